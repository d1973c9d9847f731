"""``hertzode restitution`` and :mod:`hertzode.studies.analysis.impact`."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from case_factory import CASES, V0, steel_chain
from hertzode.api import solve_reference
from hertzode.io.cases import load_case
from hertzode.io.outputs import ArchiveError
from hertzode.model import Damping, InitialState
from hertzode.studies import plot
from hertzode.studies.analysis import (
    CONTACT_TIME_CONSTANT,
    LINEAR_INTEGRAL,
    VISCOELASTIC_C1,
    com_restitution,
    hertz_impact,
    restitution,
)
from hertzode.studies.restitution import (
    pair_case,
    restitution_table,
    run_restitution,
    single_grain,
)

DAMPED = sorted((CASES / "damped").glob("*.toml"))
SPEEDS = [0.01, 0.1, 1.0]


def test_the_constants_are_the_integrals():
    """I_0 = 2 int sqrt(1 - 0.8 x^(5/2)) dx and C1 = 2 int sqrt(x) sqrt(...) dx over
    [0, 1.25^(2/5)], by scipy's quad (to 1e-10; C1 is published to 6 digits)."""
    xm = 1.25**0.4

    def root(x):
        return math.sqrt(max(1.0 - 0.8 * x**2.5, 0.0))

    assert 2 * quad(root, 0, xm, limit=200)[0] == pytest.approx(LINEAR_INTEGRAL, abs=1e-10)
    c1 = 2 * quad(lambda x: math.sqrt(x) * root(x), 0, xm, limit=200)[0]
    assert c1 == pytest.approx(VISCOELASTIC_C1, abs=1e-5)


def test_one_grain_only():
    ds = solve_reference(steel_chain(3, damping=Damping("velocity", 1.0)))
    with pytest.raises(ValueError, match="one-grain result, got 3 grains"):
        restitution(ds)
    one = solve_reference(steel_chain(1, damping=Damping("velocity", 1.0)))
    assert restitution(one) == pytest.approx(com_restitution(one), rel=1e-15)


@pytest.fixture(scope="module")
def table():
    return restitution_table([load_case(f) for f in DAMPED], SPEEDS,
                             names=[f.stem for f in DAMPED])  # fmt: skip


def test_table_against_the_known_forms(table):
    """Every shipped damped case: tsuji's e the same at every speed (to 1e-9),
    viscoelastic within 10 b^3 of its two-term series (b = 1 - e to first order, so
    10 (1 - e)^3), velocity and mass_velocity within 2 gamma^2 ~ 2 (1 - e)^2 of their
    first-order form; 1 - e grows with v for viscoelastic and falls for the others."""
    e = table["restitution"]
    th = table["restitution_theory"]
    tsuji = e.sel(case="tsuji").values
    assert np.ptp(tsuji) <= 1e-9
    assert np.isnan(th.sel(case="tsuji").values).all()
    ve = e.sel(case="viscoelastic").values
    assert np.all(np.abs(ve - th.sel(case="viscoelastic").values) <= 10 * (1 - ve) ** 3)
    assert np.all(np.diff(ve) < 0)
    for name in ("velocity", "mass-velocity"):
        lin = e.sel(case=name).values
        assert np.all(np.abs(lin - th.sel(case=name).values) <= 2 * (1 - lin) ** 2)
        assert np.all(np.diff(lin) > 0)
    assert (table["contact_time"] > 0).all() and (table["energy_dissipated"] > 0).all()
    assert plot.dataset_kind(table) == "restitution"


@pytest.mark.skipif(not plot.has_matplotlib(), reason="matplotlib is an optional extra")
def test_figure(table):
    fig = plot.restitution_figure(table)
    gids = {line.get_gid() for ax in fig.axes for line in ax.get_lines()}
    assert {"restitution-tsuji", "theory-viscoelastic"} <= gids


def test_single_grain_keeps_the_damping():
    case = load_case(DAMPED[0])
    one = single_grain(case, 0.3)
    assert len(one.chain) == 1 and one.damping == case.damping
    assert one.initial.velocity == 0.3
    with pytest.raises(ValueError, match=r"`speeds` must be > 0 m/s, got -1"):
        single_grain(case, -1.0)


def test_run_writes_the_table_and_figure(tmp_path):
    paths = run_restitution(DAMPED[:1], [0.1, 0.2], tmp_path / "out", figure_format="svg")
    assert paths["table"].is_file()
    if plot.has_matplotlib():
        assert paths["figure"].is_file()
    with pytest.raises(ArchiveError, match="exists; pass --overwrite"):
        run_restitution(DAMPED[:1], [0.1], tmp_path / "out", figure_format="svg")


@pytest.mark.parametrize(
    ("model", "c"),
    [("velocity", 2.0), ("mass_velocity", 5e3), ("viscoelastic", 1e8), ("tsuji", 0.8),
     ("coeff_restitution", 0.7)],
)  # fmt: skip
def test_pair_is_the_binary_collision(model, c):
    """The one-grain problem of :func:`pair_case` gives the e of two grains colliding:
    grain 1 at rest 1 mm from the wall, grain 2 of twice its mass arriving at 0.1 m/s,
    integrated as a chain until 2e-4 s (the pair has parted, grain 1 has not reached the
    wall): (v_2 - v_1) / 0.1 after, within 1e-11 (measured 2.4e-13 at worst)."""
    chain = steel_chain(
        2, damping=Damping(model, c), impurity=(2, 2.0), end_time=2e-4,
        initial=InitialState(velocity=(0.0, V0), wall_gap=1e-3),
    )  # fmt: skip
    ds = solve_reference(chain)
    assert set(ds["event_contact"].values.tolist()) == {1}  # the wall never touched
    v = ds["final_velocity"].values
    e_pair = restitution(solve_reference(pair_case(chain, V0)))
    assert abs((v[1] - v[0]) / V0 - e_pair) <= 1e-11
    if model == "coeff_restitution":
        assert abs(e_pair - c) <= 1e-10


def test_pair_table_and_cli(tmp_path):
    """``--pair``: the binary collision of the case's grains 1 and 2."""
    table = restitution_table([load_case(DAMPED[0])], [0.1], pair=True)
    assert table.attrs["collision"] == "pair"
    one = solve_reference(pair_case(load_case(DAMPED[0]), 0.1))
    assert table["restitution"].values[0, 0] == restitution(one)
    with pytest.raises(ValueError, match="a binary collision needs 2 grains"):
        pair_case(steel_chain(1, damping=Damping("velocity", 1.0)), 0.1)


@pytest.mark.parametrize("speed", [0.01, 0.1, 3.9])
def test_hertz_impact_closed_form(speed):
    """The undamped impact of one steel grain on a steel wall and of a steel pair (the
    one-grain problem of :func:`pair_case`): the force maximum (event table), the
    overlap there (k z^(3/2) = F) and the opening time (the contact time, from a start
    just touching) within 1e-10 of :func:`hertz_impact` (the reference's rtol 1e-12;
    C = 2 sqrt(pi) Gamma(7/5) / Gamma(9/10) = 2.943275...)."""
    wall = steel_chain(1, speed)
    pair = pair_case(steel_chain(2), speed)
    for case in (wall, pair):
        ds = solve_reference(case)
        system_k = float(ds["stiffness"].values[0])
        mass = float(ds["mass"].values[0])
        want = hertz_impact(mass, system_k, speed)
        kinds = ds["event_kind"].values
        force = float(ds["event_force"].values[kinds == 3][0])
        opened = float(ds["event_time"].values[kinds == 2][0])
        assert force == pytest.approx(want.max_force, rel=1e-10)
        assert (force / system_k) ** (2 / 3) == pytest.approx(want.max_overlap, rel=1e-10)
        assert opened == pytest.approx(want.contact_time, rel=1e-10)
    assert CONTACT_TIME_CONSTANT == pytest.approx(2.9432751843, rel=1e-10)
    with pytest.raises(ValueError, match=r"`speed` must be finite and > 0, got -1.0"):
        hertz_impact(1.0, 1.0, -1.0)
