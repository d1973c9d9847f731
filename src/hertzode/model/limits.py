"""The rules of a case as a whole: what the Hertz model describes and double precision
can represent (:mod:`hertzode.model.params`, "Limits"), checked before anything is
solved, each failure naming the field, the value and the rule."""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING

import numpy as np

from .chain import Grain
from .checks import (
    HERTZ_OVERLAP_WARNING,
    MAX_ATOL_FRACTION,
    MAX_SAMPLE_VALUES,
    MAX_SCALE_TIMES,
    MIN_INTERVAL_FRACTION,
    SCALE_RANGE,
    HertzValidityWarning,
    show,
)
from .system import build_system, contact_scales

if TYPE_CHECKING:
    from .params import Case

__all__ = [
    "check_physics",
]


def _pow10(log10: float, unit: str = "") -> str:
    """10**log10 written like ``1.2e+305`` even where a double would overflow."""
    if not math.isfinite(log10):
        return ("inf" if log10 > 0 else "0") + unit
    e = math.floor(log10)
    mantissa = f"{10.0 ** (log10 - e):.3g}"
    if mantissa == "10":
        mantissa, e = "1", e + 1
    return f"{mantissa}e{e:+03d}{unit}"


def _range_text(unit: str) -> str:
    lo, hi = SCALE_RANGE
    return f"[{lo:g}, {hi:g}] {unit}".rstrip()


def _contact_name(j: int) -> str:
    return "the wall contact" if j == 0 else f"the contact of grains {j} and {j + 1}"


def _radius_name(j: int) -> str:
    return "the radius of grain 1" if j == 0 else f"the smaller radius of grains {j} and {j + 1}"


def _grain_text(g: Grain) -> str:
    return (
        f"`youngs_modulus` {g.youngs_modulus:.6g} Pa, `poisson_ratio` {g.poisson_ratio:.6g}, "
        f"radius {g.radius:.6g} m"
    )


def _stiffness_source(case: Case, j: int) -> str:
    """Which fields the user wrote make the stiffness of contact ``j``."""
    grains = case.chain.grains
    if j > 0:
        return f"grains {j} ({_grain_text(grains[j - 1])}) and {j + 1} ({_grain_text(grains[j])})"
    wall = case.wall
    if wall.kind == "stiffness":
        return f"`stiffness` = {show(wall.stiffness)} of the wall"
    if wall.kind == "rigid":
        return f"a rigid wall and grain 1 ({_grain_text(grains[0])})"
    w = wall.material
    return (
        f"the wall's `youngs_modulus` {w.youngs_modulus:.6g} Pa and `poisson_ratio` "
        f"{w.poisson_ratio:.6g} and grain 1 ({_grain_text(grains[0])})"
    )


def _stiffness_origin(case: Case, j: int) -> str:
    """A short form of :func:`_stiffness_source`."""
    if j > 0:
        return f"the materials and radii of grains {j} and {j + 1}"
    kind = case.wall.kind
    if kind == "stiffness":
        return "`stiffness` of the wall"
    return "a rigid wall and grain 1" if kind == "rigid" else "the wall's material and grain 1's"


def _hertz_warning(text: str) -> None:
    warnings.warn(
        f"{text}: Hertz theory assumes overlaps of a small fraction of the radii (here "
        f"above {HERTZ_OVERLAP_WARNING:g}); the results are those of the Hertz law, not "
        "of real spheres",
        HertzValidityWarning,
        stacklevel=4,
    )


def _check_initial_overlaps(case: Case, system) -> None:
    """Initial overlaps: the geometric limit (error) and Hertz's (warning)."""
    radius = system.radius
    z = system.overlap0
    if z[0] >= radius[0]:
        raise ValueError(
            f"`wall_overlap` must be < the radius of grain 1, {radius[0]:.6g} m (its centre "
            f"would be at or behind the wall), got {show(case.initial.wall_overlap)}"
        )
    reach = radius[:-1] + radius[1:]
    bad = np.flatnonzero(z[1:] >= reach)
    if bad.size:
        j = int(bad[0]) + 1
        raise ValueError(
            f"`overlap` between grains {j} and {j + 1} must be < R_{j} + R_{j + 1} = "
            f"{reach[j - 1]:.6g} m (their centres would meet or cross), got {show(z[j])}"
        )
    smaller = np.minimum(radius[:-1], radius[1:])
    if z[0] > HERTZ_OVERLAP_WARNING * radius[0]:
        _hertz_warning(
            f"`wall_overlap` = {show(z[0])} m is {z[0] / radius[0]:.3g} of the radius of "
            f"grain 1 ({radius[0]:.6g} m)"
        )
    big = np.flatnonzero(z[1:] > HERTZ_OVERLAP_WARNING * smaller)
    if big.size:
        j = int(big[0]) + 1
        _hertz_warning(
            f"`overlap` between grains {j} and {j + 1} = {show(z[j])} m is "
            f"{z[j] / smaller[j - 1]:.3g} of their smaller radius ({smaller[j - 1]:.6g} m)"
        )


def _check_grains(case: Case, system) -> None:
    """Grain masses and radii within SCALE_RANGE (diameter = 1e100 m, mass = 1e-300 kg)."""
    lo, hi = SCALE_RANGE
    for name, values, unit in (("mass", system.mass, "kg"), ("radius", system.radius, "m")):
        bad = np.flatnonzero((values < lo) | (values > hi))
        if bad.size:
            i = int(bad[0])
            raise ValueError(
                f"the {name} of grain {i + 1}, {values[i]:.6g} {unit} (from its "
                f"{'`diameter`, `density`' if name == 'mass' else '`diameter`'} or `{name}`), "
                f"must lie in {_range_text(unit)} (far beyond any grain, and the solver's "
                "products of it would over- or underflow)"
            )


def _check_stiffnesses(case: Case, system) -> None:
    """Every contact stiffness (and k_g, the reference) finite and within SCALE_RANGE."""
    lo, hi = SCALE_RANGE
    k = system.stiffness
    bad = np.flatnonzero(~(np.isfinite(k) & (k >= lo) & (k <= hi)))
    if not system.wall:
        bad = bad[bad > 0]  # k_0 = 0: no wall
    if bad.size:
        j = int(bad[0])
        rule = (
            f"must lie in {_range_text('N/m^1.5')} (no material is that far out, and the "
            "solver's products of it would over- or underflow)"
        )
        if j == 0 and case.wall.kind == "stiffness":
            raise ValueError(f"`stiffness` of the wall {rule}, got {show(case.wall.stiffness)}")
        raise ValueError(
            f"the stiffness of {_contact_name(j)}, {k[j]:.6g} N/m^1.5 from "
            f"{_stiffness_source(case, j)}, {rule}"
        )
    kg = system.k_grain
    if not (math.isfinite(kg) and lo <= kg <= hi):
        raise ValueError(
            f"the reference stiffness of grain 1 against its own kind, {kg:.6g} N/m^1.5 from "
            f"{_grain_text(case.chain.grains[0])}, must lie in {_range_text('N/m^1.5')}"
        )


def _speed_text(case: Case, system, speed: float, height: float) -> str:
    if isinstance(case.initial.velocity, tuple):
        v0 = f"the largest `velocity`, {system.v_ref:.6g} m/s"
    else:
        v0 = f"`velocity` = {show(case.initial.velocity)} m/s"
    if case.gravity == 0.0:
        return v0
    return (
        f"the speed sqrt(v0^2 + 2 g h) = {speed:.6g} m/s ({v0}, `gravity` = "
        f"{show(case.gravity)} m/s^2 over a fall h = {height:.6g} m, the initial gaps)"
    )


def _check_gravity(case: Case, system) -> None:
    """The chain's own weight must not crush a contact by a radius (Hertz: warn at 0.1)."""
    g = case.gravity
    if g == 0.0:
        return
    carried = np.cumsum(system.mass[::-1])[::-1]  # contact j carries grains j+1..N
    radius = np.empty(system.n)
    radius[0] = system.radius[0]
    radius[1:] = np.minimum(system.radius[:-1], system.radius[1:])
    log_z = (2.0 / 3.0) * (math.log10(g) + np.log10(carried) - np.log10(system.stiffness))
    ratio = log_z - np.log10(radius)
    for limit, fail in ((0.0, True), (math.log10(HERTZ_OVERLAP_WARNING), False)):
        over = np.flatnonzero(ratio >= limit if fail else ratio > limit)
        if not over.size:
            continue
        j = int(over[0])
        carried_text = "the whole chain" if j == 0 else f"grains {j + 1} to {system.n}"
        text = (
            f"the weight of {carried_text}, {g * carried[j]:.3g} N, compresses "
            f"{_contact_name(j)} by (g M / k)^(2/3) = {_pow10(log_z[j], ' m')}, "
            f"{_pow10(ratio[j])} of {_radius_name(j)} ({radius[j]:.6g} m)"
        )
        if fail:
            raise ValueError(
                f"`gravity` = {show(g)} m/s^2 is too strong for these grains: {text}; that "
                "compression must be less than one radius"
            )
        _hertz_warning(f"under `gravity` = {show(g)} m/s^2 {text}")
        return


def _check_compression(case: Case, system, scales) -> None:
    """Compression, time and force scales: geometry (error), range (error), Hertz (warn)."""

    def origin(j: int) -> str:
        return (
            f"from {_speed_text(case, system, scales.speed, _height(system))}, "
            f"m = {scales.lighter_mass[j]:.6g} kg (the lighter grain) and "
            f"k = {system.stiffness[j]:.6g} N/m^1.5 (from {_stiffness_origin(case, j)})"
        )

    z, r = scales.log_compression, scales.log_radius
    bad = np.flatnonzero(z >= r)
    if bad.size:
        j = int(bad[0])
        raise ValueError(
            f"{_contact_name(j)} would be compressed by more than a grain radius: its Hertz "
            f"compression scale (5 m v^2 / (4 k))^(2/5) = {_pow10(z[j], ' m')} must be < "
            f"{_radius_name(j)} ({10.0 ** r[j]:.6g} m), {origin(j)}; lower `velocity` or "
            "make the contact stiffer"
        )
    lo, hi = (math.log10(x) for x in SCALE_RANGE)
    logs = np.stack([z, scales.log_time, scales.log_force])
    out = np.flatnonzero(((logs < lo) | (logs > hi)).any(axis=0))
    if out.size:
        j = int(out[0])
        raise ValueError(
            f"{_contact_name(j)} has a compression scale {_pow10(z[j], ' m')}, a time scale "
            f"{_pow10(scales.log_time[j], ' s')} and a force scale "
            f"{_pow10(scales.log_force[j], ' N')} {origin(j)}; each must lie in "
            f"{_range_text('(SI units)')} for double precision to represent the collision"
        )
    big = np.flatnonzero(z > r + math.log10(HERTZ_OVERLAP_WARNING))
    if big.size:
        j = int(big[0])
        _hertz_warning(
            f"the collision compresses {_contact_name(j)} by about {_pow10(z[j], ' m')} (its "
            f"Hertz compression scale {origin(j)}), {10.0 ** (z[j] - r[j]):.3g} of "
            f"{_radius_name(j)}"
        )


def _height(system) -> float:
    """The largest free fall a grain can make before it meets the chain or the wall, m:
    the sum of the initial gaps (wall gap included) below the top grain.  Touching
    grains do not fall freely; their weight is the static load of :func:`_check_gravity`.
    """
    return system.gap_total


def _check_times(case: Case, system, scales) -> None:
    """End, sample times, gaps and the sample interval against the collision time T."""
    t_min, j = scales.shortest_time
    tau = f"collision times T = {t_min:.3g} s (the shortest contact time scale, {_contact_name(j)})"
    why = "double-precision times resolve T no further"
    far = MAX_SCALE_TIMES * t_min
    end = case.end_time
    if end is not None and end > far:
        raise ValueError(
            f"`end` must be <= {MAX_SCALE_TIMES:g} {tau}, i.e. <= {far:.3g} s ({why}), "
            f"got {show(end)}"
        )
    out = case.output
    if out.times is not None and out.times[-1] > far:
        raise ValueError(
            f"`times` must stay <= {MAX_SCALE_TIMES:g} {tau}, i.e. <= {far:.3g} s ({why}), "
            f"got {show(out.times[-1])}"
        )
    reach = far * system.v_ref
    gaps = -system.overlap0
    if not system.wall:
        gaps = np.where(np.arange(gaps.size) == 0, 0.0, gaps)  # contact 0 is no gap
    if gaps.max() > reach:
        k = int(np.argmax(gaps > reach))
        name = "`wall_gap`" if k == 0 else f"`gap` between grains {k} and {k + 1}"
        raise ValueError(
            f"{name} must be <= {reach:.3g} m: closing it at the largest `velocity`, "
            f"{system.v_ref:.6g} m/s, must take at most {MAX_SCALE_TIMES:g} {tau} ({why}), "
            f"got {show(gaps[k])}"
        )
    if out.interval is not None:
        fine = MIN_INTERVAL_FRACTION * t_min
        if out.interval < fine:
            raise ValueError(
                f"`interval` must be >= {MIN_INTERVAL_FRACTION:g} {tau}, i.e. >= "
                f"{fine:.3g} s (contact events and force maxima are located, not sampled: "
                f"finer samples resolve nothing and make millions per T), got "
                f"{show(out.interval)}"
            )
        if end is not None and out.interval > end:
            raise ValueError(
                f"`interval` must not exceed the end time {show(end)} s (only t = 0 would "
                f"be sampled), got {show(out.interval)}"
            )
    n = system.n
    most = MAX_SAMPLE_VALUES // n
    rule = (
        f"samples x grains must be <= {MAX_SAMPLE_VALUES:.0e}: four doubles each, "
        f"{32 * MAX_SAMPLE_VALUES / 1e9:g} GB"
    )
    if out.samples is not None and out.samples > most:
        raise ValueError(
            f"`samples` must be <= {most} for {n} grains ({rule}), got {show(out.samples)}"
        )
    if out.times is not None and len(out.times) > most:
        raise ValueError(
            f"`times` must hold at most {most} times for {n} grains ({rule}), got {len(out.times)}"
        )
    if out.interval is not None and end is not None and end / out.interval + 1 > most:
        raise ValueError(
            f"`interval` must be >= {end / max(most - 1, 1):.3g} s for {n} grains and the end "
            f"time {show(end)} s ({rule}; it would make {end / out.interval + 1:.3g} "
            f"samples), got {show(out.interval)}"
        )


def _check_tolerances(case: Case, system) -> None:
    """Absolute tolerances well below the overlaps and speeds they measure."""
    ref = case.reference
    # the scales of reference.tolerances' defaults (in range: _check_compression passed)
    overlap_scale = min(system.length_scale, system.wall_length_scale)
    for name, value, scale, unit, what in (
        (
            "atol_overlap",
            ref.atol_overlap,
            overlap_scale,
            "m",
            "the overlap scale min(L, delta_max)",
        ),
        ("atol_velocity", ref.atol_velocity, system.v_ref, "m/s", "the largest initial speed"),
    ):
        if value is not None and value > MAX_ATOL_FRACTION * scale:
            raise ValueError(
                f"`{name}` must be <= {MAX_ATOL_FRACTION:g} of {what}, {scale:.3g} {unit}, "
                f"i.e. <= {MAX_ATOL_FRACTION * scale:.3g} {unit} (a tolerance as large as the "
                f"values themselves leaves nothing of them), got {show(value)}"
            )


def check_physics(case: Case) -> None:
    """The rules of the case as a whole (module docstring, "Limits")."""
    system = build_system(case)
    _check_initial_overlaps(case, system)
    _check_grains(case, system)
    _check_stiffnesses(case, system)
    _check_gravity(case, system)
    scales = contact_scales(system)
    fall = _height(system) if case.gravity > 0.0 else 0.0
    if fall > 0.0:  # the speed a grain reaches falling through the gaps
        speed = math.hypot(system.v_ref, math.sqrt(2.0 * case.gravity * fall))
        _check_compression(case, system, contact_scales(system, speed))
    else:
        _check_compression(case, system, scales)
    _check_times(case, system, scales)
    _check_tolerances(case, system)
