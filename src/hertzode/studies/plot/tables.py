"""Figures of the paper's tables and of a sweep over chain length and wall stiffness."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from ..analysis import first_maximum_from_sweep
from .canvas import integer_ticks, log_ticks, new_figure, title
from .kinds import dataset_kind

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure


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
    fig = new_figure((10.0, 4.3))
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
            log_ticks(ax, "x")
    left.set_ylabel("first wall-force maximum $F_A$ (N)")
    if np.nanmax(fa) / max(np.nanmin(fa), 1e-300) > 20:
        log_ticks(left, "y")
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
    fig.suptitle(title(summary, "first wall-force maximum and n_max"), fontsize=10)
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
    fig = new_figure((8.5, 3.9))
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
    integer_ticks(axes[1].xaxis)
    axes[0].set_ylabel("wall-force maximum (N)")
    fig.suptitle(title(summary, "impurity study"), fontsize=10)
    return fig


def sweep_figure(summary: xr.Dataset) -> Figure:
    """F_A against N for each wall stiffness of a sweep summary, n_max marked.

    The summary of a sweep over ``grains.count`` and ``wall.stiffness``
    (:func:`hertzode.studies.sweep.sweep`) turned into the first-maximum table by
    :func:`hertzode.studies.analysis.first_maximum_from_sweep`, drawn by
    :func:`first_maximum_figure` (Eq. (7)'s n_max is not marked: it needs v_max).
    """
    return first_maximum_figure(first_maximum_from_sweep(summary))


def damped_figure(table: xr.Dataset) -> Figure:
    """F_A (left) and the centre-of-mass restitution (right) against N, one curve per
    damping coefficient (gid ``"damped-C"``); ``damped.nc`` of ``hertzode paper``.

    Parameters
    ----------
    table : xarray.Dataset
        :func:`hertzode.studies.paper.damped_study`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if "F_A" not in table.variables or table["F_A"].dims != ("damping_coefficient", "n_grains"):
        raise ValueError("the damped figure needs `F_A` on (damping_coefficient, n_grains)")
    n = table["n_grains"].values
    fig = new_figure((10.0, 4.3))
    left, right = fig.subplots(1, 2)
    model = table.attrs.get("damping_model", "")
    for i, c in enumerate(table["damping_coefficient"].values):
        label = "undamped" if c == 0 else f"{model} c = {c:g}"
        kw = {"ms": 3.5, "lw": 1.1, "color": f"C{i % 10}", "label": label, "gid": f"damped-{c:g}"}
        left.plot(n, table["F_A"].values[i], "o-", **kw)
        right.plot(n, table["restitution"].values[i], "o-", **kw)
    for ax in (left, right):
        ax.set_xscale("log")
        ax.set_xlabel("chain length N")
    left.set_ylabel("$F_A$ (N)")
    right.set_ylabel("centre-of-mass restitution")
    left.legend(fontsize=8)
    fig.suptitle(title(table, "the paper's chains with damped contacts"))
    return fig
