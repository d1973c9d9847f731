"""The provenance of a result file: its global attributes.

CF-1.11 and ACDD-1.3 attributes; the versions of hertzode, scikit-sundae, SUNDIALS,
numpy, scipy, numba, xarray, netCDF4 and Python, the platform, the git commit of
hertzode's source where its files are tracked by one (``-dirty`` with local changes;
otherwise "unknown"); ``input_sha256``, a hash of the inputs; the units of every
dimensional attribute beside it (:data:`ATTRIBUTE_UNITS`).

With ``SOURCE_DATE_EPOCH`` set, timestamps come from it and wall-clock timings are left
out (:data:`TIMING_ATTRS`), so that the same case on the same versions gives the same
attributes.
"""

from __future__ import annotations

import datetime as _dt
import functools
import hashlib
import os
import platform
import subprocess
from collections.abc import Mapping
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from .. import __version__

__all__ = [
    "ATTRIBUTE_UNITS",
    "REFERENCES",
    "TIMING_ATTRS",
    "git_commit",
    "global_attributes",
    "input_hash",
]

REFERENCES = (
    "L. Ma, D. Huang, W. Chen, T. Jiao, M. Sun, F. Hu, J. Su, 'Oscillating collision of the "
    "granular chain on static wall', Physics Letters A 381 (2017)"
)
#: Attributes that hold wall-clock timings, dropped when SOURCE_DATE_EPOCH is set.
TIMING_ATTRS = ("solve_seconds",)

#: UDUNITS units of the dimensional global attributes an archive may carry.  netCDF
#: attributes have no units of their own, so :func:`global_attributes` writes each as a
#: companion attribute ``<name>_units`` (``k0 = 7.2e9`` beside ``k0_units = "N m-1.5"``):
#: ``ncdump -h`` then says what every number is.
ATTRIBUTE_UNITS = {
    # the system and the result (hertzode.io.dataset.build_dataset)
    "k0": "N m-1.5",
    "k_grain": "N m-1.5",
    "k0_over_kg": "1",
    "gravity": "m s-2",
    "end_time": "s",
    "initial_energy": "J",
    "energy_error": "1",
    "largest_wall_force": "N",
    "largest_wall_force_time": "s",
    "length_scale": "m",
    "time_scale": "s",
    "force_scale": "N",
    "solve_seconds": "s",
    # the integrators
    "rtol": "1",
    "cvode_rtol": "1",
    "cvode_atol_overlap": "m",
    "cvode_atol_velocity": "m s-1",
    "cvode_atol_impulse": "N s",
    "event_open_threshold": "m",
    "event_force_maximum_threshold": "m",
    "event_force_maximum_speed_threshold": "m s-1",
    "dt": "s",
    "event_threshold": "m",
    "event_threshold_relative": "1",
    # comparison and convergence reports, the paper's tables
    "v0": "m s-1",
    "peak_wall_force": "N",
    "peak_contact_force": "N",
    "other_dt": "s",
    "reference_rtol": "1",
    "richardson_order": "1",
    "other_dts": "s",
    "error_estimate_rtols": "1",
    "largest_final_velocity_error_estimate": "1",
    "observed_tolerance_order": "1",
    "grain_mass": "kg",
    "diameter": "m",
    "n_max_rtol": "1",
    "F_A_mono": "N",
    "F_later_mono": "N",
    "position_mass_ratio": "1",
}


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for dist in ("hertzode", "scikit-sundae", "numpy", "scipy", "numba", "xarray", "netCDF4"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:  # pragma: no cover
            out[dist] = "not installed"
    # imported here, not at the top: it loads SUNDIALS and numba, which nothing else of
    # the io layer needs, for the provenance of a file being written only
    from ..integrate.cvode.sundials import sksundae_types

    try:
        out["sundials"] = sksundae_types()[0]
    except ImportError:  # pragma: no cover - scikit-sundae is a dependency
        out["sundials"] = "unknown"
    return out


def _git(here: Path, *args: str) -> subprocess.CompletedProcess | None:
    try:
        return subprocess.run(
            ["git", "-C", str(here), *args],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None


@functools.cache
def git_commit() -> str:
    """The commit of the hertzode source in use: ``HEAD``, ``-dirty`` with local changes.

    "unknown" unless this package's own files are tracked by the repository around
    them (an installed copy inside some other repository is not that repository's).
    """
    here = Path(__file__).resolve().parent
    tracked = _git(here, "ls-files", "--error-unmatch", Path(__file__).name)
    if tracked is None or tracked.returncode != 0:
        return "unknown"
    head = _git(here, "rev-parse", "HEAD")
    if head is None or head.returncode != 0:
        return "unknown"
    status = _git(here, "status", "--porcelain", "--untracked-files=no", "--", ".")
    dirty = status is not None and status.returncode == 0 and status.stdout.strip() != ""
    return head.stdout.strip() + ("-dirty" if dirty else "")


def _reproducible() -> bool:
    return "SOURCE_DATE_EPOCH" in os.environ


def _now() -> str:
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch is not None:
        when = _dt.datetime.fromtimestamp(int(epoch), tz=_dt.UTC)
    else:
        when = _dt.datetime.now(tz=_dt.UTC).replace(microsecond=0)
    return when.isoformat().replace("+00:00", "Z")


def input_hash(attrs: Mapping) -> str:
    """``input_sha256`` of a result with global attributes ``attrs``: a hash of its inputs."""

    def plain(value):
        # a file read back gives numpy scalars (np.float64(1e-08)): hash the Python value
        return value.item() if isinstance(value, np.generic) else value

    h = hashlib.sha256()
    for key in ("method", "case_json", "dt"):
        h.update(f"{key}={plain(attrs.get(key, ''))!r};".encode())
    # a comparison report's inputs are the two results it compares
    for key in ("reference_input_sha256", "other_input_sha256", "other_dts"):
        if key in attrs:
            h.update(f"{key}={plain(attrs[key])!r};".encode())
    return h.hexdigest()


def global_attributes(attrs: Mapping) -> dict:
    """The global attributes of an archive of a result with attributes ``attrs``.

    CF/ACDD attributes first, then provenance, then the result's own attributes, each
    dimensional one with its units beside it (:data:`ATTRIBUTE_UNITS`).  A result read
    back from an archive keeps its ``date_created`` and ``history``.
    """
    created = attrs.get("date_created") or _now()
    history = attrs.get("history")
    if not history:
        history = f"{created} created by hertzode {__version__} (method {attrs.get('method')})"
        if attrs.get("derived_from"):
            history += (
                f" from the case recorded in {attrs['derived_from']} (input_sha256 "
                f"{attrs.get('derived_from_input_sha256', 'unknown')})"
            )
    out = {
        "Conventions": "CF-1.11, ACDD-1.3",
        "title": attrs.get("title", "hertzode result"),
        "summary": "Hertzian granular chain colliding with a static wall",
        "source": f"hertzode {__version__}",
        "history": history,
        "references": REFERENCES,
        "date_created": created,
        "platform": platform.platform(),
        "git_commit": git_commit(),
        **{f"version_{k.replace('-', '_')}": v for k, v in _versions().items()},
    }
    for key, value in attrs.items():
        if key not in out or key in ("title",):
            out[key] = value
    out["input_sha256"] = input_hash(out)
    if _reproducible():
        for key in TIMING_ATTRS:
            out.pop(key, None)
    for key, units in ATTRIBUTE_UNITS.items():
        if key in out:
            out[f"{key}_units"] = units
    out.setdefault("complete", 1)
    return out
