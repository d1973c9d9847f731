"""The limits every configuration is held to, and the checks of single values.

Each check raises :class:`ValueError` in the style "`radius` of grain 3 must be > 0, got
-1.0": the field, where it is, the rule and the value as given.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import numpy as np

__all__ = [
    "HERTZ_OVERLAP_WARNING",
    "MAX_ATOL_FRACTION",
    "MAX_GRAINS",
    "MAX_SAMPLE_VALUES",
    "MAX_SCALE_TIMES",
    "MIN_INTERVAL_FRACTION",
    "SCALE_RANGE",
    "HertzValidityWarning",
    "as_number",
    "check_finite",
    "check_nonnegative",
    "check_poisson",
    "check_positive",
    "names_text",
    "show",
]

MAX_GRAINS = 1_000_000
#: Bounds, SI units, of every contact stiffness (N/m^1.5) and of every contact's
#: compression (m), time (s) and force (N) scale.  They hold any granular system from
#: nanoparticles to boulders by dozens of decades, and keep the products and powers the
#: solver forms of them (energies m v^2, forces k z^(3/2), tolerances 1e-16 L) far from
#: the limits of double precision (1e-308, 1e308), where they would underflow to 0 or
#: overflow to inf (velocity = 1e300 or 1e-300, youngs_modulus = 1e-300).
SCALE_RANGE = (1e-100, 1e100)
#: Above this fraction of a grain radius an overlap (initial, or the compression scale
#: the collision reaches) raises :class:`HertzValidityWarning`: Hertz theory assumes a
#: contact radius sqrt(R z) small against R.  At a whole radius (or, initially, when
#: the centres would cross) the case is rejected: that is geometry, not theory.
HERTZ_OVERLAP_WARNING = 0.1
#: End time, sample times and the time to close a gap must stay below this many
#: collision times T (the shortest contact's).  A double carries 16 digits: at
#: t = 10^12 T it still resolves T to 2e-4, at 4.5e15 T not at all (t + T == t), and
#: CVODE's first step, set from the far end, fails long before (end = 1e50 s).
MAX_SCALE_TIMES = 1e12
#: The smallest sample interval, in collision times T.  Contact events and force
#: maxima are located, not sampled, so finer samples resolve nothing new; they would
#: make over a million samples per collision time (interval = 1e-300 s would make
#: about 1e297 and run until killed).
MIN_INTERVAL_FRACTION = 1e-6
#: The most stored sample values, samples x grains: each stores four doubles (position,
#: velocity, overlap, force), 32 GB at this limit, in memory for Verlet and in the
#: archive for the reference (samples = 1e12 asked numpy for 7.3 TiB at once).
MAX_SAMPLE_VALUES = 10**9
#: Absolute tolerances must stay below this fraction of their scale (overlaps: the
#: smaller of L and the wall's delta_max; velocities: the largest initial speed), as
#: ``rtol`` stays <= 1e-3: a tolerance as large as the overlaps themselves leaves
#: nothing of them (atol_overlap = 1e300 ran until the time cap).
MAX_ATOL_FRACTION = 1e-3


class HertzValidityWarning(UserWarning):
    """An overlap that Hertz theory does not describe well (more than
    :data:`HERTZ_OVERLAP_WARNING` of a grain radius), though geometry allows it."""


def show(value) -> str:
    """``value`` as a user wrote it: plain numbers (no ``np.float64(...)``), else repr."""
    if isinstance(value, bool | np.bool_):
        return repr(bool(value))
    if isinstance(value, numbers.Integral):
        return repr(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    if isinstance(value, tuple | list | np.ndarray):
        return "[" + ", ".join(show(v) for v in value) + "]"
    return repr(value)


def names_text(names: Sequence[str]) -> str:
    """```a`, `b` and `c``` (field names as the user writes them, no list repr)."""
    quoted = [f"`{n}`" for n in names]
    return quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " and " + quoted[-1]


def as_number(value, name: str, where: str) -> float:
    """``float(value)`` if it is a finite number (not a bool), else raise ValueError."""
    if isinstance(value, bool | np.bool_):
        raise ValueError(f"`{name}`{where} must be a number, got {show(value)}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}`{where} must be a number, got {show(value)}") from None
    return v


def check_positive(value: float, name: str, where: str = "") -> float:
    """Return ``float(value)`` if it is finite and > 0, else raise ValueError."""
    v = as_number(value, name, where)
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"`{name}`{where} must be finite and > 0, got {show(value)}")
    return v


def check_finite(value: float, name: str, where: str = "") -> float:
    """Return ``float(value)`` if it is a finite number, else raise ValueError."""
    v = as_number(value, name, where)
    if not math.isfinite(v):
        raise ValueError(f"`{name}`{where} must be finite, got {show(value)}")
    return v


def check_nonnegative(value: float, name: str, where: str = "") -> float:
    """Return ``float(value)`` if it is finite and >= 0, else raise ValueError."""
    v = as_number(value, name, where)
    if not math.isfinite(v) or v < 0.0:
        raise ValueError(f"`{name}`{where} must be finite and >= 0, got {show(value)}")
    return v


def check_poisson(value: float, where: str = "") -> float:
    v = as_number(value, "poisson_ratio", where)
    if not (-1.0 < v < 0.5):
        raise ValueError(f"`poisson_ratio`{where} must lie in (-1, 0.5), got {show(value)}")
    return v
