"""Collision analysis (hertzode.studies.analysis) on reference runs, against exact results.

Tolerances: the reference runs use rtol = 1e-12 (a target for the global error) and
event times are located to a few ulps, so quantities taken from the event table are
good to ~1e-11 relative; 1e-10 leaves a margin of ten.  Statements about physics
(Nesterenko's formula, F_B) use tolerances measured and stated at each assertion.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np
import pytest

from case_factory import V0, D, steel_chain
from hertzode.api import solve_reference
from hertzode.model import TAU0_CONSTANT, build_system
from hertzode.model.params import STEEL, Case, Chain, InitialState, OutputOptions, Wall
from hertzode.studies import analysis as an

#: A sample at t = 0 only: the analysis reads the event table and the final state.
case = partial(steel_chain, output=OutputOptions(times=(0.0,)))


@pytest.fixture(scope="module")
def single():
    c = case(1)
    return c, solve_reference(c)


@pytest.fixture(scope="module")
def chain20():
    return solve_reference(case(20))


@pytest.fixture(scope="module")
def long_chain():
    """200 grains on a steel wall: a ~4 s run."""
    return solve_reference(case(200))


# ------------------------------------------------------------------ N = 1: exact
def test_single_grain_maximum_is_exact(single):
    c, ds = single
    s = build_system(c)
    m, k0 = s.mass[0], s.stiffness[0]
    delta = (5 * m * V0**2 / (4 * k0)) ** 0.4
    f0 = k0 * delta**1.5
    tau0 = TAU0_CONSTANT * delta / V0
    wm = an.wall_maxima(ds)
    assert wm.force.size == 1
    assert wm.force[0] == pytest.approx(f0, rel=1e-10)
    assert wm.time[0] == pytest.approx(tau0, rel=1e-10)
    assert an.F_A(ds) == wm.force[0]
    # Eq. (2) with the exact constant is tau_0 itself; the paper's 1.47 is 1.1e-3 short
    assert an.tau0(k0, m, V0, TAU0_CONSTANT) == pytest.approx(tau0, rel=1e-14)
    assert an.tau0(k0, m, V0) / tau0 - 1 == pytest.approx(1.47 / TAU0_CONSTANT - 1, rel=1e-12)
    # the contact lasts 2 tau_0 and the grain leaves at +v0
    assert an.wall_leave_time(ds) == pytest.approx(2 * tau0, rel=1e-10)
    assert an.final_velocities(ds)[0] == pytest.approx(V0, rel=1e-10)
    assert an.com_restitution(ds) == pytest.approx(1.0, rel=1e-10)
    np.testing.assert_allclose(an.energy_partition(ds), [1.0], rtol=1e-14)
    # no impurity in a single grain, so no F_B
    assert math.isnan(an.F_B(ds))


def test_contact_table_single_grain(single):
    _, ds = single
    tab = an.contact_table(ds)
    assert tab.sizes["contact"] == 1
    assert int(tab["n_closings"][0]) == 1  # closed at the start, counted at t = 0
    assert int(tab["n_openings"][0]) == 1
    assert float(tab["first_close_time"][0]) == 0.0
    assert float(tab["last_open_time"][0]) == an.wall_leave_time(ds)
    assert float(tab["peak_force"][0]) == an.F_A(ds)
    for name in tab.data_vars:
        assert {"units", "long_name"} <= set(tab[name].attrs), name


# ------------------------------------------------------------------ F_A, F_B
def test_first_maximum_depends_on_three_grains_only(chain20):
    """Steel wall: F_A of N = 3, 5, 20 agree within 1e-9 (measured: 1e-13)."""
    f3 = an.F_A(solve_reference(case(3)))
    f5 = an.F_A(solve_reference(case(5)))
    f20 = an.F_A(chain20)
    assert f5 == pytest.approx(f3, rel=1e-9)
    assert f20 == pytest.approx(f3, rel=1e-9)
    # ... whereas the second grain still matters (measured 5.5e-7 relative)
    f2 = an.F_A(solve_reference(case(2)))
    assert abs(f2 / f3 - 1) > 1e-8


def test_light_impurity_shows_F_B(chain20):
    light = solve_reference(case(20, impurity=(5, 0.5)))
    same = solve_reference(case(20, impurity=(5, 1.0)))
    c = an.collision_forces(light)
    # F_A is made before any wave returns from grain 5: the same as without impurity
    assert c["F_A"] == pytest.approx(an.F_A(chain20), rel=1e-9)
    # F_B is the impurity's: measured 7.51 N = 1.085 F_A, after F_A, and larger than
    # every later maximum of the mono chain (largest 5.90 N)
    assert c["t_B"] > c["t_A"]
    assert c["F_B"] > 1.05 * c["F_A"]
    assert c["F_B"] > 1.2 * an.wall_maxima(chain20).force[1:].max()
    assert an.impurities(light).tolist() == [5]
    # an "impurity" of the grains' own mass is no impurity: no F_B
    assert an.impurities(same).size == 0
    assert math.isnan(an.F_B(same))
    assert math.isnan(an.F_B(chain20))
    # a threshold above F_B / F_A hides it
    assert math.isnan(an.F_B(light, min_fraction=1.2))
    assert an.F_B(light, baseline=chain20) == c["F_B"]
    # m1/m = 0.9: the largest later maximum is the mono chain's own second one (5.90 N,
    # at 41 us); against the mono baseline it is not reported
    nearly = solve_reference(case(20, impurity=(5, 0.9)))
    assert an.F_B(nearly) == pytest.approx(an.wall_maxima(chain20).force[1], rel=1e-6)
    assert math.isnan(an.F_B(nearly, baseline=chain20))


def test_collision_summaries(chain20):
    e = an.com_restitution(chain20)
    assert 0.5 < e < 1.0  # energy stays in the grains' relative motion
    share = an.energy_partition(chain20)
    assert share.shape == (20,)
    assert share.sum() == pytest.approx(1.0, rel=1e-14)
    # energy is conserved: the final kinetic energy is the initial one
    m = chain20["mass"].values
    ke = 0.5 * (m * an.final_velocities(chain20) ** 2).sum()
    assert ke == pytest.approx(chain20.attrs["initial_energy"], rel=1e-9)
    tab = an.contact_table(chain20)
    assert float(tab["last_open_time"][0]) == an.wall_leave_time(chain20)
    assert np.all(tab["n_openings"].values >= 1)


# ------------------------------------------------------------------ the wave
def test_wave_speed_matches_nesterenko(long_chain):
    """200 grains: the discrete chain's wave is ~1.2 % faster than the long-wave formula."""
    ws = an.wave_speed(long_chain)
    assert (ws.first_contact, ws.last_contact) == (50, 179)
    assert ws.speed == pytest.approx(ws.nesterenko, rel=0.02)
    assert ws.ratio > 1.0
    assert ws.speed == pytest.approx(ws.grains_per_second * D, rel=1e-14)
    zm = ws.peak_overlap
    assert an.nesterenko_speed(
        D, long_chain["stiffness"].values[100], long_chain["mass"].values[0], zm
    ) == pytest.approx(ws.nesterenko, rel=1e-3)


def test_wave_speed_scales_as_force_to_one_sixth():
    """V ~ F^(1/6) across v0 = 0.01, 0.1, 1 m/s.

    In units of (L, T, F*) the motion depends on v0 not at all (the scaling of
    the docs' "Theory"), so V ~ L/T ~ v0^(1/5) and F ~ F* ~ v0^(6/5) exactly; the default
    tolerances scale with L and v0 too.  The fitted exponent therefore equals 1/6 up to
    the integration error (~1e-10); 1e-6 is a wide margin.  60 grains keep it fast.
    """
    speeds, forces = [], []
    for v0 in (0.01, 0.1, 1.0):
        ws = an.wave_speed(solve_reference(case(60, v0=v0)))
        speeds.append(ws.speed)
        forces.append(ws.peak_force)
    slope = np.polyfit(np.log(forces), np.log(speeds), 1)[0]
    assert slope == pytest.approx(1 / 6, abs=1e-6)


def test_v_max_and_leading_wave():
    """v_max relative to the incoming chain, from samples refined by a parabola.

    At 1/40 of tau_w per sample and at 1/160 the values agree within 1e-5 relative.
    """
    s = build_system(case(20))
    step = an.tau_w(s.k_grain, s.mass[0], V0) / 40
    coarse = solve_reference(case(20, output=OutputOptions(interval=step)))
    fine = solve_reference(case(20, output=OutputOptions(interval=step / 4)))
    v1, v2 = an.v_max(coarse), an.v_max(fine)
    assert v1 == pytest.approx(v2, rel=1e-5)
    # the piston-like impact drives the leading wave towards 2 v0 in the chain's frame
    assert 1.7 * V0 < v1 < 2.0 * V0
    lw = an.leading_wave(coarse)
    assert math.isnan(float(lw["peak_velocity"][-1]))  # no window for the last grain
    arrival = lw["arrival_time"].values
    assert np.all(np.diff(arrival) > 0)  # on a steel wall the wave leaves at once
    # without samples there is no velocity peak
    assert math.isnan(an.v_max(solve_reference(case(20))))


# ------------------------------------------------------------------ theory
def test_theory_formulas():
    k_g, m = 5.1e9, 5.17e-4
    for ratio in (0.01, 1.0, 100.0):
        k0 = ratio * k_g
        vm = 0.18
        n = an.n_max_theory(V0, vm, k0, k_g)
        assert n == pytest.approx(1 + an.tau0(k0, m, V0) / an.tau_w(k_g, m, vm), rel=1e-13)
    assert an.classify_wall(1.0) == "rigid"
    assert an.classify_wall(1.99) == "rigid"
    assert an.classify_wall(2.0) == "soft"
    with pytest.raises(ValueError, match="`v_max` must be finite and > 0"):
        an.n_max_theory(V0, float("nan"), 1.0, 1.0)
    with pytest.raises(ValueError, match="`n_max` must be finite and >= 1"):
        an.classify_wall(0.5)
    with pytest.raises(ValueError, match="`k0`"):
        an.tau0(-1.0, m, V0)


def test_n_max_simulated_definition():
    n = [1, 2, 3, 4, 5, 8]
    f = [1.0, 1.5, 1.9, 1.9 + 1e-9, 1.9, 1.9]
    assert an.n_max_simulated(n, f, rtol=1e-6) == 3
    assert an.n_max_simulated(n, f, rtol=1e-12) == 5
    # only the longest chain agrees with itself: not converged
    assert an.n_max_simulated([1, 2, 3], [1.0, 2.0, 3.0]) is None
    with pytest.raises(ValueError, match="strictly increasing"):
        an.n_max_simulated([2, 1], [1.0, 1.0])


def test_analysis_needs_the_event_table(chain20):
    with pytest.raises(ValueError, match="`event_time`"):
        an.wall_maxima(chain20.drop_vars("event_time"))
    with pytest.raises(ValueError, match="first_contact = 15, last_contact = 16"):
        an.wave_speed(chain20, first_contact=15, last_contact=16)


def test_restitution_needs_an_incoming_centre_of_mass():
    # per-grain speeds: the centre of mass moves away (0.05 toward, 0.1 away)
    leaving = Case(
        chain=Chain.mono(2, 5e-3, STEEL),
        wall=Wall(material=STEEL),
        initial=InitialState(velocity=(0.05, -0.1)),
        output=OutputOptions(times=(0.0,)),
    )
    ds = solve_reference(leaving)
    with pytest.raises(ValueError, match="does not approach the wall"):
        an.com_restitution(ds)
