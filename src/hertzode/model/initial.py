"""The initial state of a chain: speeds toward the wall, gaps, precompression."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .checks import (
    check_finite,
    check_nonnegative,
    check_positive,
    show,
)

__all__ = [
    "InitialState",
]


def _per_item(value, n: int, name: str, check, unit_word: str) -> tuple[float, ...]:
    """Broadcast a scalar or check a sequence of length ``n``; apply ``check``."""
    if isinstance(value, Sequence) and not isinstance(value, str):
        if len(value) != n:
            raise ValueError(
                f"`{name}` must hold {n} values (one per {unit_word}), got {len(value)}"
            )
        return tuple(check(v, name, f" of {unit_word} {i}") for i, v in enumerate(value, 1))
    v = check(value, name)
    return (v,) * n


@dataclass(frozen=True)
class InitialState:
    """Initial positions and velocities.

    Parameters
    ----------
    velocity : float or sequence of float
        Speed toward the wall, m/s: one value for every grain (> 0), or one per grain
        (grain 1 first; finite, 0 for a grain at rest, negative for one moving away
        from the wall; all 0 only for grains that fall under gravity through a gap).
    gap : float or sequence of float
        Gap between neighbouring grains, m (>= 0): one value, or N - 1 values (the gap
        between grains i and i+1 at index i-1).  Default 0: barely touching.
    wall_gap : float
        Gap between the wall and grain 1, m (>= 0).  Default 0: grain 1 touches the wall.
    overlap : float or sequence of float, optional
        Initial overlap (precompression) between neighbours, m (>= 0); replaces ``gap``.
        Overlaps are only ever set when asked for here.  :class:`Case` requires each to
        be below R_i + R_(i+1) and warns above a tenth of the smaller radius.
    wall_overlap : float
        Initial overlap between the wall and grain 1, m (>= 0); :class:`Case` requires
        it below R_1 and warns above R_1 / 10.

    Notes
    -----
    Rules that need the grains (radii, the number of values in a list) are checked by
    :class:`Case`, which knows them.
    """

    velocity: float | tuple[float, ...]
    gap: float | tuple[float, ...] = 0.0
    wall_gap: float = 0.0
    overlap: float | tuple[float, ...] | None = None
    wall_overlap: float = 0.0

    def __post_init__(self) -> None:
        for name in ("velocity", "gap", "overlap"):
            v = getattr(self, name)
            if isinstance(v, np.ndarray) and v.ndim == 1:
                v = v.tolist()
            if isinstance(v, Sequence) and not isinstance(v, str):
                object.__setattr__(self, name, tuple(v))
        if isinstance(self.velocity, tuple):
            if len(self.velocity) == 0:
                raise ValueError("`velocity` must hold at least one value")
            for i, v in enumerate(self.velocity, 1):
                check_finite(v, "velocity", f" of grain {i}")
            # (all 0 is a drop under gravity: Case checks that the grains can fall)
        else:
            check_positive(self.velocity, "velocity")
        if isinstance(self.gap, tuple):
            for i, v in enumerate(self.gap, 1):
                self._check_gap(v, f" between grains {i} and {i + 1}")
        else:
            self._check_gap(self.gap, "")
        self._check_gap(self.wall_gap, "", name="wall_gap")
        check_nonnegative(self.wall_overlap, "wall_overlap")
        if self.overlap is not None:
            if (isinstance(self.gap, tuple) and any(g != 0 for g in self.gap)) or (
                not isinstance(self.gap, tuple) and self.gap != 0
            ):
                raise ValueError(
                    f"give `gap` or `overlap` between neighbours, not both; got gap = "
                    f"{show(self.gap)} and overlap = {show(self.overlap)}"
                )
            vals = self.overlap if isinstance(self.overlap, tuple) else (self.overlap,)
            for i, v in enumerate(vals, 1):
                check_nonnegative(
                    v,
                    "overlap",
                    f" between grains {i} and {i + 1}" if isinstance(self.overlap, tuple) else "",
                )
        if self.wall_overlap != 0 and self.wall_gap != 0:
            raise ValueError("give `wall_gap` or `wall_overlap`, not both")

    @staticmethod
    def _check_gap(value, where: str, name: str = "gap") -> None:
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"`{name}`{where} must be a number, got {show(value)}") from None
        if not math.isfinite(v):
            raise ValueError(f"`{name}`{where} must be finite, got {show(value)}")
        if v < 0:
            raise ValueError(
                f"`{name}`{where} must be >= 0, got {show(value)}; an overlap (precompression) "
                f"is only set when asked for: give it as "
                f"`{'wall_overlap' if name == 'wall_gap' else 'overlap'}`"
            )

    def speeds(self, n: int) -> tuple[float, ...]:
        """Speeds toward the wall of the ``n`` grains, m/s."""
        if isinstance(self.velocity, tuple):
            return _per_item(self.velocity, n, "velocity", check_finite, "grain")
        return _per_item(self.velocity, n, "velocity", check_positive, "grain")

    def contact_overlaps(self, n: int) -> tuple[float, ...]:
        """Signed initial overlap of the ``n`` contacts (contact 0 = wall), m.

        Positive = overlap, negative = gap.
        """
        wall = self.wall_overlap - self.wall_gap
        if n == 1:
            for name in ("gap", "overlap"):
                v = getattr(self, name)
                if isinstance(v, tuple) and len(v) != 0:
                    raise ValueError(
                        f"`{name}` must hold 0 values (one per contact between grains), "
                        f"got {len(v)}"
                    )
            return (wall,)
        if self.overlap is not None:
            inner = _per_item(self.overlap, n - 1, "overlap", check_nonnegative, "contact")
        else:
            inner = tuple(
                -g for g in _per_item(self.gap, n - 1, "gap", check_nonnegative, "contact")
            )
        return (wall, *inner)
