"""A benchmark's answers: what a result measures, and what theory or the test says.

Measured quantities come from a result's event table, where hertzode locates them
(:mod:`hertzode.io.dataset`), so that any result in that layout can be checked: the
reference, ``--method verlet``, a LAMMPS run read back by ``hertzode lammps import``:

* the contact of the test is contact 0 (grain 1 and the wall), or contact 1 (the two
  grains) without a wall;
* its first closing (t = 0 if it starts touching), its first opening after it
  (contact time: the difference), its first force maximum after it (largest force
  F_max, located where dz/dt = 0, so that the overlap there is (F_max / k)^(2/3) for
  any damping);
* the rebound speed: the final velocity (grain 1 on the wall; the separation speed of
  the two grains), or under gravity the speed at the opening, v(t_end) + g (t_end -
  t_open) in the free flight that follows;
* bounce heights under gravity: a flight from the opening of bounce k to the closing
  of bounce k + 1 lasts T_k = 2 v_k / g, so the centre rises to r + g T_k^2 / 8.

Expected values come from the case (:mod:`hertzode.studies.analysis.impact`):
:func:`~hertzode.studies.analysis.hertz_impact`,
:func:`~hertzode.studies.analysis.hertz_drop`, the restitution the damping is set for,
:func:`~hertzode.studies.analysis.hard_sphere_bounce_heights`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import xarray as xr

from ...integrate.events import CLOSE, FORCE_MAXIMUM, OPEN
from ...model.params import Case
from ...model.system import System, build_system
from ..analysis.impact import hard_sphere_bounce_heights, hertz_drop, hertz_impact
from .catalogue import Benchmark, BenchmarkError

__all__ = ["EXACT", "Check", "checks", "measure"]

#: Relative tolerance of a check against an exact closed form: 1000 times the
#: reference's default rtol (1e-12); what hertzode reaches is printed beside it.
EXACT = 1e-9


@dataclass(frozen=True)
class Check:
    """One checked quantity: the result's value against the expected one.

    ``tolerance`` is relative (of ``expected``); ``basis`` says where the expected
    value comes from.
    """

    quantity: str
    unit: str
    value: float
    expected: float
    tolerance: float
    basis: str

    @property
    def difference(self) -> float:
        """``value - expected``, in ``unit``."""
        return self.value - self.expected

    @property
    def relative(self) -> float:
        """|value - expected| / |expected|."""
        return abs(self.difference) / abs(self.expected) if self.expected else abs(self.value)

    @property
    def passed(self) -> bool:
        """Whether the value is within the tolerance (NaN never is)."""
        return bool(self.relative <= self.tolerance)


def _contact(ds: xr.Dataset) -> int:
    return 1 if ds.attrs.get("wall") == "none" else 0


def _events(ds: xr.Dataset, contact: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    mine = ds["event_contact"].values == contact
    return (
        ds["event_time"].values[mine],
        ds["event_kind"].values[mine],
        ds["event_force"].values[mine],
    )


def _first(times: np.ndarray, kinds: np.ndarray, kind: int, after: float) -> int | None:
    hits = np.flatnonzero((kinds == kind) & (times >= after))
    return int(hits[0]) if hits.size else None


def measure(ds: xr.Dataset, bounces: int = 0) -> dict[str, float | list[float]]:
    """The benchmark quantities of a result (module docstring); NaN where absent.

    Returns
    -------
    dict
        ``first_contact`` (s), ``contact_time`` (s), ``max_force`` (N),
        ``max_overlap`` (m), ``rebound_speed`` (m/s) and, for ``bounces`` > 0, the
        ``bounce_heights`` (m) of the centre of grain 1 after each complete flight.
    """
    c = _contact(ds)
    t, kind, force = _events(ds, c)
    nan = math.nan
    i_close = _first(t, kind, CLOSE, 0.0)
    i_open_any = _first(t, kind, OPEN, 0.0)
    starts_closed = i_open_any is not None and (i_close is None or i_open_any < i_close)
    t_close = 0.0 if starts_closed else (float(t[i_close]) if i_close is not None else nan)
    i_open = _first(t, kind, OPEN, t_close) if math.isfinite(t_close) else None
    t_open = float(t[i_open]) if i_open is not None else nan
    i_max = _first(t, kind, FORCE_MAXIMUM, t_close) if math.isfinite(t_close) else None
    if i_max is not None and i_open is not None and i_max > i_open:
        i_max = None  # a maximum of a later contact, not of this one
    f_max = float(force[i_max]) if i_max is not None else nan
    k = float(ds["stiffness"].values[c])
    v = ds["final_velocity"].values
    g = float(ds.attrs.get("gravity", 0.0))
    if c == 1:
        rebound = float(v[1] - v[0])
    elif g > 0.0 and math.isfinite(t_open):
        # the speed at the opening, from the free flight after it: to the next closing
        # (a flight of 2 v / g), or to the end of the run
        later = _first(t, kind, CLOSE, t_open)
        if later is None:
            rebound = float(v[0]) + g * (float(ds.attrs["end_time"]) - t_open)
        else:
            rebound = 0.5 * g * (float(t[later]) - t_open)
    else:
        rebound = float(v[0])
    out: dict[str, float | list[float]] = {
        "first_contact": t_close,
        "contact_time": t_open - t_close,
        "max_force": f_max,
        "max_overlap": (f_max / k) ** (2.0 / 3.0) if k > 0 else nan,
        "rebound_speed": rebound,
    }
    if bounces:
        r = float(ds["radius"].values[0])
        closes = t[kind == CLOSE]
        opens = t[kind == OPEN]
        heights = []
        for t_o in opens:
            after = closes[closes > t_o]
            if after.size == 0 or len(heights) == bounces:
                break
            heights.append(r + g * (float(after[0]) - float(t_o)) ** 2 / 8.0)
        out["bounce_heights"] = heights
    return out


def checks(benchmark: Benchmark, case: Case, ds: xr.Dataset) -> list[Check]:
    """The checks of ``benchmark`` for the result ``ds`` of ``case``."""
    system = build_system(case)
    got = measure(ds, benchmark.bounces)
    if benchmark.kind in ("impact", "restitution"):
        return _impact_checks(benchmark, system, got)
    if benchmark.kind in ("drop", "bounces"):
        return _drop_checks(benchmark, system, got)
    raise BenchmarkError(f"unknown benchmark kind {benchmark.kind!r}")  # pragma: no cover


def _impact_checks(benchmark: Benchmark, system: System, got: dict) -> list[Check]:
    """An impact on the wall, or of two grains without one: Hertz's closed forms
    (undamped) or the rebound speed the damping is set for."""
    if system.wall:
        m, k, w = float(system.mass[0]), float(system.stiffness[0]), -system.velocity0[0]
    else:
        m1, m2 = (float(x) for x in system.mass[:2])
        m, k = m1 * m2 / (m1 + m2), float(system.stiffness[1])
        w = system.velocity0[0] - system.velocity0[1]
    w = float(w)
    if not w > 0.0:
        raise BenchmarkError(f"{benchmark.name}: its grains do not approach (speed {w!r})")
    if benchmark.kind == "restitution":
        e = float(benchmark.restitution)
        return [
            Check("rebound speed", "m/s", got["rebound_speed"], e * w, EXACT, f"e v_in, e = {e:g}")
        ]
    theory = hertz_impact(m, k, w)
    why = "Hertz, closed form"
    return [
        Check("largest overlap", "m", got["max_overlap"], theory.max_overlap, EXACT, why),
        Check("largest force", "N", got["max_force"], theory.max_force, EXACT, why),
        Check("contact time", "s", got["contact_time"], theory.contact_time, EXACT, why),
        Check("rebound speed", "m/s", got["rebound_speed"], w, EXACT, "elastic: v_in"),
    ]


def _drop_checks(benchmark: Benchmark, system: System, got: dict) -> list[Check]:
    """A grain dropped on the wall under gravity: first contact, and undamped the
    largest overlap and rebound speed, damped the hard sphere's rebound ("drop"); or
    the heights of its bounces ("bounces")."""
    g = system.gravity
    height = -float(system.overlap0[0])
    if not (g > 0.0 and height > 0.0):
        raise BenchmarkError(f"{benchmark.name}: a drop needs gravity > 0 and a wall gap > 0")
    m, k = float(system.mass[0]), float(system.stiffness[0])
    drop = hertz_drop(m, k, height, g)
    # gravity pushes during a contact of duration t_c: against a hard sphere, a soft
    # one's rebound differs by a fraction of about g t_c / v_1 (module docstring of
    # hertzode.studies.analysis.impact), the bound (measured: 0.05 of it for DEM01)
    soft = g * hertz_impact(m, k, drop.impact_speed).contact_time / drop.impact_speed
    e = benchmark.restitution
    if benchmark.kind == "bounces":
        r = float(system.radius[0])
        e = 1.0 if e is None else float(e)
        expected = hard_sphere_bounce_heights(height + r, r, e, benchmark.bounces)
        heights = list(got["bounce_heights"]) + [math.nan] * benchmark.bounces
        return [
            Check(
                f"height after bounce {i}", "m", heights[i - 1], h, 2.0 * i * soft,
                f"hard sphere: (h0 - r) e^{2 * i} + r",
            )
            for i, h in enumerate(expected, 1)
        ]  # fmt: skip
    first = Check("first contact", "s", got["first_contact"], drop.contact_time, EXACT,
                  "sqrt(2 h / g)")  # fmt: skip
    if e is None:
        return [
            first,
            Check("largest overlap", "m", got["max_overlap"], drop.max_overlap, EXACT,
                  "Hertz with gravity"),
            Check("rebound speed", "m/s", got["rebound_speed"], drop.impact_speed, EXACT,
                  "sqrt(2 g h)"),
        ]  # fmt: skip
    e = float(e)
    return [
        first,
        Check("rebound speed", "m/s", got["rebound_speed"], e * drop.impact_speed, soft,
              f"hard sphere: e sqrt(2 g h), e = {e:g}"),
    ]  # fmt: skip
