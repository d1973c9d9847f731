"""Which kind of hertzode Dataset a file holds, from its variables."""

from __future__ import annotations

import xarray as xr

from ...io.dataset import REQUIRED
from ..verify import ERROR_METRICS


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
        sweep summary with the axes ``grains.count`` and ``wall.stiffness``), or
        ``"restitution"`` (:func:`hertzode.studies.restitution.restitution_table`), or
        ``"damped"`` (:func:`hertzode.studies.paper.damped_study`).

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
    if "restitution" in names and ds["restitution"].dims == ("case", "speed"):
        return "restitution"
    if "F_A" in names and ds["F_A"].dims == ("damping_coefficient", "n_grains"):
        return "damped"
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
