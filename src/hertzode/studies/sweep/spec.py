"""Sweep files: the axes of a sweep, its points and their cases (no Dask, no netCDF).

:func:`load_sweep` and :func:`sweep_from_dict` validate a sweep (see
:mod:`hertzode.studies.sweep` for the file's format) into a :class:`SweepSpec`;
:meth:`SweepSpec.points` builds every :class:`Point` with its validated case.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...io.cases import SCHEMA, CaseError, case_from_dict, case_to_json, check_table
from ...model.params import Case, material_preset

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


class SweepError(CaseError):
    """A sweep file or specification that cannot be read or does not validate."""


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
        label = "_".join(
            f"{a.key}={format_value(v)}" for a, v in zip(self.axes, values, strict=True)
        )
        name = re.sub(r"[^A-Za-z0-9._=+-]", "-", label)[:_NAME_LIMIT] or "point"
        data = _apply(self.base, self.axes, values)
        desc = ", ".join(
            f"{a.key} = {format_value(v)}" for a, v in zip(self.axes, values, strict=True)
        )
        data["title"] = f"{self.base.get('title', 'hertzode case')} [{desc}]"
        try:
            case = case_from_dict(data, source_text=_to_toml(data))
        except CaseError as err:
            return Point(index, values, name, None, f"{desc}: {err}")
        return Point(index, values, name, case)


def format_value(value: Any) -> str:
    """An axis value as point names, descriptions and the summary write it (floats to 6
    significant digits, booleans as in TOML, lists in brackets)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list):
        return "[" + ",".join(format_value(v) for v in value) + "]"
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
        base_text, base = _read_toml(
            p, f"`base`: cannot read case file {p}", f"`base`: {p} is not a TOML case file"
        )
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


def base_case_json(spec: SweepSpec) -> str:
    """The base case, resolved, as :func:`hertzode.io.cases.case_to_json` ("" if invalid)."""
    try:
        return case_to_json(case_from_dict(copy.deepcopy(spec.base)))
    except CaseError:
        return ""


def _read_toml(path: Path, cannot_read: str, not_toml: str) -> tuple[str, dict]:
    """The text of a TOML file and its tables; SweepError ``cannot_read: why`` if the
    file cannot be read, ``not_toml: why`` if it is not TOML."""
    try:
        text = path.read_text(encoding="utf-8")
        return text, tomllib.loads(text)
    except OSError as err:
        raise SweepError(f"{cannot_read}: {err.strerror}") from err
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise SweepError(f"{not_toml}: {err}") from err


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file; a relative ``base`` is relative to the file.

    Raises
    ------
    SweepError
        If the file cannot be read or does not validate; the message names the file.
    """
    path = Path(path)
    text, data = _read_toml(path, f"cannot read sweep file {path}", f"{path}: not a TOML file")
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
