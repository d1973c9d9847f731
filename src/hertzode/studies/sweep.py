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
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import json
import logging
import math
import os
import re
import sys
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ..io.archive import remove_stale_parts
from ..io.cases import SCHEMA, CaseError, case_from_dict, case_to_json, check_table
from ..io.progress import SweepProgress
from ..model.params import Case, material_preset

__all__ = [
    "FAILED",
    "MISSING",
    "OK",
    "Axis",
    "Point",
    "SweepError",
    "SweepSpec",
    "load_sweep",
    "point_scalars",
    "sweep",
    "sweep_from_dict",
]

#: Status flags of the summary's ``status`` variable.
OK, FAILED, MISSING = 0, 1, 2
STATUS_MEANINGS = "ok failed missing"
#: Times a task may lose its worker and be retried before it is recorded as failed
#: (the local cluster's ``distributed.scheduler.allowed-failures``; a cluster given by
#: address keeps its own setting, default 3).
ALLOWED_FAILURES = 1
#: Environment variable read by workers, for tests only: comma-separated
#: ``NAME[@MARKER]`` items; each kills (SIGKILL) the worker process running the point
#: called NAME (:attr:`Point.name`), only once if a MARKER file path is given (the
#: marker is created before the kill).
TEST_KILL_ENV = "HERTZODE_SWEEP_TEST_KILL"

_SWEEP_KEYS = ("title", "base", "mode", "axes")
_MODES = ("product", "zip")
_SPACES = ("linspace", "geomspace")
_NAME_LIMIT = 120

# Families of mutually exclusive ways of giving a quantity, per section: an axis on a
# key of one way removes the keys of the family's other ways from the base.
_WAYS: dict[str, list[list[frozenset[str]]]] = {
    "wall": [
        [
            frozenset({"material"}),
            frozenset({"stiffness"}),
            frozenset({"rigid"}),
            frozenset({"youngs_modulus", "poisson_ratio"}),
        ]
    ],
    "grains": [
        [frozenset({"material"}), frozenset({"density", "youngs_modulus", "poisson_ratio"})]
    ],
    "impurity": [[frozenset({"mass"}), frozenset({"mass_ratio"})]],
    "initial": [
        [frozenset({"gap"}), frozenset({"overlap"})],
        [frozenset({"wall_gap"}), frozenset({"wall_overlap"})],
    ],
    "output": [[frozenset({"samples"}), frozenset({"interval"}), frozenset({"times"})]],
}

_SCALARS = {
    "F_A": ("N", "first maximum of the wall force (F_A)"),
    "t_A": ("s", "time of F_A"),
    "F_B": ("N", "largest later wall-force maximum of a chain with an impurity (F_B)"),
    "t_B": ("s", "time of F_B"),
    "wall_leave_time": ("s", "time grain 1 leaves the wall (last opening of contact 0)"),
    "energy_error": ("1", "largest relative deviation of the total energy"),
    "run_time": ("s", "wall-clock time of the solver (solve_seconds)"),
    "end_time": ("s", "end of the run"),
}


class SweepError(CaseError):
    """A sweep file or specification that cannot be read or does not validate."""


# ------------------------------------------------------------------ specification
@dataclass(frozen=True)
class Axis:
    """One swept case key and its values.

    Attributes
    ----------
    key : str
        The dotted key as written, e.g. ``"grains.count"``.
    path : tuple
        ``(section, key)`` or ``("impurity", index, key)``.
    values : tuple
        The values, in order (Python scalars, strings or lists).
    """

    key: str
    path: tuple
    values: tuple


@dataclass(frozen=True)
class Point:
    """One point of a sweep: its axis values and its resolved case.

    Attributes
    ----------
    index : tuple of int
        Position in the summary (one index per axis; zip mode: ``(i,)``).
    values : tuple
        The value of every axis at this point.
    name : str
        A file-name-safe label, e.g. ``grains.count=5_wall.stiffness=7.2e+09``.
    case : Case or None
        The validated case; None if it does not validate.
    error : str
        Why the case does not validate ("" if it does).
    """

    index: tuple[int, ...]
    values: tuple
    name: str
    case: Case | None
    error: str = ""

    @property
    def case_json(self) -> str:
        """The resolved case as :func:`~hertzode.io.cases.case_to_json` writes it."""
        return case_to_json(self.case) if self.case is not None else ""

    @property
    def digest(self) -> str:
        """SHA-256 of :attr:`case_json` ("" for an invalid case)."""
        if self.case is None:
            return ""
        return hashlib.sha256(self.case_json.encode("utf-8")).hexdigest()

    @property
    def filename(self) -> str:
        """The point's archive name: label, the first 12 hex digits of the hash, ``.nc``."""
        return f"{self.name}_{self.digest[:12]}.nc" if self.case is not None else ""


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: base case mapping, axes, mode.

    Build it with :func:`load_sweep` or :func:`sweep_from_dict`.
    """

    base: dict
    axes: tuple[Axis, ...]
    mode: str = "product"
    title: str = "hertzode sweep"
    base_path: str = ""
    base_text: str = ""
    text: str = ""

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of the summary: one length per axis (product) or ``(n_points,)`` (zip)."""
        if self.mode == "zip":
            return (len(self.axes[0].values),)
        return tuple(len(a.values) for a in self.axes)

    def points(self) -> list[Point]:
        """Every point, with its case built and validated (invalid ones carry the error)."""
        if self.mode == "zip":
            combos = [((i,), tuple(a.values[i] for a in self.axes)) for i in range(self.shape[0])]
        else:
            combos = [
                (idx, tuple(a.values[i] for a, i in zip(self.axes, idx, strict=True)))
                for idx in np.ndindex(*self.shape)
            ]
        return [self._point(tuple(int(i) for i in idx), vals) for idx, vals in combos]

    def _point(self, index: tuple[int, ...], values: tuple) -> Point:
        label = "_".join(f"{a.key}={_fmt(v)}" for a, v in zip(self.axes, values, strict=True))
        name = re.sub(r"[^A-Za-z0-9._=+-]", "-", label)[:_NAME_LIMIT] or "point"
        data = _apply(self.base, self.axes, values)
        desc = ", ".join(f"{a.key} = {_fmt(v)}" for a, v in zip(self.axes, values, strict=True))
        data["title"] = f"{self.base.get('title', 'hertzode case')} [{desc}]"
        try:
            case = case_from_dict(data, source_text=_to_toml(data))
        except CaseError as err:
            return Point(index, values, name, None, f"{desc}: {err}")
        return Point(index, values, name, case)


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list):
        return "[" + ",".join(_fmt(v) for v in value) + "]"
    return str(value)


def _parse_key(key: str, base: dict) -> tuple:
    where = f"axis `{key}`"
    if not isinstance(key, str) or "." not in key:
        raise SweepError(
            f"{where}: an axis key must be `section.key` as in the case file "
            f"(sections: {', '.join(s for s in SCHEMA if s)})"
        )
    parts = key.split(".")
    section = parts[0]
    if section not in SCHEMA or section == "":
        raise SweepError(
            f"{where}: unknown section `{section}`; sections: {', '.join(s for s in SCHEMA if s)}"
        )
    if section == "impurity":
        if len(parts) == 2:
            parts = ["impurity", "0", parts[1]]
        if len(parts) != 3 or not parts[1].isdigit():
            raise SweepError(
                f"{where}: give an impurity key as `impurity.I.key` (I = index of the "
                "[[impurity]] table, from 0) or `impurity.key` (the first one)"
            )
        index = int(parts[1])
        imps = base.get("impurity", [])
        n = 1 if isinstance(imps, dict) else len(imps) if isinstance(imps, list) else 0
        if index >= n:
            raise SweepError(
                f"{where}: the base case has {n} [[impurity]] table(s), so index {index} "
                f"does not exist (indices count from 0)"
            )
        name = parts[2]
        path: tuple = ("impurity", index, name)
    else:
        if len(parts) != 2:
            raise SweepError(f"{where}: an axis key must be `section.key` (one dot)")
        name = parts[1]
        path = (section, name)
    if name not in SCHEMA[section]:
        raise SweepError(
            f"{where}: unknown key `{name}` in [{section}]; known keys: "
            f"{', '.join(sorted(SCHEMA[section]))}"
        )
    return path


def _axis_values(key: str, path: tuple, raw: Any) -> tuple:
    where = f"axis `{key}`"
    section, name = path[0], path[-1]
    types = SCHEMA[section][name]
    if isinstance(raw, dict):
        space = [s for s in _SPACES if s in raw]
        unknown = sorted(set(raw) - {*_SPACES, "num"})
        if unknown or len(space) != 1 or "num" not in raw:
            raise SweepError(
                f"{where}: a table of values must be {{ linspace = [start, stop], num = n }} "
                f"or {{ geomspace = [start, stop], num = n }}, got {raw!r}"
            )
        if float not in types:
            raise SweepError(
                f"{where}: `{name}` takes {'integers' if int in types else 'non-numbers'}; "
                f"{space[0]} gives real numbers: list the values instead"
            )
        ends, num = raw[space[0]], raw["num"]
        if (
            not isinstance(ends, list)
            or len(ends) != 2
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in ends)
            or not all(math.isfinite(v) for v in ends)
        ):
            raise SweepError(f"{where}: {space[0]} must be [start, stop] (two finite numbers)")
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise SweepError(f"{where}: `num` must be an integer >= 1, got {num!r}")
        if space[0] == "geomspace" and not (ends[0] * ends[1] > 0):
            raise SweepError(
                f"{where}: geomspace needs start and stop nonzero and of one sign, got {ends!r}"
            )
        fn = np.linspace if space[0] == "linspace" else np.geomspace
        # 12 significant digits: decades and tenths come out as written (7.2e8, 0.3)
        values = tuple(float(f"{v:.12g}") for v in fn(float(ends[0]), float(ends[1]), num))
    elif isinstance(raw, list):
        if not raw:
            raise SweepError(f"{where}: the list of values is empty; give at least one value")
        values = tuple(raw)
    else:
        raise SweepError(
            f"{where}: values must be a list or a {{ linspace | geomspace = [start, stop], "
            f"num = n }} table, got {raw!r}"
        )
    table_name = "[[impurity]]" if section == "impurity" else f"[{section}]"
    for i, v in enumerate(values, 1):
        try:
            check_table({name: v}, section, table_name)
        except CaseError as err:
            raise SweepError(f"{where}, value {i} of {len(values)}: {err}") from None
    seen: list = []
    for v in values:
        if any(type(v) is type(s) and v == s for s in seen):
            raise SweepError(f"{where}: the value {v!r} is given twice")
        seen.append(v)
    return values


def _family(section: str, name: str) -> tuple[int, int] | None:
    for f, family in enumerate(_WAYS.get(section, [])):
        for w, way in enumerate(family):
            if name in way:
                return f, w
    return None


def _check_ways(axes: Sequence[Axis]) -> None:
    taken: dict[tuple, tuple[int, str]] = {}
    for a in axes:
        fam = _family(a.path[0], a.path[-1])
        if fam is None:
            continue
        slot = (*a.path[:-1], fam[0])
        if slot in taken and taken[slot][0] != fam[1]:
            raise SweepError(
                f"axes `{taken[slot][1]}` and `{a.key}` give the same quantity two ways; "
                "sweep one of them"
            )
        taken.setdefault(slot, (fam[1], a.key))


def _set(table: dict, section: str, name: str, value: Any) -> None:
    """Set ``table[name] = value``, dropping the other ways of giving that quantity."""
    fam = _family(section, name)
    if fam is not None:
        family = _WAYS[section][fam[0]]
        mine = family[fam[1]]
        others = set().union(*(w for i, w in enumerate(family) if i != fam[1]))
        if section in ("wall", "grains") and "material" in others and "material" in table:
            preset = material_preset(table.pop("material"))  # ValueError: point fails
            props = {"youngs_modulus": preset.youngs_modulus, "poisson_ratio": preset.poisson_ratio}
            if section == "grains":
                props["density"] = preset.density
            for k, v in props.items():
                if k in mine:
                    table.setdefault(k, v)
        for k in others:
            table.pop(k, None)
    table[name] = copy.deepcopy(value)


def _apply(base: dict, axes: Sequence[Axis], values: Sequence) -> dict:
    data = copy.deepcopy(base)
    if isinstance(data.get("impurity"), dict):
        data["impurity"] = [data["impurity"]]
    for a, v in zip(axes, values, strict=True):
        section, name = a.path[0], a.path[-1]
        if section == "impurity":
            table = data["impurity"][a.path[1]]
        else:
            table = data.setdefault(section, {})
            if not isinstance(table, dict):
                raise SweepError(f"[{section}] of the base case must be a table")
        try:
            _set(table, section, name, v)
        except ValueError as err:
            # e.g. an unknown material preset in the base: the base is at fault
            raise SweepError(f"axis `{a.key}`: {err}") from None
    return data


def sweep_from_dict(
    data: Mapping[str, Any], *, root: str | Path | None = None, text: str = ""
) -> SweepSpec:
    """Validate a sweep given as a mapping (the parsed sweep file).

    Parameters
    ----------
    data : mapping
        ``base`` (a case file path, or the case itself as a mapping), ``axes`` (a
        mapping of dotted keys to values), optional ``mode`` and ``title``.
    root : str or Path, optional
        Folder a relative ``base`` path is relative to (default: the current folder).
    text : str
        The sweep file as written (recorded in the summary).

    Raises
    ------
    SweepError
        For unknown keys, a missing or invalid base, and every invalid axis.
    """
    unknown = sorted(set(data) - set(_SWEEP_KEYS))
    if unknown:
        raise SweepError(
            f"unknown key(s) {', '.join(f'`{k}`' for k in unknown)} in the sweep; known keys: "
            f"{', '.join(_SWEEP_KEYS)} (axis keys go in the [axes] table)"
        )
    if "base" not in data:
        raise SweepError("the sweep has no `base` (the case file to vary)")
    base_raw, base_path, base_text = data["base"], "", ""
    if isinstance(base_raw, str | Path):
        p = Path(base_raw)
        if not p.is_absolute():
            p = Path(root if root is not None else Path.cwd()) / p
        try:
            base_text = p.read_text(encoding="utf-8")
            base = tomllib.loads(base_text)
        except OSError as err:
            raise SweepError(f"`base`: cannot read case file {p}: {err.strerror}") from err
        except (UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
            raise SweepError(f"`base`: {p} is not a TOML case file: {err}") from err
        base_path = str(p)
    elif isinstance(base_raw, Mapping):
        base = copy.deepcopy(dict(base_raw))
    else:
        raise SweepError(f"`base` must be a case file path or a case table, got {base_raw!r}")
    try:
        case_from_dict(base)
    except CaseError as err:
        raise SweepError(f"`base` ({base_path or 'table'}) is not a valid case: {err}") from err
    axes_raw = data.get("axes")
    if not isinstance(axes_raw, Mapping) or not axes_raw:
        raise SweepError("the sweep needs an [axes] table with at least one axis")
    axes_raw = dict(axes_raw)
    mode = data.get("mode", "product")
    if "mode" in axes_raw:
        if "mode" in data:
            raise SweepError("give `mode` once: at the top or in [axes], not both")
        mode = axes_raw.pop("mode")
    if mode not in _MODES:
        raise SweepError(f"`mode` must be one of {', '.join(_MODES)}, got {mode!r}")
    title = data.get("title", "hertzode sweep")
    if not isinstance(title, str):
        raise SweepError(f"`title` must be a string, got {title!r}")
    axes = []
    paths: dict[tuple, str] = {}
    for key, raw in axes_raw.items():
        path = _parse_key(key, base)
        if path in paths:
            raise SweepError(f"axes `{paths[path]}` and `{key}` are the same key")
        paths[path] = key
        axes.append(Axis(key, path, _axis_values(key, path, raw)))
    if not axes:
        raise SweepError("the sweep needs an [axes] table with at least one axis")
    _check_ways(axes)
    if mode == "zip":
        lengths = {a.key: len(a.values) for a in axes}
        if len(set(lengths.values())) > 1:
            raise SweepError(
                f'mode = "zip" needs axes of one length, got '
                f"{', '.join(f'`{k}`: {n}' for k, n in lengths.items())}"
            )
    return SweepSpec(
        base=base,
        axes=tuple(axes),
        mode=mode,
        title=title,
        base_path=base_path,
        base_text=base_text,
        text=text,
    )


def _base_case_json(spec: SweepSpec) -> str:
    """The base case, resolved, as :func:`hertzode.io.cases.case_to_json` ("" if invalid)."""
    try:
        return case_to_json(case_from_dict(copy.deepcopy(spec.base)))
    except CaseError:
        return ""


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file; a relative ``base`` is relative to the file.

    Raises
    ------
    SweepError
        If the file cannot be read or does not validate; the message names the file.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
        data = tomllib.loads(text)
    except OSError as err:
        raise SweepError(f"cannot read sweep file {path}: {err.strerror}") from err
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise SweepError(f"{path}: not a TOML file: {err}") from err
    try:
        return sweep_from_dict(data, root=path.resolve().parent, text=text)
    except SweepError as err:
        raise SweepError(f"{path}: {err}") from err


# ------------------------------------------------------------------ TOML text of a point
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v) if isinstance(v, int) or math.isfinite(v) else str(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def _to_toml(data: Mapping) -> str:
    """A case mapping as TOML text (scalars, lists, tables, arrays of tables)."""
    head = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict | list)]
    head += [
        f"{k} = {_toml_value(v)}"
        for k, v in data.items()
        if isinstance(v, list) and not (v and isinstance(v[0], dict))
    ]
    body = []
    for k, v in data.items():
        if isinstance(v, dict):
            body.append(f"\n[{k}]")
            body += [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for t in v:
                body.append(f"\n[[{k}]]")
                body += [f"{kk} = {_toml_value(vv)}" for kk, vv in t.items()]
    return "\n".join(head + body) + "\n"


# ------------------------------------------------------------------ one point
def point_scalars(ds: xr.Dataset) -> dict[str, Any]:
    """The collision scalars of one result, as the summary stores them.

    Parameters
    ----------
    ds : xarray.Dataset
        A hertzode result (in memory or opened lazily from an archive).

    Returns
    -------
    dict
        ``F_A``, ``t_A``, ``F_B``, ``t_B`` (:func:`~hertzode.studies.analysis.collision_forces`),
        ``wall_leave_time``, ``energy_error``, ``run_time``, ``end_time``,
        ``n_grains`` and ``final_velocity`` (list, m/s away from the wall).
    """
    from .analysis import collision_forces, final_velocities, wall_leave_time

    out: dict[str, Any] = dict(collision_forces(ds))
    out["wall_leave_time"] = wall_leave_time(ds)
    out["energy_error"] = float(ds.attrs["energy_error"])
    out["run_time"] = float(ds.attrs.get("solve_seconds", math.nan))
    out["end_time"] = float(ds.attrs["end_time"])
    out["n_grains"] = int(ds.attrs["n_grains"])
    out["final_velocity"] = final_velocities(ds).tolist()
    return out


def _test_hook(name: str) -> None:
    for spec in os.environ.get(TEST_KILL_ENV, "").split(","):
        pattern, _, marker = spec.partition("@")
        if pattern != name:
            continue
        if marker:
            if os.path.exists(marker):
                continue
            Path(marker).touch()
        import signal

        os.kill(os.getpid(), signal.SIGKILL)


def _solve_point(case_json: str, source_text: str, path: str, name: str) -> dict[str, Any]:
    """Task run by a worker: solve one point straight into its archive."""
    from ..api import run_to_archive
    from ..io.cases import case_from_json

    _test_hook(name)
    try:
        case = case_from_json(case_json, source_text)
        ds = run_to_archive(case, path, overwrite=True)
        out = point_scalars(ds)
    except Exception as err:  # a failing point is a result, not a crash
        return {"status": FAILED, "message": f"{type(err).__name__}: {err}"}
    out.update(status=OK, message="")
    return out


def _read_done(path: Path, case_json: str) -> dict[str, Any] | None:
    """Scalars of a finished point's archive, or None if it must run (again)."""
    if not path.is_file():
        return None
    try:
        with xr.open_dataset(
            path, engine="netcdf4", decode_times=False, decode_timedelta=False
        ) as ds:
            if int(ds.attrs.get("complete", 0)) != 1 or ds.attrs.get("case_json") != case_json:
                return None
            out = point_scalars(ds)
    except (OSError, ValueError, KeyError, RuntimeError):
        return None
    out.update(status=OK, message="")
    return out


# ------------------------------------------------------------------ running
@contextlib.contextmanager
def _client(workers: int | None, scheduler: str | None, n_tasks: int) -> Iterator[Any]:
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler)
        except (OSError, TimeoutError, ValueError) as err:
            raise SweepError(f"`scheduler`: cannot connect to {scheduler!r}: {err}") from err
        with client:
            yield client
        return
    n = workers if workers is not None else (os.cpu_count() or 1)
    with (
        dask.config.set(
            {
                "distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
                # one task per worker at a time: a worker that dies takes only the point
                # it was running with it, never a queued bystander
                "distributed.scheduler.worker-saturation": 1.0,
            }
        ),
        LocalCluster(
            n_workers=max(1, min(n, n_tasks)),
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            # the scheduler's HTTP routes (health, metrics) listen anyway, by default on
            # 8787: a free port instead, so a second sweep or a notebook's cluster on
            # 8787 makes no "Port 8787 is already in use" warning
            scheduler_kwargs={"dashboard_address": ":0"},
            # workers log a traceback when a heartbeat finds the scheduler gone (at the
            # shutdown after Ctrl-C): not for the user; failed points are reported by
            # the sweep itself (summary `status` and `message`)
            silence_logs=logging.CRITICAL,
            preload=[__name__],
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def dask_setup(worker: Any) -> None:
    """Worker preload of the local cluster: leave Ctrl-C to the sweep's own process.

    A Ctrl-C in a terminal reaches the whole process group; the workers ignore it and
    are shut down by the sweep, which keeps every finished point and writes the summary.
    """
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _describe(exc: BaseException | None) -> str:
    if exc is None:
        return "the task was lost"
    text = f"{type(exc).__name__}: {exc}"
    if type(exc).__name__ == "KilledWorker":
        text += " (the worker process died while running the point, every time it was tried)"
    return text


def _run(
    todo: dict[str, Point],
    points_dir: Path,
    results: dict[str, dict],
    *,
    workers: int | None,
    scheduler: str | None,
    bar: SweepProgress,
) -> None:
    import uuid

    from distributed import as_completed

    with _client(workers, scheduler, len(todo)) as client:
        futures = {}
        for digest, p in todo.items():
            fut = client.submit(
                _solve_point,
                p.case_json,
                p.case.source_text,
                str((points_dir / p.filename).resolve()),
                p.name,
                key=f"hertzode-point-{digest[:12]}-{uuid.uuid4().hex[:8]}",
                pure=False,
            )
            futures[fut] = digest
        try:
            for fut in as_completed(list(futures)):
                digest = futures[fut]
                if fut.status == "finished":
                    r = fut.result()
                else:
                    try:
                        exc = fut.exception()
                    except Exception as err:  # e.g. a cancelled future
                        exc = err
                    r = {"status": FAILED, "message": _describe(exc)}
                results[digest] = r
                bar.update(r["status"] != OK)
                fut.release()
        except BaseException:
            client.cancel(list(futures))
            raise


def sweep(
    sweep_file_or_spec: str | Path | Mapping | SweepSpec,
    output_dir: str | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool | None = None,
    overwrite: bool = False,
) -> xr.Dataset:
    """Run a parameter sweep on Dask and write its summary.

    Parameters
    ----------
    sweep_file_or_spec : str, Path, mapping or SweepSpec
        A sweep file, a mapping as :func:`sweep_from_dict` takes (a relative ``base``
        is then relative to the current folder), or a validated spec.
    output_dir : str or Path
        Folder to write (created): ``points/*.nc`` (one archive per point) and
        ``summary.nc``.  Points already finished there are not run again.
    workers : int, optional
        Worker processes of the local cluster (default: the machine's cores, at most
        one per point to run).  Not with ``scheduler``.
    scheduler : str, optional
        Address of a running ``dask.distributed`` scheduler, e.g.
        ``"tcp://10.0.0.5:8786"``; its workers need hertzode and the output folder at
        the same path.
    progress : bool, optional
        Draw a progress line on stderr; default: when stderr is a terminal.
    overwrite : bool
        Replace a ``summary.nc`` of another sweep in ``output_dir``.  Without it such a
        folder is refused before anything runs (a folder holding this same sweep is
        resumed).  The points of both sweeps stay in ``points/``, each named by the
        hash of its case, so a point common to both is not run twice.

    Returns
    -------
    xarray.Dataset
        The summary, as written to ``output_dir/summary.nc``.

    Raises
    ------
    SweepError
        An invalid sweep (nothing is written), or bad ``workers``/``scheduler``.
    KeyboardInterrupt
        After writing the summary of what finished (the rest is ``missing``).
    """
    if isinstance(sweep_file_or_spec, SweepSpec):
        spec = sweep_file_or_spec
    elif isinstance(sweep_file_or_spec, str | Path):
        spec = load_sweep(sweep_file_or_spec)
    elif isinstance(sweep_file_or_spec, Mapping):
        spec = sweep_from_dict(sweep_file_or_spec)
    else:
        raise SweepError(
            f"a sweep is a file path, a mapping or a SweepSpec, got {type(sweep_file_or_spec)}"
        )
    if workers is not None and scheduler is not None:
        raise SweepError("give `workers` (a local cluster) or `scheduler`, not both")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise SweepError(f"`workers` must be an integer >= 1, got {workers!r}")
    points = spec.points()
    out = Path(output_dir)
    if out.exists() and not out.is_dir():
        raise SweepError(f"the output folder {out} (--output) exists and is not a folder")
    if not overwrite:
        _check_same_sweep(spec, out / "summary.nc")
    points_dir = out / "points"
    points_dir.mkdir(parents=True, exist_ok=True)
    # left by killed workers of this host (a live writer's file, another run of this
    # sweep or a worker on another host, is left alone)
    remove_stale_parts(points_dir)
    results: dict[str, dict] = {}
    todo: dict[str, Point] = {}
    for p in points:
        if p.case is None or p.digest in results or p.digest in todo:
            continue
        done = _read_done(points_dir / p.filename, p.case_json)
        if done is not None:
            results[p.digest] = done
        else:
            todo[p.digest] = p
    bar = SweepProgress(len(todo), len(results), sys.stderr, progress)
    try:
        if todo:
            _run(todo, points_dir, results, workers=workers, scheduler=scheduler, bar=bar)
    finally:
        bar.close()
        summary = _summary(spec, points, results)
        _write_atomic(summary, out / "summary.nc")
    return summary


# ------------------------------------------------------------------ summary
#: Units (UDUNITS) of the numeric case keys a sweep may vary, by their last name.
_KEY_UNITS = {
    "count": "1",
    "diameter": "m",
    "density": "kg m-3",
    "youngs_modulus": "Pa",
    "poisson_ratio": "1",
    "position": "1",
    "mass_ratio": "1",
    "mass": "kg",
    "stiffness": "N m-1.5",
    "velocity": "m s-1",
    "gap": "m",
    "wall_gap": "m",
    "overlap": "m",
    "wall_overlap": "m",
    "gravity": "m s-2",
    "end": "s",
    "rtol": "1",
    "atol_overlap": "m",
    "atol_velocity": "m s-1",
    "max_events": "1",
    "max_order": "1",
    "samples": "1",
    "interval": "s",
}


def _coord_attrs(axis: Axis, values: np.ndarray) -> dict[str, str]:
    """CF attributes of a swept key's coordinate (numbers get their units)."""
    attrs = {"long_name": f"swept case key {axis.key}"}
    units = _KEY_UNITS.get(str(axis.path[-1]))
    if units is not None and values.dtype.kind in "iuf":
        attrs["units"] = units
    return attrs


def sweep_digest(spec: SweepSpec) -> str:
    """SHA-256 of what a sweep computes: its mode, its axes and their values, its base.

    Recorded in the summary (``sweep_sha256``); another sweep into the same folder is
    refused unless it is this one.
    """
    text = json.dumps(
        {
            "mode": spec.mode,
            "axes": [[a.key, [_fmt(v) for v in a.values]] for a in spec.axes],
            "base": _base_case_json(spec),
        },
        sort_keys=True,
    )
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _check_same_sweep(spec: SweepSpec, summary_path: Path) -> None:
    """Raise SweepError if ``summary_path`` holds the summary of another sweep."""
    if not summary_path.exists():
        return
    try:
        with xr.open_dataset(summary_path, engine="netcdf4") as old:
            recorded = old.attrs.get("sweep_sha256")
            title = old.attrs.get("title", "")
            # summaries written before the digest was recorded: the same sweep file
            # text and base case
            # (the texts as written: a later version may resolve the same base case
            # into another case_json)
            same_text = recorded is None and (
                old.attrs.get("sweep_toml") == spec.text
                and old.attrs.get("base_toml") == spec.base_text
            )
    except (OSError, ValueError):
        recorded, title, same_text = None, "", False
    if same_text or recorded == sweep_digest(spec):
        return
    what = f"another sweep ({title!r})" if recorded else "a file that is not this sweep's summary"
    raise SweepError(
        f"--output {summary_path.parent} holds {what} in {summary_path.name}; "
        "choose another folder, or pass --overwrite to replace that summary"
    )


def _coord(axis: Axis) -> np.ndarray:
    vals = axis.values
    if any(isinstance(v, list) for v in vals):
        return np.array([_fmt(v) for v in vals], dtype=object)
    if all(isinstance(v, str) for v in vals):
        return np.array(vals, dtype=object)
    return np.asarray(vals)


def _summary(spec: SweepSpec, points: list[Point], results: dict[str, dict]) -> xr.Dataset:
    from .. import __version__
    from ..io.archive import global_attributes

    shape = spec.shape
    if spec.mode == "zip":
        dims: tuple[str, ...] = ("point",)
        coords: dict[str, Any] = {"point": np.arange(shape[0])}
        for a in spec.axes:
            c = _coord(a)
            coords[a.key] = ("point", c, _coord_attrs(a, c))
    else:
        dims = tuple(a.key for a in spec.axes)
        coords = {}
        for a in spec.axes:
            c = _coord(a)
            coords[a.key] = (a.key, c, _coord_attrs(a, c))
    scal = {k: np.full(shape, np.nan) for k in _SCALARS}
    status = np.full(shape, MISSING, dtype=np.int8)
    message = np.full(shape, "", dtype=object)
    files = np.full(shape, "", dtype=object)
    hashes = np.full(shape, "", dtype=object)
    n_grains = np.zeros(shape, dtype=np.int32)
    sizes = {len(p.case.chain) for p in points if p.case is not None}
    fixed_n = sizes.pop() if len(sizes) == 1 else None
    final_v = np.full((*shape, fixed_n), np.nan) if fixed_n else None
    for p in points:
        i = p.index
        if p.case is None:
            status[i], message[i] = FAILED, f"invalid case: {p.error}"
            continue
        n_grains[i] = len(p.case.chain)
        hashes[i] = p.digest
        r = results.get(p.digest)
        if r is None:
            message[i] = "not run (the sweep was interrupted)"
            continue
        status[i], message[i] = r["status"], r["message"]
        if r["status"] != OK:
            continue
        files[i] = f"points/{p.filename}"
        for k in _SCALARS:
            scal[k][i] = r[k]
        if final_v is not None:
            final_v[i] = r["final_velocity"]
    data_vars: dict[str, Any] = {
        k: (dims, v, {"units": _SCALARS[k][0], "long_name": _SCALARS[k][1]})
        for k, v in scal.items()
    }
    if final_v is not None:
        data_vars["final_velocity"] = (
            (*dims, "grain"),
            final_v,
            {"units": "m s-1", "long_name": "final grain velocity, positive away from the wall"},
        )
        coords["grain"] = (
            "grain",
            np.arange(1, fixed_n + 1),
            {"long_name": "grain, 1 = at the wall"},
        )
    data_vars["n_grains"] = (
        dims,
        n_grains,
        {
            "units": "1",
            "long_name": "number of grains",
            "comment": "0 where the point's case is invalid",
        },
    )
    data_vars["status"] = (
        dims,
        status,
        {
            "long_name": "outcome of the point",
            "flag_values": np.array([OK, FAILED, MISSING], dtype=np.int8),
            "flag_meanings": STATUS_MEANINGS,
        },
    )
    data_vars["message"] = (dims, message, {"long_name": "why the point failed"})
    data_vars["file"] = (dims, files, {"long_name": "the point's archive, relative to the summary"})
    data_vars["input_sha256"] = (
        dims,
        hashes,
        {"long_name": "SHA-256 of the point's resolved case (case_json)"},
    )
    ds = xr.Dataset(data_vars, coords=coords)
    counts = {
        name: int((status == flag).sum()) for flag, name in enumerate(STATUS_MEANINGS.split())
    }
    attrs = {
        "title": spec.title,
        "method": "sweep",
        "sweep_mode": spec.mode,
        "sweep_axes": json.dumps([a.key for a in spec.axes]),
        "sweep_toml": spec.text,
        "base_case": spec.base_path,
        "base_toml": spec.base_text,
        "base_case_json": _base_case_json(spec),
        "sweep_sha256": sweep_digest(spec),
        "hertzode_version": __version__,
        "n_points": int(status.size),
        "n_ok": counts["ok"],
        "n_failed": counts["failed"],
        "n_missing": counts["missing"],
        "complete": int(counts["missing"] == 0),
    }
    ds.attrs = global_attributes(attrs)
    ds.attrs.pop("input_sha256", None)
    ds.attrs["summary"] = "Parameter sweep of a Hertzian granular chain colliding with a wall"
    return ds


def _write_atomic(ds: xr.Dataset, path: Path) -> None:
    from ..io.archive import write_netcdf

    write_netcdf(ds, path, overwrite=True)
