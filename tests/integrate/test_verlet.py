"""The velocity-Verlet baseline against closed forms, invariants and the reference.

Verlet is second order: its errors scale as dt^2, so halving the step divides them by
4 (observed order log2(4) = 2).  The reference's final velocities are accurate to
~2e-11 v0 (rtol 1e-12), at least 1e4 times below every Verlet error measured here, so
the reference stands in for the exact solution.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from case_factory import ROOT, V0, D
from case_factory import steel_chain as mono
from hertzode.api import solve_reference, solve_verlet
from hertzode.integrate.events import CLOSE, FORCE_MAXIMUM, OPEN
from hertzode.integrate.step_events import (
    ULP_FACTOR,
    contact_thresholds,
    event_threshold,
    sampled_events,
)
from hertzode.integrate.verlet import EVENT_THRESHOLD, check_dt, integrate_verlet
from hertzode.io.cases import load_case
from hertzode.model import TAU0_CONSTANT, build_system
from hertzode.model.params import STEEL, Case, Chain, InitialState, OutputOptions
from hertzode.model.system import contact_forces, initial_closed
from hertzode.studies.verify import convergence

DTS = (4e-8, 2e-8, 1e-8)


def column(n: int = 5, g: float = 9.81, speed: float = 1e-4, end: float = 5e-4, **out) -> Case:
    """A column resting on the wall under gravity, kicked toward it at ``speed``.

    Overlaps start at the static equilibrium z_j = (g sum_{i>j} m_i / k_j)^(2/3)
    (1-2.5e-8 m for g = 9.81); the kick's amplitude speed/omega ~ 3e-9 m is well below
    them, so no contact ever opens and the motion is smooth.
    """
    base = mono(n)
    s = build_system(base)
    z = (g * np.cumsum(s.mass[::-1])[::-1] / s.stiffness) ** (2.0 / 3.0)
    return Case(
        chain=base.chain,
        wall=base.wall,
        initial=InitialState(speed, overlap=tuple(z[1:]), wall_overlap=float(z[0])),
        gravity=g,
        end_time=end,
        output=OutputOptions(**(out or {"samples": 501})),
    )


def slope(dts, errs) -> float:
    return float(np.polyfit(np.log(dts), np.log(errs), 1)[0])


@pytest.mark.parametrize("which", ["smooth column", "barely touching"])
def test_observed_order_is_two(which):
    case = column() if which == "smooth column" else mono(5)
    ref = solve_reference(case)
    if which == "smooth column":
        # the case is smooth only if no contact ever opens
        assert float(ref["overlap"].min()) > 0.0
        assert not np.isin(ref["event_kind"].values, [OPEN, CLOSE]).any()
    report = convergence(case, DTS, reference=ref)
    v0 = max(case.initial.speeds(5))
    # the order computed here from the final velocities, independently of verify
    errs = [
        np.abs(solve_verlet(case, dt)["final_velocity"].values - ref["final_velocity"].values).max()
        / v0
        for dt in DTS
    ]
    order = slope(DTS, errs)
    # 0.1: the order of a second-order scheme in its asymptotic range
    assert abs(order - 2.0) < 0.1
    assert float(report["observed_order_final_velocity"]) == pytest.approx(order, abs=1e-9)
    np.testing.assert_allclose(report["largest_final_velocity_error"].values, errs, rtol=1e-9)
    # Richardson extrapolation removes the dt^2 term: at least 10x below the finest error
    assert float(report["richardson_final_velocity_error"]) < 0.1 * errs[-1]


def test_paper_step_on_twenty_grains():
    case = load_case(ROOT / "cases" / "paper" / "mono-steel.toml")
    ref = solve_reference(case)
    run = solve_verlet(case)  # dt = 1e-8 s, the paper's
    assert run.attrs["dt"] == 1e-8
    err = np.abs(run["final_velocity"].values - ref["final_velocity"].values).max() / V0
    # (dt/T)^2 = (1e-8 / 1.1e-5)^2 = 8e-7: the error must be of that size, within 10x
    assert 1e-7 < err < 1e-5
    # the same events: 20 openings, as many force maxima, no spurious precursor events
    for kind in (CLOSE, OPEN, FORCE_MAXIMUM):
        assert (run["event_kind"].values == kind).sum() == (ref["event_kind"].values == kind).sum()


def test_energy_bounded_without_drift():
    """10^6 steps of the smooth column: the energy error oscillates, O(dt^2), no drift."""
    amplitude = {}
    for dt in (4e-8, 2e-8):
        steps = 1_000_000 if dt == 2e-8 else 500_000
        end = steps * dt
        case = column(end=end, interval=1000 * dt)
        run = solve_verlet(case, dt)
        s = build_system(case)
        z = run["overlap"].values
        v = run["velocity"].values
        # energy from overlaps and velocities alone, relative to t = 0: displacements
        # x_j - x_j(0) = -sum_{i<j} (z_i - z_i(0)) keep full precision (positions near
        # 0.01 m would not: m g ulp(x) ~ 2e-20 J, the size of the signal)
        dz = z - z[0]
        dx = -np.cumsum(dz, axis=1)
        kin = 0.5 * (s.mass * v**2).sum(axis=1)
        ela = (0.4 * s.stiffness * np.maximum(z, 0) ** 2.5).sum(axis=1)
        e = kin + ela + s.gravity * (s.mass * dx).sum(axis=1)
        err = e - e[0]
        scale = 0.5 * s.mass.sum() * 1e-4**2  # the kick's kinetic energy
        k = err.size // 10
        first, last = err[:k], err[-k:]
        amplitude[dt] = np.abs(err).max() / scale
        # bounded: the same oscillation at the start and at the end (within 30 %)...
        assert np.abs(last).max() == pytest.approx(np.abs(first).max(), rel=0.3)
        # ...and no drift: the mean error moves by < 5 % of the oscillation
        assert abs(last.mean() - first.mean()) < 0.05 * np.abs(err).max()
    # O(dt^2): halving dt divides the oscillation by 4 (order 2 within 0.1)
    assert math.log2(amplitude[4e-8] / amplitude[2e-8]) == pytest.approx(2.0, abs=0.1)


def test_single_grain_converges_to_closed_form():
    case = mono(1)
    s = build_system(case)
    m, k0 = s.mass[0], s.stiffness[0]
    delta = (5 * m * V0**2 / (4 * k0)) ** 0.4
    f0 = k0 * delta**1.5
    tau0 = TAU0_CONSTANT * delta / V0
    errs = {"contact": [], "time": [], "force": [], "rebound": []}
    for dt in DTS:
        run = solve_verlet(case, dt)
        kind = run["event_kind"].values
        assert (kind == OPEN).sum() == 1 and (kind == FORCE_MAXIMUM).sum() == 1
        errs["contact"].append(abs(run["event_time"].values[kind == OPEN][0] - 2 * tau0) / tau0)
        errs["time"].append(abs(run["event_time"].values[kind == FORCE_MAXIMUM][0] - tau0) / tau0)
        errs["force"].append(abs(run["event_force"].values[kind == FORCE_MAXIMUM][0] - f0) / f0)
    for name in ("contact", "time", "force"):
        # second order within 0.1; at dt = 1e-8 (dt/tau0 = 6e-4) the error is
        # (dt/tau0)^2 = 4e-7 times a constant of order 1: below 1e-6
        assert slope(DTS, errs[name]) == pytest.approx(2.0, abs=0.1), name
        assert errs[name][-1] < 1e-6, name


def test_momentum_balance_is_exact():
    """The trapezoid wall impulse is Verlet's discrete momentum balance (round-off only)."""
    case = mono(5, output=OutputOptions(samples=201))
    run = solve_verlet(case, 2e-8)
    s = build_system(case)
    p = (s.mass * run["velocity"].values).sum(axis=1)
    # round-off: a few ulps of p0 = 2.6e-4 N s over ~1e4 steps -> < 1e-15 relative sums
    np.testing.assert_allclose(p - p[0], run["wall_impulse"].values, rtol=0, atol=1e-12 * abs(p[0]))


def test_samples_do_not_change_the_run():
    """Samples are interpolated: the final state does not depend on what is sampled."""
    a = solve_verlet(mono(5, output=OutputOptions(samples=3)), 2e-8)
    b = solve_verlet(mono(5, output=OutputOptions(interval=1e-7)), 2e-8)
    np.testing.assert_array_equal(a["final_velocity"].values, b["final_velocity"].values)
    np.testing.assert_array_equal(a["event_time"].values, b["event_time"].values)
    # the interpolated samples agree with the step values to O(dt^4): at shared times
    t = a["time"].values[1]
    j = int(np.argmin(np.abs(b["time"].values - t)))
    if abs(b["time"].values[j] - t) < 1e-15:
        np.testing.assert_allclose(
            a["velocity"].values[1], b["velocity"].values[j], rtol=0, atol=1e-12 * V0
        )


def test_no_events_ahead_of_the_wave():
    """Barely touching contacts the wave has not reached yield no events."""
    case = mono(200, end_time=5e-5, output=OutputOptions(samples=2))
    run = solve_verlet(case, 1e-8)
    contacts = run["event_contact"].values
    # the wave moves about one grain per 1e-5 s (tau_w ~ T): by 5e-5 s at most ~10
    # contacts can have changed; every contact beyond 20 must be silent
    assert contacts.size > 0 and contacts.max() < 20


@pytest.mark.parametrize(
    ("dt", "match"),
    [
        (0.0, "`dt` must be finite and > 0, got 0.0"),
        (-1.0, "`dt` must be finite and > 0, got -1.0"),
        (math.nan, "`dt` must be finite and > 0, got nan"),
        (math.inf, "`dt` must be finite and > 0, got inf"),
        ("x", "`dt` must be a number, got 'x'"),
    ],
)
def test_bad_dt(dt, match):
    with pytest.raises(ValueError, match=re.escape(match)):
        solve_verlet(mono(2), dt)


@pytest.mark.parametrize("dt", [1e-5, 1.0, 9.56e-7])
def test_dt_too_large_for_the_chain_is_refused_before_any_step(dt):
    # 5 steel grains on a steel wall: T = 9.56e-6 s (the wall contact's delta_max / v0);
    # at dt = 1e-5 s the collision never ended and solve_verlet raised RuntimeError.
    with pytest.raises(ValueError) as info:
        solve_verlet(mono(5), dt)
    message = str(info.value)
    assert message.startswith("`dt` must be < T/10 = 9.56e-07 s, where T = 9.56e-06 s")
    assert message.endswith(f"got {dt!r}")


def test_dt_limit_follows_the_lightest_contact():
    light = mono(5).replace(chain=Chain.mono(5, D, STEEL).with_impurity(3, mass_ratio=0.01))
    system = build_system(light)
    assert check_dt(1e-8, system) == 1e-8
    with pytest.raises(ValueError, match=r"here of the contact of grains 2 and 3.*got 5e-07"):
        check_dt(5e-7, system)  # below T/10 of the steel contacts, not of the light grain's


# ------------------------------------------------------------------ the shared detector
def parabola(t0: float, h: float, count: int, closed: int, peak: float = 1.0):
    """One contact (the wall's) whose overlap is peak - t^2, sampled every h from t0:
    a cubic Hermite reproduces it exactly, so every event time is known in closed form
    (close at -sqrt(peak), force maximum at 0, open at +sqrt(peak))."""
    t = t0 + h * np.arange(count)
    z = (peak - t**2)[:, None]
    s = (-2.0 * t)[:, None]
    a = np.full_like(z, 2.0)  # the wall contact's closing rate is -a_1 = ds/dt = -2
    return t, z, s, a, np.array([closed], dtype=np.int8)


def test_detector_on_a_sampled_parabola():
    """Close, force maximum and open where the closed form puts them, to round-off."""
    t, z, s, a, closed = parabola(-2.0, 0.13, 32, closed=0)
    et, ec, ek, ef = sampled_events(t, z, s, a, np.array([3.0]), np.array([1e-9]), closed, False)
    assert ek.tolist() == [CLOSE, FORCE_MAXIMUM, OPEN] and ec.tolist() == [0, 0, 0]
    np.testing.assert_allclose(et, [-1.0, 0.0, 1.0], rtol=0, atol=1e-14)
    assert ef[1] == pytest.approx(3.0, rel=1e-14) and ef[0] == ef[2] == 0.0


def test_detector_hysteresis_and_the_end_of_a_collision():
    """Overlaps within the threshold give no event; an opening that crossed zero but not
    yet -e is reported only when the collision is over."""
    eps, k = np.array([1e-3]), np.array([1.0])
    t, z, s, a, closed = parabola(-2.0, 0.13, 32, closed=0, peak=1e-4)  # peak 1e-4 < eps
    assert sampled_events(t, z, s, a, k, eps, closed, False)[0].size == 0
    # closed at t0 and last sampled just past the opening (z = 1 - 1.0003^2 > -eps)
    t, z, s, a, closed = parabola(-0.6997, 0.0017, 1001, closed=1)
    assert t[-1] > 1.0 and -eps[0] < z[-1, 0] < 0.0
    running = sampled_events(t, z, s, a, k, eps, closed, False)
    ended = sampled_events(t, z, s, a, k, eps, closed, True)
    assert running[2].tolist() == [FORCE_MAXIMUM]
    assert ended[2].tolist() == [FORCE_MAXIMUM, OPEN]
    assert ended[0][1] == pytest.approx(1.0, abs=1e-14)


def test_event_threshold_is_the_floor_or_ulps_of_the_positions():
    d = np.array([[1e-3, -2e-3, 5e-4]])
    assert event_threshold(1e-30, d, 0, 0) == ULP_FACTOR * 1e-3
    assert event_threshold(1e-30, d, 0, 1) == ULP_FACTOR * 2e-3
    assert event_threshold(1.0, d, 0, 2) == 1.0
    np.testing.assert_array_equal(
        contact_thresholds(1e-30, d, 0), ULP_FACTOR * np.array([1e-3, 2e-3, 2e-3])
    )


def test_verlet_events_are_the_detectors_on_its_own_step_ends():
    """The detector the LAMMPS import runs between samples, run on Verlet's step ends
    (sampled every step), finds Verlet's events: one detector for both."""
    dt = 1e-8
    system = build_system(mono(5))
    raw = integrate_verlet(system, dt, end_time=None, sample_interval=dt)
    keep = raw.t <= raw.t_end
    t, y = raw.t[keep], raw.y[keep]
    z = np.ascontiguousarray(y[:, 1::2])
    v = y[:, 2::2] + (system.velocity0[None, :] - system.gravity * t[:, None])
    s = np.empty_like(v)
    s[:, 0] = -v[:, 0]
    s[:, 1:] = v[:, :-1] - v[:, 1:]
    f = np.concatenate((contact_forces(system.stiffness, z), np.zeros((t.size, 1))), axis=1)
    a = (f[:, :-1] - f[:, 1:]) / system.mass[None, :] - system.gravity
    # the threshold's floor: ulps of the displacements stay below it in so short a run
    eps = np.full(system.n, EVENT_THRESHOLD * system.length_scale)
    assert ULP_FACTOR * np.abs(v).max() * raw.t_end < eps[0]
    et, ec, ek, ef = sampled_events(
        t, z, s, a, system.stiffness, eps, initial_closed(system), raw.collision_ended
    )
    order = np.lexsort((ec, et))
    assert raw.collision_ended and raw.event_time.size > 10
    np.testing.assert_array_equal(ek[order], raw.event_kind)
    np.testing.assert_array_equal(ec[order], raw.event_contact)
    # velocities come back from the samples to a few ulps: times agree to about an ulp
    # (1.4e-20 s measured), forces to 2e-16 relative
    np.testing.assert_allclose(et[order], raw.event_time, rtol=0, atol=1e-18)
    np.testing.assert_allclose(ef[order], raw.event_force, rtol=1e-14, atol=0)
