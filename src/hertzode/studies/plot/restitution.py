"""The figure of ``hertzode restitution``: e against the impact speed."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from .canvas import log_ticks, new_figure

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure


def restitution_figure(table: xr.Dataset) -> Figure:
    """e(v) of each case (points, gid ``"restitution-CASE"``) with its weak-damping
    form where one is known (dashed, gid ``"theory-CASE"``); right: 1 - e on log axes.

    Parameters
    ----------
    table : xarray.Dataset
        :func:`hertzode.studies.restitution.restitution_table`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if "restitution" not in table.variables or table["restitution"].dims != ("case", "speed"):
        raise ValueError("the restitution figure needs `restitution` on (case, speed)")
    v = table["speed"].values
    fig = new_figure((10.0, 4.3))
    left, right = fig.subplots(1, 2)
    for i, name in enumerate(table["case"].values):
        color = f"C{i % 10}"
        e = table["restitution"].values[i]
        th = table["restitution_theory"].values[i]
        label = f"{name} ({table['damping_model'].values[i]})"
        for ax, y, yt in ((left, e, th), (right, 1.0 - e, 1.0 - th)):
            ax.plot(v, y, "o-", ms=4, lw=1.1, color=color, label=label, gid=f"restitution-{name}")
            if np.isfinite(yt).any():
                ax.plot(v, yt, "--", lw=0.9, color=color, gid=f"theory-{name}")
    left.set_xscale("log")
    left.set_xlabel("impact speed v (m/s)")
    left.set_ylabel("coefficient of restitution e")
    left.legend(fontsize=8)
    for which in ("x", "y"):
        log_ticks(right, which)
    right.set_xlabel("impact speed v (m/s)")
    right.set_ylabel("1 - e  (dashed: weak-damping form)")
    pair = table.attrs.get("collision") == "pair"
    fig.suptitle(
        "Restitution of grains 1 and 2 colliding" if pair else "Restitution of grain 1 on the wall"
    )
    return fig
