"""Damped contacts (:mod:`hertzode.model.damping`) integrated by the reference.

Checked against the independent integrator of ``tests/oracle.py`` (scipy's DOP853,
its own state, event scan and damping term written from the formula, the dissipated
energy integrated as extra state components) and against closed forms for one grain
on the wall: the first-order restitution of weak linear damping, the viscoelastic
series 1 - e = C1 beta v^(1/5) - C2 beta^2 v^(2/5) (Schwager & Poeschel), and the
speed independence of Tsuji's model.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from case_factory import V0, steel_chain
from hertzode.api import solve_reference
from hertzode.integrate.backends import choose_backend
from hertzode.model import Damping, InitialState, build_system
from hertzode.model.damping import tsuji_alpha
from hertzode.model.params import OutputOptions, ReferenceOptions
from hertzode.studies.analysis import com_restitution
from oracle import Oracle

#: One coefficient per model, chosen so that a 0.1 m/s steel grain on a steel wall
#: keeps e between about 0.85 and 0.99999 (weak to strong damping).
MODELS = {
    "velocity": 0.5,
    "mass_velocity": 2e3,
    "viscoelastic": 3e4,
    "tsuji": 0.8,
}


def damped(n: int, model: str, c: float, **options):
    return steel_chain(n, damping=Damping(model, c), **options)


def rebound(case) -> float:
    """e of one grain on the wall: rebound speed over impact speed."""
    ds = solve_reference(case)
    return float(ds["final_velocity"].values[0]) / float(-ds["initial_velocity"].values[0])


@pytest.mark.parametrize("model", sorted(MODELS))
@pytest.mark.parametrize("n", [1, 5, 20])
def test_against_the_oracle(model, n):
    """Final velocities within 1e-10 v0 and the same openings and closings as the
    oracle (rtol 1e-13), at the default rtol 1e-12: measured 1.1e-11 v0 at worst
    (20 grains, velocity damping), so the bound keeps a margin of 9; the event times
    within 1e-9 of the collision time.  The energy each contact dissipated (integrated
    with the state) within 1e-10 E(0) of the oracle's (measured 4.7e-12 at worst), and
    kinetic + elastic + dissipated energy conserved over the samples and the end
    (``energy_error``) to 1e-11 (measured 2.7e-13 at worst)."""
    case = damped(n, model, MODELS[model])
    system = build_system(case)
    ds = solve_reference(case)
    ref = Oracle.from_system(system).solve(rtol=1e-13)
    v = ds["final_velocity"].values
    assert np.abs(v - ref["v_end"]).max() <= 1e-10 * V0
    mine = [
        (t, c, k)
        for t, c, k in zip(
            ds["event_time"].values, ds["event_contact"].values, ds["event_kind"].values,
            strict=True,
        )
        if k != 3
    ]  # fmt: skip
    theirs = [e for e in ref["events"] if e[2] != 3]
    assert [(c, k) for _, c, k in mine] == [(c, k) for _, c, k in theirs]
    t_scale = float(ds["event_time"].values.max())
    assert max(abs(a[0] - b[0]) for a, b in zip(mine, theirs, strict=True)) <= 1e-9 * t_scale
    assert abs(ref["energy_err"]) <= 1e-11  # the oracle's own balance, dissipation included
    e0 = float(ds.attrs["initial_energy"])
    dissipated = ds["final_energy_dissipated"].values
    assert dissipated.sum() > 1e-6 * e0  # the damping did something
    assert np.abs(dissipated - ref["dissipated"]).max() <= 1e-10 * e0
    assert ds.attrs["energy_dissipated"] == pytest.approx(dissipated.sum(), rel=1e-15)
    assert 0.0 <= ds.attrs["energy_error"] <= 1e-11
    kinetic = 0.5 * float((system.mass * v**2).sum())  # every contact open at the end
    assert abs(kinetic + dissipated.sum() - e0) <= 1e-11 * e0
    series = ds["energy_dissipated"].values  # (time, contact): grows, ends at the end's
    assert np.all(np.diff(series, axis=0) >= -1e-12 * e0)
    assert np.abs(series[-1] - dissipated).max() <= 1e-12 * e0


@pytest.mark.parametrize("model", sorted(MODELS))
def test_the_damping_term_is_the_oracles(model):
    """The force maxima too (where dz/dt = 0, so the force there is the elastic one):
    the same count per contact, times within 1e-9 of the collision time and forces
    within 1e-9 of the largest, contact by contact (20 grains, default rtol)."""
    case = damped(20, model, MODELS[model])
    ds = solve_reference(case)
    ref = Oracle.from_system(build_system(case)).solve(rtol=1e-13)
    k = ds["event_kind"].values
    t = ds["event_time"].values[k == 3]
    f = ds["event_force"].values[k == 3]
    c = ds["event_contact"].values[k == 3]
    rt = np.array([e[0] for e in ref["fmax"]])
    rc = np.array([e[1] for e in ref["fmax"]])
    rf = np.array([e[2] for e in ref["fmax"]])
    for j in range(20):  # (maxima of two contacts a few ulps apart may swap order)
        assert np.array_equal(t[c == j].size, rt[rc == j].size)
        assert np.abs(t[c == j] - rt[rc == j]).max(initial=0.0) <= 1e-9 * t.max()
        assert np.abs(f[c == j] - rf[rc == j]).max(initial=0.0) <= 1e-9 * f.max()


def test_sksundae_agrees_with_direct():
    """The same damped chain through scikit-sundae's CVODE (Newton, its own
    interface to the right-hand side): final velocities within 1e-10 v0.  It does not
    integrate the dissipated energies: those are NaN, and so is its energy error."""
    base = damped(10, "viscoelastic", 3e4)
    a = solve_reference(base)
    b = solve_reference(base.replace(reference=ReferenceOptions(backend="sksundae")))
    diff = np.abs(a["final_velocity"].values - b["final_velocity"].values).max()
    assert diff <= 1e-10 * V0
    assert np.isnan(b.attrs["energy_error"])
    assert np.isnan(b["energy_dissipated"].values).all()


def test_newton_and_bdf_agree():
    """Newton's iteration and BDF on the damped chain (the dissipated energies lie
    outside the band the Newton matrix keeps; they do not feed back): final
    velocities within 1e-10 v0 and dissipated energies within 1e-10 E(0) of Adams
    with fixed-point iteration."""
    base = damped(20, "velocity", 2.0)
    a = solve_reference(base)
    e0 = a.attrs["initial_energy"]
    for ref in (ReferenceOptions(nonlinear_solver="newton"), ReferenceOptions(method="BDF")):
        b = solve_reference(base.replace(reference=ref))
        diff = np.abs(a["final_velocity"].values - b["final_velocity"].values).max()
        assert diff <= 1e-10 * V0
        d = a["final_energy_dissipated"].values - b["final_energy_dissipated"].values
        assert np.abs(d).max() <= 1e-10 * e0
        assert b.attrs["energy_error"] <= 1e-10


def hertz_integral(weight) -> float:
    """2 int_0^xm weight(x) sqrt(1 - 0.8 x^(5/2)) dx on the undamped scaled Hertz
    bounce x'' = -x^(3/2), x(0) = 0, x'(0) = 1 (x' = sqrt(1 - 0.8 x^(5/2)))."""
    xm = 1.25**0.4
    value, _ = quad(lambda x: weight(x) * math.sqrt(max(1.0 - 0.8 * x**2.5, 0.0)), 0.0, xm)
    return 2.0 * value


def scales(system) -> tuple[float, float]:
    """L = (m v^2 / k)^(2/5) and T = L / v of grain 1 on the wall."""
    m, k = system.mass[0], system.stiffness[0]
    length = (m * V0**2 / k) ** 0.4
    return length, length / V0


@pytest.mark.parametrize("model", ["velocity", "mass_velocity"])
def test_weak_linear_damping_first_order(model):
    """x'' = -x^(3/2) - gamma x' (gamma = eta T / m): 1 - e = gamma I + O(gamma^2),
    I = int x'^2 dtau on the undamped bounce.  At gamma = 1e-4 and 1e-3 the ratio
    (1 - e) / (gamma I) is within 2 gamma of 1 (the next order), and it moves
    toward 1 as gamma falls."""
    system = build_system(steel_chain(1))
    _, t_scale = scales(system)
    m = system.mass[0]
    integral = hertz_integral(lambda x: 1.0)
    ratios = []
    for gamma in (1e-3, 1e-4):
        eta = gamma * m / t_scale
        c = eta if model == "velocity" else eta / m
        e = rebound(damped(1, model, c))
        ratio = (1.0 - e) / (gamma * integral)
        assert abs(ratio - 1.0) <= 2.0 * gamma
        ratios.append(ratio)
    assert abs(ratios[1] - 1.0) < abs(ratios[0] - 1.0)


def test_viscoelastic_series():
    """Schwager & Poeschel's series for F = k z^(3/2) + a sqrt(z) dz/dt:
    e = 1 - C1 beta v^(1/5) + C2 (beta v^(1/5))^2 - ..., beta = (a / k) (k / m)^(2/5),
    C1 = 1.15344, C2 = 0.79826.  Here C1 is also the integral 2 int sqrt(x) x' dx of
    the undamped bounce (checked to 1e-5), and at beta v^(1/5) = 1e-3 the two terms
    give e within 1e-8 (the third term, about 1e-9)."""
    c1, c2 = 1.15344, 0.79826
    assert hertz_integral(math.sqrt) == pytest.approx(c1, abs=1e-5)
    system = build_system(steel_chain(1))
    m, r, k = system.mass[0], system.radius[0], system.stiffness[0]
    for g in (1e-3, 1e-2):
        a = g * k / ((k / m) ** 0.4 * V0**0.2)  # beta v^(1/5) = g
        e = rebound(damped(1, "viscoelastic", a / (m * math.sqrt(r))))
        assert abs(e - (1.0 - c1 * g + c2 * g * g)) <= 10.0 * g**3


def tsuji_restitution(alpha: float) -> float:
    """e of x'' = -x^(3/2) - alpha x^(1/4) x' (x(0) = 0, x'(0) = 1), from scipy's
    Radau at rtol 1e-12 with an event at x = 0 on the way back."""

    def f(t, y):
        x = max(y[0], 0.0)
        return [y[1], -(x**1.5) - alpha * x**0.25 * y[1]]

    def back(t, y):
        return y[0]

    back.terminal, back.direction = True, -1
    sol = solve_ivp(f, (0.0, 20.0), [1e-300, 1.0], method="Radau", events=back,
                    rtol=1e-12, atol=1e-14)  # fmt: skip
    return -float(sol.y_events[0][0][1])


def test_tsuji_restitution_is_independent_of_speed_and_mass():
    """Tsuji's eta = alpha sqrt(m k) z^(1/4) makes e a function of alpha alone: the
    same e (to 1e-9) at 0.1 and 0.01 m/s and for a grain of a quarter of the mass,
    equal to the scaled equation's e (to 1e-8, scipy's Radau).  LAMMPS's fit
    alpha(e) does not return the e asked for: e = 0.8 gives alpha = 0.322 here and a
    measured e of 0.853."""
    alpha = tsuji_alpha(0.8)
    e_scaled = tsuji_restitution(alpha)
    fast = rebound(damped(1, "tsuji", 0.8))
    slow = rebound(damped(1, "tsuji", 0.8, initial=steel_chain(1, 0.01).initial))
    light = rebound(steel_chain(1, damping=Damping("tsuji", 0.8), impurity=(1, 0.25)))
    assert abs(fast - slow) <= 1e-9
    assert abs(fast - light) <= 1e-9
    assert abs(fast - e_scaled) <= 1e-8
    assert 0.85 < fast < 0.86


def test_chain_restitution_falls_with_damping():
    """The centre-of-mass restitution of the paper's chain: 1 - e grows with the
    coefficient (viscoelastic c = 1e4, 3e4, 1e5) and stays in (0, 1)."""
    es = [com_restitution(solve_reference(damped(20, "viscoelastic", c))) for c in (1e4, 3e4, 1e5)]
    assert all(0.0 < e < 1.0 for e in es)
    assert es[0] > es[1] > es[2]


def test_clusters_refuses_and_auto_takes_direct():
    """ "clusters" has no damping: asked for, the case is refused naming the field;
    on "auto" a chain long enough for clusters takes "direct" and says why."""
    with pytest.raises(ValueError, match=r"`\[damping\] model` must be 'none' with backend"):
        damped(3, "velocity", 0.5, reference=ReferenceOptions(backend="clusters"))
    case = damped(400, "velocity", 0.5)
    choice = choose_backend(build_system(case), case.reference)
    assert choice.name == "direct"
    assert "damping" in choice.reason


def test_under_gravity_against_the_oracle():
    """Three grains falling 0.1 mm onto the wall under gravity with viscoelastic
    damping, to t = 0.02 s (velocity anchors moved as the grains fall): final
    velocities within 1e-12 v0 of the oracle (measured 3.4e-14), the same openings
    and closings, dissipated energies within 1e-12 E(0) (measured 6e-15) and the
    energy balance, gravitational energy included, to 1e-12."""
    case = damped(
        3, "viscoelastic", 1e8, gravity=9.81, end_time=0.02,
        initial=InitialState(velocity=V0, wall_gap=1e-4),
    )  # fmt: skip
    ds = solve_reference(case)
    ref = Oracle.from_system(build_system(case)).solve(rtol=1e-13, t_end=0.02)
    e0 = ds.attrs["initial_energy"]
    assert np.abs(ds["final_velocity"].values - ref["v_end"]).max() <= 1e-12 * V0
    kinds = ds["event_kind"].values
    mine = list(zip(ds["event_contact"].values[kinds != 3], kinds[kinds != 3], strict=True))
    assert mine == [(c, k) for _, c, k in ref["events"] if k != 3]
    d = ds["final_energy_dissipated"].values
    assert np.abs(d - ref["dissipated"]).max() <= 1e-12 * e0
    assert ds.attrs["energy_error"] <= 1e-12


#: Coefficients strong enough that every model's force turns attractive before the
#: contact opens (so ``limit`` acts on every contact).
STRONG = {"velocity": 8.0, "mass_velocity": 2e4, "viscoelastic": 5e8, "tsuji": 0.3}


def same_events(ds, ref, tolerance: float) -> None:
    """Openings, closings, unloadings and reloadings: the same sequence contact by
    contact as the oracle's, each within ``tolerance`` s."""
    kinds = ds["event_kind"].values
    for j in range(ds.sizes["contact"]):
        keep = (ds["event_contact"].values == j) & (kinds != 3)
        mine = list(zip(kinds[keep], ds["event_time"].values[keep], strict=True))
        theirs = [(k, t) for t, c, k in ref["events"] if c == j and k != 3]
        assert [k for k, _ in mine] == [k for k, _ in theirs], j
        assert all(abs(a - b) <= tolerance for (_, a), (_, b) in zip(mine, theirs, strict=True))


def test_strongly_damped_pair_creeps_together_without_the_limit():
    """Without the limit the paper's chain with ``mass_velocity`` at c = 2e4 keeps grains
    16 and 17 together: separating, the attractive a w outweighs k z^(3/2), and the
    overlap creeps to 0 as z = 4 a^2 / (k^2 t^2) (the balance a dz/dt = -k z^(3/2); the
    inertia term is 1.5e-4 / t of it, t in s).  Measured 0.12 % from the law at t = 0.1 s
    and 0.78 % at 0.05 s (the law's t has no offset: an offset of 1 ms would be 2-4 %);
    asserted within 1.5 %.  Later the overlap nears its absolute accuracy (2.4e-17 m at
    0.4 s, 6 % below the law)."""
    case = damped(20, "mass_velocity", STRONG["mass_velocity"], end_time=0.1,
                  output=OutputOptions(times=(0.05, 0.1)))  # fmt: skip
    ds = solve_reference(case)
    s = build_system(case)
    assert ds["overlap"].values[:, 16].min() > 0.0  # closed at both samples
    assert list(ds["overlap"].values[:, 15] > 0) == list(ds["overlap"].values[:, 17] > 0) == [
        False, False]  # fmt: skip
    a, k = s.damping[16], s.stiffness[16]
    law = 4 * a**2 / (k**2 * ds["time"].values ** 2)
    np.testing.assert_allclose(ds["overlap"].values[:, 16], law, rtol=1.5e-2)


@pytest.mark.parametrize("model", sorted(STRONG))
@pytest.mark.parametrize("n", [1, 20])
def test_limit_against_the_oracle(model, n):
    """``limit = true``: every contact unloads before it opens (an ``unload`` event
    where k z^(3/2) + a z^p dz/dt reaches 0 with z > 0), as the oracle locates them,
    times within 1e-8 of the collision time (a pair that meets again late, slowly,
    moves its events by the velocity error over its closing speed: measured 3.4e-9);
    final velocities within 1e-10 v0
    (measured 2e-12 at worst), every opening preceded by an unloading, dissipated
    energies within 1e-10 E(0), the energy
    balance to 1e-11 (measured 1.3e-12), and no sampled force is attractive while the
    same chain without the limit, run as long, has attractive forces (without the limit
    two grains of the 20 stay together: docs, "Damping"; its run is given an end)."""
    case = damped(n, model, STRONG[model]).replace(
        damping=Damping(model, STRONG[model], limit=True)
    )
    ds = solve_reference(case)
    ref = Oracle.from_system(build_system(case)).solve(rtol=1e-13)
    same_events(ds, ref, 1e-8 * float(ds["event_time"].values.max()))
    kinds = ds["event_kind"].values
    assert (kinds == 4).sum() == (kinds == 2).sum() >= n  # each contact: unload, open
    assert np.abs(ds["final_velocity"].values - ref["v_end"]).max() <= 1e-10 * V0
    e0 = ds.attrs["initial_energy"]
    assert np.abs(ds["final_energy_dissipated"].values - ref["dissipated"]).max() <= 1e-10 * e0
    assert ds.attrs["energy_error"] <= 1e-11
    assert ds["force"].values.min() >= 0.0
    unlimited = damped(n, model, STRONG[model], end_time=float(ds.attrs["end_time"]))
    assert solve_reference(unlimited)["force"].values.min() < 0.0


def test_reload():
    """Grain 2 catches grain 1 while grain 1's wall contact is unloaded: the wall
    contact reloads (mass_velocity, c = 3e4 1/s, a gap of 2 um): the same events as
    the oracle, within 1e-9 of the collision time, and final velocities within
    1e-10 v0."""
    case = steel_chain(
        2, damping=Damping("mass_velocity", 3e4, limit=True),
        initial=InitialState(velocity=V0, gap=2e-6),
    )  # fmt: skip
    ds = solve_reference(case)
    kinds = ds["event_kind"].values
    assert ((kinds == 5) & (ds["event_contact"].values == 0)).sum() == 1
    ref = Oracle.from_system(build_system(case)).solve(rtol=1e-13)
    same_events(ds, ref, 1e-9 * float(ds["event_time"].values.max()))
    assert np.abs(ds["final_velocity"].values - ref["v_end"]).max() <= 1e-10 * V0


def test_limit_raises_the_restitution():
    """Without the attractive end of the contact a grain leaves faster: e with the
    limit is higher than without (velocity damping, one grain), and both are in (0, 1)."""
    free = rebound(damped(1, "velocity", 8.0))
    limited = rebound(steel_chain(1, damping=Damping("velocity", 8.0, limit=True)))
    assert 0.0 < free < limited < 1.0


@pytest.mark.parametrize("e", [0.3, 0.5, 0.8, 0.95])
def test_coeff_restitution_gives_the_e_it_is_given(e):
    """LAMMPS's newer ``coeff_restitution`` (beta(e) = -sqrt(5) ln e / sqrt(pi^2 +
    ln^2 e) in front of sqrt(m_eff k) z^(1/4)): one grain rebounds with the e it is
    given, at 0.01, 0.1 and 1 m/s, to 1e-10 (measured 2.8e-13), where ``tsuji``'s fit
    misses by 5e-2."""
    for v in (0.01, 0.1, 1.0):
        assert abs(rebound(steel_chain(1, v, damping=Damping("coeff_restitution", e))) - e) <= 1e-10
