"""Chains without a wall (``[wall] none = true``): the mirror identity, conservation,
the independent oracle, and what such a case refuses."""

from __future__ import annotations

import numpy as np
import pytest

from hertzode.api import solve_reference, solve_verlet
from hertzode.io.cases import CaseError, case_from_text
from hertzode.model import build_system
from hertzode.model.system import absent_wall_distance, time_cap
from oracle import Oracle


def case(
    wall: str, count: int, velocity: str, extra: str = "", samples: int = 400, initial: str = ""
):
    """A 5 mm steel chain: ``extra`` TOML after [grains], ``initial`` more [initial] keys."""
    return case_from_text(
        f"""
title = "free"
[grains]
count = {count}
diameter = 5e-3
material = "steel"
{extra}
[wall]
{wall}
[initial]
velocity = {velocity}
{initial}
[output]
samples = {samples}
"""
    )


DAMPING = {
    "none": "",
    "viscoelastic": '[damping]\nmodel = "viscoelastic"\ncoefficient = 3e8',
    "mass_velocity": '[damping]\nmodel = "mass_velocity"\ncoefficient = 2e4',
    "tsuji": '[damping]\nmodel = "tsuji"\ncoefficient = 0.6',
}


@pytest.mark.parametrize("model", list(DAMPING))
def test_two_spheres_at_plus_minus_v_mirror_one_sphere_on_a_rigid_wall(model):
    # Two equal spheres at +-v and one at v on a rigid flat wall obey the same equation:
    # the pair's overlap is twice the wall's (each sphere deforms as the one on the
    # wall) and its stiffness k_w / 2^(3/2), so the force k z^(3/2) is the same; for
    # mass_velocity, viscoelastic and tsuji damping the damping force is the same too
    # (m_eff = m/2, R_eff = R/2, w = 2 w_wall).  Measured: event times within 6e-15
    # of the contact time, overlaps within 1.5e-14 of the largest, forces within 1e-14
    # (undamped) and 8e-10 (viscoelastic, whose sqrt(z) makes the force steep near the
    # opening) of the largest: the two runs take different CVODE steps, so the bounds
    # are the reference's accuracy (rtol 1e-12), not round-off.
    extra = DAMPING[model]
    pair = solve_reference(case("none = true", 2, "[-0.1, 0.1]", extra))
    one = solve_reference(case("rigid = true", 1, "0.1", extra))
    assert pair.attrs["wall"] == "none" and pair.attrs["collision_ended"] == 1
    np.testing.assert_array_equal(pair.event_kind.values, one.event_kind.values)
    assert (pair.event_contact.values == 1).all()
    t_c = float(one.event_time.values[-1])
    np.testing.assert_allclose(
        pair.event_time.values, one.event_time.values, rtol=0, atol=1e-12 * t_c
    )
    np.testing.assert_allclose(pair.time.values, one.time.values, rtol=0, atol=1e-12 * t_c)
    z_pair = pair.overlap.sel(contact=1).values
    z_one = one.overlap.sel(contact=0).values
    z_max = float(z_one.max())
    np.testing.assert_allclose(z_pair, 2.0 * z_one, rtol=0, atol=1e-12 * z_max)
    # the last sample is the opening instant, where velocity and mass_velocity damping
    # make the force jump (F = eta w at z = 0): either side is right there
    f_pair = pair.force.sel(contact=1).values[:-1]
    f_one = one.force.sel(contact=0).values[:-1]
    f_max = float(f_one.max())
    np.testing.assert_allclose(f_pair, f_one, rtol=0, atol=1e-8 * f_max)
    v = float(one.final_velocity.values[0])
    np.testing.assert_allclose(pair.final_velocity.values, [-v, v], rtol=0, atol=1e-12 * 0.1)
    assert pair.overlap.sel(contact=0).isnull().all()  # contact 0 is no contact
    assert (pair.force.sel(contact=0).values == 0.0).all()
    assert (pair.wall_force.values == 0.0).all()


def test_an_undamped_pair_bounces_as_hertz_theory_says():
    # equal spheres, equal and opposite speeds: elastic, so they exchange their
    # velocities exactly (within the reference's 1e-12 v0) and the contact lasts
    # 2.943275 z_max / w with w = 2 v the closing speed (hertzode.analysis.hertz_impact)
    from hertzode.studies.analysis import hertz_impact

    ds = solve_reference(case("none = true", 2, "[-0.2, 0.2]"))
    np.testing.assert_allclose(ds.final_velocity.values, [-0.2, 0.2], rtol=0, atol=1e-12 * 0.2)
    system = build_system(case("none = true", 2, "[-0.2, 0.2]"))
    m_eff = system.mass[0] / 2
    theory = hertz_impact(m_eff, float(system.stiffness[1]), 0.4)
    t_open = float(ds.event_time.values[ds.event_kind.values == 2][0])
    assert abs(t_open - theory.contact_time) < 1e-10 * theory.contact_time
    assert (
        abs(float(ds.overlap.sel(contact=1).max()) - theory.max_overlap) < 1e-4 * theory.max_overlap
    )


STRIKER = "[0.0, 0.0, 0.0, 0.0, 0.0, 0.1]"  # grain 6 moves at 0.1 m/s toward grain 1


@pytest.mark.parametrize("model", ["none", "viscoelastic"])
def test_a_striker_on_a_resting_chain_conserves_momentum_and_energy(model):
    ds = solve_reference(case("none = true", 6, STRIKER, DAMPING[model]))
    m = ds.mass.values
    p0 = -0.1 * m[-1]
    # momentum: no external force; measured 3.3e-15 (undamped) and 1.7e-15 of p0, energy
    # error 4.1e-13 and 8.8e-14: bounds at the reference's rtol 1e-12 and ten times it
    assert float(np.abs(ds.momentum.values - p0).max()) < 1e-12 * abs(p0)
    assert ds.attrs["energy_error"] < 1e-11
    # every grain leaves: they end moving apart, grain 1 away from the others
    v = ds.final_velocity.values
    assert (np.diff(v) >= -1e-12 * 0.1).all() and v[0] < 0.0
    # positions: the centre of mass moves at P / M, the grains sit as the overlaps say
    x, z, r = ds.position.values, ds.overlap.values, ds.radius.values
    centre = (x * m).sum(axis=1) / m.sum()
    expect = centre[0] + p0 / m.sum() * ds.time.values
    np.testing.assert_allclose(centre, expect, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.diff(x, axis=1), (r[:-1] + r[1:]) - z[:, 1:], rtol=0, atol=1e-15)
    # x = 0 at grain 1's surface at t = 0, within the round-off of sums of positions
    # of up to 0.03 m (1e-15 m)
    assert x[0, 0] == pytest.approx(r[0], abs=1e-15)


@pytest.mark.parametrize(
    ("label", "grains", "velocity"),
    [
        ("striker", "", STRIKER),
        # a light grain in the middle, grains approaching from both sides
        (
            "impurity",
            "[[impurity]]\nposition = 3\nmass_ratio = 0.3",
            "[-0.1, -0.05, 0.0, 0.05, 0.1]",
        ),
    ],
)
def test_free_chains_against_the_oracle(label, grains, velocity):
    # the oracle (DOP853 at rtol 3e-14, its own event location) given k_0 = 0 and
    # contact 0 far open; measured 1.7e-13 v0 (striker) and 1.1e-13 v0 (impurity), the
    # oracle's own error (rtol 3e-14 against 1e-13) 1e-13; bound 3e-12, the oracle
    # module's bound for chains of this size
    count = velocity.count(",") + 1
    c = case("none = true", count, velocity, grains, samples=2)
    ds = solve_reference(c)
    system = build_system(c)
    got = Oracle.from_system(system).solve(rtol=3e-14, atol_fac=1e-4)
    assert got["ended"]
    err = float(np.abs(ds.final_velocity.values - got["v_end"]).max() / system.v_ref)
    assert err < 3e-12, label
    mine = [
        (int(k), int(j)) for k, j in zip(ds.event_kind.values, ds.event_contact.values, strict=True)
    ]
    theirs = [(int(k), int(j)) for _, j, k in got["events"]]
    assert sorted(mine) == sorted(theirs), label
    assert 0 not in ds.event_contact.values


def test_contact_zero_is_too_far_to_ever_close():
    c = case("none = true", 6, STRIKER)
    system = build_system(c)
    w = -float(system.overlap0[0])
    assert system.stiffness[0] == 0.0 and not system.wall
    # no grain is faster than sqrt(2 E / m_min): it cannot cross W before the time cap
    e = 0.5 * float((system.mass * system.velocity0**2).sum())
    fastest = np.sqrt(2 * e / system.mass.min())
    assert w >= 10 * fastest * time_cap(system)
    assert w == absent_wall_distance(system) and np.log2(w) == int(np.log2(w))


def test_verlet_runs_a_free_chain():
    # the paper's Verlet on the striker chain, dt = 1e-8 s (about 1/1000 of the contact
    # time): measured 1.2e-7 v0 from the reference; bound 1e-6 v0 (a Verlet that ignored
    # the free end test would not end: it raises)
    c = case("none = true", 6, STRIKER)
    ref = solve_reference(c)
    ver = solve_verlet(c, dt=1e-8)
    err = float(np.abs(ver.final_velocity.values - ref.final_velocity.values).max()) / 0.1
    assert err < 1e-6
    assert ver.attrs["wall"] == "none"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[forces]\ngravity = 9.81\n[time]\nend = 1e-3", r"`gravity` = 9\.81 needs a wall"),
        ("", None),
    ],
)
def test_gravity_needs_a_wall(text, message):
    if message is None:
        case("none = true", 2, "[-0.1, 0.1]", text)
        return
    with pytest.raises(CaseError, match=message):
        case("none = true", 2, "[-0.1, 0.1]", text)


@pytest.mark.parametrize(
    ("wall", "count", "velocity", "extra", "initial", "message"),
    [
        ("none = true", 1, "0.1", "", "",
         r"`\[wall\] none = true` needs at least 2 grains .*got 1"),
        ("none = true", 2, "[-0.1, 0.1]", "", "wall_gap = 1e-6",
         r"`wall_gap` = 1e-06 needs a wall"),
        ("none = true\nrigid = true", 2, "[-0.1, 0.1]", "", "",
         r"the wall is given 2 ways \(rigid, none\)"),
        ("none = true", 2, "[-0.1, 0.1]", '[reference]\nbackend = "clusters"', "",
         r"`\[wall\] none` must be false with backend 'clusters'"),
    ],
    ids=["one-grain", "wall_gap", "two-ways", "clusters"],
)  # fmt: skip
def test_bad_free_chains_are_refused(wall, count, velocity, extra, initial, message):
    with pytest.raises(CaseError, match=message):
        case(wall, count, velocity, extra, initial=initial)


def test_auto_takes_direct_for_a_long_free_chain():
    from hertzode.integrate.backends import choose_backend

    c = case("none = true", 2000, "0.1", samples=2)
    choice = choose_backend(build_system(c), c.reference)
    assert choice.name == "direct"
    assert "`[wall] none` must be false with backend 'clusters'" in choice.reason


def test_striker_velocity_is_the_last_grain_moving_the_others_at_rest():
    one_line = case_from_text(
        """
[grains]
count = 6
diameter = 5e-3
material = "steel"
[wall]
none = true
[initial]
striker_velocity = 0.1
"""
    )
    assert one_line.initial.speeds(6) == (0.0, 0.0, 0.0, 0.0, 0.0, 0.1)
    spelled = case("none = true", 6, STRIKER)
    assert one_line.initial == spelled.initial


@pytest.mark.parametrize(
    ("initial", "message"),
    [
        ("velocity = 0.1\nstriker_velocity = 0.1", r"gives `velocity` and `striker_velocity`"),
        ("striker_velocity = -0.1", r"`striker_velocity` must be finite and > 0, got -0\.1"),
        ("striker_velocity = true", r"striker_velocity"),
        ("gap = 0.0", r"needs `velocity` \(m/s toward the wall\) or `striker_velocity`"),
    ],
)
def test_bad_striker_velocity(initial, message):
    src = f"""
[grains]
count = 3
diameter = 5e-3
material = "steel"
[wall]
none = true
[initial]
{initial}
"""
    with pytest.raises(CaseError, match=message):
        case_from_text(src)


def test_scikit_sundae_integrates_a_free_chain_as_the_direct_backend():
    # the same equations through scikit-sundae's CVODE (Newton): measured 3e-15 v0 apart
    from dataclasses import replace

    c = case("none = true", 6, STRIKER, samples=2)
    direct = solve_reference(c)
    sundae = solve_reference(c.replace(reference=replace(c.reference, backend="sksundae")))
    assert sundae.attrs["cvode_backend"] == "sksundae"
    np.testing.assert_array_equal(sundae.event_kind.values, direct.event_kind.values)
    err = np.abs(sundae.final_velocity.values - direct.final_velocity.values).max() / 0.1
    assert err < 1e-11
