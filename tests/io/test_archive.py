"""Reproducible netCDF archives: round trip, provenance, byte-identical rewrites,
``hertzode verify``, atomic writes and interruptions, overwrite rules, streaming."""

from __future__ import annotations

import dataclasses
import hashlib
import os
import shutil
import signal
import stat
import subprocess
import sys
import time
import tracemalloc
import warnings
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import xarray as xr

import hertzode
import hertzode.integrate.cvode.direct as direct
import hertzode.integrate.events as ev
from case_factory import MONO, steel_chain_toml
from cf_checks import float_attributes_without_units
from hertzode.api import run_to_archive, solve_reference, solve_verlet
from hertzode.cli import main
from hertzode.integrate.reference import tolerances
from hertzode.integrate.run import RunInterrupted, SampleStream
from hertzode.io import provenance
from hertzode.io.archive import (
    CHECKSUM_ATTR,
    ArchiveError,
    ArchiveWriter,
    open_archive,
    read_checksums,
    to_archive_dataset,
    write_archive,
    write_netcdf,
)
from hertzode.io.cases import case_to_json, load_case
from hertzode.io.dataset import SAMPLE_DIMS
from hertzode.model import build_system
from hertzode.model.params import STEEL, Case, Chain, InitialState, OutputOptions, Wall
from hertzode.studies.audit import audit_archive, case_from_archive, pin_solver

EPOCH = "1700000000"
EPOCH_ISO = "2023-11-14T22:13:20Z"
SAMPLES = ("time", *SAMPLE_DIMS)

#: 200 grains sampled every 0.1 us: about 16 s of integration, so a subprocess can be
#: signalled while it is integrating and writing samples.
LONG_TOML = steel_chain_toml(
    200, "interval = 1e-7", title="200-grain steel chain, long run (signal tests)"
)


@pytest.fixture(autouse=True)
def _reproducible(monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", EPOCH)
    old = np.geterr()  # cli.main() calls np.seterr(all="ignore") for the whole process
    yield
    np.seterr(**old)


@pytest.fixture(scope="module")
def case_path(tmp_path_factory) -> Path:
    """mono-steel.toml with 200 samples (a run takes well under a second)."""
    p = tmp_path_factory.mktemp("case") / "mono.toml"
    p.write_text(MONO.read_text().replace("samples = 2000", "samples = 200"), encoding="utf-8")
    return p


@pytest.fixture(scope="module")
def case(case_path):
    return load_case(case_path)


@pytest.fixture(scope="module")
def ref(case):
    return solve_reference(case)


@pytest.fixture(scope="module")
def archive(ref, tmp_path_factory) -> Path:
    """``ref`` written with write_archive under SOURCE_DATE_EPOCH (do not modify)."""
    p = tmp_path_factory.mktemp("archive") / "mono.nc"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SOURCE_DATE_EPOCH", EPOCH)
        write_archive(ref, p)
    return p


@pytest.fixture
def copy_of_archive(archive, tmp_path) -> Path:
    p = tmp_path / "copy.nc"
    p.write_bytes(archive.read_bytes())
    return p


def names(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()}


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def tamper(path: Path, name: str, index=0, factor: float = 1.0 + 1e-9) -> None:
    """Change one stored element of variable ``name`` in place (netCDF4, mode "a")."""
    with netCDF4.Dataset(path, "a") as nc:
        var = nc.variables[name]
        flat = np.asarray(var[...]).copy()
        idx = np.unravel_index(index, flat.shape)
        flat[idx] = flat[idx] * factor if flat[idx] != 0 else 1e-3
        var[...] = flat


def long_case_file(folder: Path) -> Path:
    p = folder / "long.toml"
    p.write_text(LONG_TOML, encoding="utf-8")
    return p


# ------------------------------------------------------------------ round trip
def test_round_trip_is_identical_with_attributes(ref, tmp_path):
    p = tmp_path / "mono.nc"
    assert write_archive(ref, p) == p
    back = open_archive(p)
    xr.testing.assert_identical(back, to_archive_dataset(ref))
    assert back.attrs["date_created"] == EPOCH_ISO
    assert "solve_seconds" not in back.attrs  # wall-clock timings dropped
    assert names(tmp_path) == {"mono.nc"}


def test_streamed_samples_equal_in_memory_bitwise(case, ref, tmp_path):
    p = tmp_path / "stream.nc"
    returned = run_to_archive(case, p)
    assert returned.sizes["time"] == 0  # the samples went to the file only
    back = open_archive(p)
    assert back.sizes["time"] == ref.sizes["time"] == 200
    for name in (*SAMPLES, "final_velocity", "final_position", "event_time", "event_force"):
        assert back[name].dtype == ref[name].dtype, name
        np.testing.assert_array_equal(back[name].values, ref[name].values, err_msg=name)
    for name in ("event_kind", "event_contact"):
        np.testing.assert_array_equal(back[name].values, ref[name].values, err_msg=name)
    # streaming changes nothing at all: same content as the in-memory write
    xr.testing.assert_identical(back, to_archive_dataset(ref))
    assert names(tmp_path) == {"stream.nc"}


# ------------------------------------------------------------------ attributes
VERSION_KEYS = (
    "hertzode",
    "scikit_sundae",
    "sundials",
    "numpy",
    "scipy",
    "numba",
    "xarray",
    "netCDF4",
    "python",
)


def test_cf_acdd_and_provenance_attributes(archive, case_path, case):
    ds = open_archive(archive)
    a = ds.attrs
    assert "CF-1.11" in a["Conventions"] and "ACDD-1.3" in a["Conventions"]
    for key in ("title", "source", "history", "references", "date_created"):
        assert isinstance(a[key], str) and a[key].strip(), key
    assert a["title"] == case.title
    assert a["source"] == f"hertzode {hertzode.__version__}"
    assert a["date_created"] == EPOCH_ISO and a["history"].startswith(EPOCH_ISO)
    assert "Physics Letters A 381" in a["references"]
    assert a["complete"] == 1
    # provenance: the case as written and fully resolved
    assert a["case_toml"] == case_path.read_text(encoding="utf-8")
    assert a["case_json"] == case_to_json(case)
    assert a["rtol"] == case.reference.rtol == 1e-12
    for key in ("cvode_method", "cvode_rtol", "cvode_atol_overlap", "cvode_atol_velocity"):
        assert key in a, key
    assert a["cvode_method"] == "Adams"
    # CVODE's rtol is hertzode's times the documented factor (exactly)
    assert a["cvode_rtol"] == tolerances(build_system(case), case.reference)[0]
    assert a["cvode_rtol"] < 1e-15
    for key in VERSION_KEYS:
        value = a[f"version_{key}"]
        assert isinstance(value, str) and value and value not in ("unknown", "not installed"), key
    assert a["version_hertzode"] == hertzode.__version__
    assert a["version_python"] == ".".join(map(str, sys.version_info[:3]))
    assert a["version_numpy"] == np.__version__ and a["version_xarray"] == xr.__version__
    assert isinstance(a["platform"], str) and a["platform"]
    assert isinstance(a["git_commit"], str) and a["git_commit"]
    assert len(a["input_sha256"]) == 64 and int(a["input_sha256"], 16) >= 0


@pytest.mark.slow
def test_every_number_in_the_global_attributes_has_its_units(archive, case, tmp_path):
    # netCDF attributes carry no units: each dimensional one has a ``<name>_units``
    # companion; every float attribute must have one (integers are counts and flags)
    a = open_archive(archive).attrs
    assert float_attributes_without_units(a) == []
    # each against the units of the variable holding the same kind of quantity (not
    # against hertzode's own table of attribute units)
    ds = open_archive(archive)
    same_as = {
        "k0": "stiffness",
        "k_grain": "stiffness",
        "end_time": "time",
        "largest_wall_force_time": "time",
        "time_scale": "time",
        "initial_energy": "energy",
        "largest_wall_force": "wall_force",
        "force_scale": "force",
        "length_scale": "overlap",
        "cvode_atol_overlap": "overlap",
        "event_open_threshold": "overlap",
        "cvode_atol_velocity": "velocity",
        "event_force_maximum_speed_threshold": "velocity",
        "cvode_atol_impulse": "wall_impulse",
    }
    for attr, var in same_as.items():
        assert a[f"{attr}_units"] == ds[var].attrs["units"], attr
    for attr in ("energy_error", "rtol", "cvode_rtol", "k0_over_kg"):
        assert a[f"{attr}_units"] == "1", attr
    # solve_seconds is dropped under SOURCE_DATE_EPOCH, and so is its units attribute
    assert "solve_seconds" not in a and "solve_seconds_units" not in a
    verlet = tmp_path / "verlet.nc"
    write_archive(solve_verlet(case, dt=1e-8), verlet)
    b = open_archive(verlet).attrs
    assert float_attributes_without_units(b) == []
    assert b["dt"] == 1e-8 and b["dt_units"] == "s"


def test_variable_attributes(archive):
    ds = open_archive(archive)
    for name, var in ds.variables.items():
        assert isinstance(var.attrs.get("units"), str), name
        assert isinstance(var.attrs.get("long_name"), str) and var.attrs["long_name"], name
        assert len(var.attrs.get(CHECKSUM_ATTR, "")) == 64, name
    assert ds["time"].dtype == np.float64
    assert ds["time"].attrs["units"] == "s" and "since" not in ds["time"].attrs["units"]
    kind = ds["event_kind"].attrs
    assert list(np.asarray(kind["flag_values"])) == [1, 2, 3]
    assert kind["flag_meanings"].split() == ["close", "open", "force_maximum"]
    assert set(np.unique(ds["event_kind"].values)) <= {1, 2, 3}


def test_input_sha256_identifies_the_inputs(case, ref, archive, tmp_path):
    stored = open_archive(archive).attrs["input_sha256"]
    assert to_archive_dataset(ref).attrs["input_sha256"] == stored
    again = tmp_path / "again.nc"
    run_to_archive(case, again)  # the same case again, another path
    assert open_archive(again).attrs["input_sha256"] == stored
    other = case.replace(initial=type(case.initial)(velocity=0.2))
    p = tmp_path / "other.nc"
    run_to_archive(other, p)
    assert open_archive(p).attrs["input_sha256"] != stored


# ------------------------------------------------------------------ byte-identical
@pytest.mark.parametrize("how", ["write_archive", "run_to_archive", "cli"])
def test_rewrite_is_byte_identical(how, case, case_path, ref, tmp_path, capsys):
    paths = [tmp_path / "one.nc", tmp_path / "two.nc"]
    for p in paths:
        if how == "write_archive":
            write_archive(solve_reference(case), p)
        elif how == "run_to_archive":
            run_to_archive(case, p)
        else:
            assert main(["run", str(case_path), "-o", str(p), "-q"]) == 0
    assert sha256(paths[0]) == sha256(paths[1])
    assert names(tmp_path) == {"one.nc", "two.nc"}


# ------------------------------------------------------------------ verify
def test_verify_untouched_file_passes(archive, capsys):
    report = audit_archive(archive)
    assert report.ok, str(report)
    assert main(["verify", str(archive)]) == 0
    out = capsys.readouterr().out
    assert "verification passed" in out and "FAIL" not in out
    for name in ("final_velocity", "event_time", "wall_force"):
        assert name in out


@pytest.mark.parametrize(("name", "index"), [("final_velocity", 3), ("wall_force", 57)])
def test_verify_detects_a_changed_value(copy_of_archive, name, index, capsys):
    tamper(copy_of_archive, name, index)
    report = audit_archive(copy_of_archive, rerun=False)
    assert not report.ok
    failed = [text for ok, text in report.lines if not ok]
    assert any(f"`{name}`" in text for text in failed), failed
    assert main(["verify", str(copy_of_archive)]) == 1
    out = capsys.readouterr().out
    assert "verification FAILED" in out
    assert any(line.startswith("FAIL") and f"`{name}`" in line for line in out.splitlines())


def test_verify_no_rerun_checks_checksums_only(copy_of_archive, monkeypatch, capsys):
    def no_solve(*args, **kwargs):
        raise AssertionError("--no-rerun must not solve the case again")

    monkeypatch.setattr("hertzode.api.solve", no_solve)
    monkeypatch.setattr("hertzode.api.solve_reference", no_solve)
    monkeypatch.setattr("hertzode.studies.audit.solve", no_solve)
    assert main(["verify", "--no-rerun", str(copy_of_archive)]) == 0
    out = capsys.readouterr().out
    assert "checksums of all" in out and "verification passed" in out
    report = audit_archive(copy_of_archive, rerun=False)
    # checksums, the inputs' hash and the units: nothing that needs a solve
    assert report.ok and len(report.lines) == 3, str(report)
    tamper(copy_of_archive, "event_time", 5)
    assert main(["verify", "--no-rerun", str(copy_of_archive)]) == 1
    assert "`event_time`" in capsys.readouterr().out


def test_verify_a_file_that_is_not_netcdf_exits_2(tmp_path, capsys):
    junk = tmp_path / "junk.nc"
    junk.write_text("this is not netCDF\n", encoding="utf-8")
    assert main(["verify", str(junk)]) == 2
    assert "junk.nc" in capsys.readouterr().err
    assert main(["verify", "--no-rerun", str(junk)]) == 2


def test_verify_passes_an_untouched_verlet_archive(case, tmp_path, capsys):
    """A Verlet file read back carries dt as np.float64: the inputs' hash must still match
    (it once compared the repr np.float64(1e-08) with 1e-08 and failed every Verlet
    file), and the re-run with Verlet is bit-identical."""
    p = tmp_path / "verlet.nc"
    write_archive(solve_verlet(case, 1e-8), p)
    report = audit_archive(p)
    assert report.ok, str(report)
    assert any("input_sha256 matches" in t for _, t in report.lines)
    assert main(["verify", str(p)]) == 0


def test_verify_detects_edited_attributes(copy_of_archive, capsys):
    """Values untouched, metadata edited: the checksums cannot see it, the re-run can."""
    with netCDF4.Dataset(copy_of_archive, "a") as nc:
        nc.setncattr("k0", 1.0)
        nc.setncattr("rtol", 1e-3)  # would widen the re-run's bound 1e9 times
        nc.variables["stiffness"].setncattr("units", "kN")
    report = audit_archive(copy_of_archive)
    assert not report.ok
    failed = " | ".join(text for ok, text in report.lines if not ok)
    assert "`stiffness` in 'kN'" in failed and "N m-1.5" in failed, failed
    assert "k0 = 1.0 stored" in failed and "rtol = 0.001 stored, 1e-12" in failed, failed
    # the bound comes from the recorded case's rtol, not the edited attribute
    bound_line = next(text for ok, text in report.lines if text.startswith("final_velocity"))
    bound = float(bound_line.split("bound ")[1].split()[0])
    assert bound <= 100 * 1e-12 * float(
        np.abs(open_archive(copy_of_archive)["final_velocity"]).max()
    )
    assert main(["verify", str(copy_of_archive)]) == 1


def test_verify_detects_an_edited_case(copy_of_archive):
    with netCDF4.Dataset(copy_of_archive, "a") as nc:
        nc.setncattr("case_json", nc.getncattr("case_json").replace('"rtol":1e-12', '"rtol":1e-11'))
    report = audit_archive(copy_of_archive, rerun=False)
    assert not report.ok
    assert any("input_sha256 does not match" in t for ok, t in report.lines if not ok)


@pytest.mark.slow
def test_verify_says_a_partial_file_is_partial(tmp_path, capsys):
    proc, out = _start_long_run(tmp_path)
    _signal_and_wait(proc, signal.SIGINT)
    assert proc.returncode == 130
    report = audit_archive(out, rerun=False)
    assert report.ok, str(report)
    assert any("a partial run (complete = 0)" in t for _, t in report.lines), str(report)


def test_verify_refuses_a_file_that_is_not_a_result(ref, tmp_path, capsys):
    """A comparison report is netCDF from hertzode, but not a result: exit 2, no traceback."""
    report_nc = tmp_path / "report.nc"
    assert (
        main(["compare", str(MONO), "--dt", "2e-8", "--dt", "1e-8", "-o", str(report_nc), "-q"])
        == 0
    )
    capsys.readouterr()
    assert main(["verify", str(report_nc)]) == 2
    err = capsys.readouterr().err
    assert "is not a hertzode result" in err and "Traceback" not in err


def test_git_commit_is_unknown_outside_hertzodes_own_repository(tmp_path, monkeypatch):
    """A copy of the package inside another repository must not record that one's HEAD."""

    repo = tmp_path / "other"
    pkg = repo / "site" / "hertzode_copy"
    shutil.copytree(
        Path(provenance.__file__).parent, pkg, ignore=shutil.ignore_patterns("__pycache__")
    )
    env = {
        "GIT_AUTHOR_NAME": "t",
        "GIT_AUTHOR_EMAIL": "t@t",
        "GIT_COMMITTER_NAME": "t",
        "GIT_COMMITTER_EMAIL": "t@t",
    }
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    subprocess.run(["git", "init", "-q", str(repo)], check=True)
    (repo / "README").write_text("x", encoding="utf-8")
    subprocess.run(["git", "-C", str(repo), "add", "README"], check=True)
    subprocess.run(["git", "-C", str(repo), "commit", "-q", "-m", "x"], check=True)
    monkeypatch.setattr(provenance, "__file__", str(pkg / "provenance.py"))
    provenance.git_commit.cache_clear()
    try:
        assert provenance.git_commit() == "unknown"
        # tracked and then changed: HEAD with -dirty
        subprocess.run(["git", "-C", str(repo), "add", "site"], check=True)
        subprocess.run(["git", "-C", str(repo), "commit", "-q", "-m", "pkg"], check=True)
        provenance.git_commit.cache_clear()
        head = subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        assert provenance.git_commit() == head
        (pkg / "provenance.py").write_text("# changed\n", encoding="utf-8")
        provenance.git_commit.cache_clear()
        assert provenance.git_commit() == head + "-dirty"
    finally:
        provenance.git_commit.cache_clear()


def test_verify_a_missing_file_exits_2(tmp_path, capsys):
    assert main(["verify", str(tmp_path / "missing.nc")]) == 2
    assert "missing.nc" in capsys.readouterr().err


# ------------------------------------------------------------------ never half-written
def _boom(*args, **kwargs):
    raise RuntimeError("boom")


@pytest.mark.parametrize("how", ["write_archive", "run_to_archive"])
def test_failure_in_finish_leaves_nothing(how, case, ref, tmp_path, monkeypatch):
    monkeypatch.setattr(ArchiveWriter, "finish", _boom)
    p = tmp_path / "out.nc"
    with pytest.raises(RuntimeError, match="boom"):
        if how == "write_archive":
            write_archive(ref, p)
        else:
            run_to_archive(case, p)
    assert names(tmp_path) == set()


def test_failure_in_the_sample_stream_leaves_nothing(many, tmp_path, monkeypatch):
    calls = {"n": 0}
    original = SampleStream.__call__

    def failing(self, t, y):
        calls["n"] += 1
        if calls["n"] == 3:
            raise RuntimeError("disk full")
        original(self, t, y)

    monkeypatch.setattr(SampleStream, "__call__", failing)
    p = tmp_path / "out.nc"
    with pytest.raises(RuntimeError, match="disk full"):
        run_to_archive(many, p)
    assert calls["n"] == 3
    assert names(tmp_path) == set()


def test_failure_leaves_an_existing_file_untouched(ref, tmp_path, monkeypatch):
    p = tmp_path / "out.nc"
    p.write_bytes(b"old")
    monkeypatch.setattr(ArchiveWriter, "finish", _boom)
    with pytest.raises(RuntimeError, match="boom"):
        write_archive(ref, p, overwrite=True)
    assert p.read_bytes() == b"old" and names(tmp_path) == {"out.nc"}


#: Safety nets (s) of the subprocess tests: never reached unless something hangs.
STARTUP_LIMIT = 600.0
EXIT_LIMIT = 600.0


def _sigint_default() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start_long_run(folder: Path, *extra: str) -> tuple[subprocess.Popen, Path]:
    out = folder / "long.nc"
    case = long_case_file(folder)
    argv = [sys.executable, "-m", "hertzode.cli", "run", str(case), "-o", str(out), "-q", *extra]
    proc = subprocess.Popen(
        argv,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a child of a job started in the background (nohup, `&`) inherits SIGINT
        # ignored, and Python then keeps ignoring it: give the CLI the default
        preexec_fn=_sigint_default,
    )
    # wait until it integrates: the temporary file exists and has received samples
    # (the time limit is a safety net only: a cold numba cache under load takes minutes)
    deadline = time.monotonic() + STARTUP_LIMIT
    while time.monotonic() < deadline:
        for part in folder.glob(".long.nc.*.part"):
            try:
                size = part.stat().st_size
            except FileNotFoundError:
                continue  # the output check's probe file, made and removed at the start
            if size > 100_000:
                return proc, out
        if proc.poll() is not None:
            pytest.fail(f"`hertzode run` ended early ({proc.returncode}): {proc.communicate()}")
        time.sleep(0.02)
    proc.kill()
    proc.wait()
    pytest.fail(f"`hertzode run` did not start writing samples within {STARTUP_LIMIT:.0f} s")


def _signal_and_wait(proc: subprocess.Popen, sig: int) -> str:
    """Send ``sig`` to a run of :func:`_start_long_run`, wait for it to end, return its
    stderr (the process is killed, and the test fails, if it has not ended after
    :data:`EXIT_LIMIT`)."""
    try:
        proc.send_signal(sig)
        try:
            _, err = proc.communicate(timeout=EXIT_LIMIT)
        except subprocess.TimeoutExpired:
            pytest.fail(
                f"`hertzode run` did not end within {EXIT_LIMIT:.0f} s of "
                f"{signal.Signals(sig).name}"
            )
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return err


@pytest.mark.slow
def test_sigkill_leaves_nothing_under_the_final_name(case_path, tmp_path, capsys):
    proc, out = _start_long_run(tmp_path)
    during = out.exists()
    _signal_and_wait(proc, signal.SIGKILL)
    assert not during
    assert proc.returncode == -signal.SIGKILL
    assert not out.exists()
    # the killed process's temporary file is left; the next write to the name removes it
    assert len(list(tmp_path.glob(".long.nc.*.part"))) == 1
    assert main(["run", str(case_path), "-o", str(out), "-q"]) == 0
    assert names(tmp_path) == {"long.toml", "long.nc"}


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupt_leaves_a_valid_incomplete_file(sig, tmp_path):
    proc, out = _start_long_run(tmp_path)
    err = _signal_and_wait(proc, sig)
    assert proc.returncode == 130, err
    assert "interrupted at t =" in err and "complete = 0" in err
    assert names(tmp_path) == {"long.toml", "long.nc"}  # no temporary file left
    ds = open_archive(out)
    assert ds.attrs["complete"] == 0
    t = ds["time"].values
    assert t.dtype == np.float64 and t.size > 0 and t[0] == 0.0
    assert np.all(np.diff(t) > 0), "sample times must increase (no repeated rows)"
    end = float(ds.attrs["end_time"])
    assert 0.0 < end < 6e-3  # below the end of the collision (6.3e-3 s)
    assert t[-1] <= end, f"samples up to {t[-1]!r} s but end_time = {end!r} s"
    assert np.isfinite(ds["velocity"].values).all()
    assert audit_archive(out, rerun=False).ok  # checksums
    report = audit_archive(out)  # and a re-run to the recorded end
    assert report.ok, str(report)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("sig", "earlier_partial"),
    [(signal.SIGINT, False), (signal.SIGTERM, False), (signal.SIGINT, True)],
    ids=["SIGINT", "SIGTERM", "SIGINT-twice"],
)
def test_interrupted_overwrite_keeps_the_previous_file(sig, earlier_partial, archive, tmp_path):
    """Replacing a complete result and interrupted: the old file stays as it was, the
    run so far goes beside it, to long.partial.nc; if an earlier interrupted run left
    long.partial.nc, that stays too and this run goes to long.partial-2.nc."""
    old = tmp_path / "long.nc"
    old.write_bytes(archive.read_bytes())
    before = sha256(old)
    expected = {"long.toml", "long.nc", "long.partial.nc"}
    partial = tmp_path / "long.partial.nc"
    if earlier_partial:
        partial.write_bytes(b"an earlier interrupted run")
        partial = tmp_path / "long.partial-2.nc"
        expected.add(partial.name)
    proc, out = _start_long_run(tmp_path, "--overwrite")
    err = _signal_and_wait(proc, sig)
    assert proc.returncode == 130, err
    assert (
        f"{partial} holds the run up to there (attribute complete = 0); {out} is unchanged" in err
    )
    assert sha256(out) == before
    assert names(tmp_path) == expected
    if earlier_partial:
        assert (tmp_path / "long.partial.nc").read_bytes() == b"an earlier interrupted run"
    ds = open_archive(partial)
    assert ds.attrs["complete"] == 0 and 0 < ds.sizes["time"]
    assert audit_archive(partial, rerun=False).ok  # checksums


# In-process: a KeyboardInterrupt at a chosen point, as a SIGINT arriving there would
# raise it.  Between two steps (in the event scan) all is well; inside a sample write
# (where a streamed run spends most of its time, so where the subprocess tests above
# land) the file repeats rows or holds samples past its recorded end.
def _check_cut_archive(p: Path, full: xr.Dataset) -> None:
    ds = open_archive(p)
    assert ds.attrs["complete"] == 0
    t = ds["time"].values
    assert np.all(np.diff(t) > 0), "sample times must increase (no repeated rows)"
    n = t.size
    assert 0 < n < full.sizes["time"]
    for name in SAMPLES:  # the samples written are those of the full run, bit for bit
        np.testing.assert_array_equal(ds[name].values, full[name].values[:n], err_msg=name)
    end = float(ds.attrs["end_time"])
    assert t[-1] <= end < full.attrs["end_time"], f"samples up to {t[-1]!r} s, end {end!r} s"
    report = audit_archive(p)  # checksums, then a re-run to the recorded end
    assert report.ok, str(report)


@pytest.fixture(scope="module")
def many(case):
    """The mono case sampled every 0.1 us: 4600 samples, nine chunks of the stream.

    Newton, so that both backends take the very same steps as ``many_full``."""

    return case.replace(
        output=OutputOptions(interval=1e-7),
        reference=dataclasses.replace(case.reference, nonlinear_solver="newton"),
    )


@pytest.fixture(scope="module")
def many_full(many):
    return solve_reference(many)


@pytest.mark.parametrize("backend", [pytest.param("sksundae", marks=pytest.mark.slow), "direct"])
def test_interrupt_between_steps_keeps_the_file_consistent(backend, many, many_full, tmp_path):
    """A KeyboardInterrupt where the driver regains control between steps: the Python
    event scan (scikit-sundae backend) or the return from the compiled step loop
    (direct backend)."""

    calls = {"n": 0}
    target, name = (ev, "scan_step") if backend == "sksundae" else (direct.DirectCVODE, "advance")
    original = getattr(target, name)
    nth = 2000 if backend == "sksundae" else 20

    def interrupting(*args, **kw):
        calls["n"] += 1
        if calls["n"] == nth:
            raise KeyboardInterrupt
        return original(*args, **kw)

    case = many.replace(reference=dataclasses.replace(many.reference, backend=backend))
    p = tmp_path / "cut.nc"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(target, name, interrupting)
        with pytest.raises(RunInterrupted) as info:
            run_to_archive(case, p)
    assert info.value.result.attrs["complete"] == 0
    assert names(tmp_path) == {"cut.nc"}
    _check_cut_archive(p, many_full)


@pytest.mark.parametrize("after_write", [True, False], ids=["after-write", "before-write"])
def test_interrupt_during_a_sample_write_keeps_the_file_consistent(
    after_write, many, many_full, tmp_path
):
    calls = {"n": 0}
    original = ArchiveWriter.append

    def append(self, variables):
        calls["n"] += 1
        if calls["n"] == 3 and not after_write:
            raise KeyboardInterrupt
        original(self, variables)
        if calls["n"] == 3 and after_write:
            raise KeyboardInterrupt  # e.g. during nc.sync()

    p = tmp_path / "cut.nc"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ArchiveWriter, "append", append)
        with pytest.raises(RunInterrupted):
            run_to_archive(many, p)
    assert names(tmp_path) == {"cut.nc"}
    _check_cut_archive(p, many_full)


# ------------------------------------------------------------------ overwrite
def test_existing_output_is_kept_without_overwrite(ref, case, tmp_path):
    p = tmp_path / "out.nc"
    p.write_bytes(b"old")
    with pytest.raises(ArchiveError, match="overwrite"):
        write_archive(ref, p)
    with pytest.raises(ArchiveError, match="overwrite"):
        run_to_archive(case, p)
    assert p.read_bytes() == b"old" and names(tmp_path) == {"out.nc"}
    write_archive(ref, p, overwrite=True)
    xr.testing.assert_identical(open_archive(p), to_archive_dataset(ref))
    p.write_bytes(b"old")
    run_to_archive(case, p, overwrite=True)
    assert open_archive(p).sizes["time"] == 200
    assert names(tmp_path) == {"out.nc"}


def test_cli_existing_output_exit_2_and_overwrite(case_path, ref, tmp_path, capsys):
    p = tmp_path / "out.nc"
    p.write_bytes(b"old")
    assert main(["run", str(case_path), "-o", str(p), "-q"]) == 2
    assert "exists" in capsys.readouterr().err and p.read_bytes() == b"old"
    assert main(["run", str(case_path), "-o", str(p), "-q", "--overwrite"]) == 0
    xr.testing.assert_identical(open_archive(p), to_archive_dataset(ref))
    assert names(tmp_path) == {"out.nc"}


def test_archive_permissions_follow_the_umask(ref, tmp_path):
    p = tmp_path / "out.nc"
    old = os.umask(0o022)
    try:
        write_archive(ref, p)
    finally:
        os.umask(old)
    assert stat.S_IMODE(p.stat().st_mode) == 0o644  # like any other file written there


# ------------------------------------------------------------------ streaming memory
@pytest.mark.slow
def test_long_runs_stream_in_bounded_memory(case, ref, tmp_path):
    n_samples = 100_000
    end = float(ref.attrs["end_time"])
    many = case.replace(output=OutputOptions(interval=end / n_samples))
    n_state = 2 * 20 + 1
    # the sample history alone: the states plus position, velocity, overlap, force
    history = n_samples * (n_state + 4 * 20) * 8
    bound = 8 * 2**20  # 8 MiB
    assert history > 10 * bound

    p = tmp_path / "long.nc"
    tracemalloc.start()
    try:
        returned = run_to_archive(many, p)
        _, peak_streamed = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak_streamed < bound, f"streamed run peaked at {peak_streamed / 2**20:.1f} MiB"
    assert returned.sizes["time"] == 0

    tracemalloc.start()
    try:
        full = solve_reference(many)
        _, peak_memory = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak_memory > history > 10 * peak_streamed

    with netCDF4.Dataset(p) as nc:
        assert nc.dimensions["time"].size == full.sizes["time"] >= n_samples
        np.testing.assert_array_equal(nc["time"][-1000:], full["time"].values[-1000:])
        np.testing.assert_array_equal(nc["velocity"][-5:], full["velocity"].values[-5:])


# ------------------------------------------------------------------ re-run
def test_run_from_archive_repeats_bit_for_bit(archive, ref, tmp_path, capsys):
    new = tmp_path / "again.nc"
    assert main(["run", "--from-archive", str(archive), "--output", str(new), "-q"]) == 0
    a, b = open_archive(archive), open_archive(new)
    for name in ("final_velocity", "final_position", "event_time", "event_kind"):
        np.testing.assert_array_equal(b[name].values, a[name].values, err_msg=name)
    np.testing.assert_array_equal(b["final_velocity"].values, ref["final_velocity"].values)
    assert b.attrs["case_toml"] == a.attrs["case_toml"]
    assert b.attrs["case_json"] == a.attrs["case_json"]
    assert b.attrs["input_sha256"] == a.attrs["input_sha256"]
    # the new file says where its case came from, in its attributes and its history
    assert b.attrs["derived_from"] == archive.name
    assert b.attrs["derived_from_input_sha256"] == a.attrs["input_sha256"]
    assert b.attrs["history"].endswith(
        f"from the case recorded in {archive.name} (input_sha256 {a.attrs['input_sha256']})"
    )
    assert "derived_from" not in a.attrs and "from the case" not in a.attrs["history"]
    # and the re-run of the re-run still verifies (the provenance is not an input)
    report = audit_archive(new)
    assert report.ok, str(report)
    # the same provenance with --error-estimate (its file is written at the end)
    est = tmp_path / "again-estimate.nc"
    argv = ["run", "--from-archive", str(archive), "--error-estimate", "-o", str(est), "-q"]
    assert main(argv) == 0
    c = open_archive(est)
    assert c.attrs["derived_from"] == archive.name
    assert c.attrs["derived_from_input_sha256"] == a.attrs["input_sha256"]
    assert "from the case recorded in" in c.attrs["history"]


# ------------------------------------------------------------------ plain readers
def test_open_archive_opens_every_file_hertzode_writes(archive, tmp_path):
    """The one reader: results (checked), other files (``result=False``), lazily
    (``load=False``) and as stored (``raw=True``)."""
    table = tmp_path / "table.nc"
    write_netcdf(xr.Dataset({"F_A": ("n", [1.0, 2.0], {"units": "N"})}), table)
    with pytest.raises(ArchiveError, match="is not a hertzode result"):
        open_archive(table)
    assert open_archive(table, result=False)["F_A"].values.tolist() == [1.0, 2.0]
    with open_archive(archive, load=False) as lazy:
        xr.testing.assert_identical(lazy.load(), open_archive(archive))
    with open_archive(archive, result=False, raw=True, load=False) as raw:
        stored = {name: var.attrs.get(CHECKSUM_ATTR) for name, var in raw.variables.items()}
    assert stored == {name: pair[0] for name, pair in read_checksums(archive).items()}
    with pytest.raises(ArchiveError, match="no such archive"):
        open_archive(tmp_path / "missing.nc")
    junk = tmp_path / "junk.nc"
    junk.write_bytes(b"not netCDF")
    with pytest.raises(ArchiveError, match="is not a readable netCDF file"):
        open_archive(junk, result=False)


def test_plain_netcdf4_reads_it(archive):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with netCDF4.Dataset(archive) as nc:
            assert nc.getncattr("Conventions").startswith("CF-1.11")
            assert nc["time"].dtype == np.float64 and nc["time"].units == "s"
            t = np.asarray(nc["time"][:])
            v = np.asarray(nc["final_velocity"][:])
    ref = open_archive(archive)
    np.testing.assert_array_equal(t, ref["time"].values)
    np.testing.assert_array_equal(v, ref["final_velocity"].values)


def test_plain_xarray_reads_it_with_float64_times(archive):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with xr.open_dataset(archive) as ds:
            ds = ds.load()
    for name in ("time", "event_time"):
        assert ds[name].dtype == np.float64, name
        assert ds[name].attrs["units"] == "s", name
    xr.testing.assert_identical(ds, open_archive(archive))


def test_verify_pins_the_solver_the_run_used(tmp_path):
    """A case left at nonlinear_solver = "auto" re-runs with the solver and order its
    file records (so verification takes the same steps wherever it runs); a file that
    predates those attributes was made with Newton and order 12, and is re-run so."""
    case = Case(
        chain=Chain.mono(3, 5e-3, STEEL),
        wall=Wall(material=STEEL),
        initial=InitialState(velocity=0.1),
        output=OutputOptions(samples=20),
    )
    p = tmp_path / "r.nc"
    ds = run_to_archive(case, p)
    assert ds.attrs["cvode_nonlinear_solver"] in ("fixedpoint", "newton")
    back = open_archive(p)
    pinned = pin_solver(case_from_archive(back), back).reference
    assert pinned.nonlinear_solver == ds.attrs["cvode_nonlinear_solver"]
    assert pinned.max_order == ds.attrs["cvode_max_order"] == 8
    assert audit_archive(p).ok
    old = back.copy()
    del old.attrs["cvode_nonlinear_solver"], old.attrs["cvode_max_order"]
    pinned_old = pin_solver(case_from_archive(old), old).reference
    assert (pinned_old.nonlinear_solver, pinned_old.max_order) == ("newton", 12)
