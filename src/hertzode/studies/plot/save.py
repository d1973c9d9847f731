"""Every figure that fits a Dataset, and writing figures to files (``hertzode plot``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import xarray as xr

from ...io.archive import check_output, write_atomic
from .kinds import dataset_kind
from .reports import comparison_figure, convergence_figure
from .restitution import restitution_figure
from .results import spacetime_figure, velocity_figure, wall_force_figure
from .tables import damped_figure, first_maximum_figure, impurity_figure, sweep_figure

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

#: File formats :func:`save_figures` writes.
FORMATS = ("png", "svg")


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
        for a result; ``convergence``; ``comparison``; ``first-maximum``; ``impurity``;
        ``restitution``; ``damped``.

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
        "restitution": lambda: {"restitution": restitution_figure(ds)},
        "damped": lambda: {"damped": damped_figure(ds)},
    }[kind]()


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
