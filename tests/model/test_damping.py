"""The ``[damping]`` configuration (hertzode.model.damping): its rules, LAMMPS's
formulas for each contact's prefactor, the case file and the case record."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from case_factory import MONO, steel_chain
from hertzode.integrate.run import initial_energy
from hertzode.integrate.verlet import integrate_verlet
from hertzode.io.cases import CaseError, case_from_json, case_from_text, case_to_json
from hertzode.io.lammps import write_deck
from hertzode.model import Damping, build_system
from hertzode.model.damping import (
    LAW_CONSTANT,
    LAW_LIMIT,
    LAW_NONE,
    LAW_QUARTER,
    LAW_SQRT,
    damping_law,
    restitution_beta,
    tsuji_alpha,
)


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"model": "hooke"}, r"`model` of \[damping\] must be one of 'none', .*got 'hooke'"),
        ({"model": "velocity", "coefficient": -1.0}, r"`coefficient` .*>= 0, got -1\.0"),
        ({"model": "velocity", "coefficient": math.inf}, r"`coefficient` .*finite.*got inf"),
        ({"model": "velocity", "coefficient": "1"}, r"`coefficient` .*a number, got '1'"),
        ({"model": "velocity", "wall_coefficient": -2.0}, r"`wall_coefficient` .*got -2\.0"),
        ({"model": "tsuji", "coefficient": 1.5}, r"restitution e .*\(0, 1\], got 1\.5"),
        ({"model": "tsuji"}, r"`coefficient` of \[damping\] \(e\) must be given"),
        ({"model": "coeff_restitution", "coefficient": 0.0}, r"\(e\) must be given"),
        ({"model": "coeff_restitution", "coefficient": 2.0}, r"'coeff_restitution' and must"),
        ({"model": "none", "coefficient": 3.0}, r"0 and false with model 'none', got 3\.0 and"),
        ({"model": "none", "limit": True}, r"`limit` .*with model 'none', got 0\.0 and true"),
        ({"model": "velocity", "limit": 1}, r"`limit` .*true or false, got 1"),
    ],
)
def test_rules_name_the_field_and_the_value(fields, match):
    with pytest.raises(ValueError, match=match):
        Damping(**fields)


def beta(e: float) -> float:
    """LAMMPS's coeff_restitution factor as its source writes it (Hertzian branch)."""
    log_e = math.log(e)
    return (
        -1.22474487139158894067 * 1.82574185835055380345 * log_e / math.sqrt(math.pi**2 + log_e**2)
    )


def test_restitution_beta_is_lammps():
    """sqrt(3/2) 2 sqrt(5/6) = sqrt(5): the same factor to 4 ulps; 0 at e = 1."""
    for e in (0.1, 0.5, 0.9):
        assert restitution_beta(e) == pytest.approx(beta(e), rel=1e-15)
    assert restitution_beta(1.0) == 0.0


def test_tsuji_alpha_is_lammps_fit():
    """LAMMPS's polynomial: alpha(1) is the sum of its coefficients, 0.0003; alpha
    falls from 1.2728 at e = 0 to near 0 at e = 1 (values of the fit, not of Tsuji's
    paper)."""
    assert tsuji_alpha(1.0) == pytest.approx(0.0003, abs=1e-12)
    assert tsuji_alpha(0.0) == 1.2728
    es = np.linspace(0.05, 1.0, 20)
    assert np.all(np.diff([tsuji_alpha(e) for e in es]) < 0)


def two_grain_case(model: str, c: float, wall_c: float | None = None):
    """Grain 1: steel, 5 mm; grain 2 half its mass and 6 mm across."""
    case = steel_chain(2, damping=Damping(model, c, wall_coefficient=wall_c))
    chain = case.chain.with_impurity(2, mass_ratio=0.5, diameter=6e-3)
    return case.replace(chain=chain)


@pytest.mark.parametrize(
    ("model", "law"),
    [("velocity", LAW_CONSTANT), ("mass_velocity", LAW_CONSTANT), ("viscoelastic", LAW_SQRT),
     ("tsuji", LAW_QUARTER), ("coeff_restitution", LAW_QUARTER)],
)  # fmt: skip
def test_prefactors_are_lammps(model, law):
    """a_j of eta = a_j z^p as LAMMPS's PairGranular::compute forms it, from each
    grain's own mass and radius: m_eff = m1 m2 / (m1 + m2), R_eff likewise, grain 1's
    own for the wall, whose coefficient is its own."""
    c, wall_c = (0.7, 0.9) if model in ("tsuji", "coeff_restitution") else (3.0, 5.0)
    system = build_system(two_grain_case(model, c, wall_c))
    (m1, m2), (r1, r2), (k0, k1) = system.mass, system.radius, system.stiffness
    m_eff, r_eff = m1 * m2 / (m1 + m2), r1 * r2 / (r1 + r2)
    expected = {
        "velocity": [wall_c, c],
        "mass_velocity": [wall_c * m1, c * m_eff],
        "viscoelastic": [wall_c * m1 * math.sqrt(r1), c * m_eff * math.sqrt(r_eff)],
        "tsuji": [tsuji_alpha(wall_c) * math.sqrt(m1 * k0), tsuji_alpha(c) * math.sqrt(m_eff * k1)],
        "coeff_restitution": [beta(wall_c) * math.sqrt(m1 * k0), beta(c) * math.sqrt(m_eff * k1)],
    }[model]
    assert system.damping_law == law
    np.testing.assert_allclose(system.damping, expected, rtol=1e-15)


def test_limit_is_a_bit_of_the_law():
    assert damping_law(Damping("viscoelastic", 1.0, limit=True)) == LAW_SQRT | LAW_LIMIT
    assert damping_law(Damping("tsuji", 0.5, limit=True)) == LAW_QUARTER | LAW_LIMIT


def test_undamped_by_default():
    system = build_system(steel_chain(3))
    assert system.damping_law == LAW_NONE == damping_law(Damping())
    assert not system.damped
    assert np.array_equal(system.damping, np.zeros(3))


def test_case_file_table():
    text = MONO.read_text()
    case = case_from_text(text + '\n[damping]\nmodel = "viscoelastic"\ncoefficient = 1e4\n')
    assert case.damping == Damping("viscoelastic", 1e4)
    with pytest.raises(CaseError, match=r"unknown key `gamma` in \[damping\]; known keys"):
        case_from_text(text + '\n[damping]\nmodel = "velocity"\ngamma = 1.0\n')
    with pytest.raises(CaseError, match=r"`coefficient` of \[damping\] must be finite and >= 0"):
        case_from_text(text + '\n[damping]\nmodel = "velocity"\ncoefficient = -1.0\n')


def test_case_record_round_trip():
    """A damped case's record keeps its damping exactly; an undamped one's has no
    damping key (its record, and so its hash, is what it was before damping)."""
    case = steel_chain(4, damping=Damping("mass_velocity", 123.456, wall_coefficient=7.0))
    again = case_from_json(case_to_json(case))
    assert again.damping == case.damping
    assert "damping" not in json.loads(case_to_json(steel_chain(4)))
    assert case_from_json(case_to_json(steel_chain(4))).damping == Damping()


def test_verlet_and_the_deck_take_damping(tmp_path):
    """The Verlet baseline integrates a damped chain (the chain leaves with less energy)
    and the LAMMPS deck writes its damping (tests/integrate/test_verlet_damped.py and
    tests/io/test_lammps_damped.py check them against the reference and LAMMPS)."""
    case = steel_chain(3, damping=Damping("velocity", 0.5))
    system = build_system(case)
    raw = integrate_verlet(system, 1e-8, end_time=None)
    v = raw.y_end[2::2] + system.velocity0
    assert 0.5 * float((system.mass * v**2).sum()) < 0.999 * initial_energy(system)
    deck = write_deck(case, tmp_path / "deck", lammps_version="29 Sep 2021")
    assert "hertz/material" in deck.input.read_text()
    assert " 0.5 0.0 damping velocity tangential" in deck.input.read_text()
