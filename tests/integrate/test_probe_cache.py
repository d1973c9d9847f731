"""The probe verdicts kept on disk: keyed on everything they depend on, read instead of
probing again, and never a reason for a run to fail."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

import hertzode.integrate.cvode.direct as direct
from hertzode.integrate.cvode import probe_cache, sundials


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv(probe_cache.ENV, str(folder))
    return folder


@pytest.fixture
def libs(tmp_path):
    files = []
    for name in ("libsundials_core.so.7", "libsundials_cvode.so.7"):
        path = tmp_path / name
        path.write_bytes(name.encode() * 100)
        files.append(str(path))
    return files


def counting(value):
    calls = []

    def fused_thing_ok():
        calls.append(1)
        return value

    return fused_thing_ok, calls


def test_key_follows_the_libraries_content_and_hertzodes_version(libs, monkeypatch):
    """Another library content, another hertzode version: another key; the same files
    give the same key (the key is what separates one machine code from another)."""
    key = probe_cache.key.__wrapped__
    first = key(tuple(libs))
    assert first == key(tuple(libs)) and len(first) == 32
    with open(libs[1], "ab") as f:
        f.write(b"\x00")  # a rebuilt library
    rebuilt = key(tuple(libs))
    assert rebuilt != first
    monkeypatch.setattr(probe_cache, "__version__", "9.9.9")
    assert key(tuple(libs)) not in (first, rebuilt)


def test_a_verdict_is_probed_once_then_read_from_disk(cache, libs):
    """Each ``remember`` stands for a new process: the first probes and writes, the
    next reads the file and does not probe; a False verdict is kept as well."""
    for value in (True, False):
        check, calls = counting(value)
        name_files = lambda: libs  # noqa: E731
        assert probe_cache.remember(name_files, check)() is value
        assert probe_cache.remember(name_files, check)() is value
        assert len(calls) == 1
        (path,) = cache.glob("probes-*.json")
        assert json.loads(path.read_text())["fused_thing_ok"] is value
        path.unlink()
    # the probe itself stays reachable (tests probe afresh through it)
    assert probe_cache.remember(lambda: libs, check).__wrapped__ is check


def test_a_damaged_or_unwritable_cache_changes_nothing(cache, libs, tmp_path, monkeypatch):
    check, calls = counting(True)
    cache.mkdir()
    path = probe_cache.cache_file(libs)
    path.write_text("{not json")
    assert probe_cache.remember(lambda: libs, check)() is True
    assert json.loads(path.read_text()) == {"fused_thing_ok": True}  # rewritten whole
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv(probe_cache.ENV, str(blocker / "below"))  # cannot be made
    assert probe_cache.remember(lambda: libs, check)() is True
    assert len(calls) == 2


def test_the_disk_can_be_turned_off(monkeypatch, libs, tmp_path):
    monkeypatch.setenv(probe_cache.ENV, "")
    assert probe_cache.cache_dir() is None
    check, calls = counting(True)
    for _ in range(2):
        assert probe_cache.remember(lambda: libs, check)() is True
    assert len(calls) == 2


def test_missing_libraries_probe_uncached(cache):
    def missing():
        raise OSError("libsundials_core not found")

    check, calls = counting(False)
    assert probe_cache.remember(missing, check)() is False
    assert calls == [1] and not cache.exists()


def test_the_default_folder_is_the_users_cache(monkeypatch, tmp_path):
    monkeypatch.delenv(probe_cache.ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert probe_cache.cache_dir() == tmp_path / "hertzode"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert probe_cache.cache_dir() == probe_cache.Path.home() / ".cache" / "hertzode"


@pytest.mark.skipif(not direct.available(), reason="the direct backend needs SUNDIALS")
def test_a_warm_process_neither_probes_nor_imports_scikit_sundae(tmp_path, monkeypatch):
    """With the verdicts on disk (this process's probes wrote them), a new process runs
    a direct solve and writes its archive without running a probe (they are made to
    raise) and without importing scikit-sundae or scipy.optimize (0.5 s of start-up);
    the archive still names the SUNDIALS it ran."""
    for check in (direct.local_interp_ok, direct.fused_prediction_ok, direct.fast_norm_ok,
                  direct.fast_error_weights_ok, direct.fused_scale_add_ok,
                  direct.fast_scale_ok, direct.fused_fixed_point_ok):  # fmt: skip
        check()
    sundials.sksundae_types()
    assert probe_cache.cache_file(sundials.library_files()).exists()
    out = tmp_path / "one.nc"
    code = f"""
import sys
import hertzode as hz
from hertzode.integrate.cvode import checks, solver
def no_probe(*a, **k):
    raise AssertionError("probed")
checks._probe_run = checks._probe_same_steps = no_probe
checks.probe_cvode = solver.probe_cvode = no_probe
case = hz.Case(chain=hz.Chain.mono(3, 5e-3, hz.STEEL), wall=hz.Wall(material=hz.STEEL),
               initial=hz.InitialState(velocity=0.1))
ds = hz.run_to_archive(case, {str(out)!r})
print(ds.attrs["cvode_fast_paths"])
print("sksundae" in sys.modules, "scipy.optimize" in sys.modules)
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=os.environ.copy(), timeout=600, check=False)  # fmt: skip
    assert run.returncode == 0, run.stderr
    paths, imported = run.stdout.strip().splitlines()[-2:]
    assert "fused Nordsieck prediction" in paths and "fixed-point iteration in two" in paths
    assert imported == "False False"
    import xarray as xr

    with xr.open_dataset(out) as ds:
        assert ds.attrs["version_sundials"] == sundials.sksundae_types()[0]
