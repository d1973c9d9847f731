"""Which SUNDIALS the direct backend drives: its libraries found where scikit-sundae's
wheel (or a conda prefix) puts them on each system, its version, index type and precision
read and checked, and the fast paths off where it was not tested."""

from __future__ import annotations

import os
import warnings

import pytest
import sksundae

import hertzode.integrate.cvode.direct as direct
from hertzode.integrate.cvode import checks, solver, sundials
from hertzode.integrate.cvode.library import (
    SundialsBuild,
    SundialsVersionError,
    SundialsVersionWarning,
    find_library,
    index_type_name,
    precision_name,
    search_roots,
)

#: the files each system's packaging leaves, relative to a root (site-packages or prefix)
_LAYOUTS = {
    "Linux": {
        "wheel": [
            "scikit_sundae.libs/libsundials_core-943007ef.so.7.9.0",
            "scikit_sundae.libs/libsundials_cvodes-11112222.so.7.9.0",
            "scikit_sundae.libs/libsundials_cvode-cf29dc23.so.7.9.0",
        ],
        "conda": ["lib/libsundials_core.so.7", "lib/libsundials_cvode.so.7.9.0"],
    },
    "Darwin": {
        "wheel": [
            "sksundae/.dylibs/libsundials_core.7.9.0.dylib",
            "sksundae/.dylibs/libsundials_cvodes.7.dylib",
            "sksundae/.dylibs/libsundials_cvode.7.dylib",
        ],
        "conda": ["lib/libsundials_core.7.dylib", "lib/libsundials_cvode.dylib"],
    },
    "Windows": {
        "wheel": [
            "scikit_sundae.libs/sundials_core-1a2b3c4d.dll",
            "scikit_sundae.libs/sundials_cvodes-99999999.dll",
            "scikit_sundae.libs/libsundials_cvode-5e6f7a8b.dll",
        ],
        "conda": ["Library/bin/sundials_core.dll", "Library/bin/sundials_cvode.dll"],
    },
}


def _make(root, files):
    for f in files:
        path = root / f
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"")


@pytest.mark.parametrize("system", sorted(_LAYOUTS))
@pytest.mark.parametrize("kind", ["wheel", "conda"])
def test_the_libraries_are_found_where_each_system_packages_them(tmp_path, system, kind):
    """core and cvode (not cvodes) in the wheel's folder of each system or a conda
    prefix; the first root that holds a library wins; none, and the message names where
    it looked."""
    files = _LAYOUTS[system][kind]
    _make(tmp_path / "root", files)
    empty = tmp_path / "empty"
    empty.mkdir()
    roots = [None, str(empty), str(tmp_path / "root")]
    for stem in ("core", "cvode"):
        found = find_library(stem, roots, system)
        want = next(f for f in files if f"sundials_{stem}-" in f or f"sundials_{stem}." in f)
        assert found == os.path.join(str(tmp_path / "root"), want)
    with pytest.raises(OSError, match=r"libsundials_nvecserial not found.*empty"):
        find_library("nvecserial", roots, system)


def test_the_wheel_is_searched_before_a_prefix(tmp_path):
    """A wheel's library beside scikit-sundae comes before a conda prefix's."""
    _make(tmp_path / "site", _LAYOUTS["Linux"]["wheel"])
    _make(tmp_path / "prefix", _LAYOUTS["Linux"]["conda"])
    found = find_library("core", [str(tmp_path / "site"), str(tmp_path / "prefix")], "Linux")
    assert "scikit_sundae.libs" in found


@pytest.mark.skipif(not direct.available(), reason="the direct backend needs SUNDIALS")
def test_the_installed_wheel_is_found_and_read_here():
    """On this machine: every library the backend loads is found beside scikit-sundae,
    and the version read from the library is scikit-sundae's."""
    roots = search_roots(sksundae.__file__)
    for stem in ("core", "nvecserial", "sunmatrixband", "sunlinsolband", "cvode"):
        assert os.path.isfile(find_library(stem, roots))
    got = sundials.build()
    from sksundae import _cy_common

    assert got.version_text == _cy_common.SUNDIALS_VERSION
    assert got.index_type == index_type_name(_cy_common.SUNDIALS_INT_TYPE)
    attrs = direct.build_attributes()
    assert attrs["sundials_version"] == got.version_text
    assert attrs["sundials_precision"] == "double"
    assert "sundials_direct_unavailable" not in attrs
    assert attrs["sundials_tested"] == int(got.tested)


def test_the_names_of_index_types_and_precisions():
    assert index_type_name("int") == index_type_name("int32_t") == "int32"
    assert index_type_name("int64_t") == index_type_name("long long int") == "int64"
    assert index_type_name("short") == "short"
    assert precision_name("double") == "double"
    assert precision_name("float") == "single"
    assert precision_name("long double") == "extended"


@pytest.mark.parametrize(
    ("build", "found"),
    [
        (SundialsBuild((6, 6, 2), "", "int32", "double"), "SUNDIALS 6.6.2"),
        (SundialsBuild((8, 0, 0), "dev", "int64", "double"), "SUNDIALS 8.0.0-dev"),
        (SundialsBuild((7, 9, 0), "", "int32", "single"), "single precision"),
        (SundialsBuild((7, 9, 0), "", "int16", "double"), "int16 index"),
    ],
)
def test_a_sundials_this_code_cannot_drive_raises_naming_it(build, found):
    """Another major version, precision or index type: the error names what was found
    and what is supported."""
    with pytest.raises(SundialsVersionError, match=found) as err:
        build.check()
    assert "supports SUNDIALS 7.x in double precision" in str(err.value)
    assert "tested: 7.9" in str(err.value)


def test_an_untested_sundials_warns_that_the_fast_paths_are_off():
    """SUNDIALS 7.3 or a 64-bit index: drivable, not tested, so a warning says the
    public interfaces only run; the tested build is silent."""
    for build in (
        SundialsBuild((7, 3, 0), "", "int32", "double"),
        SundialsBuild((7, 9, 0), "", "int64", "double"),
    ):
        assert not build.tested
        with pytest.warns(SundialsVersionWarning, match="public interfaces only"):
            build.check()
    tested = SundialsBuild((7, 9, 0), "", "int32", "double")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tested.check()
    assert tested.tested == (os.uname().sysname == "Linux")


@pytest.mark.skipif(not direct.available(), reason="the direct backend needs SUNDIALS")
def test_on_an_untested_sundials_the_fast_paths_are_still_checked(monkeypatch):
    """With a build that was not tested, every fast path goes through SUNDIALS' public
    interfaces (hertzode's N_Vector and nonlinear solver, CVodeWFtolerances), so each is
    still checked against SUNDIALS and taken if its check passes."""
    untested = SundialsBuild((7, 3, 0), "", "int32", "double")
    monkeypatch.setattr(sundials, "build", lambda: untested)
    assert not sundials.tested_build()
    for check in (
        checks.fused_prediction_ok,
        checks.fused_scale_add_ok,
        checks.fast_scale_ok,
        checks.fast_norm_ok,
        checks.fast_error_weights_ok,
        checks.fused_fixed_point_ok,
        solver.local_interp_ok,
    ):
        assert check.__wrapped__(), check.__name__


def test_an_unavailable_backend_says_why_once(monkeypatch):
    """If the direct backend does not load, asking for it warns (a DirectBackendWarning
    naming the reason) and the reason is there to record in a result."""
    monkeypatch.setattr(sundials, "_status", lambda: "OSError: libsundials_core not found")
    with pytest.warns(sundials.DirectBackendWarning, match="libsundials_core not found"):
        assert not sundials.available.__wrapped__()
    assert sundials.unavailable_reason() == "OSError: libsundials_core not found"
    assert "not found" in sundials.build_attributes()["sundials_direct_unavailable"]
