"""LAMMPS decks of damped chains: written, run with the real ``lmp``, read back.

Tests that run LAMMPS are skipped only if ``lmp`` is not on PATH (CI installs it with
apt-get: ``.ci/run``).  What the figures mean (LAMMPS 29 Sep 2021, Debian 12):

* The step-0 probes compare LAMMPS's own force on a damped contact (a pair, and grain 1
  on the wall) with :func:`hertzode.model.contact.contact_force` at the same overlap
  and closing speed: measured within 1.6e-15 relative for every model, so the deck's
  coefficients, LAMMPS's m_eff and R_eff (m_1 and R_1 for the flat wall) and its
  conversion of Tsuji's e to alpha(e) in both ``pair_coeff`` and ``fix wall/gran`` are
  hertzode's; 1e-13 asserted.
* ``damping_velocity = "half_step"`` is LAMMPS's scheme step for step, so the final
  velocities differ by round-off grown over the collision: measured 3.0e-10 to
  7.4e-10 v0 on the paper's 20 grains at dt = 1e-8 s (the undamped chain: 7e-10),
  under the 1e-9 v0 asserted.  Both are first order from the reference, with errors at
  1e-8 s of 6.3e-5 (velocity), 5.1e-5 (mass_velocity), 4.5e-5 (viscoelastic) and
  1.4e-4 v0 (tsuji); asserted within 10 % of those and within 1e-8 v0 of each other.
* 20 grains, the paper's chain of ``cases/damped``: the order measurements are on it,
  and a chain this long has every kind of contact (wall, pairs, re-contacts); each round
  trip takes about 4 s of LAMMPS (46 000 steps) and 3 s of hertzode.
* Events: LAMMPS's positions carry the round-off of absolute coordinates, so an event
  moves by about the positions' difference over the speed it is crossed at.  Most
  agree within 2e-12 s; a slow opening of a tsuji contact (6.4e-5 m/s, the damping's
  attraction near z = 0 holding the grains back) moves by 1.6e-11 s.  The tolerance of
  each event is therefore ``max(2e-12 s, 1e-9 v0 t / |s|)`` for openings and closings at
  closing speed s, and ``max(2e-12 s, 1e-9 v0 (t / T) / |a|)`` for force maxima
  (closing acceleration a), from the 1e-9 v0 asserted on the velocities
  (``event_checks.time_tolerance``).
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import xarray as xr

from case_factory import CASES, V0, steel_chain
from event_checks import assert_same_events, time_tolerance
from hertzode.api import solve_reference, solve_verlet
from hertzode.io.cases import case_from_json, load_case
from hertzode.io.lammps import (
    DECK_FILES,
    LammpsError,
    LammpsExportError,
    read_dump,
    read_run,
    run_lammps,
    write_deck,
)
from hertzode.model import Damping, build_system
from hertzode.model.contact import contact_force
from hertzode.model.params import InitialState, OutputOptions

DT = 1e-8

#: |t_LAMMPS - t_Verlet| floor, s (tests/io/test_lammps.py's EVENT_TIME_TOL)
EVENT_TIME_TOL = 2e-12

#: The largest final-velocity error over v0 against the reference at dt = 1e-8 s,
#: measured (benchmarks/damped_verlet_order.py, "half_step")
MEASURED = {
    "velocity": 6.26e-5,
    "mass_velocity": 5.13e-5,
    "viscoelastic": 4.48e-5,
    "tsuji": 1.41e-4,
}

#: A coefficient per model for the probes, the wall's its own
PROBES = {
    "velocity": (2.0, 3.0),
    "mass_velocity": (5e3, 7e3),
    "viscoelastic": (1e8, 2e8),
    "tsuji": (0.8, 0.6),
}

needs_lmp = pytest.mark.skipif(
    shutil.which("lmp") is None, reason="LAMMPS (`lmp`) is not on PATH: apt-get install lammps"
)


def damped_case(model: str):
    return load_case(CASES / "damped" / f"{model.replace('_', '-')}.toml")


# ------------------------------------------------------------------ the deck's words
def test_deck_writes_the_damping(tmp_path):
    """``damping MODEL`` with c (for tsuji: e) after hertz/material E c 0, the wall's
    own c on fix wall/gran; the wall moved a few ulps behind x = 0 for a grain 1 that
    touches it (fix wall/gran takes an exact touch as a contact)."""
    case = steel_chain(3, damping=Damping("tsuji", 0.8, wall_coefficient=0.6))
    deck = write_deck(case, tmp_path / "deck", dt=DT, lammps_version="29 Sep 2021")
    text = deck.input.read_text()
    pairs = [line for line in text.splitlines() if line.startswith("pair_coeff")]
    assert pairs and all(" 0.8 0.0 damping tsuji tangential linear_nohistory 0 0" in p
                         for p in pairs)  # fmt: skip
    wall = next(line for line in text.splitlines() if line.startswith("fix wall "))
    assert " 0.6 0.0 damping tsuji tangential linear_nohistory 0 0 xplane " in wall
    x_wall = float(wall.split(" xplane ")[1].split()[0])
    r1 = build_system(case).radius[0]
    assert -8 * np.spacing(r1) <= x_wall < 0.0 and (r1 - x_wall) ** 2 > r1 * r1
    # undamped decks keep the wall at 0 and write damping velocity with c = 0
    plain = write_deck(steel_chain(3), tmp_path / "plain", dt=DT, lammps_version="29 Sep 2021")
    text = plain.input.read_text()
    assert "xplane 0.0 NULL" in text
    assert "hertz/material" in text and " 0.0 0.0 damping velocity tangential" in text


def test_import_refuses_a_case_with_other_damping(tmp_path):
    case = steel_chain(3, damping=Damping("velocity", 2.0))
    write_deck(case, tmp_path / "deck", dt=DT, lammps_version="29 Sep 2021")
    other = case.replace(damping=Damping("velocity", 2.5))
    with pytest.raises(LammpsError, match=r"`\[damping\]` is model 'velocity', coefficient 2.5"):
        read_run(tmp_path / "deck", other)


# ------------------------------------------------------------------ LAMMPS's force at step 0
@needs_lmp
@pytest.mark.parametrize("where", ["pair", "wall"])
@pytest.mark.parametrize("model", sorted(PROBES))
def test_damping_probe(tmp_path, model, where):
    """LAMMPS's force on a damped contact at step 0 (with v(0)) is hertzode's contact
    law at the dumped overlap and closing speed; the damping term is 2 to 18 % of it."""
    c, c_wall = PROBES[model]
    damping = Damping(model, c, wall_coefficient=c_wall)
    if where == "pair":  # grain 2 leaves grain 1 at 0.1 m/s: an opening, attractive term
        initial = InitialState((0.0, -V0), overlap=1e-6, wall_gap=1e-3)
        case = steel_chain(2, initial=initial, end_time=DT, damping=damping)
    else:  # grain 1 pushed into the wall at 0.1 m/s
        initial = InitialState(V0, wall_overlap=1e-6)
        case = steel_chain(1, initial=initial, end_time=DT, damping=damping)
    deck = write_deck(case, tmp_path / "deck", dt=DT)
    run_lammps(deck.directory)
    d = read_dump(deck.directory / DECK_FILES["dump"], len(case.chain))
    assert d.steps[0] == 0
    s = build_system(case)
    x, v, fx = d.x[0], d.vx[0], d.fx[0]
    if where == "pair":
        j, z, w, f_lammps = 1, s.radius[0] + s.radius[1] - (x[1] - x[0]), v[0] - v[1], fx[1]
    else:
        j, z, w, f_lammps = 0, s.radius[0] - x[0], -v[0], fx[0]
    f = contact_force(s.stiffness[j], s.damping[j], s.damping_law, z, w)
    elastic = contact_force(s.stiffness[j], 0.0, 0, z, 0.0)
    assert 0.01 < abs(f - elastic) / abs(f) < 0.3
    assert abs(f_lammps / f - 1.0) < 1e-13


# ------------------------------------------------------------------ round trips
def _event_tolerance(verlet, case) -> np.ndarray:
    """Per event of ``verlet``, s (module docstring): its states from a second run
    sampled at the event times."""
    times = tuple(float(t) for t in verlet["event_time"].values)
    states = solve_verlet(case.replace(output=OutputOptions(times=times)), DT)
    ev = xr.Dataset(
        {
            "event_time": ("event", verlet["event_time"].values),
            "event_contact": ("event", verlet["event_contact"].values),
            "event_kind": ("event", verlet["event_kind"].values),
            "event_velocity": (("event", "grain"), states["velocity"].values),
            "event_overlap": (("event", "contact"), states["overlap"].values),
        }
    )
    return np.maximum(EVENT_TIME_TOL, time_tolerance(ev, build_system(case), 1e-9))


@needs_lmp
@pytest.mark.parametrize("model", sorted(MEASURED))
def test_round_trip_damped_20_grains(tmp_path, model):
    case = damped_case(model)
    deck = write_deck(case, tmp_path / "deck", dt=DT)
    run_lammps(deck.directory)
    ds = read_run(deck.directory)  # the case the deck recorded: damping read back
    assert case_from_json(ds.attrs["case_json"]).damping == case.damping
    assert ds.attrs["lammps_force_check"] < 1e-12  # measured <= 1.8e-15
    assert deck.end_source == "collision end" and ds.attrs["collision_ended"] == 1
    verlet = solve_verlet(case, DT)
    assert verlet.attrs["damping_velocity"] == "half_step"
    dv = np.abs(ds["final_velocity"].values - verlet["final_velocity"].values).max()
    assert dv < 1e-9 * V0
    ref = solve_reference(case)
    e_lmp = float(np.abs(ds["final_velocity"].values - ref["final_velocity"].values).max()) / V0
    e_ver = float(np.abs(verlet["final_velocity"].values - ref["final_velocity"].values).max())
    e_ver /= V0
    assert abs(e_lmp - e_ver) < 1e-8
    assert 0.9 * MEASURED[model] < e_ver < 1.1 * MEASURED[model]
    assert_same_events(verlet, ds, tol=_event_tolerance(verlet, case), names=("verlet", "lammps"))
    # momentum balance: the wall impulse is the momentum change
    mom = (ds["mass"] * ds["velocity"]).sum("grain").values
    assert np.allclose(ds["wall_impulse"].values, mom - mom[0], rtol=0, atol=1e-15)


def test_damped_decks_name_the_versions_they_need(tmp_path):
    """Older than 29 Sep 2021: refused for every model; tsuji from the 2023 granular
    rewrite on (its factor carries sqrt(2)); the others are written for new releases."""
    case = steel_chain(3, damping=Damping("mass_velocity", 5e3))
    with pytest.raises(LammpsExportError, match=r"`\[damping\] model` 'mass_velocity' cannot "
                                                r"target LAMMPS 29 Oct 2020"):  # fmt: skip
        write_deck(case, tmp_path / "old", dt=DT, lammps_version="29 Oct 2020")
    write_deck(case, tmp_path / "new", dt=DT, lammps_version="2 Aug 2023")
    tsuji = steel_chain(3, damping=Damping("tsuji", 0.8))
    with pytest.raises(LammpsExportError, match=r"'tsuji' cannot target LAMMPS 2 Aug 2023"):
        write_deck(tsuji, tmp_path / "tsuji", dt=DT, lammps_version="2 Aug 2023")


#: Coefficients at which every model's force turns attractive before the opening, and
#: the measured |LAMMPS - Verlet| of the final velocities over v0 with limit_damping
LIMITED = {
    "velocity": (8.0, 6.7e-9),
    "mass_velocity": (2e4, 8.8e-10),
    "viscoelastic": (5e8, 3.8e-10),
    "tsuji": (0.3, 3.1e-10),
}


@needs_lmp
@pytest.mark.parametrize("model", sorted(LIMITED))
def test_round_trip_limit_damping(tmp_path, model):
    """``limit = true`` writes LAMMPS's ``limit_damping`` on the pairs and the wall:
    LAMMPS's step-0 forces are the case's (to 1e-12) and its final velocities within
    twice the measured difference from hertzode's Verlet (3.1e-10 to 8.8e-10 v0, and
    6.7e-9 v0 for velocity damping, whose clamped force switches at round-off-sized
    differences of the overlap where k z^(3/2) + c w crosses 0), and no sampled force
    of the Verlet run is attractive."""
    c, measured = LIMITED[model]
    case = damped_case(model).replace(damping=Damping(model, c, limit=True))
    deck = write_deck(case, tmp_path / "deck", dt=DT)
    assert (deck.directory / DECK_FILES["input"]).read_text().count("limit_damping") == 2
    run_lammps(deck.directory)
    ds = read_run(deck.directory)
    assert case_from_json(ds.attrs["case_json"]).damping == case.damping
    assert ds.attrs["lammps_force_check"] < 1e-12
    verlet = solve_verlet(case, DT)
    dv = np.abs(ds["final_velocity"].values - verlet["final_velocity"].values).max()
    assert dv < 2 * measured * V0
    assert verlet["force"].values.min() >= 0.0


def test_coeff_restitution_decks_are_refused(tmp_path):
    """LAMMPS 29 Sep 2021 has no ``damping coeff_restitution``: no deck is written."""
    case = steel_chain(3, damping=Damping("coeff_restitution", 0.8))
    with pytest.raises(LammpsExportError, match=r"'coeff_restitution' cannot be written"):
        write_deck(case, tmp_path / "deck", dt=DT)
    assert not (tmp_path / "deck").exists() or not any((tmp_path / "deck").iterdir())
