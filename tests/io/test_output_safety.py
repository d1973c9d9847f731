"""Outputs are written safely: unsafe or unwritable outputs are refused before anything
is computed (exit 2, the option, the path and the rule named, no traceback), a write that
fails at the end is reported (exit 1) and keeps the previous file, an interruption never
claims a file it did not write, every file gets the mode 0o666 & ~umask, and temporary
files of killed processes are cleaned up by the next write."""

from __future__ import annotations

import dataclasses
import errno
import os
import re
import socket
import stat
import subprocess
import sys
from pathlib import Path

import pytest
import xarray as xr

import hertzode.api
import hertzode.cli.commands
import hertzode.integrate.cvode.direct as direct
import hertzode.integrate.reference
import hertzode.integrate.verlet
import hertzode.io.lammps
import hertzode.io.outputs as outputs
import hertzode.studies.paper
import hertzode.studies.plot
import hertzode.studies.sweep
import hertzode.studies.verify
from case_factory import MONO
from hertzode.api import solve_reference
from hertzode.cli import main
from hertzode.io.archive import (
    ArchiveError,
    ArchiveWriter,
    partial_path,
    write_atomic,
    write_netcdf,
)
from hertzode.io.cases import load_case


@pytest.fixture(autouse=True)
def _keep_numpy_errstate(keep_numpy_errstate):
    """Every test here runs ``main()`` (conftest.keep_numpy_errstate)."""


def tree(folder: Path) -> dict[str, tuple]:
    """Every entry under ``folder`` (hidden ones too): kind, and bytes or link target."""
    out: dict[str, tuple] = {}
    for p in sorted(folder.rglob("*")):
        st = p.lstat()
        if stat.S_ISLNK(st.st_mode):
            out[str(p.relative_to(folder))] = ("link", os.readlink(p))
        elif stat.S_ISREG(st.st_mode):
            out[str(p.relative_to(folder))] = ("file", p.read_bytes())
        else:
            out[str(p.relative_to(folder))] = (stat.S_IFMT(st.st_mode), None)
    return out


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.fixture
def no_computing(monkeypatch):
    """Make every command's computation fail loudly: checks must come before it."""

    def computed(*args, **kwargs):
        raise AssertionError("the computation started before the output was checked")

    for module, name in [
        (hertzode.api, "run_to_archive"),
        (hertzode.api, "solve_reference"),
        (hertzode.integrate.reference, "run_reference"),
        (hertzode.studies.verify, "error_estimate"),
        (hertzode.studies.verify, "convergence"),
        (hertzode.studies.verify, "compare"),
        (hertzode.studies.plot, "figures_for"),
        (hertzode.studies.paper, "run_paper"),
        (hertzode.studies.sweep, "sweep"),
        (hertzode.io.lammps, "write_deck"),
        (hertzode.io.lammps, "read_run"),
    ]:
        original = getattr(module, name)
        # every module that imported the function by name (the CLI's commands, ...)
        for other in list(sys.modules.values()):
            if getattr(other, "__name__", "").startswith("hertzode") and (
                getattr(other, name, None) is original
            ):
                monkeypatch.setattr(other, name, computed)


def _make_read_only(folder: Path, monkeypatch) -> None:
    """``folder`` made read-only: mode 0555, and, where that does not stop us (root),
    creating files in it fails as the kernel would fail it for anyone else."""
    folder.mkdir()
    folder.chmod(0o555)
    probe = folder / "probe"
    try:
        probe.touch()
    except PermissionError:
        return
    probe.unlink()
    real_open = os.open

    def open_(path, flags, *args, **kwargs):
        if flags & os.O_CREAT and Path(path).parent == folder:
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(path))
        return real_open(path, flags, *args, **kwargs)

    monkeypatch.setattr(os, "open", open_)


# (id, how to make the bad output in tmp_path -> output path, regex on the message)
def _fifo(tmp: Path) -> Path:
    os.mkfifo(tmp / "out.nc")
    return tmp / "out.nc"


def _socket(tmp: Path) -> Path:
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(tmp / "out.nc"))
    s.close()
    return tmp / "out.nc"


def _folder(tmp: Path) -> Path:
    (tmp / "out.nc").mkdir()
    (tmp / "out.nc" / "inside.txt").write_text("kept")
    return tmp / "out.nc"


def _symlink(tmp: Path) -> Path:
    (tmp / "target.nc").write_bytes(b"the target")
    (tmp / "out.nc").symlink_to("target.nc")
    return tmp / "out.nc"


def _dangling(tmp: Path) -> Path:
    (tmp / "out.nc").symlink_to("missing.nc")
    return tmp / "out.nc"


def _parent_is_a_file(tmp: Path) -> Path:
    (tmp / "file.txt").write_text("a file")
    return tmp / "file.txt" / "out.nc"


def _missing_folder(tmp: Path) -> Path:
    return tmp / "no" / "such" / "out.nc"


BAD_FILES = [
    ("fifo", _fifo, r"exists and is a FIFO \(named pipe\); an output must be a new name"),
    ("socket", _socket, r"exists and is a socket; an output must be a new name"),
    ("folder", _folder, r"exists and is a folder; an output must be a new name"),
    ("symlink", _symlink, r"is a symbolic link \(to target\.nc\); hertzode neither replaces"),
    ("dangling-symlink", _dangling, r"is a symbolic link \(to missing\.nc\)"),
    (
        "parent-is-a-file",
        _parent_is_a_file,
        r"cannot write --output .*: .*file\.txt is not a folder",
    ),
    ("missing-folder", _missing_folder, r"cannot write --output .*: folder .*such does not exist"),
    ("read-only-folder", None, r"cannot write --output .*: folder .*ro is not writable"),
]

FILE_COMMANDS = [
    ("run", ["run", "{case}", "-o", "{out}"]),
    ("run-error-estimate", ["run", "{case}", "--error-estimate", "-o", "{out}"]),
    ("run-verlet", ["run", "{case}", "--method", "verlet", "-o", "{out}"]),
    ("compare", ["compare", "{case}", "--dt", "2e-8", "--dt", "1e-8", "-o", "{out}"]),
    ("lammps-import", ["lammps", "import", "{deck}", "-o", "{out}"]),
]


@pytest.mark.parametrize(
    ("argv",), [(c[1],) for c in FILE_COMMANDS], ids=[c[0] for c in FILE_COMMANDS]
)
@pytest.mark.parametrize(
    ("make", "match"), [b[1:] for b in BAD_FILES], ids=[b[0] for b in BAD_FILES]
)
def test_unsafe_output_file_is_refused_before_computing(
    argv, make, match, small_case, tmp_path, monkeypatch, no_computing, capsys
):
    if make is None:
        _make_read_only(tmp_path / "ro", monkeypatch)
        out = tmp_path / "ro" / "out.nc"
    else:
        out = make(tmp_path)
    names = {"case": small_case, "out": out, "deck": tmp_path}
    before = tree(tmp_path)
    # refused before computing: `no_computing` makes any computation raise
    code = main([a.format(**names) for a in argv] + ["--overwrite", "-q"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("hertzode: error: ") and "Traceback" not in err
    assert "--output" in err and str(out) in err
    assert re.search(match, err), err
    assert tree(tmp_path) == before  # nothing replaced, no temporary file left


FOLDER_COMMANDS = [
    ("plot", ["plot", "{file}", "-o", "{out}"]),
    ("paper", ["paper", "--quick", "-o", "{out}"]),
    ("sweep", ["sweep", "{file}", "-o", "{out}"]),
    ("lammps-export", ["lammps", "export", "{case}", "-o", "{out}"]),
]


def _file_in_the_way(tmp: Path) -> Path:
    (tmp / "figs").write_text("a file")
    return tmp / "figs"


BAD_FOLDERS = [
    ("file-in-the-way", _file_in_the_way, r"--output .*figs exists and is not a folder"),
    ("parent-is-a-file", _parent_is_a_file, r"cannot create --output .*: .*file\.txt is not a"),
    ("missing-parent", _missing_folder, r"cannot create --output .*: folder .*such does not exist"),
    ("read-only", "ro", r"cannot write into --output .*ro: folder .*ro is not writable"),
    ("in-read-only", "ro/new", r"cannot create --output .*new: folder .*ro is not writable"),
]


@pytest.mark.parametrize(
    ("argv",), [(c[1],) for c in FOLDER_COMMANDS], ids=[c[0] for c in FOLDER_COMMANDS]
)
@pytest.mark.parametrize(
    ("make", "match"), [b[1:] for b in BAD_FOLDERS], ids=[b[0] for b in BAD_FOLDERS]
)
def test_unwritable_output_folder_is_refused_before_computing(
    argv, make, match, small_case, tmp_path, monkeypatch, no_computing, capsys
):
    if isinstance(make, str):
        _make_read_only(tmp_path / "ro", monkeypatch)
        out = tmp_path / make
    else:
        out = make(tmp_path)
    (tmp_path / "input.nc").write_bytes(b"not read before the output is checked")
    names = {"case": small_case, "out": out, "file": tmp_path / "input.nc"}
    before = tree(tmp_path)
    code = main([a.format(**names) for a in argv] + ["-q"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("hertzode: error: ") and "Traceback" not in err
    assert re.search(match, err), err
    assert tree(tmp_path) == before


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "{case}", "-o", "{case}", "--overwrite"],
        ["run", "{case}", "-o", "{alias}", "--overwrite"],  # the same file by another name
        ["run", "--from-archive", "{archive}", "-o", "{archive}", "--overwrite"],
        ["compare", "{case}", "--against", "{archive}", "-o", "{archive}", "--overwrite"],
        ["compare", "{case}", "--against", "{other}", "-o", "{case}", "--overwrite"],
        ["lammps", "import", "{deck}", "-o", "{deck}/dump.hertzode", "--overwrite"],
    ],
    ids=["run-case", "run-hard-link", "from-archive", "against", "compare-case", "lammps-dump"],
)
def test_an_input_is_never_the_output(argv, small_case, tmp_path, no_computing, capsys):
    (tmp_path / "mono.nc").write_bytes(b"an archive")
    (tmp_path / "other.nc").write_bytes(b"another archive")
    os.link(small_case, tmp_path / "alias.toml")
    deck = tmp_path / "deck"
    deck.mkdir()
    (deck / "dump.hertzode").write_text("LAMMPS's dump")
    names = {
        "case": small_case,
        "alias": tmp_path / "alias.toml",
        "archive": tmp_path / "mono.nc",
        "other": tmp_path / "other.nc",
        "deck": deck,
    }
    before = tree(tmp_path)
    assert main([a.format(**names) for a in argv] + ["-q"]) == 2
    err = capsys.readouterr().err
    assert re.search(r"--output .* is an input of this run \(.*\); write the output to", err), err
    assert tree(tmp_path) == before


def test_a_taken_partial_name_is_left_alone(small_case, tmp_path, capsys):
    # a folder (or an earlier run's partial file) under keep.partial.nc is never
    # touched: an interrupted run would write to the next free name instead
    out = tmp_path / "keep.nc"
    out.write_bytes(b"the previous result")
    (tmp_path / "keep.partial.nc").mkdir()
    (tmp_path / "keep.partial.nc" / "mine.txt").write_text("a user's file")
    assert partial_path(out) == tmp_path / "keep.partial-2.nc"
    assert main(["run", str(small_case), "-o", str(out), "--overwrite", "-q"]) == 0
    assert (tmp_path / "keep.partial.nc" / "mine.txt").read_text() == "a user's file"
    assert out.read_bytes() != b"the previous result"


def test_library_refuses_links_and_special_files(ref_like, tmp_path):
    fifo = _fifo(tmp_path)
    with pytest.raises(ArchiveError, match="FIFO"):
        ArchiveWriter(fifo, overwrite=True)
    with pytest.raises(ArchiveError, match="FIFO"):
        write_atomic(fifo, lambda tmp: tmp.write_text("x"), overwrite=True)
    assert stat.S_ISFIFO(fifo.lstat().st_mode)
    link = tmp_path / "link.nc"
    link.symlink_to("fifo-target.nc")
    (tmp_path / "fifo-target.nc").write_bytes(b"the target")
    with pytest.raises(ArchiveError, match="symbolic link"):
        write_netcdf(ref_like, link, overwrite=True)
    assert link.is_symlink() and (tmp_path / "fifo-target.nc").read_bytes() == b"the target"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo-target.nc", "link.nc", "out.nc"]


@pytest.fixture
def ref_like() -> xr.Dataset:
    return xr.Dataset({"a": ("x", [1.0, 2.0])})


#: ``python -m hertzode.cli`` with every computation the commands below could start
#: replaced by an exit with status 99 and a message on stderr
NO_COMPUTING_CLI = """\
import runpy, sys
import hertzode.api, hertzode.integrate.reference, hertzode.studies.verify

def computed(*args, **kwargs):
    sys.stderr.write("the computation started before the output was checked\\n")
    sys.stderr.flush()
    raise SystemExit(99)

for module, name in [
    (hertzode.api, "run_to_archive"),
    (hertzode.api, "solve_reference"),
    (hertzode.integrate.reference, "run_reference"),
    (hertzode.studies.verify, "compare"),
    (hertzode.studies.verify, "convergence"),
    (hertzode.studies.verify, "error_estimate"),
]:
    setattr(module, name, computed)
runpy.run_module("hertzode.cli", run_name="__main__", alter_sys=True)
"""


@pytest.mark.parametrize(
    ("argv", "make"),
    [
        (["run", str(MONO), "-o", "{out}", "--overwrite"], _fifo),
        (["compare", str(MONO), "--dt", "2e-8", "--dt", "1e-8", "-o", "{out}"], _missing_folder),
    ],
    ids=["run-onto-fifo", "compare-missing-folder"],
)
def test_subprocess_refuses_at_once_without_traceback(argv, make, tmp_path):
    out = make(tmp_path)
    r = subprocess.run(
        [sys.executable, "-c", NO_COMPUTING_CLI, *(a.format(out=out) for a in argv)],
        capture_output=True,
        text=True,
        timeout=600,  # a safety net only: a refusal takes the interpreter's start
    )
    assert "the computation started" not in r.stderr, r.stderr
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("hertzode: error: --output") or "cannot write --output" in r.stderr
    assert "Traceback" not in r.stderr
    if make is _fifo:
        assert stat.S_ISFIFO(out.lstat().st_mode)


# ------------------------------------------------------------------ failures at the end
@pytest.mark.parametrize("method", ["reference", "verlet"])
def test_write_failure_at_the_end_keeps_the_previous_file(
    method, small_case, tmp_path, monkeypatch, capsys
):
    out = tmp_path / "out.nc"
    out.write_bytes(b"the previous result")

    def disk_full(self, ds, attrs):
        raise RuntimeError("NetCDF: HDF error")  # what netCDF4 raises on a full disk

    monkeypatch.setattr(ArchiveWriter, "_write_rest", disk_full)
    code = main(["run", str(small_case), "-o", str(out), "--overwrite", "--method", method, "-q"])
    err = capsys.readouterr().err
    assert code == 1, err
    assert "Traceback" not in err
    assert re.search(
        rf"hertzode: error: cannot write {re.escape(str(out))}: NetCDF: HDF error .*; the "
        "previous file is unchanged",
        err,
    ), err
    assert out.read_bytes() == b"the previous result"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mono.toml", "out.nc"]


def test_report_write_failure_is_reported(small_case, tmp_path, monkeypatch, capsys):
    out = tmp_path / "conv.nc"

    def disk_full(self, path, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(xr.Dataset, "to_netcdf", disk_full)
    code = main(["compare", str(small_case), "--dt", "2e-8", "--dt", "1e-8", "-o", str(out), "-q"])
    err = capsys.readouterr().err
    assert code == 1, err
    assert f"cannot write {out}: No space left on device; nothing was written" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mono.toml"]


# ------------------------------------------------------------------ interruptions
@pytest.mark.parametrize("existing", [False, True], ids=["new", "existing"])
def test_interrupted_verlet_says_nothing_was_written(
    existing, small_case, tmp_path, monkeypatch, capsys
):
    out = tmp_path / "v.nc"
    if existing:
        out.write_bytes(b"the previous result")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt  # as a SIGINT during the Verlet loop raises it

    monkeypatch.setattr(hertzode.integrate.verlet, "integrate_verlet", interrupted)
    argv = ["run", str(small_case), "-o", str(out), "--method", "verlet", "--overwrite", "-q"]
    assert main(argv) == 130
    err = capsys.readouterr().err
    state = "is unchanged" if existing else "was not created"
    assert f"hertzode: interrupted; nothing was written ({out} {state};" in err, err
    assert "holds the run" not in err
    if existing:
        assert out.read_bytes() == b"the previous result"
    else:
        assert not out.exists()
    assert {p.name for p in tmp_path.iterdir()} == {"mono.toml", "v.nc"} - (
        set() if existing else {"v.nc"}
    )


@pytest.mark.parametrize("which", ["first-run", "second-run"])
def test_interrupted_error_estimate_claims_no_file(which, small_case, tmp_path, capsys):
    """A KeyboardInterrupt inside CVODE's step loop (direct backend), where a SIGINT
    lands: during the run at rtol, or during the first looser run."""

    case = load_case(small_case)
    case = case.replace(reference=dataclasses.replace(case.reference, backend="direct"))
    original = direct.DirectCVODE.advance
    calls = {"n": 0, "at": None}

    def advance(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == calls["at"]:
            raise KeyboardInterrupt
        return original(*args, **kwargs)

    out = tmp_path / "ie.nc"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(direct.DirectCVODE, "advance", advance)
        solve_reference(case)  # count the steps of one run
        per_run, calls["n"] = calls["n"], 0
        calls["at"] = per_run // 2 if which == "first-run" else per_run + 10
        argv = ["run", str(small_case), "--backend", "direct", "--error-estimate", "-o", str(out)]
        code = main([*argv, "-q"])
    err = capsys.readouterr().err
    assert calls["n"] == calls["at"]  # it was interrupted there
    assert code == 130, err
    assert f"hertzode: interrupted; nothing was written ({out} was not created;" in err, err
    assert "holds the run" not in err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mono.toml"]


# ------------------------------------------------------------------ file modes
@pytest.fixture
def umask_027():
    old = os.umask(0o027)
    yield 0o640
    os.umask(old)


def test_atomic_writes_follow_the_umask(tmp_path, umask_027):
    text = write_atomic(tmp_path / "a.md", lambda tmp: tmp.write_text("x"))
    table = write_netcdf(xr.Dataset({"a": ("x", [1.0])}), tmp_path / "t.nc")
    assert mode(text) == mode(table) == umask_027
    os.umask(0o002)
    assert mode(write_atomic(tmp_path / "b.md", lambda tmp: tmp.write_text("x"))) == 0o664


def test_cli_outputs_follow_the_umask(small_case, tmp_path, umask_027, capsys):
    assert main(["run", str(small_case), "-o", str(tmp_path / "run.nc"), "-q"]) == 0
    report = tmp_path / "conv.nc"
    assert (
        main(["compare", str(small_case), "--dt", "2e-8", "--dt", "1e-8", "-o", str(report)]) == 0
    )
    assert main(["plot", str(tmp_path / "run.nc"), "-o", str(tmp_path / "figs"), "-q"]) == 0
    assert main(["lammps", "export", str(small_case), "-o", str(tmp_path / "deck"), "-q"]) == 0
    capsys.readouterr()
    written = [tmp_path / "run.nc", report, *(tmp_path / "figs").iterdir()]
    written += list((tmp_path / "deck").iterdir())
    assert len(written) >= 2 + 3 + 3
    assert {p.name: mode(p) for p in written} == {p.name: umask_027 for p in written}


def test_sweep_summary_follows_the_umask(tmp_path, umask_027):
    """The writer of summary.nc (its points are run archives, tested above); run
    without a Dask cluster, whose scheduler wants port 8787 that other work may hold."""
    from hertzode.studies.sweep import write_summary

    path = tmp_path / "summary.nc"
    write_summary(xr.Dataset({"F_A": ("point", [1.0, 2.0])}), path)
    assert mode(path) == umask_027
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.nc"]


# ------------------------------------------------------------------ killed writers
def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_temporary_files_of_killed_processes_are_removed(tmp_path):
    out = tmp_path / "out.nc"
    host = outputs.HOST
    # alive until this test ends (it waits for its stdin to close)
    wait = [sys.executable, "-c", "import sys; sys.stdin.read()"]
    sleeper = subprocess.Popen(wait, stdin=subprocess.PIPE)
    # killed, not yet reaped by its parent (as when `timeout -s KILL` dies with it)
    zombie = subprocess.Popen(wait, stdin=subprocess.PIPE)
    zombie.kill()
    try:
        # until it has died (SIGKILL cannot be caught), left unreaped (WNOWAIT)
        os.waitid(os.P_PID, zombie.pid, os.WEXITED | os.WNOWAIT)
        stale = tmp_path / f".out.nc.{host}-{_dead_pid()}-0123abcd.part"
        killed = tmp_path / f".out.nc.{host}-{zombie.pid}-0123abcd.part"
        alive = tmp_path / f".out.nc.{host}-{sleeper.pid}-0123abcd.part"
        mine = tmp_path / f".out.nc.{host}-{os.getpid()}-0123abcd.part"
        elsewhere = tmp_path / f".out.nc.{host}x-{_dead_pid()}-0123abcd.part"
        legacy = tmp_path / ".out.nc.k2j4h5_9.part"  # tempfile.mkstemp's, before
        other = tmp_path / f".other.nc.{host}-{_dead_pid()}-0123abcd.part"
        for p in (stale, killed, alive, mine, elsewhere, legacy, other):
            p.write_bytes(b"part")
        write_atomic(out, lambda tmp: tmp.write_text("new"))
        left = {p.name for p in tmp_path.iterdir()}
    finally:
        for proc in (sleeper, zombie):
            proc.kill()
            proc.wait()
            proc.stdin.close()
    assert out.read_text() == "new"
    assert left == {p.name for p in (out, alive, mine, elsewhere, legacy, other)}


def test_folder_clean_up_removes_files_and_work_folders_of_killed_writers(tmp_path):
    # what a resumed sweep does to its points folder: a point whose archive was renamed
    # into place just before its worker was killed keeps no work folder (.events)
    host = outputs.HOST
    dead, alive = _dead_pid(), os.getpid()
    gone_folder = tmp_path / f".a.nc.{host}-{dead}-0123abcd.events"
    (gone_folder / "run-0").mkdir(parents=True)
    (gone_folder / "run-0" / "times.f8").write_bytes(b"x" * 16)
    gone_file = tmp_path / f".b.nc.{host}-{dead}-0123abcd.part"
    gone_file.write_bytes(b"part")
    live_folder = tmp_path / f".c.nc.{host}-{alive}-0123abcd.events"
    live_folder.mkdir()
    other_host = tmp_path / f".d.nc.{host}x-{dead}-0123abcd.events"
    other_host.mkdir()
    done = tmp_path / "a.nc"
    done.write_bytes(b"complete")
    outputs.remove_stale_parts(tmp_path)
    left = {p.name for p in tmp_path.iterdir()}
    assert left == {live_folder.name, other_host.name, done.name}


def test_a_partial_name_taken_while_writing_is_not_replaced(tmp_path, monkeypatch):
    # the free partial name is taken between the start of the final write and the
    # rename (another process): the file goes to the next free name, nothing is lost
    out = tmp_path / "keep.nc"
    out.write_bytes(b"the previous result")
    original = ArchiveWriter._write_rest

    def racing(self, ds, attrs):
        original(self, ds, attrs)
        (tmp_path / "keep.partial.nc").write_bytes(b"another process")

    monkeypatch.setattr(ArchiveWriter, "_write_rest", racing)
    with ArchiveWriter(out, overwrite=True) as w:
        where = w.finish(xr.Dataset({"a": ("x", [1.0, 2.0])}), complete=False)
    assert where == tmp_path / "keep.partial-2.nc"
    assert (tmp_path / "keep.partial.nc").read_bytes() == b"another process"
    assert out.read_bytes() == b"the previous result"
    with xr.open_dataset(where) as ds:
        assert ds.attrs["complete"] == 0 and list(ds["a"].values) == [1.0, 2.0]
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "keep.nc",
        "keep.partial-2.nc",
        "keep.partial.nc",
    ]


def test_partial_path_names(tmp_path):
    assert partial_path("a/keep.nc") == Path("a/keep.partial.nc")
    assert partial_path("keep") == Path("keep.partial")
    # taken names are skipped, a dangling symbolic link included
    (tmp_path / "keep.partial.nc").write_bytes(b"earlier")
    assert partial_path(tmp_path / "keep.nc") == tmp_path / "keep.partial-2.nc"
    (tmp_path / "keep.partial-2.nc").symlink_to(tmp_path / "nowhere")
    assert partial_path(tmp_path / "keep.nc") == tmp_path / "keep.partial-3.nc"
