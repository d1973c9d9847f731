"""Figures of results, comparison reports and the paper's tables (matplotlib, optional).

Every function takes a Dataset and returns a new :class:`matplotlib.figure.Figure` on an
Agg canvas, with constrained layout; nothing touches pyplot's global state, so figures
are garbage-collected like any object and never pop up.  matplotlib is imported inside
the functions: install it with ``pip install "hertzode[plot]"``.

=============================  ==========================================================
function                       what it draws
=============================  ==========================================================
:func:`wall_force_figure`      wall force against time, every maximum (event table)
                               marked, F_A and F_B labelled, openings of grain 1 marked
:func:`spacetime_figure`       contact force against contact index and time, with the
                               contact openings on top
:func:`velocity_figure`        velocities of a few grains against time, and the final
                               velocity profile along the chain
:func:`comparison_figure`      wall-force error against time, event-time errors
                               (a :func:`hertzode.studies.verify.compare` report)
:func:`convergence_figure`     errors against the Verlet step, log-log, fitted slopes
                               (a :func:`hertzode.studies.verify.convergence` report)
:func:`first_maximum_figure`   F_A against N per wall stiffness, n_max marked
                               (``first_maximum.nc`` of :func:`hertzode.studies.paper.run_paper`)
:func:`impurity_figure`        F_A and F_B against the impurity's mass and position
                               (``light_impurity.nc``, ``heavy_impurity.nc``)
=============================  ==========================================================

:func:`dataset_kind` tells which of these a Dataset is, :func:`figures_for` makes all
figures that fit it, and :func:`save_figures` writes them (``hertzode plot``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from ..integrate.events import OPEN
from ..io.dataset import REQUIRED
from . import analysis as an
from .verify import ERROR_METRICS

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = [
    "FORMATS",
    "comparison_figure",
    "convergence_figure",
    "dataset_kind",
    "default_grains",
    "figures_for",
    "first_maximum_figure",
    "impurity_figure",
    "save_figures",
    "spacetime_figure",
    "sweep_figure",
    "velocity_figure",
    "wall_force_figure",
]

#: File formats :func:`save_figures` writes.
FORMATS = ("png", "svg")

#: Short legend names of the :data:`hertzode.studies.verify.ERROR_METRICS` errors.
_METRIC_LABELS = {
    "largest_final_velocity_error": "final velocity / $v_0$",
    "largest_wall_force_error_relative": "wall force / peak wall force",
    "largest_wall_maximum_time_error": "wall-maximum time / $T$",
    "largest_wall_maximum_force_error": "wall-maximum size / peak wall force",
    "largest_contact_event_time_error": "opening/closing time / $T$",
}

_SIZE = (7.0, 4.2)


# ------------------------------------------------------------------ helpers
def _figure(size: tuple[float, float] = _SIZE) -> Figure:
    """A new Figure on an Agg canvas with constrained layout (no pyplot)."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as err:  # pragma: no cover - depends on the installation
        raise ImportError(
            'hertzode.studies.plot needs matplotlib: pip install "hertzode[plot]"'
        ) from err
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _time_unit(t_max: float) -> tuple[float, str]:
    """Factor and unit name that make times up to ``t_max`` seconds readable."""
    if not (math.isfinite(t_max) and t_max > 0):
        return 1.0, "s"
    for factor, unit in ((1e9, "ns"), (1e6, "µs"), (1e3, "ms")):
        if t_max * factor <= 5e3:
            return factor, unit
    return 1.0, "s"


def _run_span(ds: xr.Dataset) -> float:
    """The largest time of a result: last sample, last event or end time, s."""
    vals = [float(ds.attrs.get("end_time", 0.0))]
    if ds.sizes.get("time", 0):
        vals.append(float(ds["time"].values[-1]))
    if ds.sizes.get("event", 0):
        vals.append(float(np.max(ds["event_time"].values)))
    finite = [v for v in vals if math.isfinite(v)]
    return max(finite) if finite else 0.0


def _title(ds: xr.Dataset, fallback: str) -> str:
    """The Dataset's title, wrapped to two lines of at most 90 characters."""
    import textwrap

    title = str(ds.attrs.get("title", fallback)).removeprefix("hertzode ")
    return "\n".join(textwrap.wrap(title, 90, max_lines=2, placeholder=" ...")) or fallback


def _require_result(ds: xr.Dataset, what: str, needs: Iterable[str] = ()) -> None:
    missing = [v for v in (*REQUIRED, *needs) if v not in ds.variables]
    if missing:
        raise ValueError(
            f"{what} needs a hertzode result; the dataset lacks the variables {missing}"
        )


def _require_samples(ds: xr.Dataset, what: str) -> None:
    if ds.sizes.get("time", 0) < 2:
        raise ValueError(
            f"{what} needs sampled data, but the result has {ds.sizes.get('time', 0)} "
            "sample(s); run the case with [output] samples = 2000 (for example)"
        )


# ------------------------------------------------------------------ kinds
def dataset_kind(ds: xr.Dataset) -> str:
    """Which kind of hertzode Dataset ``ds`` is, from its variables.

    Parameters
    ----------
    ds : xarray.Dataset

    Returns
    -------
    str
        ``"result"`` (a run, :mod:`hertzode.io.dataset` layout), ``"convergence"``
        (:func:`hertzode.studies.verify.convergence`: errors on a ``dt`` dimension),
        ``"comparison"`` (:func:`hertzode.studies.verify.compare`), ``"first_maximum"``
        (F_A on ``stiffness_ratio`` x ``n_grains`` with ``n_max_simulated``) or
        ``"impurity"`` (F_A and F_B on ``mass_ratio`` and ``position``), ``"sweep"`` (a
        sweep summary with the axes ``grains.count`` and ``wall.stiffness``).

    Raises
    ------
    ValueError
        If ``ds`` is none of these.
    """
    names = set(map(str, ds.variables))
    if set(REQUIRED) <= names:
        return "result"
    metrics = [m for m in ERROR_METRICS if m in names]
    if metrics and "dt" in ds.dims and all(ds[m].dims == ("dt",) for m in metrics):
        return "convergence"
    if metrics and all(ds[m].ndim == 0 for m in metrics):
        return "comparison"
    if (
        "F_A" in names
        and ds["F_A"].dims == ("stiffness_ratio", "n_grains")
        and "n_max_simulated" in names
    ):
        return "first_maximum"
    if {"F_A_mass_ratio", "F_B_mass_ratio"} <= names or {"F_A_position", "F_B_position"} <= names:
        return "impurity"
    if "F_A" in names and {"grains.count", "wall.stiffness"} <= set(map(str, ds.dims)):
        return "sweep"
    shown = sorted(names)
    if len(shown) > 8:
        shown = [*shown[:8], "..."]
    raise ValueError(
        "not a hertzode result, comparison/convergence report or paper table: it has the "
        f"variables {shown}; a result has at least {list(REQUIRED)}, a convergence report "
        f"{list(ERROR_METRICS)[:1]} on a `dt` dimension, a paper table `F_A` on "
        "(stiffness_ratio, n_grains) or `F_A_mass_ratio`"
    )


def default_grains(n: int) -> list[int]:
    """The grains :func:`velocity_figure` shows by default: 1, 2, N // 2 and N."""
    return sorted({g for g in (1, 2, n // 2, n) if 1 <= g <= n})


# ------------------------------------------------------------------ results
def wall_force_figure(ds: xr.Dataset) -> Figure:
    """The wall force against time with its maxima, F_A, F_B and grain 1's openings.

    The curve is the sampled ``wall_force``; the maxima (line with gid
    ``"wall-maxima"``, one marker per maximum) and the openings come from the event
    table, so they are exact even between samples.  F_A and F_B are those of
    :func:`hertzode.studies.analysis.collision_forces` (F_B only for a chain with an impurity).
    Vertical lines mark when grain 1 leaves the wall (contact 0 opens, gid
    ``"wall-openings"``) and when it separates from grain 2 (contact 1 opens, gid
    ``"grain-openings"``).

    Parameters
    ----------
    ds : xarray.Dataset
        A hertzode result; without samples only the maxima are drawn.

    Returns
    -------
    matplotlib.figure.Figure
    """
    _require_result(ds, "the wall-force figure", ("event_contact", "event_force"))
    factor, unit = _time_unit(_run_span(ds))
    fig = _figure()
    ax = fig.add_subplot()
    if ds.sizes.get("time", 0):
        ax.plot(
            ds["time"].values * factor,
            ds["wall_force"].values,
            color="C0",
            lw=1.2,
            label="wall force (samples)",
            gid="wall-force",
        )
    maxima = an.wall_maxima(ds)
    ax.plot(
        maxima.time * factor,
        maxima.force,
        ls="none",
        marker="o",
        ms=5,
        mfc="white",
        mec="C3",
        mew=1.3,
        label=f"maxima ({maxima.time.size}, from events)",
        gid="wall-maxima",
    )
    forces = an.collision_forces(ds)
    top = float(np.nanmax([*maxima.force, *np.atleast_1d(ds["wall_force"].values), 0.0]))
    for key, tkey, marker in (("F_A", "t_A", "o"), ("F_B", "t_B", "s")):
        f, t = forces[key], forces[tkey]
        if not math.isfinite(f):
            continue
        name = f"$F_{key[-1]}$"
        ax.plot(
            [t * factor],
            [f],
            ls="none",
            marker=marker,
            ms=7,
            color="C3",
            label=f"{name} = {f:.4g} N at $t$ = {t * factor:.4g} {unit}",
            gid=f"point-{key}",
            zorder=3,
        )
        ax.annotate(
            name,
            xy=(t * factor, f),
            xytext=(0, 7),
            textcoords="offset points",
            ha="center",
            va="bottom",
            fontsize=11,
            color="C3",
            gid=f"label-{key}",
        )
    t_ev, c_ev, k_ev = (
        np.asarray(ds[v].values) for v in ("event_time", "event_contact", "event_kind")
    )
    for contact, style, label, gid in (
        (0, "--", "grain 1 leaves the wall", "wall-openings"),
        (1, ":", "grain 1 leaves grain 2", "grain-openings"),
    ):
        times = np.sort(t_ev[(k_ev == OPEN) & (c_ev == contact)])
        for i, t in enumerate(times):
            ax.axvline(
                t * factor,
                ls=style,
                lw=1.0,
                color="0.35" if contact == 0 else "C2",
                label=label if i == 0 else None,
                gid=gid,
            )
    ax.set_xlabel(f"time $t$ ({unit})")
    ax.set_ylabel("wall force $F_w$ (N)")
    ax.set_ylim(bottom=min(0.0, ax.get_ylim()[0]), top=1.2 * top if top > 0 else None)
    ax.set_xlim(left=0.0)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8.5, framealpha=0.9)
    ax.set_title(_title(ds, "hertzode run"), fontsize=10)
    return fig


def spacetime_figure(ds: xr.Dataset) -> Figure:
    """Contact forces on a contact index x time map, with every contact opening on top.

    Colour is the sampled ``force`` (time, contact) on a square-root colour scale, so the
    weak reflected waves stay visible beside the strong ones; the openings (events of
    kind 2) are drawn as a scatter (gid ``"openings"``).

    Parameters
    ----------
    ds : xarray.Dataset
        A sampled hertzode result.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        If the result has fewer than two samples.
    """
    from matplotlib.colors import PowerNorm

    _require_result(ds, "the space-time figure", ("force", "event_contact"))
    _require_samples(ds, "the space-time figure")
    factor, unit = _time_unit(_run_span(ds))
    t = ds["time"].values * factor
    force = np.asarray(ds["force"].transpose("contact", "time").values)
    contacts = np.asarray(ds["contact"].values)
    fig = _figure((7.0, 4.6))
    ax = fig.add_subplot()
    vmax = float(np.nanmax(force)) if np.isfinite(force).any() else 1.0
    mesh = ax.pcolormesh(
        t,
        contacts,
        force,
        shading="nearest",
        cmap="inferno",
        norm=PowerNorm(0.5, vmin=0.0, vmax=vmax if vmax > 0 else 1.0),
        rasterized=True,
    )
    bar = fig.colorbar(mesh, ax=ax, pad=0.01)
    bar.set_label("contact force $F$ (N)")
    kinds = ds["event_kind"].values
    sel = kinds == OPEN
    ax.scatter(
        ds["event_time"].values[sel] * factor,
        ds["event_contact"].values[sel],
        s=14,
        marker="x",
        color="#4fd1ff",
        linewidths=1.0,
        label=f"contact opens ({int(sel.sum())})",
        gid="openings",
        zorder=3,
    )
    ax.set_xlim(t[0], max(t[-1], float(np.max(ds["event_time"].values[sel], initial=0.0)) * factor))
    ax.set_ylim(contacts[0] - 0.5, contacts[-1] + 0.5)
    ax.set_xlabel(f"time $t$ ({unit})")
    ax.set_ylabel("contact $j$ (0 = wall, $j$ = grains $j$, $j$+1)")
    if contacts.size <= 40:
        from matplotlib.ticker import MaxNLocator

        ax.yaxis.set_major_locator(MaxNLocator(nbins=min(contacts.size, 11), integer=True))
    ax.legend(loc="upper right", fontsize=8.5, facecolor="0.15", labelcolor="white")
    ax.set_title(_title(ds, "hertzode run"), fontsize=10)
    return fig


def velocity_figure(ds: xr.Dataset, grains: Sequence[int] | None = None) -> Figure:
    """Velocities of a few grains against time, and the final velocity along the chain.

    Parameters
    ----------
    ds : xarray.Dataset
        A hertzode result (the left panel needs samples; the right one does not).
    grains : sequence of int, optional
        Grain numbers (1 = at the wall) of the left panel; default
        :func:`default_grains` (1, 2, N // 2, N).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        If a grain is not in 1..N.
    """
    _require_result(ds, "the velocity figure")
    n = int(ds["final_velocity"].size)
    chosen = default_grains(n) if grains is None else [int(g) for g in grains]
    bad = [g for g in chosen if not 1 <= g <= n]
    if bad or not chosen:
        raise ValueError(f"`grains` must be grain numbers within 1..{n}, got {list(grains or [])}")
    fig = _figure((8.0, 3.9))
    left, right = fig.subplots(1, 2, width_ratios=(1.6, 1.0))
    factor, unit = _time_unit(_run_span(ds))
    if ds.sizes.get("time", 0) >= 2:
        t = ds["time"].values * factor
        v = ds["velocity"].transpose("time", "grain").values
        for i, g in enumerate(chosen):
            left.plot(t, v[:, g - 1], lw=1.2, color=f"C{i % 10}", label=f"grain {g}")
        left.legend(fontsize=8.5, loc="best")
    else:
        left.text(0.5, 0.5, "no samples", transform=left.transAxes, ha="center", va="center")
    left.axhline(0.0, color="0.5", lw=0.6)
    left.set_xlabel(f"time $t$ ({unit})")
    left.set_ylabel("velocity $v$ (m/s, > 0 away from the wall)")
    left.grid(alpha=0.3)
    grain = np.asarray(ds["grain"].values) if "grain" in ds.coords else np.arange(1, n + 1)
    final = ds["final_velocity"].values
    right.plot(grain, final, "o-", ms=4, lw=1.0, color="C0", label="final", gid="final-velocity")
    try:
        v_init = an.initial_velocity(ds)
    except ValueError:
        v_init = None
    if v_init is not None:
        right.plot(grain, v_init, ls="--", lw=1.0, color="0.5", label="initial")
    if "mass" in ds.variables:
        imp = an.impurities(ds)
        if imp.size:
            right.plot(
                imp,
                final[imp - 1],
                ls="none",
                marker="s",
                ms=8,
                mfc="none",
                mec="C3",
                label="impurity",
            )
    right.axhline(0.0, color="0.5", lw=0.6)
    right.set_xlabel("grain $i$ (1 = at the wall)")
    right.set_ylabel("final velocity $v_i$ (m/s)")
    if n <= 30:
        from matplotlib.ticker import MaxNLocator

        right.xaxis.set_major_locator(MaxNLocator(nbins=min(n, 10), integer=True))
    right.grid(alpha=0.3)
    right.legend(fontsize=8.5, loc="best")
    fig.suptitle(_title(ds, "hertzode run"), fontsize=10)
    return fig


# ------------------------------------------------------------------ reports
def convergence_figure(report: xr.Dataset) -> Figure:
    """Errors against the Verlet step on log-log axes, each with its fitted slope.

    Every error of :data:`hertzode.studies.verify.ERROR_METRICS` in the report is drawn against
    ``dt`` with its least-squares line; the legend gives the slope (the report's
    ``observed_order_*``, or a fit if the report lacks it).

    Parameters
    ----------
    report : xarray.Dataset
        A :func:`hertzode.studies.verify.convergence` report (errors on a ``dt`` dimension).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if dataset_kind(report) != "convergence":
        raise ValueError("the convergence figure needs a report with errors on a `dt` dimension")
    dt = np.asarray(report["dt"].values, dtype=np.float64)
    fig = _figure((6.4, 4.6))
    ax = fig.add_subplot()
    drawn = 0
    for i, (name, order_name) in enumerate(ERROR_METRICS.items()):
        if name not in report.variables:
            continue
        err = np.asarray(report[name].values, dtype=np.float64)
        ok = np.isfinite(err) & (err > 0)
        if ok.sum() == 0:
            continue
        color = f"C{i}"
        slope = math.nan
        if ok.sum() >= 2:
            coef = np.polyfit(np.log(dt[ok]), np.log(err[ok]), 1)
            slope = float(report[order_name]) if order_name in report.variables else coef[0]
            fit_dt = np.geomspace(dt[ok].min(), dt[ok].max(), 20)
            fit = np.exp(np.polyval(coef, np.log(fit_dt)))
            ax.plot(fit_dt, fit, ls="--", lw=0.9, color=color, alpha=0.7)
        text = f"slope {slope:.2f}" if math.isfinite(slope) else "slope -"
        ax.plot(
            dt[ok],
            err[ok],
            marker="o",
            ls="none",
            color=color,
            label=f"{_METRIC_LABELS.get(name, name)}: {text}",
            gid=f"error-{name}",
        )
        drawn += 1
    if drawn == 0:
        ax.text(0.5, 0.5, "no positive errors", transform=ax.transAxes, ha="center")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"Verlet step $\Delta t$ (s)")
    ax.set_ylabel("largest error (dimensionless, relative)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(
        fontsize=8.5, loc="lower right", title="error (fitted log-log slope)", title_fontsize=8.5
    )
    ax.set_title(_title(report, "Verlet convergence"), fontsize=10)
    return fig


def comparison_figure(report: xr.Dataset) -> Figure:
    """Wall-force error against time and opening/closing time errors of a comparison.

    Parameters
    ----------
    report : xarray.Dataset
        A :func:`hertzode.studies.verify.compare` report.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if dataset_kind(report) != "comparison":
        raise ValueError("the comparison figure needs a hertzode.studies.verify.compare report")
    t_all = []
    if "time" in report.variables and report.sizes.get("time", 0):
        t_all.append(float(np.max(report["time"].values)))
    if "contact_event_reference_time" in report.variables and report.sizes.get("contact_event"):
        t_all.append(float(np.max(report["contact_event_reference_time"].values)))
    factor, unit = _time_unit(max(t_all) if t_all else 0.0)
    fig = _figure((8.0, 3.9))
    left, right = fig.subplots(1, 2)
    if "wall_force_error" in report.variables and report.sizes.get("time", 0):
        left.plot(report["time"].values * factor, report["wall_force_error"].values, lw=1.0)
    left.set_xlabel(f"time $t$ ({unit})")
    left.set_ylabel(r"wall-force error $\Delta F_w$ (N)")
    left.grid(alpha=0.3)
    if report.sizes.get("contact_event", 0):
        kind = report["contact_event_kind"].values
        tr = report["contact_event_reference_time"].values * factor
        err = np.abs(report["contact_event_time_error"].values)
        for k, name, marker in ((1, "closings", "^"), (2, "openings", "v")):
            sel = (kind == k) & (err > 0)
            right.plot(tr[sel], err[sel], ls="none", marker=marker, ms=4, label=name)
        if np.any(err > 0):
            right.set_yscale("log")
            right.legend(fontsize=8.5)
    right.set_xlabel(f"reference event time ({unit})")
    right.set_ylabel(r"|event time error| (s)")
    right.grid(alpha=0.3, which="both")
    other = report.attrs.get("other_method", "other")
    ref = report.attrs.get("reference_method", "reference")
    fig.suptitle(f"{other} against {ref}", fontsize=10)
    return fig


# ------------------------------------------------------------------ paper tables
def first_maximum_figure(summary: xr.Dataset) -> Figure:
    """F_A against the chain length for each wall stiffness, with n_max marked.

    Left: F_A(N) per k0/kg, the long-chain F_A dotted, n_max simulated as a star (gid
    ``"n-max-simulated"``, one point per finite ``n_max_simulated``) and Eq. (7) as a
    diamond (gid ``"n-max-theory"``).  Right: |F_A(N) - F_A,ref| / F_A,ref on a log scale
    with the tolerance that defines n_max: n_max is where each curve drops below it for
    good.

    Parameters
    ----------
    summary : xarray.Dataset
        ``first_maximum.nc`` of :func:`hertzode.studies.paper.run_paper` (or
        :func:`hertzode.studies.paper.first_maximum_study`).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if dataset_kind(summary) != "first_maximum":
        raise ValueError(
            "the first-maximum figure needs `F_A` on (stiffness_ratio, n_grains) and "
            "`n_max_simulated` (first_maximum.nc of hertzode paper)"
        )
    ratios = np.asarray(summary["stiffness_ratio"].values, dtype=np.float64)
    lengths = np.asarray(summary["n_grains"].values, dtype=np.float64)
    fa = np.asarray(summary["F_A"].transpose("stiffness_ratio", "n_grains").values)
    n_sim = np.asarray(summary["n_max_simulated"].values, dtype=np.float64)
    n_th = (
        np.asarray(summary["n_max_theory"].values, dtype=np.float64)
        if "n_max_theory" in summary.variables
        else np.full(ratios.size, np.nan)
    )
    limit = (
        np.asarray(summary["F_A_limit"].values, dtype=np.float64)
        if "F_A_limit" in summary.variables
        else fa[:, -1]
    )
    rtol = float(summary.attrs.get("n_max_rtol", 1e-6))
    fig = _figure((10.0, 4.3))
    left, right = fig.subplots(1, 2)
    sx, sy, tx, ty = [], [], [], []
    for r, ratio in enumerate(ratios):
        color = f"C{r % 10}"
        left.plot(lengths, fa[r], "o-", ms=3.5, lw=1.1, color=color, label=f"{ratio:.3g}")
        left.axhline(limit[r], ls=":", lw=0.8, color=color)
        rel = np.abs(fa[r] - limit[r]) / abs(limit[r])
        right.plot(lengths, np.maximum(rel, 1e-16), "o-", ms=3.5, lw=1.1, color=color)
        if math.isfinite(n_sim[r]):
            sx.append(n_sim[r])
            sy.append(limit[r])
        if math.isfinite(n_th[r]):
            tx.append(n_th[r])
            ty.append(limit[r])
    left.plot(
        sx,
        sy,
        ls="none",
        marker="*",
        ms=12,
        mfc="gold",
        mec="k",
        mew=0.7,
        zorder=4,
        label="$n_{max}$ simulated",
        gid="n-max-simulated",
    )
    left.plot(
        tx,
        ty,
        ls="none",
        marker="D",
        ms=6,
        mfc="none",
        mec="k",
        mew=1.0,
        zorder=4,
        label="$n_{max}$ Eq. (7)",
        gid="n-max-theory",
    )
    right.axhline(rtol, color="k", ls="--", lw=0.9, label=f"tolerance of $n_{{max}}$: {rtol:g}")
    colors = [f"C{r % 10}" for r in range(ratios.size) if math.isfinite(n_sim[r])]
    for i, (x, color) in enumerate(zip(sx, colors, strict=True)):
        right.plot(
            [x],
            [rtol],
            ls="none",
            marker="*",
            ms=12,
            mfc=color,
            mec="k",
            mew=0.7,
            zorder=4,
            label="$n_{max}$ simulated" if i == 0 else None,
        )
    for ax in (left, right):
        ax.set_xlabel("chain length $N$ (grains)")
        ax.grid(alpha=0.3, which="both")
        span = max(lengths.max(), *(sx or [1.0]), *(tx or [1.0])) / max(lengths.min(), 1.0)
        if span > 30:
            from matplotlib.ticker import LogLocator, NullFormatter, StrMethodFormatter

            ax.set_xscale("log")
            ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            ax.xaxis.set_major_formatter(StrMethodFormatter("{x:g}"))
            ax.xaxis.set_minor_formatter(NullFormatter())
    left.set_ylabel("first wall-force maximum $F_A$ (N)")
    if np.nanmax(fa) / max(np.nanmin(fa), 1e-300) > 20:
        from matplotlib.ticker import LogLocator, NullFormatter, StrMethodFormatter

        left.set_yscale("log")
        left.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        left.yaxis.set_major_formatter(StrMethodFormatter("{x:g}"))
        left.yaxis.set_minor_formatter(NullFormatter())
    right.set_yscale("log")
    right.set_ylabel(r"$|F_A(N) - F_{A,\mathrm{ref}}|\ /\ F_{A,\mathrm{ref}}$ (1)")
    handles, labels = left.get_legend_handles_labels()
    extra = [
        (h, t)
        for h, t in zip(*right.get_legend_handles_labels(), strict=True)
        if t.startswith("tolerance")
    ]
    fig.legend(
        [*handles, *(h for h, _ in extra)],
        [*labels, *(t for _, t in extra)],
        loc="outside right upper",
        fontsize=8,
        title="$k_0/k_g$",
        title_fontsize=8,
    )
    fig.suptitle(_title(summary, "first wall-force maximum and n_max"), fontsize=10)
    return fig


def impurity_figure(summary: xr.Dataset) -> Figure:
    """F_A and F_B against the impurity's mass ratio and against its position.

    Parameters
    ----------
    summary : xarray.Dataset
        ``light_impurity.nc`` or ``heavy_impurity.nc`` of :func:`hertzode.studies.paper.run_paper`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if dataset_kind(summary) != "impurity":
        raise ValueError("the impurity figure needs an impurity table of hertzode paper")
    fig = _figure((8.5, 3.9))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, dim, xlabel in (
        (axes[0], "mass_ratio", "impurity mass ratio $m_1/m$ (1)"),
        (axes[1], "position", "impurity position (grain, 1 = at the wall)"),
    ):
        if f"F_A_{dim}" in summary.variables:
            x = summary[dim].values
            ax.plot(x, summary[f"F_A_{dim}"].values, "o-", ms=4, label="$F_A$")
            ax.plot(x, summary[f"F_B_{dim}"].values, "s-", ms=4, label="$F_B$")
        if "F_A_mono" in summary.attrs:
            ax.axhline(
                float(summary.attrs["F_A_mono"]),
                color="0.5",
                ls=":",
                lw=0.9,
                label="$F_A$ mono chain",
            )
        ax.set_xlabel(xlabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8.5)
    from matplotlib.ticker import MaxNLocator

    axes[1].xaxis.set_major_locator(MaxNLocator(integer=True))
    axes[0].set_ylabel("wall-force maximum (N)")
    fig.suptitle(_title(summary, "impurity study"), fontsize=10)
    return fig


# ------------------------------------------------------------------ all at once
def figures_for(ds: xr.Dataset, *, grains: Sequence[int] | None = None) -> dict[str, Figure]:
    """Every figure that fits the kind of ``ds`` (see :func:`dataset_kind`).

    Parameters
    ----------
    ds : xarray.Dataset
        A result, a comparison or convergence report, or a paper table.
    grains : sequence of int, optional
        Grains of the velocity figure of a result.

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        By name: ``wall-force``, ``spacetime`` (sampled results only) and ``velocity``
        for a result; ``convergence``; ``comparison``; ``first-maximum``; ``impurity``.

    Raises
    ------
    ValueError
        If ``ds`` is not a hertzode Dataset of a known kind.
    """
    kind = dataset_kind(ds)
    if kind == "result":
        figs = {"wall-force": wall_force_figure(ds)}
        if ds.sizes.get("time", 0) >= 2 and "force" in ds.variables:
            figs["spacetime"] = spacetime_figure(ds)
        figs["velocity"] = velocity_figure(ds, grains)
        return figs
    if grains is not None:
        raise ValueError(f"`grains` applies to a result only, not to a {kind} table")
    return {
        "convergence": lambda: {"convergence": convergence_figure(ds)},
        "comparison": lambda: {"comparison": comparison_figure(ds)},
        "first_maximum": lambda: {"first-maximum": first_maximum_figure(ds)},
        "impurity": lambda: {"impurity": impurity_figure(ds)},
        "sweep": lambda: {"first-maximum": sweep_figure(ds)},
    }[kind]()


def sweep_figure(summary: xr.Dataset) -> Figure:
    """F_A against N for each wall stiffness of a sweep summary, n_max marked.

    The summary of a sweep over ``grains.count`` and ``wall.stiffness``
    (:func:`hertzode.studies.sweep.sweep`) turned into the first-maximum table by
    :func:`hertzode.studies.analysis.first_maximum_from_sweep`, drawn by
    :func:`first_maximum_figure` (Eq. (7)'s n_max is not marked: it needs v_max).
    """
    from .analysis import first_maximum_from_sweep

    return first_maximum_figure(first_maximum_from_sweep(summary))


def save_figures(
    figures: Mapping[str, Figure],
    folder: str | Path,
    *,
    fmt: str = "png",
    prefix: str = "",
    dpi: float = 150,
    overwrite: bool = True,
) -> dict[str, Path]:
    """Write figures as ``folder/{prefix}{name}.{fmt}``.

    Parameters
    ----------
    figures : mapping of str to Figure
        E.g. from :func:`figures_for`.
    folder : str or Path
        Existing folder, or one whose parent exists (then it is created).
    fmt : {"png", "svg"}
    prefix : str
        Put before every name (e.g. ``"mono-"``).
    dpi : float
        Resolution of PNGs.
    overwrite : bool
        Replace existing files (default); if False, raise before writing anything.

    Returns
    -------
    dict of str to Path
        The paths written, by figure name.
    """
    if fmt not in FORMATS:
        raise ValueError(f"`fmt` must be one of {list(FORMATS)}, got {fmt!r}")
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out} is a file, not a folder")
    paths = {name: out / f"{prefix}{name}.{fmt}" for name in figures}
    if not overwrite:
        existing = [str(p) for p in paths.values() if p.exists()]
        if existing:
            raise ValueError(f"{existing} exist; pass --overwrite to replace them")
    from ..io.archive import check_output, write_atomic

    if out.is_dir():  # no folder, device, FIFO or link under a figure's name
        for p in paths.values():
            check_output(p, overwrite=overwrite, probe=False)
    if not out.exists():
        if not out.parent.is_dir():
            raise ValueError(f"cannot create {out}: folder {out.parent} does not exist")
        out.mkdir()
    metadata = {"Software": "hertzode"} if fmt == "png" else {"Creator": "hertzode", "Date": None}
    for name, fig in figures.items():
        write_atomic(
            paths[name],
            lambda tmp, fig=fig: fig.savefig(tmp, format=fmt, dpi=dpi, metadata=metadata),
            overwrite=overwrite,
        )
    return paths
