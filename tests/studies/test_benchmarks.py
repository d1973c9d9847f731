"""The built-in DEM benchmarks: every answer reproduced, cases editable, the CLI, and
LAMMPS decks of them that `compare` accepts."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from case_factory import ROOT
from hertzode.api import solve_reference, solve_verlet
from hertzode.cli import main
from hertzode.io.archive import write_archive
from hertzode.io.lammps import read_run, run_lammps, write_deck
from hertzode.studies.analysis import hard_sphere_bounce_heights, hertz_drop, hertz_impact
from hertzode.studies.benchmarks import (
    BENCHMARKS,
    EXACT,
    BenchmarkError,
    compare_benchmark,
    get_benchmark,
    measure,
    run_benchmark,
)

needs_lmp = pytest.mark.skipif(
    shutil.which("lmp") is None, reason="LAMMPS (`lmp`) is not on PATH: apt-get install lammps"
)

#: What the reference reaches on the exact answers (measured: 1.7e-13 relative at most,
#: the rebound of two glass spheres; overlaps, forces, times 1e-16 to 1.2e-14): a tenth
#: of the checks' own EXACT = 1e-9, so a regression by 100 shows
REACHED = 1e-11


@pytest.mark.parametrize("name", list(BENCHMARKS))
def test_every_benchmark_reproduces_its_answer(name):
    rows, _ = run_benchmark(name)
    assert rows, name
    for r in rows:
        assert r.passed, (name, r)
        if r.tolerance == EXACT:  # an exact closed form: the reference's accuracy
            assert r.relative < REACHED, (name, r)


def test_the_repository_folder_is_the_built_in_one():
    folder = ROOT / "cases" / "benchmarks"
    assert sorted(p.stem for p in folder.glob("*.toml")) == sorted(BENCHMARKS)
    for b in BENCHMARKS.values():
        assert (folder / f"{b.name}.toml").read_text() == b.case_file.read_text()


def test_closed_forms_match_their_definitions():
    # hertz_drop: the turning point's energy balance, to round-off
    m, k, h, g = 10.89, 3.15e10, 0.4, 9.81
    d = hertz_drop(m, k, h, g)
    assert d.contact_time == math.sqrt(2 * h / g) and d.impact_speed == math.sqrt(2 * g * h)
    balance = 0.4 * k * d.max_overlap**2.5 - m * g * d.max_overlap - 0.5 * m * d.impact_speed**2
    assert abs(balance) < 1e-13 * 0.5 * m * d.impact_speed**2
    # gravity deepens the overlap: by 2 g z / v^2 / (5/2 - 1) to first order
    z0 = hertz_impact(m, k, d.impact_speed).max_overlap
    first_order = z0 * (1 + 2 * g * z0 / d.impact_speed**2 / 2.5)
    assert abs(d.max_overlap - first_order) < 1e-5 * z0
    assert hard_sphere_bounce_heights(0.5, 0.1, 0.9, 2) == pytest.approx(
        [0.424, 0.36244], rel=1e-15
    )
    with pytest.raises(ValueError, match=r"`height` must be finite and > 0, got 0\.0"):
        hertz_drop(m, k, 0.0, g)


def test_an_edited_case_carries_its_own_answer(tmp_path):
    # a smaller aluminium sphere: the closed form follows the file
    src = get_benchmark("chung-ooi-2-aluminium").case_file.read_text()
    edited = tmp_path / "small.toml"
    edited.write_text(src.replace("diameter = 0.20", "diameter = 0.05"))
    rows, ds = run_benchmark("chung-ooi-2-aluminium", edited)
    assert float(ds.radius.values[0]) == 0.025
    big, _ = run_benchmark("chung-ooi-2-aluminium")
    assert all(r.passed for r in rows)
    assert rows[0].expected < 0.5 * big[0].expected  # a lighter sphere, a shallower dent


def test_a_verlet_run_is_compared_beside_the_reference():
    name = "chung-ooi-2-magnesium"
    case = get_benchmark(name).case()
    run = solve_verlet(case, dt=1e-7)
    rows, ref = compare_benchmark(name, run)
    assert [r.quantity for r in rows] == [r.quantity for r in ref]
    assert all(r.passed for r in ref)
    # Verlet at 1/7700 of the contact time: second order, measured 1.2e-8 relative at
    # most (the force); bound 5e-8
    assert max(r.relative for r in rows) < 5e-8
    other = solve_reference(get_benchmark("chung-ooi-2-aluminium").case())
    with pytest.raises(BenchmarkError, match="not of benchmark 'chung-ooi-2-magnesium'"):
        compare_benchmark(name, other)


def test_measure_reads_the_event_table():
    _, ds = run_benchmark("mfix-dem02")
    got = measure(ds, bounces=4)
    assert len(got["bounce_heights"]) == 4
    # heights fall as e^(2k): their ratios within the soft sphere's 1e-3 of e^2
    h = np.array(got["bounce_heights"]) - 0.1
    assert np.allclose(h[1:] / h[:-1], 0.81, rtol=1e-3)


def test_cli_list_run_and_errors(capsys):
    assert main(["benchmark", "list"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in BENCHMARKS)
    assert main(["benchmark", "run", "chung-ooi-1-glass", "mfix-dem01"]) == 0
    out = capsys.readouterr().out
    assert "largest overlap (m)" in out and "first contact (s)" in out and "FAIL" not in out
    assert main(["benchmark", "run", "nope"]) == 2
    assert "unknown benchmark 'nope'" in capsys.readouterr().err
    assert main(["benchmark", "run", "mfix-dem01", "mfix-dem02", "--case", "x.toml"]) == 2
    assert main(["benchmark"]) == 2


def test_cli_run_fails_with_status_1_when_a_check_fails(tmp_path, capsys):
    # a case edited against the benchmark's fixed e: the published answer no longer holds
    src = get_benchmark("chung-ooi-3-alumina-e0.6").case_file.read_text()
    edited = tmp_path / "e.toml"
    edited.write_text(src.replace("coefficient = 0.48", "coefficient = 0.58"))
    assert main(["benchmark", "run", "chung-ooi-3-alumina-e0.6", "--case", str(edited)]) == 1
    captured = capsys.readouterr()
    assert "FAIL" in captured.out and "outside their tolerance" in captured.err


def test_cli_compare(tmp_path, capsys):
    case = get_benchmark("chung-ooi-1-limestone").case()
    path = tmp_path / "verlet.nc"
    write_archive(solve_verlet(case, dt=1e-8), path)
    assert main(["benchmark", "compare", "chung-ooi-1-limestone", str(path)]) == 0
    out = capsys.readouterr().out
    assert "reference" in out and "contact time (s)" in out
    assert main(["benchmark", "compare", "chung-ooi-1-limestone", str(tmp_path / "no.nc")]) == 2


@pytest.mark.parametrize("name", list(BENCHMARKS))
def test_every_benchmark_exports_a_deck(tmp_path, name):
    # dt: a tenth of the contact time scale at most (the export refuses coarser steps)
    dt = 1e-6 if name.startswith("mfix") else 1e-8
    deck = write_deck(get_benchmark(name).case(), tmp_path / "deck", dt=dt,
                      lammps_version="29 Sep 2021")  # fmt: skip
    text = deck.input.read_text()
    assert ("wall/gran" in text) == (not name.startswith("chung-ooi-1"))


@needs_lmp
@pytest.mark.parametrize(
    ("name", "dt", "bound"),
    [
        # LAMMPS's Verlet against the closed forms: measured 4.2e-8 (glass, dt 1e-8 s),
        # 8.1e-5 (e = 0.6: the damping is first order in dt, 1e-8 s), 2.4e-6 (the drop,
        # dt 1e-6 s, its overlap); bounds twice these
        ("chung-ooi-1-glass", 1e-8, 1e-7),
        ("chung-ooi-3-alumina-e0.6", 1e-8, 2e-4),
        ("mfix-dem01", 1e-6, 5e-6),
    ],
)
def test_lammps_runs_of_benchmarks_are_compared(tmp_path, name, dt, bound):
    case = get_benchmark(name).case()
    deck = write_deck(case, tmp_path / "deck", dt=dt)
    run_lammps(deck.directory)
    run = read_run(deck.directory, case)
    rows, ref = compare_benchmark(name, run)
    assert all(r.passed for r in ref)
    assert max(r.relative for r in rows) < bound
    # and it is the same run as hertzode's Verlet at that step, to round-off
    verlet = solve_verlet(case, dt=dt)
    v_rows, _ = compare_benchmark(name, verlet)
    for a, b in zip(rows, v_rows, strict=True):
        assert abs(a.value - b.value) <= 1e-9 * abs(b.expected), (a, b)
