"""Figures of comparison and convergence reports (:mod:`hertzode.studies.verify`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from ..verify import ERROR_METRICS
from .canvas import new_figure, time_unit, title
from .kinds import dataset_kind

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

#: Short legend names of the :data:`hertzode.studies.verify.ERROR_METRICS` errors.
_METRIC_LABELS = {
    "largest_final_velocity_error": "final velocity / $v_0$",
    "largest_wall_force_error_relative": "wall force / peak wall force",
    "largest_wall_maximum_time_error": "wall-maximum time / $T$",
    "largest_wall_maximum_force_error": "wall-maximum size / peak wall force",
    "largest_contact_event_time_error": "opening/closing time / $T$",
    "largest_contact_force_error_relative": "contact force / peak contact force",
}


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
    fig = new_figure((6.4, 4.6))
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
    ax.set_title(title(report, "Verlet convergence"), fontsize=10)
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
    factor, unit = time_unit(max(t_all) if t_all else 0.0)
    fig = new_figure((8.0, 3.9))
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
