"""Figures (hertzode.studies.plot) and ``hertzode plot``: checked on the Figure objects
and files."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

pytest.importorskip("matplotlib")

from case_factory import CASES
from hertzode.api import solve_reference, solve_verlet
from hertzode.cli import main
from hertzode.io.archive import write_archive
from hertzode.io.cases import load_case
from hertzode.model.params import OutputOptions
from hertzode.studies import analysis as an
from hertzode.studies import plot
from hertzode.studies.paper import StudyGrid, first_maximum_study, paper_case
from hertzode.studies.verify import ERROR_METRICS, compare, convergence

LIGHT = CASES / "paper" / "light-impurity.toml"

TINY_GRID = StudyGrid(
    stiffness_ratios=(0.1, 1.0),
    lengths=(1, 2, 3, 4),
    max_length=12,
    wave_length=12,
    impurity_length=6,
    impurity_position=2,
    light_ratios=(0.5,),
    heavy_ratios=(2.0,),
    light_ratio=0.5,
    heavy_ratio=2.0,
    positions=(2,),
    archives=False,
)


@pytest.fixture(autouse=True)
def _keep_numpy_errstate():
    # main() calls np.seterr(all="ignore") for the whole process: undo it after each test
    old = np.geterr()
    yield
    np.seterr(**old)


@pytest.fixture(scope="module")
def reference_run() -> xr.Dataset:
    """The light-impurity case (20 grains) with 400 samples: F_A and F_B."""
    case = load_case(LIGHT)
    return solve_reference(case.replace(output=OutputOptions(samples=400)))


@pytest.fixture(scope="module")
def short_case():
    return paper_case(4, output=OutputOptions(samples=300))


@pytest.fixture(scope="module")
def verlet_run(short_case) -> xr.Dataset:
    return solve_verlet(short_case, dt=1e-8)


@pytest.fixture(scope="module")
def convergence_report(short_case) -> xr.Dataset:
    return convergence(short_case, [4e-8, 2e-8, 1e-8])


@pytest.fixture(scope="module")
def compare_report(short_case, verlet_run) -> xr.Dataset:
    return compare(solve_reference(short_case), verlet_run)


@pytest.fixture(scope="module")
def summary() -> xr.Dataset:
    """A first_maximum.nc table of hertzode paper on a tiny grid (one n_max is NaN)."""
    return first_maximum_study(TINY_GRID)


def by_gid(ax, gid: str) -> list:
    return [a for a in (*ax.lines, *ax.collections) if a.get_gid() == gid]


def legend_texts(ax) -> list[str]:
    leg = ax.get_legend()
    return [t.get_text() for t in leg.get_texts()] if leg is not None else []


def wall_events(ds: xr.Dataset, kind: int, contact: int) -> np.ndarray:
    sel = (ds["event_kind"].values == kind) & (ds["event_contact"].values == contact)
    return ds["event_time"].values[sel]


# ------------------------------------------------------------------ kinds
def test_dataset_kind(reference_run, verlet_run, convergence_report, compare_report, summary):
    assert plot.dataset_kind(reference_run) == "result"
    assert plot.dataset_kind(verlet_run) == "result"
    assert plot.dataset_kind(convergence_report) == "convergence"
    assert plot.dataset_kind(compare_report) == "comparison"
    assert plot.dataset_kind(summary) == "first_maximum"
    rand = xr.Dataset({"a": ("x", np.random.default_rng(0).random(5))})
    with pytest.raises(ValueError, match="not a hertzode result"):
        plot.dataset_kind(rand)
    with pytest.raises(ValueError, match="not a hertzode result"):
        plot.figures_for(rand)


def test_default_grains():
    assert plot.default_grains(20) == [1, 2, 10, 20]
    assert plot.default_grains(3) == [1, 2, 3]
    assert plot.default_grains(1) == [1]


# ------------------------------------------------------------------ results
@pytest.mark.parametrize("which", ["reference_run", "verlet_run"])
def test_wall_force_figure(which, request):
    ds = request.getfixturevalue(which)
    fig = plot.wall_force_figure(ds)
    (ax,) = fig.axes
    assert ax.get_xlabel() == "time $t$ (µs)"
    assert ax.get_ylabel() == "wall force $F_w$ (N)"
    (maxima,) = by_gid(ax, "wall-maxima")
    expected = wall_events(ds, 3, 0)
    assert len(maxima.get_xdata()) == expected.size == an.wall_maxima(ds).time.size > 0
    np.testing.assert_allclose(np.sort(maxima.get_xdata()), np.sort(expected) * 1e6)
    texts = [t.get_text() for t in ax.texts]
    forces = an.collision_forces(ds)
    assert "$F_A$" in texts
    assert any(t.startswith(f"$F_A$ = {forces['F_A']:.4g} N") for t in legend_texts(ax))
    if np.isfinite(forces["F_B"]):
        assert "$F_B$" in texts
        assert any(t.startswith(f"$F_B$ = {forces['F_B']:.4g} N") for t in legend_texts(ax))
    else:
        assert "$F_B$" not in texts
    assert len(by_gid(ax, "wall-openings")) == wall_events(ds, 2, 0).size
    assert len(by_gid(ax, "grain-openings")) == wall_events(ds, 2, 1).size


def test_reference_run_has_F_B(reference_run):
    texts = [t.get_text() for t in plot.wall_force_figure(reference_run).axes[0].texts]
    assert texts == ["$F_A$", "$F_B$"]


@pytest.mark.parametrize("which", ["reference_run", "verlet_run"])
def test_spacetime_figure(which, request):
    ds = request.getfixturevalue(which)
    fig = plot.spacetime_figure(ds)
    ax, cbar_ax = fig.axes
    assert ax.get_xlabel() == "time $t$ (µs)"
    assert ax.get_ylabel().startswith("contact $j$ (0 = wall")
    assert cbar_ax.get_ylabel() == "contact force $F$ (N)"
    mesh = next(c for c in ax.collections if c.get_array() is not None and c.get_gid() is None)
    assert mesh.get_array().size == ds.sizes["time"] * ds.sizes["contact"]
    (openings,) = by_gid(ax, "openings")
    n_open = int((ds["event_kind"].values == 2).sum())
    assert len(openings.get_offsets()) == n_open > 0
    np.testing.assert_array_equal(
        np.sort(np.asarray(openings.get_offsets())[:, 1]),
        np.sort(ds["event_contact"].values[ds["event_kind"].values == 2]),
    )


def test_spacetime_needs_samples():
    ds = solve_reference(paper_case(3))  # samples t = 0 only
    with pytest.raises(ValueError, match="needs sampled data"):
        plot.spacetime_figure(ds)
    assert set(plot.figures_for(ds)) == {"wall-force", "velocity"}


@pytest.mark.parametrize("which", ["reference_run", "verlet_run"])
def test_velocity_figure(which, request):
    ds = request.getfixturevalue(which)
    n = ds.sizes["grain"]
    fig = plot.velocity_figure(ds)
    left, right = fig.axes
    assert left.get_xlabel() == "time $t$ (µs)"
    assert left.get_ylabel().startswith("velocity $v$ (m/s")
    assert right.get_xlabel() == "grain $i$ (1 = at the wall)"
    assert right.get_ylabel() == "final velocity $v_i$ (m/s)"
    assert legend_texts(left) == [f"grain {g}" for g in plot.default_grains(n)]
    (final,) = by_gid(right, "final-velocity")
    np.testing.assert_array_equal(final.get_ydata(), ds["final_velocity"].values)
    fig = plot.velocity_figure(ds, grains=[1, n])
    assert legend_texts(fig.axes[0]) == ["grain 1", f"grain {n}"]
    with pytest.raises(ValueError, match="grain numbers within"):
        plot.velocity_figure(ds, grains=[0])


def test_figures_for_result(reference_run):
    figs = plot.figures_for(reference_run, grains=[1, 5])
    assert list(figs) == ["wall-force", "spacetime", "velocity"]
    assert legend_texts(figs["velocity"].axes[0]) == ["grain 1", "grain 5"]


# ------------------------------------------------------------------ reports
def test_convergence_figure(convergence_report):
    fig = plot.convergence_figure(convergence_report)
    (ax,) = fig.axes
    assert ax.get_xscale() == ax.get_yscale() == "log"
    assert ax.get_xlabel() == r"Verlet step $\Delta t$ (s)"
    assert "error" in ax.get_ylabel() and "dimensionless" in ax.get_ylabel()
    labels = legend_texts(ax)
    assert len(labels) == len(ERROR_METRICS)
    for name, order in ERROR_METRICS.items():
        (line,) = by_gid(ax, f"error-{name}")
        np.testing.assert_allclose(line.get_xdata(), convergence_report["dt"].values)
        np.testing.assert_allclose(line.get_ydata(), convergence_report[name].values)
        slope = float(re.search(r"slope (-?\d+\.\d+)", line.get_label()).group(1))
        assert slope == pytest.approx(float(convergence_report[order]), abs=0.005)
        assert slope == pytest.approx(2.0, abs=0.1)  # Verlet is second order
    assert plot.figures_for(convergence_report).keys() == {"convergence"}


def test_comparison_figure(compare_report):
    figs = plot.figures_for(compare_report)
    assert list(figs) == ["comparison"]
    left, right = figs["comparison"].axes
    assert left.get_xlabel() == "time $t$ (µs)"
    assert left.get_ylabel() == r"wall-force error $\Delta F_w$ (N)"
    assert right.get_ylabel() == "|event time error| (s)"


def test_first_maximum_figure(summary):
    fig = plot.first_maximum_figure(summary)
    left, right = fig.axes
    for ax in (left, right):
        assert ax.get_xlabel() == "chain length $N$ (grains)"
    assert left.get_ylabel() == "first wall-force maximum $F_A$ (N)"
    assert right.get_yscale() == "log"
    n_sim = summary["n_max_simulated"].values
    assert np.isnan(n_sim).sum() == 1  # one stiffness did not settle by N = 12
    (sim,) = by_gid(left, "n-max-simulated")
    np.testing.assert_array_equal(sim.get_xdata(), n_sim[np.isfinite(n_sim)])
    (theory,) = by_gid(left, "n-max-theory")
    np.testing.assert_allclose(theory.get_xdata(), summary["n_max_theory"].values)
    # one F_A curve per wall stiffness, labelled by k0/kg
    (legend,) = fig.legends
    texts = [t.get_text() for t in legend.get_texts()]
    assert texts[:2] == [f"{r:.3g}" for r in summary["stiffness_ratio"].values]
    assert "$n_{max}$ simulated" in texts and "$n_{max}$ Eq. (7)" in texts
    assert plot.figures_for(summary).keys() == {"first-maximum"}
    with pytest.raises(ValueError, match="applies to a result only"):
        plot.figures_for(summary, grains=[1])


def test_impurity_figure():
    ds = xr.Dataset(
        {
            "F_A_mass_ratio": ("mass_ratio", [6.9, 6.9]),
            "F_B_mass_ratio": ("mass_ratio", [7.9, 7.5]),
            "F_A_position": ("position", [6.9, 6.9]),
            "F_B_position": ("position", [7.2, 7.5]),
        },
        coords={"mass_ratio": [0.25, 0.5], "position": [2, 5]},
        attrs={"F_A_mono": 6.92},
    )
    assert plot.dataset_kind(ds) == "impurity"
    left, right = plot.impurity_figure(ds).axes
    assert left.get_xlabel().startswith("impurity mass ratio")
    assert left.get_ylabel() == "wall-force maximum (N)"
    assert right.get_xlabel().startswith("impurity position")


def test_no_pyplot_figures_left(reference_run):
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    plot.figures_for(reference_run)
    assert plt.get_fignums() == before


def test_save_figures(tmp_path, verlet_run):
    figs = plot.figures_for(verlet_run)
    paths = plot.save_figures(figs, tmp_path / "f", fmt="svg", prefix="v-")
    assert sorted(p.name for p in paths.values()) == [
        "v-spacetime.svg",
        "v-velocity.svg",
        "v-wall-force.svg",
    ]
    with pytest.raises(ValueError, match="exist"):
        plot.save_figures(figs, tmp_path / "f", fmt="svg", prefix="v-", overwrite=False)
    with pytest.raises(ValueError, match="`fmt`"):
        plot.save_figures(figs, tmp_path, fmt="jpg")


# ------------------------------------------------------------------ CLI
@pytest.fixture(scope="module")
def files(tmp_path_factory, verlet_run, convergence_report, summary) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("inputs")
    run = write_archive(verlet_run, folder / "run.nc")
    conv = folder / "conv.nc"
    convergence_report.to_netcdf(conv)
    first = folder / "first_maximum.nc"
    summary.to_netcdf(first)
    rand = folder / "random.nc"
    xr.Dataset({"a": ("x", np.random.default_rng(1).random(4))}).to_netcdf(rand)
    text = folder / "notes.txt"
    text.write_text("not a netCDF file\n", encoding="utf-8")
    return {"run": run, "conv": conv, "first": first, "random": rand, "text": text}


@pytest.mark.parametrize("fmt", ["png", "svg"])
def test_cli_plot_writes_files(fmt, files, tmp_path, capsys):
    out = tmp_path / "figs"
    for key in ("run", "conv", "first"):
        assert main(["plot", str(files[key]), "--output", str(out), "--format", fmt]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(
        f"{n}.{fmt}"
        for n in (
            "run-wall-force",
            "run-spacetime",
            "run-velocity",
            "conv-convergence",
            "first_maximum-first-maximum",
        )
    )
    head = (out / f"run-wall-force.{fmt}").read_bytes()[:200]
    assert head.startswith(b"\x89PNG") if fmt == "png" else b"<svg" in head or b"<?xml" in head
    assert "written" in capsys.readouterr().out


def test_cli_plot_grains_and_overwrite(files, tmp_path, capsys):
    out = tmp_path / "figs"
    assert main(["plot", str(files["run"]), "-o", str(out), "--grains", "1,3", "-q"]) == 0
    assert main(["plot", str(files["run"]), "-o", str(out), "-q"]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert main(["plot", str(files["run"]), "-o", str(out), "-q", "--overwrite"]) == 0
    assert main(["plot", str(files["run"]), "-o", str(out), "--grains", "x"]) == 2
    assert "--grains" in capsys.readouterr().err
    assert main(["plot", str(files["run"]), "-o", str(out), "--grains", "9", "--overwrite"]) == 2
    assert "within 1..4" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("key", "message"),
    [
        ("random", "not a hertzode result"),
        ("text", "is not a readable netCDF file"),
    ],
)
def test_cli_plot_bad_file(key, message, files, tmp_path, capsys):
    out = tmp_path / "figs"
    assert main(["plot", str(files[key]), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hertzode: error: ") and message in err
    assert not out.exists()


def test_cli_plot_missing_file(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "nope.nc"), "-o", str(tmp_path / "f")]) == 2
    assert "no such file" in capsys.readouterr().err
