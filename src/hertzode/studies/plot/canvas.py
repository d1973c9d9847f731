"""What every figure shares: the one import of matplotlib, a new Figure, units, titles.

matplotlib is optional (``pip install "hertzode[plot]"``): :func:`mpl` imports it, the
one place that does, when the first figure is drawn, so that importing
:mod:`hertzode.studies.plot` (and the command line, which does) stays fast without it.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Iterable
from importlib.util import find_spec
from types import SimpleNamespace
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from ...io.dataset import REQUIRED

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.axis import Axis
    from matplotlib.figure import Figure

SIZE = (7.0, 4.2)


def mpl() -> SimpleNamespace:
    """matplotlib's modules the figures use: ``figure``, ``backend_agg``, ``colors``,
    ``ticker``.

    The one import of matplotlib (see the module docstring).

    Raises
    ------
    ImportError
        If matplotlib is not installed, saying how to install it.
    """
    try:
        from matplotlib import colors, ticker
        from matplotlib import figure as figure_module
        from matplotlib.backends import backend_agg
    except ImportError as err:  # pragma: no cover - depends on the installation
        raise ImportError(
            'hertzode.studies.plot needs matplotlib: pip install "hertzode[plot]"'
        ) from err
    return SimpleNamespace(
        figure=figure_module, backend_agg=backend_agg, colors=colors, ticker=ticker
    )


def has_matplotlib() -> bool:
    """True if matplotlib is installed (found, not imported)."""
    return find_spec("matplotlib") is not None


def new_figure(size: tuple[float, float] = SIZE) -> Figure:
    """A new Figure on an Agg canvas with constrained layout (no pyplot)."""
    m = mpl()
    fig = m.figure.Figure(figsize=size, layout="constrained")
    m.backend_agg.FigureCanvasAgg(fig)
    return fig


def log_ticks(ax: Axes, which: str) -> None:
    """Put the ``which`` ("x" or "y") axis of ``ax`` on a log scale ticked at 1, 2 and 5
    per decade, labelled with plain numbers."""
    ticker = mpl().ticker
    getattr(ax, f"set_{which}scale")("log")
    axis = getattr(ax, f"{which}axis")
    axis.set_major_locator(ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(ticker.StrMethodFormatter("{x:g}"))
    axis.set_minor_formatter(ticker.NullFormatter())


def integer_ticks(axis: Axis, nbins: int | None = None) -> None:
    """Tick ``axis`` at integers only (grain and contact numbers), at most ``nbins``."""
    bins = {} if nbins is None else {"nbins": nbins}
    axis.set_major_locator(mpl().ticker.MaxNLocator(integer=True, **bins))


def time_unit(t_max: float) -> tuple[float, str]:
    """Factor and unit name that make times up to ``t_max`` seconds readable."""
    if not (math.isfinite(t_max) and t_max > 0):
        return 1.0, "s"
    for factor, unit in ((1e9, "ns"), (1e6, "µs"), (1e3, "ms")):
        if t_max * factor <= 5e3:
            return factor, unit
    return 1.0, "s"


def run_span(ds: xr.Dataset) -> float:
    """The largest time of a result: last sample, last event or end time, s."""
    vals = [float(ds.attrs.get("end_time", 0.0))]
    if ds.sizes.get("time", 0):
        vals.append(float(ds["time"].values[-1]))
    if ds.sizes.get("event", 0):
        vals.append(float(np.max(ds["event_time"].values)))
    finite = [v for v in vals if math.isfinite(v)]
    return max(finite) if finite else 0.0


def title(ds: xr.Dataset, fallback: str) -> str:
    """The Dataset's title, wrapped to two lines of at most 90 characters."""
    text = str(ds.attrs.get("title", fallback)).removeprefix("hertzode ")
    return "\n".join(textwrap.wrap(text, 90, max_lines=2, placeholder=" ...")) or fallback


def require_result(ds: xr.Dataset, what: str, needs: Iterable[str] = ()) -> None:
    """Raise ValueError unless ``ds`` is a result with the variables ``needs`` too."""
    missing = [v for v in (*REQUIRED, *needs) if v not in ds.variables]
    if missing:
        raise ValueError(
            f"{what} needs a hertzode result; the dataset lacks the variables {missing}"
        )


def require_samples(ds: xr.Dataset, what: str) -> None:
    """Raise ValueError unless ``ds`` has two samples or more."""
    if ds.sizes.get("time", 0) < 2:
        raise ValueError(
            f"{what} needs sampled data, but the result has {ds.sizes.get('time', 0)} "
            "sample(s); run the case with [output] samples = 2000 (for example)"
        )
