"""Parameter sweeps of a case on Dask: one machine by default, a cluster on request.

A sweep file (TOML) names a base case and the axes to vary::

    title = "F_A against chain length and wall stiffness"     # optional
    base = "../paper/mono-steel.toml"      # relative to the sweep file, or absolute
    mode = "product"                       # or "zip"; default "product"
    [axes]
    "grains.count" = [1, 2, 3, 5, 10, 20]
    "wall.stiffness" = { geomspace = [7.2e7, 7.2e11], num = 9 }

Axis keys
---------
Any key of the case file, dotted as ``section.key`` (``grains.count``,
``initial.velocity``, ``reference.rtol``, ``time.end`` ...).  Impurities are addressed
as ``impurity.I.key`` with ``I`` the index of the ``[[impurity]]`` table in the base
case, counted from 0, or ``impurity.key`` for the first one; the base case must have
that impurity.

An axis replaces the base's *way of giving* a quantity: ``wall.stiffness`` drops the
base wall's ``material`` (or ``rigid``, or ``youngs_modulus``/``poisson_ratio``);
``wall.youngs_modulus`` or ``grains.density`` on a base that names a ``material``
preset expands the preset into its properties and then changes the one swept;
``impurity.mass`` replaces ``mass_ratio`` and the other way round; ``initial.overlap``
replaces ``gap``, ``initial.wall_overlap`` replaces ``wall_gap``, and one of
``output.samples``/``interval``/``times`` replaces the others.

Axis values
-----------
A non-empty list of values of the key's type (``[1, 2, 3]``; for a key that takes a
list, a list of lists), or a table ``{ linspace = [start, stop], num = n }`` /
``{ geomspace = [start, stop], num = n }`` (both ends included, values rounded to 12
significant digits; real-valued keys only).

``mode = "product"`` runs every combination (the summary has one dimension per axis);
``mode = "zip"`` pairs the i-th values of every axis (all axes of one length; the
summary has one ``point`` dimension).  ``mode`` may also be given inside ``[axes]``.

Running
-------
:func:`sweep` (``hertzode sweep``) validates the axes and then every point's case
before anything runs: a bad axis raises :class:`SweepError` and writes nothing; a
point whose case does not validate is recorded as failed with its message.  Each
remaining point is one task on a ``dask.distributed`` cluster (a ``LocalCluster`` of
single-threaded worker processes unless a scheduler address is given); the worker
writes the point's archive atomically under ``OUTPUT/points/`` as soon as it is done.
``OUTPUT/summary.nc`` holds the collision scalars of every point.

A sweep is resumable: a point whose archive exists, is complete and records exactly
the point's resolved case (``case_json``, also hashed into the file name) is read back,
not run again; failed and missing points are run.  Two sweeps must not write into the
same output folder at the same time.

With ``scheduler=`` the workers must import the same hertzode and see the output
folder at the same path (a shared file system).

The package: :mod:`.spec` reads and validates sweeps (no Dask), :mod:`.run` runs them
on Dask, :mod:`.summary` writes what they found.
"""

from .run import ALLOWED_FAILURES, TEST_KILL_ENV, dask_setup, sweep
from .spec import Axis, Point, SweepError, SweepSpec, load_sweep, sweep_from_dict
from .summary import (
    FAILED,
    MISSING,
    OK,
    STATUS_MEANINGS,
    point_scalars,
    sweep_digest,
    write_summary,
)

__all__ = [
    "ALLOWED_FAILURES",
    "FAILED",
    "MISSING",
    "OK",
    "STATUS_MEANINGS",
    "TEST_KILL_ENV",
    "Axis",
    "Point",
    "SweepError",
    "SweepSpec",
    "dask_setup",
    "load_sweep",
    "point_scalars",
    "sweep",
    "sweep_digest",
    "sweep_from_dict",
    "write_summary",
]
