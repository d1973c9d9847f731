"""The ``hertzode`` command line: version, help, a run, and bad input (exit 2)."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import hertzode
from case_factory import MONO, steel_chain_toml
from hertzode.cli import main
from hertzode.cli.parser import build_parser

VARIABLES = {
    "position",
    "velocity",
    "overlap",
    "force",
    "wall_force",
    "wall_impulse",
    "energy",
    "momentum",
    "final_velocity",
    "final_position",
    "mass",
    "radius",
    "stiffness",
    "event_time",
    "event_contact",
    "event_kind",
    "event_force",
}


@pytest.fixture(autouse=True)
def _keep_numpy_errstate(keep_numpy_errstate):
    """Every test here runs ``main()`` (conftest.keep_numpy_errstate)."""


def files(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()}


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"hertzode {hertzode.__version__}"


def test_run_help_shows_examples(capsys):
    with pytest.raises(SystemExit) as info:
        main(["run", "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "--output" in out and "--overwrite" in out and "--rtol" in out
    assert "examples:" in out
    assert "hertzode run cases/paper/mono-steel.toml --output" in out


def test_no_command_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    assert "usage:" in capsys.readouterr().err


#: what the command line must not load to print its help or a usage error
HEAVY = ("numba", "sksundae", "xarray", "netCDF4", "scipy", "dask", "distributed", "matplotlib")

HELP_ARGV = [
    (["--help"], 0),
    (["run", "--help"], 0),
    (["compare", "--help"], 0),
    (["verify", "--help"], 0),
    (["paper", "--help"], 0),
    (["plot", "--help"], 0),
    (["sweep", "--help"], 0),
    (["lammps", "--help"], 0),
    (["lammps", "export", "--help"], 0),
    (["lammps", "import", "--help"], 0),
    (["restitution", "--help"], 0),
    ([], 2),
    (["run"], 2),
]


@pytest.mark.parametrize(
    ("argv", "status"), HELP_ARGV, ids=[" ".join(a) or "no-command" for a, _ in HELP_ARGV]
)
def test_help_and_usage_errors_import_nothing_heavy(argv, status):
    """`python -X importtime` lists every module imported: none of the heavy ones."""
    result = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "hertzode", *argv],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == status, result.stderr
    assert "usage: hertzode" in result.stdout + result.stderr
    imported = {
        line.rpartition("|")[2].strip()
        for line in result.stderr.splitlines()
        if line.startswith("import time:")
    }
    assert "hertzode.cli.parser" in imported  # the listing is there
    heavy = sorted(m for m in imported if m.partition(".")[0] in HEAVY)
    assert heavy == [], f"hertzode {' '.join(argv)} imported {heavy}"


# every subcommand that writes, with its required arguments other than --output
WRITERS = [
    ["run", "case.toml"],
    ["compare", "case.toml"],
    ["paper"],
    ["plot", "run.nc"],
    ["sweep", "sweep.toml"],
    ["lammps", "export", "case.toml"],
    ["lammps", "import", "deck"],
    ["restitution", "case.toml", "--speeds", "0.1"],
]


@pytest.mark.parametrize("head", WRITERS, ids=[" ".join(w) for w in WRITERS])
def test_writing_subcommands_share_the_output_options(head):
    parser = build_parser()
    args = parser.parse_args([*head, "-o", "out"])
    assert (args.output, args.overwrite, args.quiet) == ("out", False, False)
    args = parser.parse_args([*head, "--output", "out", "--overwrite", "--quiet"])
    assert (args.output, args.overwrite, args.quiet) == ("out", True, True)
    args = parser.parse_args([*head, "-q", "-o", "out"])
    assert args.quiet


@pytest.mark.parametrize("head", [w for w in WRITERS if w[0] != "compare"], ids=" ".join)
def test_output_is_required_except_for_compare(head, capsys):
    with pytest.raises(SystemExit) as info:
        build_parser().parse_args(head)
    assert info.value.code == 2
    assert "the following arguments are required: -o/--output" in capsys.readouterr().err
    assert build_parser().parse_args(["compare", "case.toml"]).output is None


def test_run_mono_steel(tmp_path, capsys):
    out = tmp_path / "mono.nc"
    assert main(["run", str(MONO), "--output", str(out)]) == 0
    captured = capsys.readouterr()
    assert files(tmp_path) == {"mono.nc"}  # no temporary file left behind
    with xr.open_dataset(out, decode_times=False, decode_timedelta=False) as ds:
        assert VARIABLES <= set(ds.variables)
        assert ds.sizes["grain"] == 20 and ds.sizes["time"] == 2000
        assert ds.attrs["n_grains"] == 20
        assert ds.attrs["collision_ended"] == 1
        assert ds.attrs["k0_over_kg"] == pytest.approx(np.sqrt(2.0), rel=1e-12)
        assert ds.attrs["energy_error"] < 1e-9
        assert ds["time"].attrs["units"] == "s"
        assert ds["time"].dtype == np.float64
        n_events = ds.sizes["event"]
    text = captured.out
    assert re.search(r"^grains\s+N = 20$", text, re.M)
    assert re.search(r"k0/kg = 1\.41421\b", text)
    assert re.search(rf"^events\s+{n_events} \(\d+ close, \d+ open, \d+ force maxima\)", text, re.M)
    assert re.search(r"^largest F_wall\s+\d+\.\d+ N at \S+ s$", text, re.M)
    assert re.search(r"^energy error\s+\S+e-\d+ \(relative\)$", text, re.M)
    assert re.search(rf"^written\s+{re.escape(str(out))}$", text, re.M)


def test_quiet_prints_nothing(small_case, tmp_path, capsys):
    assert main(["run", str(small_case), "-o", str(tmp_path / "q.nc"), "-q"]) == 0
    assert capsys.readouterr().out == ""
    with xr.open_dataset(tmp_path / "q.nc", decode_times=False, decode_timedelta=False) as ds:
        assert ds.attrs["complete"] == 1 and ds.attrs["collision_ended"] == 1
        assert ds.sizes["time"] == 200 and ds.sizes["grain"] == 20


def test_overwrite_replaces(small_case, tmp_path, capsys):
    out = tmp_path / "out.nc"
    out.write_bytes(b"old")
    assert main(["run", str(small_case), "-o", str(out), "--overwrite", "-q"]) == 0
    with xr.open_dataset(out, decode_times=False, decode_timedelta=False) as ds:
        assert ds.sizes["time"] == 200


def _bad_unknown_key(tmp_path: Path) -> Path:
    p = tmp_path / "bad.toml"
    p.write_text(MONO.read_text().replace("[initial]", "[initial]\ncolour = 1"), encoding="utf-8")
    return p


# (id, argv after "run" with {case} {out} placeholders, setup, regex on stderr)
BAD_INPUT = [
    ("missing-case", ["{missing}", "-o", "{out}"], None, r"cannot read case file .*nope\.toml"),
    (
        "unknown-key",
        ["{bad}", "-o", "{out}"],
        None,
        r"bad\.toml: unknown key `colour` in \[initial\]; known keys: gap, overlap, "
        r"striker_velocity, velocity, wall_gap, wall_overlap",
    ),
    ("rtol-out-of-range", ["{case}", "-o", "{out}", "--rtol", "1"], None, r"`rtol`.*got 1\.0"),
    ("rtol-nan", ["{case}", "-o", "{out}", "--rtol", "nan"], None, r"`rtol`.*nan"),
    ("end-negative", ["{case}", "-o", "{out}", "--end", "-1"], None, r"`end`.*-1\.0"),
    ("existing-output", ["{case}", "-o", "{out}"], b"old", r"out\.nc exists.*--overwrite"),
]


@pytest.mark.parametrize(
    ("argv", "existing", "match"),
    [b[1:] for b in BAD_INPUT],
    ids=[b[0] for b in BAD_INPUT],
)
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, argv, existing, match):
    case = tmp_path / "mono.toml"
    shutil.copy(MONO, case)
    out = tmp_path / "out.nc"
    if existing is not None:
        out.write_bytes(existing)
    names = {
        "case": case,
        "out": out,
        "missing": tmp_path / "nope.toml",
        "bad": _bad_unknown_key(tmp_path),
    }
    before = files(tmp_path)
    assert main(["run", *(a.format(**names) for a in argv)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("hertzode: error: ")
    assert re.search(match, captured.err), captured.err
    assert files(tmp_path) == before
    if existing is not None:
        assert out.read_bytes() == existing


def test_rtol_not_a_number_is_a_usage_error(tmp_path, capsys):
    out = tmp_path / "out.nc"
    with pytest.raises(SystemExit) as info:
        main(["run", str(MONO), "-o", str(out), "--rtol", "tight"])
    assert info.value.code == 2
    assert re.search(r"--rtol: invalid float value: 'tight'", capsys.readouterr().err)
    assert not out.exists()


def test_output_folder_missing_exits_2_before_solving(tmp_path, capsys):
    # The ArchiveError is raised before the solve and becomes exit 2, not a traceback.
    out = tmp_path / "no" / "such" / "folder" / "out.nc"
    assert main(["run", str(MONO), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert re.search(r"hertzode: error: .*folder .*does not exist", err)


def test_the_garbage_collector_is_on_again_after_a_command(tmp_path, capsys):
    # main() keeps the collector off while it imports the library, then freezes what the
    # imports made and turns it back on (if it was on): a failing command leaves it on.
    import gc

    argv = ["run", str(tmp_path / "missing.toml"), "-o", str(tmp_path / "o.nc")]
    assert main(argv) == 2
    assert gc.isenabled()
    assert gc.get_freeze_count() > 0
    # a caller that had turned it off finds it off
    gc.disable()
    try:
        assert main(argv) == 2
        assert not gc.isenabled()
    finally:
        gc.enable()
    capsys.readouterr()


def test_case_not_utf8_exits_2(tmp_path, capsys):
    # A UnicodeDecodeError in load_case becomes a CaseError naming the file (exit 2).
    p = tmp_path / "latin1.toml"
    p.write_bytes(MONO.read_text().replace("Ma et al.", "Ma \xe9t al.").encode("latin-1"))
    assert main(["run", str(p), "-o", str(tmp_path / "out.nc")]) == 2
    assert "latin1.toml" in capsys.readouterr().err


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hertzode.cli", *args],
        capture_output=True,
        text=True,
        timeout=600,  # a safety net only
    )


@pytest.mark.slow
def test_subprocess_exit_codes(small_case, tmp_path):
    out = tmp_path / "sub.nc"
    ok = _cli("run", str(small_case), "--output", str(out))
    assert ok.returncode == 0, ok.stderr
    assert "N = 20" in ok.stdout
    with xr.open_dataset(out, decode_times=False, decode_timedelta=False) as ds:
        assert ds.attrs["complete"] == 1 and ds.sizes["time"] == 200

    again = _cli("run", str(small_case), "--output", str(out))
    assert again.returncode == 2
    assert "exists" in again.stderr and "--overwrite" in again.stderr
    assert "Traceback" not in again.stderr


# ---------------------------------------------------------------------------
# Hostile and impossible case files: exit 2 before any solve, the message on stderr
# naming the field, the value written and the rule.

BASE = steel_chain_toml(5, "samples = 50")

# (id, old text, new text, what stderr must contain)
HOSTILE = [
    (
        "overlap-huge",
        "velocity = 0.1",
        "velocity = 0.1\noverlap = 1e-2",
        "`overlap` between grains 1 and 2 must be < R_1 + R_2 = 0.005 m (their centres would "
        "meet or cross), got 0.01",
    ),
    (
        "wall-overlap-huge",
        "velocity = 0.1",
        "velocity = 0.1\nwall_overlap = 3e-3",
        "`wall_overlap` must be < the radius of grain 1, 0.0025 m",
    ),
    ("vel-huge", "velocity = 0.1", "velocity = 1e300", "`velocity` = 1e+300 m/s"),
    ("vel-tiny", "velocity = 0.1", "velocity = 1e-300", "`velocity` = 1e-300 m/s"),
    (
        "E-tiny",
        'material = "steel"\n[wall]',
        "density = 7900\nyoungs_modulus = 1e-300\npoisson_ratio = 0.3\n[wall]",
        "`youngs_modulus` 1e-300 Pa",
    ),
    ("count-huge", "count = 5", "count = 100000000000", "`count` in [grains] must be <= 1000000"),
    (
        "samples-huge",
        "samples = 50",
        "samples = 1000000000000",
        "`samples` must be <= 200000000 for 5 grains",
    ),
    (
        "k0-huge",
        '[wall]\nmaterial = "steel"',
        "[wall]\nstiffness = 1e300",
        "`stiffness` of the wall must lie in [1e-100, 1e+100] N/m^1.5",
    ),
    (
        "k0-tiny",
        '[wall]\nmaterial = "steel"',
        "[wall]\nstiffness = 1e-300",
        "`stiffness` of the wall must lie in [1e-100, 1e+100] N/m^1.5",
    ),
    ("end-huge", "[output]", "[time]\nend = 1e300\n[output]", "`end` must be <= 1e+12"),
    (
        "gravity-huge",
        "[output]",
        "[forces]\ngravity = 1e300\n[time]\nend = 1e-4\n[output]",
        "`gravity` = 1e+300 m/s^2 is too strong",
    ),
    (
        "interval-tiny",
        "samples = 50",
        "interval = 1e-300",
        "`interval` must be >= 1e-06 collision times",
    ),
    (
        "atol-huge",
        "[output]",
        "[reference]\natol_overlap = 1e300\n[output]",
        "`atol_overlap` must be <= 0.001 of the overlap scale",
    ),
    (
        "impurity-diameter-negative",
        "[wall]",
        "[[impurity]]\nposition = 2\ndiameter = -1.0\n[wall]",
        "`diameter` of the impurity at position 2 must be finite and > 0, got -1.0",
    ),
    (
        "impurity-diameter-tiny",
        "[wall]",
        "[[impurity]]\nposition = 2\ndiameter = 1e-300\n[wall]",
        "`diameter` = 1e-300 m of the impurity at position 2",
    ),
    (
        "impurity-nothing",
        "[wall]",
        "[[impurity]]\nposition = 2\n[wall]",
        "changes nothing: give at least one of `mass_ratio`, `mass`, `diameter`",
    ),
    (
        "diameter-tiny",
        "diameter = 5.0e-3",
        "diameter = 1e-300",
        "`diameter` = 1e-300 m with `density` = 7900.0 kg/m^3",
    ),
]


@pytest.mark.parametrize(
    ("old", "new", "message"), [h[1:] for h in HOSTILE], ids=[h[0] for h in HOSTILE]
)
def test_hostile_case_exits_2_naming_the_field(tmp_path, capsys, old, new, message):
    assert old in BASE
    case = tmp_path / "bad.toml"
    case.write_text(BASE.replace(old, new), encoding="utf-8")
    out = tmp_path / "x.nc"
    assert main(["run", "-q", str(case), "-o", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("hertzode: error: ")
    assert message in captured.err, captured.err
    assert "np.float64" not in captured.err and "['" not in captured.err
    assert not out.exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["run", "{case}", "-o", "{out}", "--method", "verlet", "--dt", "1e-5"],
            "--dt 1e-05: `dt` must be < T/10 = 9.56e-07 s, where T = 9.56e-06 s",
        ),
        (
            ["run", "{case}", "-o", "{out}", "--method", "verlet", "--dt", "1.0"],
            "--dt 1.0: `dt` must be < T/10 = 9.56e-07 s",
        ),
        (
            ["compare", "{case}", "--dt", "1e-5", "--dt", "2e-5"],
            "--dt 1e-05: `dt` must be < T/10 = 9.56e-07 s",
        ),
        (
            ["compare", "{case}", "--dt", "1e-8"],
            "`--dt` must be given at least twice (a convergence study needs two or more "
            "steps), got it once: --dt 1e-08",
        ),
        (
            ["compare", "{case}", "--dt", "1e-8", "--dt", "1e-8"],
            "`--dt` must be given distinct steps, got --dt 1e-08 --dt 1e-08",
        ),
    ],
    ids=["run-dt-1e-5", "run-dt-1", "compare-dt-too-large", "compare-one-dt", "compare-same-dt"],
)
def test_verlet_step_checked_before_any_solve(tmp_path, capsys, argv, message):
    # Checked before any solve (for compare, before the reference), not a RuntimeError.
    case = tmp_path / "base.toml"
    case.write_text(BASE, encoding="utf-8")
    out = tmp_path / "x.nc"
    assert main([a.format(case=case, out=out) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hertzode: error: ")
    assert message in err, err
    assert "dts" not in err
    assert not out.exists()


def test_hertz_validity_warning_is_one_line_on_stderr(tmp_path, capsys):
    case = tmp_path / "squeezed.toml"
    case.write_text(
        BASE.replace("count = 5", "count = 2").replace(
            "velocity = 0.1", "velocity = 0.1\nwall_overlap = 1e-3"
        ),
        encoding="utf-8",
    )
    assert main(["run", "-q", str(case), "-o", str(tmp_path / "x.nc")]) == 0
    err = capsys.readouterr().err
    assert err.startswith(
        "hertzode: warning: `wall_overlap` = 0.001 m is 0.4 of the radius of grain 1"
    ), err
    assert "Hertz theory assumes overlaps of a small fraction of the radii" in err
    assert "HertzValidityWarning" not in err and "warnings.warn" not in err
    assert err.count("hertzode: warning:") == 1


def test_sweep_output_that_is_a_file_names_the_option(tmp_path, capsys):
    sweep_file = Path(__file__).resolve().parents[2] / "cases" / "sweeps" / "first-maximum.toml"
    out = tmp_path / "file"
    out.write_bytes(b"x")
    assert main(["sweep", str(sweep_file), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert f"--output {out} exists and is not a folder" in err, err
    assert "output_dir" not in err
    assert out.read_bytes() == b"x"


@pytest.mark.parametrize(
    ("old", "new", "extra", "message"),
    [
        ("velocity = 0.1", "velocity = 1e300", [], "`velocity` = 1e+300 m/s"),
        ("velocity = 0.1", "velocity = 1e-300", [], "`velocity` = 1e-300 m/s"),
        ("samples = 50", "samples = 1000000000000", [], "`samples` must be <= 200000000"),
        ("samples = 50", "samples = 50", ["--method", "verlet", "--dt", "1e-5"], "--dt 1e-05"),
    ],
    ids=["velocity-huge", "velocity-tiny", "samples-huge", "verlet-dt"],
)
def test_subprocess_hostile_input_exits_2_without_traceback(tmp_path, old, new, extra, message):
    case = tmp_path / "bad.toml"
    case.write_text(BASE.replace(old, new), encoding="utf-8")
    result = _cli("run", "-q", str(case), "-o", str(tmp_path / "x.nc"), *extra)
    assert result.returncode == 2, result.stderr
    assert result.stderr.startswith("hertzode: error: ")
    assert message in result.stderr
    assert "Traceback" not in result.stderr and "[ERROR]" not in result.stderr
    assert result.stdout == ""
    assert not (tmp_path / "x.nc").exists()


@pytest.mark.parametrize("flag", [["--rtol", "1e-10"], ["--backend", "sksundae"]])
def test_reference_options_are_refused_with_verlet(tmp_path, capsys, flag):
    """Refused, not ignored: a user asking for rtol 1e-10 must not get plain Verlet."""
    case = Path(__file__).resolve().parents[2] / "cases" / "paper" / "mono-steel.toml"
    out = tmp_path / "v.nc"
    assert main(["run", str(case), "-o", str(out), "--method", "verlet", "-q", *flag]) == 2
    assert f"{flag[0]} applies to --method reference only" in capsys.readouterr().err
    assert not out.exists()


def test_restitution(tmp_path, capsys):
    """e(v) of a shipped damped case: the table and figure written, exit 0; a speed
    that is not > 0, or a missing case file, exit 2 with the rule on stderr."""
    case = str(MONO.parents[1] / "damped" / "viscoelastic.toml")
    out = tmp_path / "rst"
    assert main(["restitution", case, "--speeds", "0.05", "0.1", "-o", str(out), "-q"]) == 0
    table = xr.load_dataset(out / "restitution.nc")
    assert table["restitution"].shape == (1, 2)
    assert ((table["restitution"] > 0.9) & (table["restitution"] < 1.0)).all()
    assert main(["restitution", case, "--speeds", "0", "-o", str(tmp_path / "b")]) == 2
    assert "--speeds must be > 0 m/s, got 0.0" in capsys.readouterr().err
    assert main(["restitution", "nope.toml", "--speeds", "1", "-o", str(tmp_path / "c")]) == 2
    assert "no such case file: nope.toml" in capsys.readouterr().err
