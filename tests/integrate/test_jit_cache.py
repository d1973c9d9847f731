"""numba's cache of hertzode is dropped whole when any source file changes."""

from __future__ import annotations

import os
from pathlib import Path

import hertzode
from hertzode._jit_cache import STAMP_NAME, keep_consistent, sources_stamp


def make_package(root: Path) -> Path:
    pkg = root / "pkg"
    (pkg / "__pycache__").mkdir(parents=True)
    (pkg / "model.py").write_text("x = 1\n")
    (pkg / "loop.py").write_text("y = 2\n")
    for name in ("loop.f-1.py311.nbi", "loop.f-1.py311.1.nbc", "model.cpython-311.pyc"):
        (pkg / "__pycache__" / name).write_bytes(b"0")
    return pkg


def cached(pkg: Path) -> set[str]:
    return {p.name for p in (pkg / "__pycache__").iterdir() if p.suffix in (".nbi", ".nbc")}


def test_an_edited_source_drops_every_cached_function(tmp_path):
    """An edit of one file (model.py) must drop the machine code cached for functions
    of the other files (loop.py), which may have compiled model.py's code into
    themselves; unchanged sources must leave the cache alone, and Python's own
    bytecode is never touched."""
    pkg = make_package(tmp_path)
    assert keep_consistent(pkg) == 2  # no stamp yet: nothing is known to match
    assert cached(pkg) == set()
    assert (pkg / "__pycache__" / "model.cpython-311.pyc").exists()
    (pkg / "__pycache__" / "loop.f-1.py311.nbi").write_bytes(b"0")  # numba caches anew
    assert keep_consistent(pkg) == 0
    assert cached(pkg) == {"loop.f-1.py311.nbi"}
    st = (pkg / "model.py").stat()
    os.utime(pkg / "model.py", ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    assert keep_consistent(pkg) == 1
    assert cached(pkg) == set()
    (pkg / "model.py").write_text("x = 10\n")  # same time, other size
    os.utime(pkg / "model.py", ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    (pkg / "__pycache__" / "loop.f-1.py311.nbi").write_bytes(b"0")
    assert keep_consistent(pkg) == 1


def test_subpackages_are_stamped_and_cleared(tmp_path):
    """A kernel of a subpackage (integrate/loop.py) compiles code of another
    (model/rhs.py) into itself: an edit of either, or a file added to a subpackage,
    drops the machine code cached in every subpackage's __pycache__."""
    pkg = make_package(tmp_path)
    for sub, name in (("model", "rhs.py"), ("integrate", "loop.py")):
        (pkg / sub / "__pycache__").mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
        (pkg / sub / name).write_text("z = 3\n")
        (pkg / sub / "__pycache__" / f"{name[:-3]}.f-1.py311.nbi").write_bytes(b"0")
    assert "model/rhs.py " in sources_stamp(pkg)
    assert keep_consistent(pkg) == 4  # the two of make_package and one per subpackage
    assert cached(pkg / "model") == cached(pkg / "integrate") == set()
    (pkg / "integrate" / "__pycache__" / "loop.f-1.py311.nbi").write_bytes(b"0")
    assert keep_consistent(pkg) == 0  # nothing changed: the cache stays
    st = (pkg / "model" / "rhs.py").stat()
    os.utime(pkg / "model" / "rhs.py", ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    assert keep_consistent(pkg) == 1
    assert cached(pkg / "integrate") == set()
    (pkg / "integrate" / "__pycache__" / "loop.f-1.py311.nbi").write_bytes(b"0")
    (pkg / "model" / "law.py").write_text("w = 4\n")  # a new file
    assert keep_consistent(pkg) == 1


def test_a_read_only_cache_is_left_alone(tmp_path):
    """Without a writable __pycache__ (numba then caches elsewhere) nothing fails."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "model.py").write_text("x = 1\n")
    (pkg / "__pycache__").write_text("not a folder")
    assert keep_consistent(pkg) == 0
    assert (pkg / "__pycache__").read_text() == "not a folder"  # left as it was
    assert sorted(p.name for p in pkg.iterdir()) == ["__pycache__", "model.py"]


def test_importing_hertzode_stamps_its_sources():
    """hertzode's import has checked its own cache: the stamp matches its sources."""
    pkg = Path(hertzode.__file__).parent
    stamp = pkg / "__pycache__" / STAMP_NAME
    if os.access(pkg / "__pycache__", os.W_OK):
        assert stamp.read_text() == sources_stamp(pkg)


def test_the_cvode_subpackages_are_in_the_stamp():
    """The CVODE backends' modules two packages down (cvode/clusters),
    whose kernels compile those of cvode/ and model/ into themselves, are stamped like
    every other source file."""
    stamp = sources_stamp(Path(hertzode.__file__).parent)
    for path in (
        "integrate/cvode/nonlinear.py",
        "integrate/cvode/prediction.py",
        "integrate/cvode/nvector.py",
        "integrate/cvode/clusters/scheduler.py",
        "integrate/cvode/interpolant.py",
        "integrate/cvode/stepping.py",
    ):
        assert f"\n{path} " in "\n" + stamp, path
