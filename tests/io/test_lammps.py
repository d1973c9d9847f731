"""LAMMPS in and out: decks that reproduce the case's physics, read back exactly.

Every test that runs LAMMPS uses the real ``lmp`` and is skipped only if it is not on
PATH.  What the figures mean:

* LAMMPS's ``run_style verlet`` + ``fix nve`` is the scheme of :mod:`hertzode.integrate.verlet`
  step for step, so their final velocities differ by round-off only.  LAMMPS computes
  overlaps as differences of absolute positions (about 1e-17 m of precision near
  0.1 m, 1e-11 of the overlap scale), hertzode from displacements; amplified over the
  collision that gives 7e-10 v0 on 20 grains at dt = 1e-8 s (measured), under the
  bound of 1e-9 v0 asserted.
* Both are O(dt^2) from the reference: at dt = 1e-8 s the final-velocity error on 20
  grains is 9.5e-7 v0 (measured); the bound asserted is 2e-6 v0, and on 5 grains 1e-6.
* The stiffness probes read k = F / z^(3/2) from LAMMPS's own force at step 0, with z
  from the dumped positions: relative round-off ~1e-13 for z = 1e-6 m, against the
  1e-9 asserted.
"""

from __future__ import annotations

import math
import re
import shutil
from functools import partial
from pathlib import Path

import numpy as np
import pytest

import hertzode.io.lammps as lammps
from case_factory import MONO, ROOT, V0, D, steel_chain
from event_checks import assert_same_events
from hertzode.api import solve_reference, solve_verlet
from hertzode.cli import main
from hertzode.integrate.events import FORCE_MAXIMUM
from hertzode.io.archive import open_archive, write_archive
from hertzode.io.cases import load_case
from hertzode.io.lammps import (
    DECK_FILES,
    LammpsError,
    LammpsExportError,
    detect_lammps,
    parse_version,
    read_dump,
    read_run,
    run_lammps,
    write_deck,
)
from hertzode.model import build_system
from hertzode.model.params import (
    STEEL,
    Case,
    Chain,
    Damping,
    InitialState,
    Material,
    OutputOptions,
    Wall,
)
from hertzode.studies.verify import compare

DT = 1e-8

#: |t_LAMMPS - t_Verlet| of one event, s: 2e-4 of a step at dt = 1e-8 s, 10x the
#: largest difference measured (2.1e-13 s, 20 grains)
EVENT_TIME_TOL = 2e-12

needs_lmp = pytest.mark.skipif(
    shutil.which("lmp") is None, reason="LAMMPS (`lmp`) is not on PATH: apt-get install lammps"
)


#: The steel chains compared with LAMMPS: 500 samples.
mono = partial(steel_chain, output=OutputOptions(samples=500))


def run_case(case: Case, folder: Path, **kw):
    deck = write_deck(case, folder, dt=DT, **kw)
    run_lammps(deck.directory)
    return deck, read_run(deck.directory, case)


@pytest.fixture(scope="module")
def five(tmp_path_factory):
    """A 5-grain chain through the CLI: export, lmp, import."""
    folder = tmp_path_factory.mktemp("lammps5") / "deck"
    case_file = folder.parent / "five.toml"
    case_file.write_text(
        MONO.read_text(encoding="utf-8").replace("count = 20", "count = 5"), encoding="utf-8"
    )
    assert main(["lammps", "export", str(case_file), "-o", str(folder), "-q"]) == 0
    run_lammps(folder)
    out = folder.parent / "five-lammps.nc"
    assert main(["lammps", "import", str(folder), "--case", str(case_file), "-o", str(out)]) == 0
    return load_case(case_file), folder, out


# ------------------------------------------------------------------ round trips
@needs_lmp
def test_round_trip_5_grains_cli(five, tmp_path, capsys):
    case, folder, out = five
    ds = open_archive(out)
    assert ds.attrs["method"] == "lammps"
    assert ds.attrs["lammps_version"].startswith(("29 Sep 2021", "2"))  # recorded from the log
    assert ds.attrs["lammps_force_check"] < 1e-12
    verlet = solve_verlet(case, DT)
    dv = np.abs(ds["final_velocity"].values - verlet["final_velocity"].values).max()
    assert dv < 1e-9 * V0
    ref = solve_reference(case)
    assert float(compare(ref, ds)["largest_final_velocity_error"]) < 1e-6
    assert float(compare(ref, verlet)["largest_final_velocity_error"]) < 1e-6
    # the events, located between LAMMPS's step ends, are Verlet's, contact by contact
    # (the same steps; LAMMPS's overlaps carry the round-off of absolute positions):
    # within 2e-12 s, 2e-4 of a step (measured: at most 2.1e-13 s on 20 grains)
    assert_same_events(verlet, ds, tol=EVENT_TIME_TOL, names=("verlet", "lammps"))
    # momentum balance: the wall impulse is the momentum change
    mom = (ds["mass"] * ds["velocity"]).sum("grain").values
    assert np.allclose(ds["wall_impulse"].values, mom - mom[0], rtol=0, atol=1e-15)
    # and the CLI comparison reports LAMMPS's error
    capsys.readouterr()
    ref_file = tmp_path / "ref.nc"

    write_archive(ref, ref_file)
    code = main(["compare", str(folder.parent / "five.toml"), "--against", str(out),
                 "--reference", str(ref_file)])  # fmt: skip
    assert code == 0
    assert "final_velocity_error" in capsys.readouterr().out


@needs_lmp
def test_round_trip_20_grains(tmp_path):
    case = load_case(MONO)
    deck, ds = run_case(case, tmp_path / "deck")
    assert deck.end_source == "collision end" and ds.attrs["collision_ended"] == 1
    verlet = solve_verlet(case, DT)
    dv = np.abs(ds["final_velocity"].values - verlet["final_velocity"].values).max()
    assert dv < 1e-9 * V0
    ref = solve_reference(case)
    e_lmp = float(compare(ref, ds)["largest_final_velocity_error"])
    e_verlet = float(compare(ref, verlet)["largest_final_velocity_error"])
    assert e_lmp < 2e-6 and e_verlet < 2e-6
    assert abs(e_lmp - e_verlet) < 1e-8
    assert_same_events(verlet, ds, tol=EVENT_TIME_TOL, names=("verlet", "lammps"))
    walls = (ds["event_kind"] == FORCE_MAXIMUM) & (ds["event_contact"] == 0)
    assert int(walls.sum()) >= 2


@needs_lmp
def test_impurity_gaps_velocities_direct_wall_gravity(tmp_path):
    """Two atom types, gaps, per-grain speeds, k0 given directly, gravity, a fixed end."""
    chain = Chain.mono(6, D, STEEL).with_impurity(
        3, mass_ratio=0.4, radius=2e-3, youngs_modulus=70e9, poisson_ratio=0.33
    )
    case = Case(
        chain=chain,
        wall=Wall(stiffness=4.0e9),
        initial=InitialState((0.1, 0.12, 0.08, 0.1, 0.11, 0.1), gap=(0, 1e-7, 0, 2e-7, 0)),
        gravity=9.81,
        end_time=2.5e-4,
        output=OutputOptions(samples=200),
    )
    deck, ds = run_case(case, tmp_path / "deck", every=7)
    assert deck.steps == 25000 and len(set(deck.types)) == 2
    verlet = solve_verlet(case, DT)
    dv = np.abs(ds["final_velocity"].values - verlet["final_velocity"].values).max()
    assert dv < 1e-9 * V0
    dx = np.abs(ds["final_position"].values - verlet["final_position"].values).max()
    assert dx < 1e-12


@needs_lmp
@pytest.mark.parametrize("damping", ["none", "viscoelastic"])
def test_a_free_chain_without_a_wall(tmp_path, damping):
    """No wall: the deck has no fix wall/gran, LAMMPS's run agrees with hertzode's
    Verlet to round-off (positions measured from grain 1's surface at t = 0 in both),
    contact 0 has no event, and against the reference its error is Verlet's."""
    damped = Damping("viscoelastic", 3e8) if damping == "viscoelastic" else Damping()
    case = Case(
        chain=Chain.mono(5, D, STEEL).with_impurity(3, mass_ratio=0.4),
        wall=Wall(none=True),
        initial=InitialState((-0.1, -0.05, 0.0, 0.05, 0.1)),
        damping=damped,
        output=OutputOptions(samples=200),
    )
    deck, ds = run_case(case, tmp_path / "deck")
    assert "wall/gran" not in deck.input.read_text()
    assert deck.end_source == "collision end" and ds.attrs["collision_ended"] == 1
    verlet = solve_verlet(case, DT)
    dv = np.abs(ds["final_velocity"].values - verlet["final_velocity"].values).max()
    assert dv < 1e-9 * V0
    # positions at the deck's first steps (both runs sample every step there): the
    # same origin, grain 1's surface at t = 0
    x_l = ds["position"].values[:3]
    x_v = verlet.interp(time=ds["time"].values[:3])["position"].values
    assert np.abs(x_l - x_v).max() < 1e-12
    assert 0 not in ds["event_contact"].values
    assert_same_events(verlet, ds, tol=EVENT_TIME_TOL, names=("verlet", "lammps"))
    report = compare(solve_reference(case), ds)
    assert float(report["largest_final_velocity_error"]) < 1e-5


# ------------------------------------------------------------------ stiffness probes
def _probe_force(case: Case, folder: Path) -> tuple[np.ndarray, np.ndarray]:
    """Positions and LAMMPS's forces at step 0 of the deck of ``case``."""
    deck = write_deck(case, folder, dt=DT)
    assert deck.steps == 1
    run_lammps(folder)
    d = read_dump(folder / DECK_FILES["dump"], len(case.chain))
    assert d.steps[0] == 0
    return d.x[0], d.fx[0]


@needs_lmp
@pytest.mark.parametrize("second", ["steel", "other"])
def test_pair_stiffness_probe(tmp_path, second):
    """Two grains pushed together, far from the wall: F = k_g z^(3/2) on grain 2."""
    case = steel_chain(2, initial=InitialState(V0, overlap=1e-6, wall_gap=1e-3), end_time=DT)
    if second == "other":
        chain = case.chain.with_impurity(2, mass=1e-4, radius=1.5e-3, youngs_modulus=70e9,
                                         poisson_ratio=0.33)  # fmt: skip
        case = case.replace(chain=chain)
    x, fx = _probe_force(case, tmp_path / "deck")
    r = build_system(case).radius
    z = r[0] + r[1] - (x[1] - x[0])
    assert abs(z - 1e-6) < 1e-15
    k_lammps = fx[1] / z**1.5
    k_case = build_system(case).stiffness[1]
    assert abs(k_lammps / k_case - 1.0) < 1e-9
    assert fx[0] == pytest.approx(-fx[1], rel=1e-15)  # no wall force


@needs_lmp
@pytest.mark.parametrize(
    "wall",
    [
        Wall(material=STEEL),
        Wall(rigid=True),
        Wall(stiffness=3.0e9),
        Wall(material=Material(2.7e3, 70e9, 0.33, "aluminium")),
    ],
    ids=["steel", "rigid", "direct", "aluminium"],
)
def test_wall_stiffness_probe(tmp_path, wall):
    """One grain pressed into the wall: F = k0 z^(3/2)."""
    case = steel_chain(1, wall=wall, initial=InitialState(V0, wall_overlap=2e-6), end_time=DT)
    x, fx = _probe_force(case, tmp_path / "deck")
    z = build_system(case).radius[0] - x[0]
    k_lammps = fx[0] / z**1.5
    assert abs(k_lammps / build_system(case).stiffness[0] - 1.0) < 1e-9


# ------------------------------------------------------------------ bad output
DUMP = """\
ITEM: TIMESTEP
0
ITEM: NUMBER OF ATOMS
2
ITEM: BOX BOUNDS ff pp pp
-0.01 0.02
-0.01 0.01
-0.01 0.01
ITEM: ATOMS id x vx fx
1 0.0025 -0.1 0
2 0.0075 -0.1 0
ITEM: TIMESTEP
1
ITEM: NUMBER OF ATOMS
2
ITEM: BOX BOUNDS ff pp pp
-0.01 0.02
-0.01 0.01
-0.01 0.01
ITEM: ATOMS id x vx fx
1 0.0024999 -0.1 1.5
2 0.0074999 -0.1 0
"""


def test_read_dump_good(tmp_path):
    p = tmp_path / "d"
    p.write_text(DUMP)
    d = read_dump(p, 2)
    assert d.steps.tolist() == [0, 1]
    assert d.x[1, 0] == 0.0024999 and d.fx[1, 0] == 1.5


@pytest.mark.parametrize(
    ("edit", "line", "words"),
    [
        (lambda s: s[: s.rindex("2 0.0074999")], 22, "truncated"),
        (lambda s: s[:-5], 22, "ends inside this line"),
        (lambda s: s[: s.rindex("ITEM: ATOMS")], 20, "truncated"),
        (lambda s: s.replace("1 0.0024999 -0.1 1.5", "1 0.0024999 -0.1 abc"), 21, "4 finite"),
        (lambda s: s.replace("1 0.0024999 -0.1 1.5", "1 0.0024999 -0.1"), 21, "4 finite"),
        (lambda s: s.replace("1 0.0024999 -0.1 1.5", "1 0.0024999 -0.1 nan"), 21, "4 finite"),
        (lambda s: s.replace("ITEM: TIMESTEP\n1", "ITEM: TIMESTEP\nx"), 13, "timestep"),
        (lambda s: s.replace("ITEM: TIMESTEP\n1", "ITEM: TIMESTEP\n0"), 13, "does not follow"),
        (lambda s: s.replace("ITEM: TIMESTEP\n1", "ITEM: TIMESTAMP\n1"), 12, "ITEM: TIMESTEP"),
        (lambda s: s.replace("2\nITEM: BOX", "3\nITEM: BOX", 1), 4, "expected 2 atoms"),
        (lambda s: s.replace("id x vx fx\n1 0.0025", "id x fx vx\n1 0.0025"), 9, "ITEM: ATOMS"),
        (lambda s: s.replace("2 0.0075 -0.1 0", "3 0.0075 -0.1 0"), 11, "atom id 2"),
    ],
    ids=[
        "truncated-row",
        "truncated-mid-line",
        "truncated-header",
        "not-a-number",
        "short-row",
        "nan",
        "bad-step",
        "step-order",
        "bad-item",
        "atom-count",
        "columns",
        "ids",
    ],
)
def test_read_dump_malformed_names_file_and_line(tmp_path, edit, line, words):
    p = tmp_path / "dump.hertzode"
    p.write_text(edit(DUMP))
    with pytest.raises(LammpsError) as info:
        read_dump(p, 2)
    msg = str(info.value)
    assert msg.startswith(f"{p}, line {line}:"), msg
    assert words in msg


def test_read_dump_missing_and_empty(tmp_path):
    with pytest.raises(LammpsError, match="no such file"):
        read_dump(tmp_path / "nope", 2)
    (tmp_path / "empty").write_text("")
    with pytest.raises(LammpsError, match="empty dump"):
        read_dump(tmp_path / "empty", 2)


@needs_lmp
def test_import_of_a_damaged_run(five, tmp_path):
    case, folder, _out = five
    bad = tmp_path / "bad"
    shutil.copytree(folder, bad)
    dump = bad / DECK_FILES["dump"]
    text = dump.read_text()
    dump.write_text(text[: len(text) // 2])
    with pytest.raises(LammpsError, match=rf"{dump}, line \d+: the file ends"):
        read_run(bad, case)
    # LAMMPS's forces not the case's: a tampered force is caught
    lines = text.split("\n")
    lines[9 + 14 * 200] = " ".join([*lines[9 + 14 * 200].split()[:3], "123.0"])
    dump.write_text("\n".join(lines))
    with pytest.raises(LammpsError, match="differ from the case's Hertz forces"):
        read_run(bad, case)
    dump.write_text(text)
    # a case that is not the deck's
    other = case.replace(initial=InitialState(0.2))
    with pytest.raises(
        LammpsError, match=re.escape("the initial velocity of grain 1 is -0.2, the deck's is -0.1")
    ):
        read_run(bad, other)
    # a log of a failed run, and no log at all
    log = bad / DECK_FILES["log"]
    log.write_text(log.read_text() + "ERROR: Lost atoms: original 5 current 4\n")
    with pytest.raises(LammpsError, match="LAMMPS stopped: ERROR: Lost atoms"):
        read_run(bad, case)
    log.unlink()
    with pytest.raises(LammpsError, match=f"{log}: no such file"):
        read_run(bad, case)
    assert main(["lammps", "import", str(bad), "-o", str(tmp_path / "x.nc")]) == 2


def test_import_without_a_deck(tmp_path, capsys):
    with pytest.raises(LammpsError, match="does not hold a deck"):
        read_run(tmp_path)
    assert main(["lammps", "import", str(tmp_path), "-o", str(tmp_path / "x.nc")]) == 2
    assert "hertzode-lammps.json: no such file" in capsys.readouterr().err


# ------------------------------------------------------------------ refusals, versions
def test_refused_end_time_not_whole_steps(tmp_path, capsys):
    case = mono(3, end_time=1.00000005e-4)
    with pytest.raises(LammpsExportError, match=r"cannot express end time 0.000100000005 s"):
        write_deck(case, tmp_path / "d", lammps_version="29 Sep 2021")
    case_file = tmp_path / "c.toml"
    case_file.write_text(
        MONO.read_text(encoding="utf-8") + "\n[time]\nend = 1.5e-7\n", encoding="utf-8"
    )
    args = ["lammps", "export", str(case_file), "-o", str(tmp_path / "d"), "--dt", "1e-7"]
    assert main([*args, "--lammps-version", "29 Sep 2021"]) == 2
    err = capsys.readouterr().err
    assert "LAMMPS cannot shorten its last step" in err
    assert not (tmp_path / "d").exists()


def test_refused_old_version_bad_dt_bad_every(tmp_path):
    case = mono(2, end_time=1e-6)
    with pytest.raises(LammpsExportError, match="cannot target LAMMPS 7 Aug 2019"):
        write_deck(case, tmp_path / "d", lammps_version="7Aug2019")
    with pytest.raises(LammpsExportError, match=re.escape("`dt` must be finite and > 0, got -1.0")):
        write_deck(case, tmp_path / "d", dt=-1.0, lammps_version="29 Sep 2021")
    with pytest.raises(LammpsExportError, match=re.escape("`dt` must be < T/10 = 9.56e-07 s")):
        write_deck(case, tmp_path / "d", dt=1e-5, lammps_version="29 Sep 2021")
    with pytest.raises(LammpsExportError, match="`every` must be an integer >= 1"):
        write_deck(case, tmp_path / "d", every=0, lammps_version="29 Sep 2021")
    with pytest.raises(LammpsError, match="cannot read a LAMMPS version"):
        write_deck(case, tmp_path / "d", lammps_version="latest")


def test_existing_deck_needs_overwrite(tmp_path):
    case = mono(2, end_time=1e-6)
    write_deck(case, tmp_path / "d", lammps_version="2021-09-29")
    with pytest.raises(LammpsExportError, match=re.escape("already holds in.hertzode")):
        write_deck(case, tmp_path / "d", lammps_version="2021-09-29")
    deck = write_deck(case, tmp_path / "d", lammps_version="2021-09-29", overwrite=True)
    assert deck.steps == 100


def test_deck_content_exact_doubles_and_stiffness_comments(tmp_path):
    case = load_case(ROOT / "cases" / "paper" / "light-impurity.toml").replace(end_time=1e-6)
    deck = write_deck(case, tmp_path / "d", lammps_version="29 Sep 2021 - Update 2")
    system = build_system(case)
    text = deck.input.read_text()
    assert f"expected k0 = {float(system.stiffness[0])!r} N/m^1.5" in text
    assert f"expected k = {float(system.stiffness[1])!r} N/m^1.5" in text
    assert "k0 = (4/3) E/(2 (1 - nu)) sqrt(R1) (this version)" in text
    assert "set type 2 mass" in text and "tangential linear_nohistory 0 0" in text
    assert "run 100" in text and "timestep 1e-08" in text
    data = (tmp_path / "d" / DECK_FILES["data"]).read_text().split("\n")
    atoms = data[data.index("Atoms # sphere") + 2 :][:20]
    x = np.array([float(a.split()[4]) for a in atoms])
    mass = system.mass
    assert deck.types[4] == 2 and deck.types.count(2) == 1
    r = system.radius
    assert x[0] == r[0] and np.array_equal(x, np.cumsum(np.r_[r[0], r[:-1] + r[1:]]))
    assert f"set type 2 mass {float(mass[4])!r}" in text


@pytest.mark.parametrize(
    ("text", "date", "label"),
    [
        ("29 Sep 2021 - Update 2", (2021, 9, 29), "29 Sep 2021 - Update 2"),
        ("LAMMPS (29 Sep 2021 - Update 2)", (2021, 9, 29), "29 Sep 2021 - Update 2"),
        ("stable_29Sep2021_update2", (2021, 9, 29), "29 Sep 2021 - Update 2"),
        ("2Aug2023", (2023, 8, 2), "2 Aug 2023"),
        ("2024-08-29", (2024, 8, 29), "2024-08-29"),
    ],
)
def test_parse_version(text, date, label):
    v = parse_version(text)
    assert (v.date.year, v.date.month, v.date.day) == date
    assert v.label == label


def test_wall_formula_by_version():
    assert "(1 - nu)" in parse_version("29 Sep 2021").wall_formula
    assert "(1 - nu^2)" in parse_version("2 Aug 2023").wall_formula


@needs_lmp
def test_installed_version_is_detected(tmp_path):
    version, packages = detect_lammps()
    assert "GRANULAR" in packages
    deck = write_deck(mono(2, end_time=1e-6), tmp_path / "d")
    assert deck.version == version.label
    assert math.isfinite(version.date.toordinal())


def test_the_package_keeps_the_public_names_one_module_a_job():
    public = {
        "DECK_FILES": "deck",
        "DEFAULT_DUMP_ROWS": "deck",
        "Deck": "deck",
        "LammpsExportError": "deck",
        "write_deck": "deck",
        "Dump": "dump",
        "read_dump": "dump",
        "FORCE_CHECK_TOLERANCE": "run",
        "read_run": "run",
        "run_lammps": "run",
        "MIN_VERSION": "version",
        "NEW_WALL_FORMULA": "version",
        "LammpsError": "version",
        "LammpsVersion": "version",
        "detect_lammps": "version",
        "parse_version": "version",
    }
    assert set(public) <= set(lammps.__all__)
    for name, module in public.items():
        sub = getattr(lammps, module)
        assert getattr(lammps, name) is getattr(sub, name), name
        if callable(getattr(lammps, name)) and hasattr(getattr(lammps, name), "__module__"):
            assert getattr(lammps, name).__module__ == f"hertzode.io.lammps.{module}", name
