"""Figures of one result: the wall force, the contact forces in space and time, velocities."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from ...integrate.events import OPEN
from .. import analysis as an
from .canvas import (
    integer_ticks,
    mpl,
    new_figure,
    require_result,
    require_samples,
    run_span,
    time_unit,
    title,
)
from .kinds import default_grains

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure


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
    require_result(ds, "the wall-force figure", ("event_contact", "event_force"))
    factor, unit = time_unit(run_span(ds))
    fig = new_figure()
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
    ax.set_title(title(ds, "hertzode run"), fontsize=10)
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
    require_result(ds, "the space-time figure", ("force", "event_contact"))
    require_samples(ds, "the space-time figure")
    factor, unit = time_unit(run_span(ds))
    t = ds["time"].values * factor
    force = np.asarray(ds["force"].transpose("contact", "time").values)
    contacts = np.asarray(ds["contact"].values)
    fig = new_figure((7.0, 4.6))
    ax = fig.add_subplot()
    vmax = float(np.nanmax(force)) if np.isfinite(force).any() else 1.0
    mesh = ax.pcolormesh(
        t,
        contacts,
        force,
        shading="nearest",
        cmap="inferno",
        norm=mpl().colors.PowerNorm(0.5, vmin=0.0, vmax=vmax if vmax > 0 else 1.0),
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
        integer_ticks(ax.yaxis, min(contacts.size, 11))
    ax.legend(loc="upper right", fontsize=8.5, facecolor="0.15", labelcolor="white")
    ax.set_title(title(ds, "hertzode run"), fontsize=10)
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
    require_result(ds, "the velocity figure")
    n = int(ds["final_velocity"].size)
    chosen = default_grains(n) if grains is None else [int(g) for g in grains]
    bad = [g for g in chosen if not 1 <= g <= n]
    if bad or not chosen:
        raise ValueError(f"`grains` must be grain numbers within 1..{n}, got {list(grains or [])}")
    fig = new_figure((8.0, 3.9))
    left, right = fig.subplots(1, 2, width_ratios=(1.6, 1.0))
    factor, unit = time_unit(run_span(ds))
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
        integer_ticks(right.xaxis, min(n, 10))
    right.grid(alpha=0.3)
    right.legend(fontsize=8.5, loc="best")
    fig.suptitle(title(ds, "hertzode run"), fontsize=10)
    return fig
