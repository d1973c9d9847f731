"""Whether two results, or a result and a case, are of one system."""

from __future__ import annotations

import numpy as np
import xarray as xr

from ...io.dataset import check_layout
from ...model.params import Case
from ...model.system import build_system

#: The variables that define the system a result was computed for, with their units.
_SYSTEM_VARIABLES = {
    "mass": "kg",
    "radius": "m",
    "stiffness": "N m-1.5",
    "initial_velocity": "m s-1",
    "initial_overlap": "m",
}

#: Relative agreement two results' system arrays need to count as the same system: far
#: below any physical difference, far above the round-off of a text round trip (LAMMPS
#: decks carry 17 significant digits).
SAME_SYSTEM_RTOL = 1e-9


def _system_arrays(ds: xr.Dataset) -> dict[str, np.ndarray]:
    """The system arrays ``ds`` carries (older archives lack the initial state)."""
    out = {
        name: np.asarray(ds[name].values, dtype=np.float64)
        for name in _SYSTEM_VARIABLES
        if name in ds
    }
    out["gravity"] = np.array([float(ds.attrs.get("gravity", 0.0))])
    return out


def _system_arrays_of_case(case: Case) -> dict[str, np.ndarray]:
    s = build_system(case)
    return {
        "mass": s.mass,
        "radius": s.radius,
        "stiffness": s.stiffness,
        "initial_velocity": s.velocity0,
        "initial_overlap": s.overlap0,
        "gravity": np.array([s.gravity]),
    }


def _item(name: str, i: int) -> str:
    if name == "gravity":
        return "gravity"
    if name in ("stiffness", "initial_overlap"):
        return f"{name} of contact {i}" + (" (the wall)" if i == 0 else "")
    return f"{name} of grain {i + 1}"


def _system_differences(ours: dict[str, np.ndarray], theirs: dict[str, np.ndarray]) -> list[str]:
    """What differs between two systems' arrays (names present in both only)."""
    diffs = []
    for name in ours.keys() & theirs.keys():
        a, b = ours[name], theirs[name]
        if a.shape != b.shape:
            diffs.append(f"{name} has {b.size} entries, not {a.size}")
            continue
        scale = max(float(np.abs(a).max(initial=0.0)), float(np.abs(b).max(initial=0.0)))
        bad = np.flatnonzero(np.abs(a - b) > SAME_SYSTEM_RTOL * scale)
        units = _SYSTEM_VARIABLES.get(name, "m s-2")
        diffs.extend(
            f"{_item(name, int(i))} is {float(b[i])!r} {units}, not {float(a[i])!r}" for i in bad
        )
    return sorted(diffs)


def _raise_if_different(diffs: list[str], what: str) -> None:
    if diffs:
        more = f" (and {len(diffs) - 3} more differences)" if len(diffs) > 3 else ""
        raise ValueError(f"{what}: " + "; ".join(diffs[:3]) + more)


def check_same_system(reference_ds: xr.Dataset, other_ds: xr.Dataset) -> None:
    """Raise ValueError unless two results were computed for the same system.

    Compares the grain masses, radii, contact stiffnesses, initial velocities and
    overlaps (each to :data:`SAME_SYSTEM_RTOL` of its largest entry) and gravity.
    Arrays that a result does not carry (archives written before they were recorded)
    are not compared.

    Raises
    ------
    ValueError
        Naming the first differences, e.g. "mass of grain 3 is 0.0052 kg, not 0.00052".
    """
    n_ref = reference_ds.sizes["grain"]
    n_oth = other_ds.sizes["grain"]
    if n_ref != n_oth:
        raise ValueError(
            f"`other_ds` has {n_oth} grains but `reference_ds` has {n_ref}: not the same chain"
        )
    ours, theirs = _system_arrays(reference_ds), _system_arrays(other_ds)
    _raise_if_different(
        _system_differences(ours, theirs),
        "`other_ds` is not the same system as `reference_ds` (other, not reference)",
    )


def check_reference(reference_ds: xr.Dataset, case: Case | None = None) -> None:
    """Raise ValueError unless ``reference_ds`` can serve as the reference of ``case``.

    It must be a complete run of hertzode's reference integrator (``method =
    "reference"``, ``complete = 1``) and, if ``case`` is given, of ``case``'s system
    (:func:`check_same_system`).
    """
    check_layout(reference_ds, "the reference")
    method = reference_ds.attrs.get("method", "unknown")
    if method != "reference":
        raise ValueError(
            f"the reference must be a run of hertzode's reference integrator "
            f"(method 'reference'), got method {method!r}"
        )
    if int(reference_ds.attrs.get("complete", 1)) != 1:
        raise ValueError(
            "the reference is a partial run (complete = 0, interrupted at t = "
            f"{float(reference_ds.attrs.get('end_time', float('nan'))):.6g} s); "
            "it cannot measure a whole run"
        )
    if case is not None:
        _raise_if_different(
            _system_differences(_system_arrays_of_case(case), _system_arrays(reference_ds)),
            "the reference was computed for another system than the case (reference, not case)",
        )
