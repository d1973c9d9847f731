"""``hertzode paper --quick``: runs in-process, writes the tables with their variables."""

from __future__ import annotations

import os
import stat
import time

import numpy as np
import pytest
import xarray as xr

from cf_checks import float_attributes_without_units
from hertzode.cli import main
from hertzode.model import TAU0_CONSTANT
from hertzode.studies.paper import QUICK


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "study"
    # CPU time of this process (the study runs in it, in one thread): other processes
    # competing for the cores do not stretch it as they stretch the wall clock
    start = time.process_time()
    rc = main(["paper", "--output", str(out), "--quick", "--quiet"])
    return rc, out, time.process_time() - start


def _open(path):
    with xr.open_dataset(path, engine="netcdf4", decode_times=False) as ds:
        return ds.load()


def _has_metadata(ds):
    for name in ds.variables:
        assert {"units", "long_name"} <= set(ds[name].attrs), name
    assert float_attributes_without_units(ds.attrs) == []


def test_quick_runs_in_time(quick_run):
    rc, out, seconds = quick_run
    assert rc == 0
    assert seconds < 30, f"{seconds:.1f} s of CPU"  # the CI budget (measured ~6 s)
    for name in ("first_maximum.nc", "light_impurity.nc", "heavy_impurity.nc", "tables.md"):
        assert (out / name).is_file(), name
    assert not list(out.rglob(".*.part"))  # atomic writes leave no temporaries
    # figures of the study (matplotlib is in the test extra)
    for name in ("first_maximum", "light_impurity", "heavy_impurity"):
        png = out / "figures" / f"{name}.png"
        assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name


def test_first_maximum_table(quick_run):
    _, out, _ = quick_run
    ds = _open(out / "first_maximum.nc")
    _has_metadata(ds)
    assert ds["n_max_simulated"].dims == ("stiffness_ratio",)
    assert ds["n_max_theory"].dims == ("stiffness_ratio",)
    assert ds["F_A"].dims == ("stiffness_ratio", "n_grains")
    np.testing.assert_allclose(ds["stiffness_ratio"].values, QUICK.stiffness_ratios)
    assert ds["n_grains"].values.tolist() == list(QUICK.lengths)
    assert np.isfinite(ds["F_A"].values).all()
    # k0/kg = 1: F_A settles from N = 3 on (measured; F_A(2) differs by 3e-6)
    assert int(ds["n_max_simulated"].sel(stiffness_ratio=1.0)) == 3
    # softer walls need longer chains
    assert np.all(np.diff(ds["n_max_simulated"].values) <= 0)
    # tau_0: N = 1 is exact against Eq. (2) with the exact constant (1e-10, event times)
    np.testing.assert_allclose(ds["tau0_simulated"], ds["tau0_exact"], rtol=1e-10)
    np.testing.assert_allclose(ds["tau0_paper"] / ds["tau0_exact"], 1.47 / TAU0_CONSTANT)
    assert set(ds["wall_class"].values.tolist()) <= {1, 2}


def test_impurity_tables(quick_run):
    _, out, _ = quick_run
    for kind, ratios in (("light", QUICK.light_ratios), ("heavy", QUICK.heavy_ratios)):
        ds = _open(out / f"{kind}_impurity.nc")
        _has_metadata(ds)
        for var in ("F_A", "F_B", "t_B", "restitution"):
            assert ds[f"{var}_mass_ratio"].dims == ("mass_ratio",)
            assert ds[f"{var}_position"].dims == ("position",)
        np.testing.assert_allclose(ds["mass_ratio"].values, ratios)
        assert ds["position"].values.tolist() == list(QUICK.positions)
        fb = ds["F_B_mass_ratio"]
        assert np.isnan(float(fb.sel(mass_ratio=1.0)))  # no impurity, no F_B
        assert np.all(np.isfinite(fb.where(ds["mass_ratio"] != 1.0, drop=True)))
        assert np.all(np.isfinite(ds["F_B_position"].values))


def test_markdown_and_overwrite(quick_run):
    _, out, _ = quick_run
    text = (out / "tables.md").read_text(encoding="utf-8")
    assert "### F_A (N) against the chain length N" in text
    assert "n_max Eq. (7)" in text and "n_max simulated" in text
    assert "### Light impurity" in text and "### Heavy impurity" in text
    # a second run into the same folder refuses without --overwrite (exit 2)
    assert main(["paper", "--output", str(out), "--quick", "--quiet"]) == 2


def test_files_follow_the_umask(quick_run):
    """Tables, markdown and figures get 0o666 & ~umask, like the run archives."""
    _, out, _ = quick_run
    umask = os.umask(0)
    os.umask(umask)
    files = [p for p in out.rglob("*") if p.is_file()]
    assert len(files) >= 7
    assert {p.name: stat.S_IMODE(p.stat().st_mode) for p in files} == {
        p.name: 0o666 & ~umask for p in files
    }


def test_damped_table(quick_run):
    """F_A and the centre-of-mass restitution against N with viscoelastic damping:
    undamped, one grain rebounds with e = 1 (to 1e-9) and nothing is dissipated, and
    more damping lowers F_A and the restitution and dissipates more, at every N."""
    _, out, _ = quick_run
    ds = _open(out / "damped.nc")
    _has_metadata(ds)
    assert ds["F_A"].dims == ("damping_coefficient", "n_grains")
    np.testing.assert_array_equal(ds["n_grains"].values, QUICK.damped_lengths)
    c = ds["damping_coefficient"].values
    assert c[0] == 0.0 and np.all(np.diff(c) > 0)
    assert abs(ds["restitution"].sel(n_grains=1).values[0] - 1.0) <= 1e-9
    assert np.all(ds["dissipated_share"].values[0] == 0.0)
    for name in ("F_A", "restitution"):
        assert np.all(np.diff(ds[name].values, axis=0) < 0), name
    assert np.all(np.diff(ds["dissipated_share"].values, axis=0) > 0)
    assert ((ds["restitution"] > 0) & (ds["restitution"] <= 1 + 1e-9)).all()
    png = out / "figures" / "damped.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "With viscoelastic damping" in (out / "tables.md").read_text(encoding="utf-8")
