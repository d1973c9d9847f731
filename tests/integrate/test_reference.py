"""The CVODE reference against closed forms, conservation laws and an independent integrator.

Tolerances: hertzode's default rtol is 1e-12, a target for the global error; measured
errors of the final velocities are ~2e-11 v0 for 20 grains (docs, "Accuracy").  Every
check below asks for 1e-10, which leaves a factor of about 5.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import hyp2f1

import hertzode.integrate.cvode.direct as direct
import hertzode.integrate.driver as driver
from case_factory import V0, D
from case_factory import steel_chain as mono
from event_checks import assert_alternates, assert_same_events, time_tolerance
from hertzode.api import solve_reference
from hertzode.integrate.events import CLOSE, FORCE_MAXIMUM, OPEN
from hertzode.integrate.records import EventLog
from hertzode.integrate.run import RunInterrupted
from hertzode.model import TAU0_CONSTANT, build_system, closing_speeds
from hertzode.model.params import (
    STEEL,
    Case,
    Chain,
    InitialState,
    OutputOptions,
    ReferenceOptions,
    Wall,
)
from oracle import Oracle


def one_pass(case, times=(0.0,), **out):
    """Solve with explicit sample times (one pass)."""
    return solve_reference(case.replace(output=OutputOptions(times=tuple(times), **out)))


# ---------------------------------------------------------------- N = 1, closed form
@pytest.fixture(scope="module")
def single():
    case = mono(1)
    s = build_system(case)
    m, k0 = s.mass[0], s.stiffness[0]
    delta = (5 * m * V0**2 / (4 * k0)) ** 0.4
    tau0 = TAU0_CONSTANT * delta / V0
    return case, delta, tau0, k0 * delta**1.5


def test_single_grain_maximum_contact_time_and_rebound(single):
    case, _, tau0, f0 = single
    ds = one_pass(case)
    kind = ds.event_kind.values
    assert list(kind) == [FORCE_MAXIMUM, OPEN]
    t_max, t_open = ds.event_time.values
    # closed form (docs, "Theory"): tau_0 = 1.4716... delta/v0, contact time 2 tau_0
    assert t_max == pytest.approx(tau0, rel=1e-10)
    assert t_open == pytest.approx(2 * tau0, rel=1e-10)
    assert ds.event_force.values[0] == pytest.approx(f0, rel=1e-10)
    assert ds.attrs["largest_wall_force"] == pytest.approx(f0, rel=1e-10)
    assert ds.final_velocity.values[0] == pytest.approx(+V0, rel=1e-10)
    assert ds.attrs["collision_ended"] == 1
    assert ds.attrs["end_time"] == pytest.approx(2 * tau0, rel=1e-10)


def test_single_grain_overlap_follows_closed_form_loading_branch(single):
    case, delta, tau0, _ = single
    z = delta * np.array([1e-6, 1e-3, 0.1, 0.5, 0.9, 0.99, 0.999999])
    t = (z / V0) * hyp2f1(0.5, 0.4, 1.4, (z / delta) ** 2.5)
    # the unloading branch mirrors the loading one: z(2 tau0 - t) = z(t)
    times = np.concatenate([t, (2 * tau0 - t)[::-1]])
    ds = one_pass(case, times)
    got = ds.overlap.sel(contact=0).values
    want = np.concatenate([z, z[::-1]])
    # 1e-10 relative in z; near the end of unloading z -> 0 and an overlap error is a
    # time error: allow the overlap of a 1e-12 tau_0 shift (v0 * 1e-12 tau_0 ~ 1.4e-18 m)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=V0 * 1e-12 * tau0)


# ------------------------------------------------------- conservation laws, N = 2, 5, 20
CHAINS = {
    "mono-2": Chain.mono(2, D, STEEL),
    "mono-5": Chain.mono(5, D, STEEL),
    "mono-20": Chain.mono(20, D, STEEL),
    "light-5": Chain.mono(5, D, STEEL).with_impurity(3, mass_ratio=0.3),
    "heavy-20": Chain.mono(20, D, STEEL).with_impurity(5, mass_ratio=3.0),
    "light-2": Chain.mono(2, D, STEEL).with_impurity(1, mass_ratio=0.5),
}


def gauss_wall_impulse(case, ds, nodes=200):
    """Wall impulse by composite Gauss-Legendre quadrature over the wall-contact intervals.

    Independent of the integrator's impulse state.  Each interval is cut into one panel
    per wall-force maximum in it (the force oscillates), each panel with ``nodes``
    nodes.  The force behaves as (t - a)^(3/2) at the ends of an interval, where
    Gauss-Legendre converges as n^-5: 200 nodes leave ~1e-12 of the end panels.
    """
    et, ec, ek = ds.event_time.values, ds.event_contact.values, ds.event_kind.values
    wall = ec == 0
    starts, ends = [0.0], []
    for t, k in zip(et[wall], ek[wall], strict=True):
        if k == OPEN:
            ends.append(t)
        elif k == CLOSE:
            starts.append(t)
    assert len(starts) == len(ends)
    maxima = et[wall & (ek == FORCE_MAXIMUM)]
    x, w = np.polynomial.legendre.leggauss(nodes)
    times, weights = [], []
    for a, b in zip(starts, ends, strict=True):
        panels = 1 + int(((maxima > a) & (maxima < b)).sum())
        edges = np.linspace(a, b, panels + 1)
        for lo, hi in itertools.pairwise(edges):
            times.append(0.5 * (hi - lo) * x + 0.5 * (lo + hi))
            weights.append(0.5 * (hi - lo) * w)
    ts = np.concatenate(times)
    order = np.argsort(ts)
    dq = one_pass(case, ts[order])
    return float(np.dot(np.concatenate(weights)[order], dq.wall_force.values))


@pytest.mark.parametrize("name", list(CHAINS))
def test_energy_and_momentum_impulse_balance(name):
    case = Case(chain=CHAINS[name], wall=Wall(material=STEEL), initial=InitialState(V0))
    ds = solve_reference(case.replace(output=OutputOptions(samples=400)))
    m = ds.mass.values
    e0 = 0.5 * (m * V0**2).sum()
    # energy at every sample and at the end, recomputed here from the Dataset
    k = ds.stiffness.values
    z = ds.overlap.values
    elastic = (0.4 * k * np.where(z > 0, z, 0.0) ** 2.5).sum(axis=1)
    e = 0.5 * (m * ds.velocity.values**2).sum(axis=1) + elastic
    assert np.max(np.abs(e - e0)) / e0 < 1e-10
    e_end = 0.5 * (m * ds.final_velocity.values**2).sum()
    assert abs(e_end - e0) / e0 < 1e-10
    assert ds.attrs["energy_error"] < 1e-10
    # momentum change = wall impulse, both from the impulse state and by quadrature
    p0 = -(m * V0).sum()
    dp = (m * ds.final_velocity.values).sum() - p0
    impulse = gauss_wall_impulse(case, ds)
    assert abs(dp - impulse) / abs(p0) < 1e-10
    # the impulse state is integrated like the rest of the state: 1e-10 of its size
    assert abs(ds.wall_impulse.values[-1] - impulse) / abs(impulse) < 1e-10


# ------------------------------------------------------------- tolerance convergence
@pytest.mark.parametrize("n", [20, 100])
def test_rtol_is_the_global_error(n):
    """``rtol`` is a target for the global error of the final velocities: at rtol 1e-6,
    1e-8, 1e-10 and the default 1e-12 the error against an independent integrator
    (``tests/oracle.py``, DOP853 at rtol 3e-14; its own error 1.6e-13 v0 at 20 grains,
    8.3e-13 at 100) must lie within 3 x rtol v0 plus the oracle's error, and must
    shrink as rtol does.  Measured: 0.07 to 1.1 x rtol (20 grains), 0.16 to 2.5 x
    (100).  With CVODE's old floor (1e-15) the default was 3.5 x and 8.2 x rtol."""

    case = mono(n)
    s = build_system(case)
    ref = Oracle.from_system(s).solve(rtol=3e-14, atol_fac=1e-5)["v_end"]
    oracle_error = 1.6e-13 if n == 20 else 8.3e-13
    errors = []
    for rtol in (1e-6, 1e-8, 1e-10, 1e-12):
        ds = one_pass(mono(n, reference=ReferenceOptions(rtol=rtol)))
        assert ds.attrs["collision_ended"] == 1
        err = np.max(np.abs(ds.final_velocity.values - ref)) / V0
        assert err < 3 * rtol + oracle_error, (rtol, err)
        errors.append(err)
    assert errors == sorted(errors, reverse=True), errors


# ------------------------------------------------------------- independent integrator
def test_dop853_agrees_on_five_grains():
    """scipy's DOP853 at rtol 1e-13 on a formulation written here from scratch.

    State: lab positions and velocities; the force law max(z, 0)^(3/2) is written out
    again; no events.  After the last contact opens the velocities are constant, so the
    final velocities are read at a time past the reference's end.
    """
    case = mono(5)
    s = build_system(case)
    ds = one_pass(case)
    n, m, r, k = 5, s.mass, s.radius, s.stiffness

    def f(t, y):
        x, v = y[:n], y[n:]
        z = np.empty(n)
        z[0] = r[0] - x[0]
        z[1:] = r[:-1] + r[1:] - np.diff(x)
        force = k * np.where(z > 0, z, 0.0) ** 1.5
        acc = (force - np.append(force[1:], 0.0)) / m
        return np.concatenate([v, acc])

    x0 = r[0] + np.concatenate([[0.0], np.cumsum(r[:-1] + r[1:])])
    y0 = np.concatenate([x0, -V0 * np.ones(n)])
    t_end = 1.2 * ds.attrs["end_time"]
    sol = solve_ivp(f, (0, t_end), y0, method="DOP853", rtol=1e-13, atol=1e-22)
    assert sol.success
    v_dop = sol.y[n:, -1]
    assert np.max(np.abs(v_dop - ds.final_velocity.values)) / V0 < 1e-10


# ------------------------------------------------------------------- long chain
def test_200_grains_run_to_their_own_end():
    ds = one_pass(mono(200))
    assert ds.attrs["collision_ended"] == 1
    v = ds.final_velocity.values
    assert np.all(np.diff(v) >= -1e-12 * V0)
    assert v[0] >= 0
    ec, ek = ds.event_contact.values, ds.event_kind.values
    for c in range(200):
        seq = ek[(ec == c) & (ek != FORCE_MAXIMUM)]
        # contacts start closed (barely touching): open, close, open, ..., ending open
        assert len(seq) >= 1
        assert np.all(seq[0::2] == OPEN) and np.all(seq[1::2] == CLOSE), c
        assert seq[-1] == OPEN
    # the precursor ahead of the wave must not produce events: every contact's first
    # event is a real force maximum, well above round-off
    first_max = ds.event_force.values[ek == FORCE_MAXIMUM]
    assert first_max.min() > 1e-6 * ds.attrs["force_scale"]
    # energy of a 200-grain run
    assert ds.attrs["energy_error"] < 1e-10


# ------------------------------------------------------------ events and samples
def test_event_functions_vanish_at_the_located_events():
    ds = one_pass(mono(5), event_states=True)
    s = build_system(mono(5))
    kinds = ds.event_kind.values
    contact = ds.event_contact.values
    z = ds.event_overlap.values[np.arange(kinds.size), contact]
    L = s.length_scale
    openings = kinds == OPEN
    # located on the interpolant to a few ulps in time: |z| <= |dz/dt| * few ulp(t)
    assert np.all(np.abs(z[openings]) < 1e-12 * L)
    wall_max = (kinds == FORCE_MAXIMUM) & (contact == 0)
    v1 = ds.event_velocity.values[wall_max, 0]
    assert np.all(np.abs(v1) < 1e-12 * V0)


def test_samples_do_not_change_the_solution():
    a = one_pass(mono(10))
    b = one_pass(mono(10), times=np.linspace(0, 1e-4, 777))
    np.testing.assert_array_equal(a.final_velocity.values, b.final_velocity.values)
    np.testing.assert_array_equal(a.event_time.values, b.event_time.values)


def test_scaling_law_in_units_of_L_and_T():
    """In units (L, T, F*) the motion depends only on N, mass ratios and k0/kg."""
    base = mono(6, v0=0.1)
    other = Case(
        chain=Chain.mono(6, 2e-3, STEEL),
        wall=Wall(material=STEEL),
        initial=InitialState(velocity=1.3),
    )
    out = []
    for case in (base, other):
        s = build_system(case)
        ds = one_pass(case)
        out.append(
            (
                ds.event_time.values / s.time_scale,
                ds.event_force.values / s.force_scale,
                ds.final_velocity.values / s.v_ref,
            )
        )
    for a, b in zip(out[0], out[1], strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)


def test_gapped_chain_closes_contacts_at_the_free_flight_time():
    # grain 2 catches grain 1 across a 1 um gap at 0.1 m/s relative speed: t = 1e-5 s,
    # long before grain 1 crosses its 10 um wall gap (1e-4 s in free flight)
    case = Case(
        chain=Chain.mono(3, D, STEEL),
        wall=Wall(rigid=True),
        initial=InitialState(velocity=(0.1, 0.2, 0.2), gap=(1e-6, 0.0), wall_gap=1e-5),
    )
    ds = one_pass(case)
    ek, ec, et = ds.event_kind.values, ds.event_contact.values, ds.event_time.values
    # free flight is exact in the model: the closing time to 1e-12 relative
    assert et[(ec == 1) & (ek == CLOSE)][0] == pytest.approx(1e-6 / 0.1, rel=1e-12)
    assert et[(ec == 0) & (ek == CLOSE)][0] < 1e-4
    # equal speeds: the wall gap alone decides when grain 1 lands
    same = case.replace(initial=InitialState(velocity=0.1, gap=(1e-6, 0.0), wall_gap=2e-6))
    d2 = one_pass(same)
    first = d2.event_time.values[(d2.event_contact.values == 0) & (d2.event_kind.values == CLOSE)]
    assert first[0] == pytest.approx(2e-6 / 0.1, rel=1e-12)
    for d in (ds, d2):
        assert d.attrs["energy_error"] < 1e-10
        v = d.final_velocity.values
        assert np.all(np.diff(v) >= 0) and v[0] >= 0


def test_end_time_stops_the_run_and_free_flight_extends_it():
    case = mono(3)
    natural = one_pass(case)
    t_nat = natural.attrs["end_time"]
    early = one_pass(case.replace(end_time=0.5 * t_nat))
    assert early.attrs["collision_ended"] == 0
    assert early.attrs["end_time"] == 0.5 * t_nat
    late = one_pass(case.replace(end_time=3 * t_nat))
    assert late.attrs["collision_ended"] == 1
    np.testing.assert_allclose(
        late.final_velocity.values, natural.final_velocity.values, rtol=0, atol=1e-15
    )
    # positions move in free flight after the collision: x(t) = x_end + v (t - t_end)
    dx = late.final_position.values - natural.final_position.values
    np.testing.assert_allclose(dx, natural.final_velocity.values * 2 * t_nat, rtol=1e-12)


def test_rigid_wall_single_grain_uses_rigid_stiffness():
    ds = one_pass(mono(1, wall=Wall(rigid=True)))
    s = build_system(mono(1, wall=Wall(rigid=True)))
    assert s.stiffness[0] == pytest.approx(2**1.5 * s.k_grain, rel=1e-14)
    delta = (5 * s.mass[0] * V0**2 / (4 * s.stiffness[0])) ** 0.4
    assert ds.event_time.values[0] == pytest.approx(TAU0_CONSTANT * delta / V0, rel=1e-10)
    assert math.isclose(ds.final_velocity.values[0], V0, rel_tol=1e-10)


def test_end_time_inside_a_step_with_later_events():
    """Regression: events after the end time, in the same CVODE step, must not count.

    With 11 grains on a soft wall (k0 = 0.1 k_g) a contact changes shortly after
    t = 5.6e-4 s; the run must stop at the end time with nothing logged past it.
    """
    kg = build_system(mono(2)).k_grain
    case = Case(
        chain=Chain.mono(11, D, STEEL),
        wall=Wall(stiffness=0.1 * kg),
        initial=InitialState(V0),
        end_time=5.6e-4,
        output=OutputOptions(interval=1e-5),
    )
    ds = solve_reference(case)
    assert ds.attrs["end_time"] == 5.6e-4
    assert ds.event_time.values.max() <= 5.6e-4
    assert ds.time.values.max() <= 5.6e-4
    # samples k * 1e-5 <= 5.6e-4 (56 * 1e-5 rounds above 5.6e-4 in binary)
    assert ds.sizes["time"] == int(np.sum(np.arange(100) * 1e-5 <= 5.6e-4))
    # the same run to the end of the collision logs the same events up to 5.6e-4
    full = one_pass(case.replace(end_time=None))
    early = full.event_time.values <= 5.6e-4
    np.testing.assert_array_equal(full.event_time.values[early], ds.event_time.values)


@pytest.mark.parametrize(
    "case",
    [
        mono(1),
        Case(
            chain=Chain.mono(6, D, STEEL).with_impurity(3, mass_ratio=0.4),
            wall=Wall(stiffness=2e9),
            initial=InitialState(velocity=(0.1, 0.12, 0.1, 0.1, 0.3, 0.1), gap=1e-7),
        ),
        mono(30),
    ],
    ids=["single", "impure-gapped", "mono-30"],
)
def test_direct_backend_is_bit_identical(case):
    """The ctypes backend runs the same SUNDIALS library with the same settings and the
    same right-hand side, so it must take the very same steps: equality is exact."""
    out = {}
    for backend in ("sksundae", "direct"):
        c = case.replace(
            reference=ReferenceOptions(backend=backend, nonlinear_solver="newton"),
            output=OutputOptions(samples=50) if case.end_time else OutputOptions(times=(0.0,)),
        )
        out[backend] = solve_reference(c)
    a, b = out["sksundae"], out["direct"]
    for name in ("final_velocity", "event_time", "event_force", "velocity", "overlap"):
        np.testing.assert_array_equal(a[name].values, b[name].values)
    for key in ("count_steps", "count_rhs_calls", "count_restarts"):
        assert a.attrs[key] == b.attrs[key], key


def test_backends_agree_under_gravity():
    """Under gravity the velocity anchor moves when a velocity drifts v0 from it: the
    direct backend shifts CVODE's solution in place, scikit-sundae (which gives no access
    to CVODE's history) restarts, so the steps differ.  The results must agree to the
    tolerance: measured 1.4e-13 v0 in the final velocities, 4.1e-13 in the samples,
    2.5e-14 T in the event times, with the same events."""
    case = Case(
        chain=Chain.mono(4, D, STEEL),
        wall=Wall(rigid=True),
        initial=InitialState(velocity=1e-3, overlap=2e-7, wall_overlap=2e-7),
        gravity=9.81,
        end_time=2e-4,
        output=OutputOptions(samples=50),
    )
    out = {
        backend: solve_reference(
            case.replace(reference=ReferenceOptions(backend=backend, nonlinear_solver="newton"))
        )
        for backend in ("sksundae", "direct")
    }
    a, b = out["sksundae"], out["direct"]
    s = build_system(case)
    assert a.attrs["count_reanchors"] > 10 and b.attrs["count_reanchors"] > 10
    assert a.attrs["count_steps"] > b.attrs["count_steps"]  # the restarts cost steps
    v = s.v_ref
    np.testing.assert_allclose(a.final_velocity.values, b.final_velocity.values, atol=2e-12 * v)
    np.testing.assert_allclose(a.velocity.values, b.velocity.values, atol=2e-12 * v)
    assert_same_events(a, b, tol=1e-12 * s.time_scale, names=("sksundae", "direct"))


@pytest.mark.parametrize(
    "case",
    [
        mono(20),
        Case(
            chain=Chain.mono(12, D, STEEL).with_impurity(1, mass_ratio=0.05),
            wall=Wall(rigid=True),
            initial=InitialState(velocity=0.1),
        ),
        Case(
            chain=Chain.mono(12, D, STEEL).with_impurity(2, mass_ratio=20.0),
            wall=Wall(stiffness=1e8),
            initial=InitialState(velocity=(0.1, 0.3, 0.1, 0.05, 0.1, 0.2) * 2, gap=2e-7),
        ),
        # at rest inside, the closing speeds are zero in exact arithmetic and flicker at
        # round-off with Newton: no maxima may come of it (speed hysteresis)
        Case(
            chain=Chain.mono(20, D, STEEL),
            wall=Wall(material=STEEL),
            initial=InitialState(velocity=0.1, overlap=1e-7, wall_overlap=1e-7),
        ),
    ],
    ids=["mono-20", "light-rigid", "heavy-soft-gapped", "precompressed"],
)
def test_fixed_point_and_newton_agree(case):
    """The default direct backend solves each Adams step by fixed-point iteration; Newton
    (scikit-sundae's only choice) must give the same physics within the tolerance.

    Both runs are at rtol 1e-12, whose measured global errors are 2e-11 to 1.5e-10 v0
    on such chains (docs, "Accuracy"); 5e-10 v0 is the bound on their difference,
    and the events must agree contact by contact within the time tolerance of that
    bound (``tests/event_checks.py``).
    """
    out = {}
    for solver in ("fixedpoint", "newton"):
        c = case.replace(
            reference=ReferenceOptions(backend="direct", nonlinear_solver=solver),
            output=OutputOptions(times=(0.0,), event_states=True),
        )
        out[solver] = solve_reference(c)
    a, b = out["fixedpoint"], out["newton"]
    assert a.attrs["cvode_nonlinear_solver"] == "fixedpoint"
    assert b.attrs["cvode_nonlinear_solver"] == "newton"
    assert a.attrs["cvode_nonlinear_solver_description"].startswith("fixed-point")
    assert b.attrs["cvode_nonlinear_solver_description"].startswith("Newton")
    assert a.attrs["cvode_max_order"] == b.attrs["cvode_max_order"] == 8
    v0 = np.abs(np.atleast_1d(case.initial.velocity)).max()
    dv = np.abs(a["final_velocity"].values - b["final_velocity"].values).max() / v0
    assert dv < 5e-10, dv
    tol = time_tolerance(a, build_system(case), 5e-10)
    assert_same_events(a, b, tol=tol, names=("fixed point", "Newton"))
    assert_alternates(a)
    # and the default is fixed point with order 8 on this backend
    d = solve_reference(case.replace(output=OutputOptions(times=(0.0,))))
    np.testing.assert_array_equal(d["final_velocity"].values, a["final_velocity"].values)


def test_maxima_located_in_compiled_code_match_the_python_driver(monkeypatch):
    """The direct backend locates force maxima inside its compiled loop unless event
    states are kept (then the Python driver does, on the same interpolant).  Both run
    the same iteration, so the event logs must be equal bit for bit, also when the
    maxima buffer fills up and is emptied many times (capacity forced down to 4 N = 48)."""

    case = mono(12).replace(reference=ReferenceOptions(backend="direct"))
    plain = solve_reference(case.replace(output=OutputOptions(times=(0.0,))))
    with_states = solve_reference(
        case.replace(output=OutputOptions(times=(0.0,), event_states=True))
    )
    monkeypatch.setattr(direct.DirectCVODE, "MAXIMA_BUFFER", 20)
    monkeypatch.setattr(EventLog, "CAPACITY", 1)  # and the event log grows often
    small = solve_reference(case.replace(output=OutputOptions(times=(0.0,))))
    n_max = int((plain["event_kind"].values == FORCE_MAXIMUM).sum())
    assert n_max > 50  # many more maxima than the forced buffer holds
    for other in (with_states, small):
        for name in ("event_time", "event_contact", "event_kind", "event_force", "final_velocity"):
            np.testing.assert_array_equal(plain[name].values, other[name].values, err_msg=name)
        assert other.attrs["count_steps"] == plain.attrs["count_steps"]


@pytest.mark.parametrize("backend", ["direct", "sksundae"])
def test_results_do_not_depend_on_how_often_python_looks_in(monkeypatch, backend):
    """The step loop hands back to Python every STEPS_PER_CALL steps; the scan buffers'
    rows take turns holding a step's start and end in the compiled loop.  Stopping it
    after 1, 2 or 3 steps (either row last, the loop run out or broken off) must give
    the very same run, event for event and bit for bit, as stopping it rarely."""

    case = Case(
        chain=Chain.mono(12, D, STEEL).with_impurity(4, mass_ratio=0.3),
        wall=Wall(material=STEEL),
        initial=InitialState(velocity=V0),
        reference=ReferenceOptions(backend=backend),
        output=OutputOptions(samples=40),  # (a sample time ends a call too)
    )
    rare = solve_reference(case)
    assert rare.attrs["count_steps"] > 1000
    if backend == "direct":
        plain_advance, calls = direct.DirectCVODE.advance, []

        def advance(self, t_start, t_out, t_stop, max_steps, drift_limit, scan):
            """On return row 1 of the scan buffers is the end of the last step, row 0
            its start if the loop broke off (candidates, a sample time), its end too if
            the loop ran out of steps."""
            out = plain_advance(self, t_start, t_out, t_stop, max_steps, drift_limit, scan)
            steps, nc, _flag, t0, t1, y0, y1 = out
            if steps:
                ran_out = steps == max_steps and not nc and t1 < t_stop
                ya, ta = (y1, t1) if ran_out else (y0, t0)
                for row, y, t in ((0, ya, ta), (1, y1, t1)):
                    s = np.empty(y.size // 2)
                    closing_speeds(t, y, scan.velocity0, scan.gravity, s)
                    np.testing.assert_array_equal(scan.z[row], y[1::2])
                    np.testing.assert_array_equal(scan.s[row], s)
                calls.append((steps, nc, ran_out))
            return out

        monkeypatch.setattr(direct.DirectCVODE, "advance", advance)
    for every in (1, 2, 3):
        monkeypatch.setattr(driver, "STEPS_PER_CALL", every)
        often = solve_reference(case)
        for name in ("event_time", "event_kind", "event_force", "final_velocity", "velocity"):
            np.testing.assert_array_equal(
                rare[name].values, often[name].values, err_msg=f"{name}, {every=}"
            )
        for key in ("count_steps", "count_rhs_calls", "count_restarts"):
            assert rare.attrs[key] == often.attrs[key], (key, every)
    if backend == "direct":  # the checks above ran on calls of every kind
        assert {steps for steps, _, _ in calls} >= {1, 2, 3}
        kinds = {
            ("candidates" if nc else "ran out" if ran_out else "sample") for _, nc, ran_out in calls
        }
        assert kinds == {"candidates", "ran out", "sample"}


def test_maxima_on_a_few_rows_of_the_interpolant_are_bit_identical(monkeypatch):
    """The compiled loop interpolates only the five state components a force maximum
    reads, straight from CVODE's Nordsieck array (O(q), not O(q N)), with CVodeGetDky's
    own operations in its order.  The check that this matches CVodeGetDky must pass here
    (else the fast path is silently off), and a run on it must give the very same event
    log, interpolation count and steps as a run on CVodeGetDky of the whole state."""

    assert direct.local_interp_ok()
    case = Case(
        chain=Chain.mono(40, D, STEEL).with_impurity(7, mass_ratio=0.3),
        wall=Wall(material=STEEL),
        initial=InitialState(velocity=V0),
        reference=ReferenceOptions(backend="direct"),
        output=OutputOptions(times=(0.0,)),
    )
    fast = solve_reference(case)
    monkeypatch.setattr(direct, "local_interp_ok", lambda: False)
    slow = solve_reference(case)
    n_max = int((fast["event_kind"].values == FORCE_MAXIMUM).sum())
    assert n_max > 500
    for name in ("event_time", "event_contact", "event_kind", "event_force", "final_velocity"):
        np.testing.assert_array_equal(fast[name].values, slow[name].values, err_msg=name)
    for key in ("count_steps", "count_interpolations", "count_rhs_calls"):
        assert fast.attrs[key] == slow.attrs[key], key


def _record_solvers(monkeypatch, after_init=None) -> list:
    """Every DirectCVODE made from now on, kept alive (so its counters can be read);
    every fast path's check runs first, so that its probe solvers are not counted."""

    for check in (direct.fused_prediction_ok, direct.local_interp_ok,
                  direct.fast_error_weights_ok, direct.fused_scale_add_ok,
                  direct.fast_scale_ok, direct.fused_fixed_point_ok,
                  direct.fast_norm_ok):  # fmt: skip
        check()
    solvers = []
    original = direct.DirectCVODE.__init__

    def keeping_init(self, *args, **kwargs):
        original(self, *args, **kwargs)
        if after_init is not None:
            after_init(self)
        solvers.append(self)

    monkeypatch.setattr(direct.DirectCVODE, "__init__", keeping_init)
    return solvers


def _fast_path_case(**reference) -> Case:
    """25 grains, an impurity and gaps, on the direct backend (samples: two passes)."""
    return Case(
        chain=Chain.mono(25, D, STEEL).with_impurity(4, mass_ratio=3.0),
        wall=Wall(material=STEEL),
        initial=InitialState(velocity=V0, gap=2e-8),
        reference=ReferenceOptions(backend="direct", **reference),
        output=OutputOptions(samples=40),
    )


def _assert_same_run(fast, slow) -> None:
    """Bit for bit the same run: samples, events, final state and counters."""
    for name in ("final_velocity", "velocity", "overlap", "event_time", "event_force"):
        np.testing.assert_array_equal(fast[name].values, slow[name].values, err_msg=name)
    for key in ("count_steps", "count_rhs_calls", "count_restarts"):
        assert fast.attrs[key] == slow.attrs[key], key


@pytest.mark.parametrize("solver, order", [("fixedpoint", 8), ("newton", 8), ("fixedpoint", 12)])
def test_fused_prediction_takes_the_very_same_steps(monkeypatch, solver, order):
    """CVODE's prediction (36 passes over the state at order 8) runs as one pass on the
    direct backend up to order 8, with the same additions in the same order (above it,
    CVODE's own passes): a run must be bit for bit the run without it, and every
    prediction must have gone through the interception."""
    from hertzode.integrate.cvode import prediction

    assert direct.fused_prediction_ok()
    solvers = _record_solvers(monkeypatch)
    case = _fast_path_case(nonlinear_solver=solver, max_order=order)
    fast = solve_reference(case)
    assert solvers and all(cv.zn_state is not None for cv in solvers)
    for cv in solvers:
        seen, fused = int(cv.zn_state[prediction.ZN_COUNT]), int(cv.zn_state[prediction.ZN_FUSED])
        assert seen >= fast.attrs["count_steps"] // len(solvers) and fused > 0
        if order <= 8:
            assert fused == seen
        else:
            assert fused < seen  # orders 9 and up ran on CVODE's own passes
    runs = len(solvers)
    monkeypatch.setattr(direct, "fused_prediction_ok", lambda: False)
    slow = solve_reference(case)
    assert len(solvers) > runs and all(cv.zn_state is None for cv in solvers[runs:])
    _assert_same_run(fast, slow)


@pytest.mark.parametrize("solver", ["fixedpoint", "newton"])
def test_one_pass_weights_and_correction_take_the_very_same_steps(monkeypatch, solver):
    """CVODE's error weights (three passes over the state per step) and its correction of
    the Nordsieck array (q + 1 passes) run as one pass each on the direct backend, and
    N_VScale compiled here, with the same operations per component in the same order:
    a run must be bit for bit the run without them, and every solver of the run must
    have taken them."""
    from hertzode.integrate.cvode import callbacks, nvector

    assert direct.fast_error_weights_ok() and direct.fused_scale_add_ok()
    assert direct.fast_scale_ok()
    solvers = _record_solvers(monkeypatch)
    case = _fast_path_case(nonlinear_solver=solver)
    fast = solve_reference(case)
    assert solvers and all(cv.fast_ewt and cv.fused_scale_add and cv.fast_scale for cv in solvers)
    zn0 = solvers[-1].nordsieck_heads()[0]  # CVODE's vectors inherited the operation
    assert nvector.op_address(zn0, "ScaleAddMulti") == callbacks.scale_add_multi_c.address
    runs = len(solvers)
    monkeypatch.setattr(direct, "fast_error_weights_ok", lambda: False)
    monkeypatch.setattr(direct, "fused_scale_add_ok", lambda: False)
    monkeypatch.setattr(direct, "fast_scale_ok", lambda: False)
    slow = solve_reference(case)
    assert all(not (cv.fast_ewt or cv.fused_scale_add or cv.fast_scale) for cv in solvers[runs:])
    assert "error weights" in fast.attrs["cvode_fast_paths"]
    assert "error weights" not in slow.attrs["cvode_fast_paths"]
    _assert_same_run(fast, slow)


@pytest.mark.parametrize("max_iterations", [3, 2])
def test_fused_fixed_point_takes_the_very_same_steps(monkeypatch, max_iterations):
    """CVODE's fixed-point iteration (six passes over the state per iteration) runs in
    two on the direct backend, with the same operations per component in the same order
    and CVODE's own convergence test: a run must be bit for bit the run without it (its
    counters too), every solve of every solver must have run in the fused iteration;
    with two iterations allowed, through convergence failures (which this case takes
    with SUNDIALS' fixed-step bounds, (0, 1.5), and not with hertzode's)."""
    from hertzode.integrate.cvode import nonlinear

    assert direct.fused_fixed_point_ok()
    if max_iterations == 2:
        monkeypatch.setattr(direct.DirectCVODE, "FIXED_STEP_BOUNDS", (0.0, 1.5))

    def fewer_iterations(cv):
        if cv.NLS is not None:
            cv.lib["CVodeSetMaxNonlinIters"](cv.mem, max_iterations)

    solvers = _record_solvers(monkeypatch, fewer_iterations)
    case = _fast_path_case(nonlinear_solver="fixedpoint")
    fast = solve_reference(case)
    assert solvers and all(cv.fused_fp for cv in solvers)
    assert sum(int(cv.fp_state[nonlinear.FP_SOLVES]) for cv in solvers) >= fast.attrs["count_steps"]
    counts = [cv.counters() for cv in solvers]
    runs = len(solvers)
    monkeypatch.setattr(direct, "fused_fixed_point_ok", lambda: False)
    slow = solve_reference(case)
    assert len(solvers) > runs and all(not cv.fused_fp for cv in solvers[runs:])
    assert [cv.counters() for cv in solvers[runs:]] == counts
    if max_iterations == 2:
        assert sum(c[3] for c in counts) > 0  # convergence failures were taken
    assert "fixed-point iteration in two passes" in fast.attrs["cvode_fast_paths"]
    assert "fixed-point iteration" not in slow.attrs["cvode_fast_paths"]
    _assert_same_run(fast, slow)


def test_interrupt_after_maxima_are_logged_keeps_events_within_the_run(monkeypatch):
    """A KeyboardInterrupt just after the compiled loop's maxima entered the event log
    (before the driver moved its last good time on): the partial run must hold exactly
    the full run's events up to its own end time, none beyond."""

    case = mono(12).replace(
        reference=ReferenceOptions(backend="direct"), output=OutputOptions(times=(0.0,))
    )
    full = solve_reference(case)
    original = EventLog.extend_maxima
    calls = {"n": 0}

    def interrupting(self, t, contact, force):
        original(self, t, contact, force)
        if t.size:
            calls["n"] += 1
            if calls["n"] == 5:
                raise KeyboardInterrupt

    monkeypatch.setattr(EventLog, "extend_maxima", interrupting)
    with pytest.raises(RunInterrupted) as info:
        solve_reference(case)
    cut = info.value.result
    end = float(cut.attrs["end_time"])
    t = cut["event_time"].values
    assert 0 < t.size < full.sizes["event"]
    assert np.all(t <= end), (t.max(), end)
    k = t.size
    for name in ("event_time", "event_contact", "event_kind", "event_force"):
        np.testing.assert_array_equal(cut[name].values, full[name].values[:k], err_msg=name)
    # and nothing of the full run up to that end is missing
    assert full["event_time"].values[k] > end


@pytest.mark.parametrize(
    ("speeds", "expected"),
    [
        # grain 1 at rest on the wall, grain 2 leaving: nothing can ever happen
        ((0.0, -0.1), (0.0, 0.1)),
        # every grain moving away
        ((-0.1, -0.1), (0.1, 0.1)),
        # a Newton's cradle: grain 1 bounces off the wall and hands its speed to grain 2,
        # which then moves as fast as grain 3; exactly (0, 0.1, 0.1) in exact arithmetic,
        # and the end must not hang on grain 1's round-off speed (-1.3e-14 m/s)
        ((0.1, 0.0, -0.1), (0.0, 0.1, 0.1)),
    ],
    ids=["at-rest-and-leaving", "all-leaving", "cradle"],
)
def test_runs_end_when_nothing_can_meet(speeds, expected):
    case = Case(
        chain=Chain.mono(len(speeds), D, STEEL),
        wall=Wall(material=STEEL),
        initial=InitialState(velocity=speeds),
    )
    ds = one_pass(case)
    assert ds.attrs["collision_ended"] == 1
    if speeds[0] <= 0.0:
        assert ds.attrs["end_time"] == 0.0
        assert ds.sizes["event"] == 0
    # equal masses exchange speeds: the final velocities are exact to the tolerance
    np.testing.assert_allclose(ds.final_velocity.values, expected, rtol=0, atol=1e-12 * V0)
