"""How far one trajectory is from another: errors, observed order, tolerance sweeps.

* :func:`compare` measures a result (a Verlet run, another code's output in the hertzode
  layout) against a reference result.
* :func:`convergence` runs the reference once and Verlet at several steps, and fits the
  observed order of convergence of every error.
* :func:`error_estimate` runs the reference at looser tolerances as well and attaches
  per-quantity error estimates to the result (CF ``ancillary_variables``).

All functions are pure: they take and return :class:`xarray.Dataset` objects.

The package: :mod:`.system` (are two results of one system?), :mod:`.compare`
(:func:`compare`), :mod:`.estimates` (:func:`convergence`, :func:`error_estimate`, and
the runs and files of ``hertzode compare`` and ``hertzode run --error-estimate``).
"""

from .compare import (
    ERROR_METRICS,
    WALL_FORCE_CONSISTENCY,
    compare,
    contact_forces_at,
    wall_force_at,
)
from .estimates import (
    VerletStepError,
    check_verlet_steps,
    compare_case,
    convergence,
    error_estimate,
    error_estimate_to_archive,
    write_report,
)
from .system import SAME_SYSTEM_RTOL, check_reference, check_same_system

__all__ = [
    "ERROR_METRICS",
    "SAME_SYSTEM_RTOL",
    "WALL_FORCE_CONSISTENCY",
    "VerletStepError",
    "check_reference",
    "check_same_system",
    "check_verlet_steps",
    "compare",
    "compare_case",
    "contact_forces_at",
    "convergence",
    "error_estimate",
    "error_estimate_to_archive",
    "wall_force_at",
    "write_report",
]
