"""TOML case files to validated :class:`~hertzode.model.params.Case` objects.

A case file (``[grains]``, ``[wall]`` and ``[initial]`` are required)::

    title = "Mono-dispersed steel chain on a steel wall"
    [grains]
    count = 20                   # 1 .. 1000000 (hertzode.model.params.MAX_GRAINS)
    diameter = 5.0e-3            # m, > 0
    material = "steel"           # or all of density (kg/m^3, > 0),
                                 # youngs_modulus (Pa, > 0), poisson_ratio (-1 .. 0.5)
    [[impurity]]                 # optional, repeatable; changes one grain
    position = 5                 # required: 1 .. count (1 = the grain at the wall)
    mass_ratio = 0.5             # > 0, or mass = 2.585e-4 (kg, > 0); not both
    # diameter = 6e-3            # m, > 0 (without a mass: the grain's density is kept)
    # youngs_modulus = 1e11      # Pa, > 0;  poisson_ratio = 0.3 (-1 .. 0.5)
    [wall]                       # exactly one of:
    material = "steel"           # or stiffness = 7.2e9 (N/m^1.5, > 0), or rigid = true,
                                 # or youngs_modulus + poisson_ratio (Pa, 1), or
                                 # none = true (no wall: a free chain, no gravity)
    [initial]
    velocity = 0.1               # m/s toward the wall, > 0; or one finite value per
                                 # grain (0 at rest, < 0 moving away; not all 0)
    # striker_velocity = 0.1     # m/s, > 0: instead of velocity, the last grain moving
                                 # toward grain 1, the others at rest (a striker)
    gap = 0.0                    # m between neighbours, >= 0 (or a list of N - 1)
    wall_gap = 0.0               # m between the wall and grain 1, >= 0
    # overlap = 1e-7             # precompression between neighbours, m, >= 0 (or a
                                 # list of N - 1); instead of gap; only when asked for
    # wall_overlap = 0.0         # m, >= 0, between the wall and grain 1; not with wall_gap
    [forces]
    gravity = 0.0                # m/s^2 toward the wall, >= 0 (> 0 needs [time] end)
    [damping]                    # optional: F = k z^(3/2) + eta(z) dz/dt, as LAMMPS
    model = "none"               # "none", "velocity", "mass_velocity", "viscoelastic",
                                 # "tsuji", "coeff_restitution" (hertzode.model.damping)
    # coefficient = 0.0          # c in the model's unit (N s/m, 1/s, 1/(m s)), >= 0;
                                 # for the last two the restitution e, 0 < e <= 1
    # wall_coefficient = 0.0     # the wall contact's own c (default: coefficient)
    # limit = false              # true: LAMMPS's limit_damping, F = max(F, 0)
    [time]
    end = 1.0e-3                 # s, > 0; default: the end of the collision
    [reference]
    rtol = 1e-12                 # 1e-13 .. 1e-3
    # atol_overlap = 1e-18       # m, > 0; default rtol x the overlap scale
    # atol_velocity = 1e-13      # m/s, > 0; default rtol x the largest initial speed
    # method = "Adams"           # "Adams" or "BDF"
    # max_events = 10000000      # integer >= 1: the run stops with an error beyond it
    # backend = "auto"           # "auto", "sksundae", "direct" or "clusters"
    # nonlinear_solver = "auto"  # "auto", "fixedpoint" (not with "sksundae") or "newton"
    # max_order = 8              # integer, 1 .. 12 for Adams, 1 .. 5 for BDF
    [output]                     # one of samples, interval, times (default 1000 samples)
    samples = 2000               # integer >= 2, evenly spaced over the run
    # interval = 1e-7            # s, > 0, from t = 0
    # times = [0.0, 1e-5]        # s, >= 0, strictly increasing, not past [time] end
    event_states = false         # true: also store the full state at every event

Unknown keys and wrong types are rejected with the list of known keys.

Besides each key's own rule, the case as a whole must make sense (see
:mod:`hertzode.model.params`, "Limits"): no contact compressed by a grain radius or more,
initially (``overlap`` < R_i + R_(i+1), ``wall_overlap`` < R_1) or by the collision
(the Hertz compression scale (5 m v0^2 / (4 k))^(2/5) < R), nor by the chain's weight
under ``gravity``; a :class:`~hertzode.model.params.HertzValidityWarning` above a tenth of a
radius; stiffnesses and the compression, time and force scales within 1e-100 .. 1e100
(SI); ``end``, ``times`` and the time to close a gap within 1e12 collision times T,
``interval`` at least 1e-6 T and not past ``end``; samples x grains <= 1e9;
``atol_overlap`` and ``atol_velocity`` <= 1e-3 of the overlap scale and of the largest
initial speed.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..model.damping import Damping
from ..model.params import (
    MAX_GRAINS,
    Case,
    Chain,
    Grain,
    InitialState,
    Material,
    OutputOptions,
    ReferenceOptions,
    Wall,
    material_preset,
)

__all__ = [
    "SCHEMA",
    "CaseError",
    "case_from_dict",
    "case_from_json",
    "case_from_text",
    "case_to_json",
    "check_table",
    "load_case",
]


class CaseError(ValueError):
    """A case file that cannot be read or does not validate."""


_NUM = (int, float)
_NUMS = (int, float, list)
#: Every key a case file may hold: section ("" = top level) -> key -> accepted types.
#: The sweep file's axes and the documentation's key table are checked against it.
SCHEMA: dict[str, dict[str, tuple]] = {
    "": {"title": (str,)},
    "grains": {
        "count": (int,),
        "diameter": _NUM,
        "material": (str,),
        "density": _NUM,
        "youngs_modulus": _NUM,
        "poisson_ratio": _NUM,
    },
    "impurity": {
        "position": (int,),
        "mass_ratio": _NUM,
        "mass": _NUM,
        "diameter": _NUM,
        "youngs_modulus": _NUM,
        "poisson_ratio": _NUM,
    },
    "wall": {
        "material": (str,),
        "stiffness": _NUM,
        "rigid": (bool,),
        "none": (bool,),
        "youngs_modulus": _NUM,
        "poisson_ratio": _NUM,
    },
    "initial": {
        "velocity": _NUMS,
        "striker_velocity": _NUM,
        "gap": _NUMS,
        "wall_gap": _NUM,
        "overlap": _NUMS,
        "wall_overlap": _NUM,
    },
    "forces": {"gravity": _NUM},
    "damping": {
        "model": (str,),
        "coefficient": _NUM,
        "wall_coefficient": _NUM,
        "limit": (bool,),
    },
    "time": {"end": _NUM},
    "reference": {
        "rtol": _NUM,
        "atol_overlap": _NUM,
        "atol_velocity": _NUM,
        "method": (str,),
        "max_events": (int,),
        "backend": (str,),
        "nonlinear_solver": (str,),
        "max_order": (int,),
    },
    "output": {
        "samples": (int,),
        "interval": _NUM,
        "times": (list,),
        "event_states": (bool,),
    },
}
_SECTIONS = [s for s in SCHEMA if s]


def _type_name(types: tuple) -> str:
    names = {int: "integer", float: "number", str: "string", bool: "boolean", list: "list"}
    if types == _NUM:
        return "number"
    if types == _NUMS:
        return "number or list of numbers"
    return " or ".join(names[t] for t in types)


def _article(noun: str) -> str:
    return ("an " if noun[0] in "aeiou" else "a ") + noun


def check_table(table: dict, section: str, where: str) -> dict:
    """Check the keys and value types of one table of ``section`` against
    :data:`SCHEMA`; ``where`` names it in the error (:class:`CaseError`).  Returns it."""
    known = SCHEMA[section]
    for key, value in table.items():
        if section == "" and key in _SECTIONS:
            continue
        if key not in known:
            raise CaseError(
                f"unknown key `{key}` in {where}; known keys: {', '.join(sorted(known))}"
                + (f"; sections: {', '.join(_SECTIONS)}" if section == "" else "")
            )
        types = known[key]
        ok = isinstance(value, types) and not (isinstance(value, bool) and bool not in types)
        if ok and isinstance(value, list):
            ok = all(isinstance(v, _NUM) and not isinstance(v, bool) for v in value)
        if not ok:
            raise CaseError(
                f"`{key}` in {where} must be {_article(_type_name(types))}, "
                f"got {value!r} ({type(value).__name__})"
            )
    return table


def _section(data: dict, name: str, required: bool = False) -> dict:
    if name not in data:
        if required:
            raise CaseError(f"the case has no [{name}] section, which is required")
        return {}
    table = data[name]
    if not isinstance(table, dict):
        raise CaseError(f"[{name}] must be a table, got {table!r}")
    return check_table(table, name, f"[{name}]")


def _keys(names: list[str]) -> str:
    """```a`, `b` and `c```: key names as written in a case file (no list repr)."""
    quoted = [f"`{n}`" for n in names]
    return quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " and " + quoted[-1]


def _material(table: dict, where: str, need_density: bool) -> Material:
    props = [k for k in ("density", "youngs_modulus", "poisson_ratio") if k in table]
    if "material" in table:
        if props:
            raise CaseError(f"{where}: give `material` or {_keys(props)}, not both")
        return material_preset(table["material"])
    needed = ["youngs_modulus", "poisson_ratio"] + (["density"] if need_density else [])
    missing = [k for k in needed if k not in table]
    if missing:
        raise CaseError(
            f"{where}: give `material` or all of {_keys(needed)}; missing {_keys(missing)}"
        )
    # a wall needs no density: none is recorded rather than a made-up one
    return Material(
        density=table.get("density"),
        youngs_modulus=table["youngs_modulus"],
        poisson_ratio=table["poisson_ratio"],
    )


def _scalar_or_tuple(value):
    return tuple(float(v) for v in value) if isinstance(value, list) else value


def case_from_dict(data: dict[str, Any], source_text: str = "") -> Case:
    """Build a :class:`Case` from the parsed TOML mapping.

    The sections are checked one by one and every problem found is reported at once
    (one per part of the case: the grains and impurities, the wall, the initial state,
    the reference and output options, the forces and the time); rules that concern the
    case as a whole are checked once its parts are good.

    Raises
    ------
    CaseError
        For unknown keys, wrong types and every rule of :mod:`hertzode.model.params`; with
        several problems the message lists them, one a line.
    """
    problems: list[str] = []

    def attempt(build: Callable[[], Any]) -> Any:
        try:
            return build()
        except (ValueError, TypeError) as err:  # CaseError included
            problems.append(str(err))
            return None

    attempt(lambda: check_table(data, "", "the case file"))
    chain = attempt(lambda: _chain_of(data))
    wall = attempt(lambda: _wall_of(data))
    initial = attempt(lambda: _initial_of(data, len(chain) if chain is not None else None))
    ref = attempt(lambda: ReferenceOptions(**_section(data, "reference")))
    out = attempt(lambda: _output_of(data))
    gravity = attempt(lambda: _section(data, "forces").get("gravity", 0.0))
    damping = attempt(lambda: Damping(**_section(data, "damping")))
    end_time = attempt(lambda: _section(data, "time").get("end"))
    if problems:
        if len(problems) == 1:
            raise CaseError(problems[0])
        raise CaseError(f"{len(problems)} problems:\n  " + "\n  ".join(problems))
    try:
        return Case(
            chain=chain,
            wall=wall,
            initial=initial,
            gravity=gravity,
            end_time=end_time,
            reference=ref,
            output=out,
            damping=damping,
            title=data.get("title", "hertzode case"),
            source_text=source_text,
        )
    except CaseError:
        raise
    except (ValueError, TypeError) as err:
        raise CaseError(str(err)) from err


def _chain_of(data: dict[str, Any]) -> Chain:
    """The chain of [grains] and its [[impurity]] tables."""
    grains = _section(data, "grains", required=True)
    if "count" not in grains or "diameter" not in grains:
        raise CaseError("[grains] needs `count` and `diameter`")
    material = _material(grains, "[grains]", need_density=True)
    count = grains["count"]
    if count < 1:
        raise CaseError(f"`count` in [grains] must be >= 1, got {count}")
    if count > MAX_GRAINS:
        raise CaseError(
            f"`count` in [grains] must be <= {MAX_GRAINS} (memory; see "
            f"hertzode.model.params.MAX_GRAINS), got {count}"
        )
    chain = Chain((Grain.sphere(grains["diameter"], material),) * count)
    impurities = data.get("impurity", [])
    if isinstance(impurities, dict):
        impurities = [impurities]
    if not isinstance(impurities, list):
        raise CaseError("[[impurity]] must be an array of tables")
    seen: set[int] = set()
    for k, imp in enumerate(impurities, 1):
        if not isinstance(imp, dict):
            raise CaseError(f"[[impurity]] number {k} must be a table")
        check_table(imp, "impurity", f"[[impurity]] number {k}")
        if "position" not in imp:
            raise CaseError(f"[[impurity]] number {k} needs `position`")
        if imp["position"] in seen:
            raise CaseError(f"[[impurity]] number {k}: position {imp['position']} is given twice")
        seen.add(imp["position"])
        changes = [key for key in SCHEMA["impurity"] if key != "position"]
        if not any(key in imp for key in changes):
            raise CaseError(
                f"[[impurity]] number {k} (position {imp['position']}) changes nothing: "
                f"give at least one of {_keys(changes)}"
            )
        chain = chain.with_impurity(
            imp["position"],
            mass=imp.get("mass"),
            mass_ratio=imp.get("mass_ratio"),
            diameter=imp.get("diameter"),
            youngs_modulus=imp.get("youngs_modulus"),
            poisson_ratio=imp.get("poisson_ratio"),
        )
    return chain


def _wall_of(data: dict[str, Any]) -> Wall:
    """The wall of [wall], given one way."""
    wall_t = _section(data, "wall")
    wall_ways = [k for k in ("material", "stiffness", "rigid", "none") if k in wall_t]
    if "youngs_modulus" in wall_t or "poisson_ratio" in wall_t:
        wall_ways.append("youngs_modulus/poisson_ratio")
    for flag in ("rigid", "none"):
        if wall_t.get(flag) is False:
            wall_ways.remove(flag)
    if len(wall_ways) > 1:
        raise CaseError(
            f"the wall is given {len(wall_ways)} ways ({', '.join(wall_ways)}); give one"
        )
    if not wall_ways:
        raise CaseError(
            "[wall] must give the wall one way: `material`, `stiffness`, `rigid = true`, "
            "`youngs_modulus` and `poisson_ratio`, or `none = true` (no wall)"
        )
    if wall_t.get("none"):
        return Wall(none=True)
    if "stiffness" in wall_t:
        return Wall(stiffness=wall_t["stiffness"])
    if wall_t.get("rigid"):
        return Wall(rigid=True)
    return Wall(material=_material(wall_t, "[wall]", need_density=False))


def _initial_of(data: dict[str, Any], count: int | None) -> InitialState:
    """The initial state of [initial]; ``striker_velocity`` is expanded here to one
    speed per grain (``count`` of them, None if [grains] is bad: not checked then)."""
    init = _section(data, "initial", required=True)
    velocity = init.get("velocity")
    if "striker_velocity" in init:
        if velocity is not None:
            raise CaseError(
                "[initial] gives `velocity` and `striker_velocity`; give one (a striker: "
                "the last grain at `striker_velocity` toward grain 1, the others at rest)"
            )
        striker = init["striker_velocity"]
        ok = isinstance(striker, int | float) and not isinstance(striker, bool)
        if not (ok and math.isfinite(striker) and striker > 0):
            raise CaseError(f"`striker_velocity` must be finite and > 0, got {striker!r}")
        if count is None:
            velocity = float(striker)
        elif count < 2:
            raise CaseError(
                f"`striker_velocity` needs at least 2 grains (a striker and a grain it "
                f"hits), got {count}"
            )
        else:
            velocity = [0.0] * (count - 1) + [float(striker)]
    if velocity is None:
        raise CaseError("[initial] needs `velocity` (m/s toward the wall) or `striker_velocity`")
    return InitialState(
        velocity=_scalar_or_tuple(velocity),
        gap=_scalar_or_tuple(init.get("gap", 0.0)),
        wall_gap=init.get("wall_gap", 0.0),
        overlap=_scalar_or_tuple(init["overlap"]) if "overlap" in init else None,
        wall_overlap=init.get("wall_overlap", 0.0),
    )


def _output_of(data: dict[str, Any]) -> OutputOptions:
    """The output options of [output]."""
    out = _section(data, "output")
    if "times" in out:
        out = {**out, "times": tuple(out["times"])}
    return OutputOptions(**out)


def case_from_text(text: str) -> Case:
    """Parse TOML text into a :class:`Case`."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise CaseError(f"not valid TOML: {err}") from err
    return case_from_dict(data, source_text=text)


def load_case(path: str | Path) -> Case:
    """Read and validate a case file.

    Raises
    ------
    CaseError
        If the file cannot be read or does not validate; the message names the file.

    Examples
    --------
    >>> from hertzode import load_case
    >>> case = load_case("cases/paper/mono-steel.toml")
    >>> len(case.chain.grains), case.initial.velocity
    (20, 0.1)
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise CaseError(f"cannot read case file {path}: {err.strerror}") from err
    except UnicodeDecodeError as err:
        raise CaseError(f"{path}: not UTF-8 text: {err}") from err
    try:
        return case_from_text(text)
    except CaseError as err:
        raise CaseError(f"{path}: {err}") from err


def case_to_json(case: Case) -> str:
    """The fully resolved case as canonical JSON (every grain, every option).

    Floats are written with ``repr``, so :func:`case_from_json` rebuilds the case
    exactly; archives store this text (and hash it) so a run can be repeated from the
    file alone.  ``source_text`` (the TOML as written) is left out: archives keep it
    separately.
    """
    data = dataclasses.asdict(case)
    data.pop("source_text", None)
    if not case.damping.active:
        data.pop("damping")  # (an undamped case's record is what it was before damping)
    if not case.wall.none:
        data["wall"].pop("none")  # (and a case with a wall's, before walls could be absent)
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)


def case_from_json(text: str, source_text: str = "") -> Case:
    """Rebuild a :class:`Case` from :func:`case_to_json` output."""
    try:
        d = json.loads(text)
        wall = d["wall"]
        material = Material(**wall["material"]) if wall["material"] is not None else None
        init = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d["initial"].items()}
        out = dict(d["output"])
        if out.get("times") is not None:
            out["times"] = tuple(out["times"])
        grains = d["chain"]["grains"]
        if not isinstance(grains, list):
            raise ValueError("`chain.grains` must be a list of grain records")
        return Case(
            chain=Chain(tuple(Grain.from_record(g, i) for i, g in enumerate(grains, 1))),
            wall=Wall(
                stiffness=wall["stiffness"],
                material=material,
                rigid=wall["rigid"],
                none=wall.get("none", False),
            ),
            initial=InitialState(**init),
            gravity=d["gravity"],
            end_time=d["end_time"],
            reference=ReferenceOptions(**d["reference"]),
            output=OutputOptions(**out),
            damping=Damping(**d.get("damping", {})),
            title=d["title"],
            source_text=source_text,
        )
    except KeyError as err:
        raise CaseError(f"not a hertzode case record: it has no key {err}") from err
    except (TypeError, ValueError) as err:
        raise CaseError(f"not a hertzode case record: {err}") from err
