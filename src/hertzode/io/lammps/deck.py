"""Writing the LAMMPS input deck of a case (the package docstring says what it holds)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path

import numpy as np

from ... import __version__
from ...integrate.run import initial_energy
from ...integrate.verlet import DEFAULT_DT, check_dt, integrate_verlet
from ...model.params import Case
from ...model.system import System, build_system
from ..archive import write_atomic
from ..cases import case_to_json
from .version import (
    DAMPED_MIN_VERSION,
    MIN_VERSION,
    NEW_WALL_FORMULA,
    LammpsError,
    LammpsVersion,
    detect_lammps,
    parse_version,
)

__all__ = [
    "DECK_FILES",
    "DEFAULT_DUMP_ROWS",
    "META_FORMAT",
    "Deck",
    "LammpsExportError",
    "write_deck",
]

#: Names of the deck's files and of LAMMPS's outputs, inside the deck's folder.
DECK_FILES = {
    "input": "in.hertzode",
    "data": "chain.data",
    "meta": "hertzode-lammps.json",
    "dump": "dump.hertzode",
    "final": "final.dump",
    "log": "log.lammps",
}

#: Default cap on dumped atom rows (N x snapshots) when ``every`` is not given.
DEFAULT_DUMP_ROWS = 1_000_000

#: The ``format`` of the deck's description file (``DECK_FILES["meta"]``).
META_FORMAT = "hertzode-lammps-deck"


class LammpsExportError(ValueError):
    """A case (or a target version) the LAMMPS deck cannot express."""


@dataclasses.dataclass(frozen=True)
class Deck:
    """A written LAMMPS deck.

    Attributes
    ----------
    directory : Path
        The folder holding the deck (run LAMMPS there).
    steps : int
        Steps of the run.
    every : int
        Dump interval, steps.
    dt : float
        Step, s.
    end_time : float
        ``steps * dt``, s.
    end_source : str
        Where the end came from: ``"case"`` or ``"collision end"``.
    version : str
        The LAMMPS version the deck was written for.
    types : tuple of int
        Atom type of every grain.
    """

    directory: Path
    steps: int
    every: int
    dt: float
    end_time: float
    end_source: str
    version: str
    types: tuple[int, ...]

    @property
    def input(self) -> Path:
        """The input script."""
        return self.directory / DECK_FILES["input"]


def _run_steps(case: Case, system: System, dt: float) -> tuple[int, str]:
    """Steps of the run: the case's end time, or past the collision's end."""
    if case.end_time is not None:
        k = round(case.end_time / dt)
        if k < 1 or abs(k * dt - case.end_time) > 1e-9 * dt:
            raise LammpsExportError(
                f"cannot express end time {case.end_time!r} s with dt = {dt!r} s in LAMMPS: "
                f"it is {case.end_time / dt!r} steps, and LAMMPS cannot shorten its last step; "
                "give an end time that is a whole number of steps, or another --dt"
            )
        return int(k), "case"
    # LAMMPS runs the same scheme as hertzode's Verlet: its collision ends at the same step
    raw = integrate_verlet(system, dt, end_time=None)
    k = int(raw.counters["steps"])
    return k + max(100, k // 100), "collision end"


def _grain_types(case: Case) -> tuple[list[int], list[tuple[float, float, float, float]]]:
    kinds: dict[tuple[float, float, float, float], int] = {}
    types = []
    for g in case.chain.grains:
        key = (g.mass, g.radius, g.youngs_modulus, g.poisson_ratio)
        if key not in kinds:
            kinds[key] = len(kinds) + 1
        types.append(kinds[key])
    return types, list(kinds)


def _lammps_modulus(k: float, r_eff: float) -> float:
    """E with nu = 0 such that LAMMPS's (4/3) E/2 sqrt(R*) equals ``k``."""
    return 1.5 * k / math.sqrt(r_eff)


def _damping_words(model: str, coefficient: float, limit: bool = False) -> tuple[str, float]:
    """The damping words after ``hertz/material E c nu`` and the coefficient c.

    LAMMPS's damping force is c times its model's factor: ``velocity`` 1,
    ``mass_velocity`` m_eff, ``viscoelastic`` m_eff sqrt(R_eff z), ``tsuji``
    sqrt(m_eff k_n a) with c converted from the restitution e by alpha(e) when the
    coefficients are read (``PairGranular::coeff``, ``FixWallGran`` for the wall), so
    hertzode's c (for tsuji: e) is passed as it is.  Undamped: ``damping velocity``
    with c = 0, no damping force at all.  ``limit``: LAMMPS's ``limit_damping``.
    """
    words = "tangential linear_nohistory 0 0" + (" limit_damping" if limit else "")
    if model == "none":
        return f"damping velocity {words}", 0.0
    return f"damping {model} {words}", float(coefficient)


def _damping_comment(damping) -> str:
    if not damping.active:
        return "#   No damping: 'damping velocity' with the coefficient 0."
    return (
        f"#   Damping {damping.model!r} (hertzode's [damping]): F = k z^(3/2) + eta(z) dz/dt, "
        f"c = {damping.coefficient!r} for grain pairs, {damping.wall!r} for the wall "
        f"({damping.unit})."
    )


def _wall_position(system: System, x1: float) -> float:
    """The wall's x in the deck: 0, or just behind it for a damped grain 1 touching it.

    ``fix wall/gran`` counts a grain at exactly R_1 from the wall as a contact (it skips
    only ``rsq > radius^2``; ``pair granular`` takes ``rsq < radsum^2``), and with a
    damping of power p = 0 that contact carries c dz/dt at zero overlap, where hertzode's
    contact law, like the reference, has no force at z <= 0.  A grain 1 that starts
    exactly touching the wall would get that force at LAMMPS's step 0 and its first
    half kick, off by c v0 dt / (2 m_1) (2e-5 v0 for the paper's grains at c = 2 N s/m).
    So a damped deck moves the wall the least distance behind x = 0 (a few ulps of
    R_1, about 1e-18 m) that makes LAMMPS see no contact there; its overlaps are then
    hertzode's to that distance, far below LAMMPS's own round-off of positions.
    """
    r1 = float(system.radius[0])
    if not system.wall or not system.damped or system.overlap0[0] > 0.0:
        return 0.0
    wall = 0.0
    step = math.ulp(r1)
    while (x1 - wall) * (x1 - wall) <= r1 * r1:
        wall = -step
        step *= 2.0
    return wall


def _positions(system: System) -> np.ndarray:
    """Grain centres at t = 0, m: from the wall, or without one from where grain 1's
    surface is (as :func:`hertzode.model.system.from_state`)."""
    r = system.radius
    z = system.overlap0
    spacing = np.empty_like(z)
    spacing[0] = r[0] - z[0] if system.wall else r[0]
    spacing[1:] = r[:-1] + r[1:] - z[1:]
    return np.cumsum(spacing)


def _target_version(lammps_version: str | None, lmp: str) -> LammpsVersion | None:
    if lammps_version is not None:
        v = parse_version(lammps_version)
    else:
        try:
            v, packages = detect_lammps(lmp)
        except LammpsError:
            return None
        if packages and "GRANULAR" not in packages:
            raise LammpsExportError(
                f"the installed LAMMPS ({v.label}) lacks the GRANULAR package, which "
                "pair_style granular and fix wall/gran need"
            )
    if v.date < MIN_VERSION:
        raise LammpsExportError(
            f"cannot target LAMMPS {v.label}: the deck needs pair_style granular with "
            f"'damping velocity' and fix wall/gran granular, LAMMPS {MIN_VERSION:%d %b %Y} "
            "or newer"
        )
    return v


def _check_damping_version(case: Case, version: LammpsVersion | None) -> None:
    """Refuse a damped deck for a LAMMPS whose damping is not hertzode's (see the
    package docstring): before :data:`DAMPED_MIN_VERSION`, and ``tsuji`` from the
    granular rewrite on (:data:`NEW_WALL_FORMULA`; its newest source scales alpha(e) by
    sqrt(2)).  An unknown target (no ``lmp``) is written for 29 Sep 2021."""
    model = case.damping.model
    if model == "coeff_restitution":
        raise LammpsExportError(
            "`[damping] model` 'coeff_restitution' cannot be written to a deck yet: LAMMPS "
            "has it only in releases after 29 Sep 2021 (the LAMMPS hertzode's decks are "
            "checked on), whose granular package differs; use 'tsuji' for LAMMPS "
            "29 Sep 2021"
        )
    if version is None or model == "none":
        return
    if version.date < DAMPED_MIN_VERSION:
        raise LammpsExportError(
            f"`[damping] model` {model!r} cannot target LAMMPS {version.label}: damped "
            f"decks need LAMMPS {DAMPED_MIN_VERSION:%d %b %Y} or newer, whose damping was "
            "checked against hertzode's (older fix wall/gran lacks mass_velocity and "
            "does not convert tsuji's e)"
        )
    if model == "tsuji" and version.date >= NEW_WALL_FORMULA:
        raise LammpsExportError(
            f"`[damping] model` 'tsuji' cannot target LAMMPS {version.label}: from "
            f"{NEW_WALL_FORMULA:%d %b %Y} on LAMMPS's granular package was rewritten and "
            "its newest tsuji damping is sqrt(2) alpha(e) sqrt(m_eff F_n / z), not the "
            "alpha(e) sqrt(m_eff k) z^(1/4) of 29 Sep 2021 that hertzode integrates; "
            "target LAMMPS 29 Sep 2021 (--lammps-version)"
        )


def _write_text(path: Path, text: str) -> None:
    """One file of the deck, atomically (:func:`hertzode.io.archive.write_atomic`)."""
    write_atomic(path, lambda tmp: tmp.write_text(text, encoding="utf-8"), overwrite=True)


def write_deck(
    case: Case,
    directory: str | Path,
    *,
    dt: float = DEFAULT_DT,
    lammps_version: str | None = None,
    every: int | None = None,
    overwrite: bool = False,
    lmp: str = "lmp",
) -> Deck:
    """Write a LAMMPS input deck that integrates ``case`` with velocity Verlet.

    Parameters
    ----------
    case : Case
        The problem.
    directory : str or Path
        Folder to write (created; must not hold a deck unless ``overwrite``).
    dt : float
        Step, s (default 1e-8, the paper's).
    lammps_version : str, optional
        The LAMMPS to target (``"29 Sep 2021"``, ``"2021-09-29"``, ...); default the
        version of ``lmp`` on PATH, if any.
    every : int, optional
        Dump every ``every`` steps; default 1, or more so the dump holds at most
        :data:`DEFAULT_DUMP_ROWS` atom rows.
    overwrite : bool
        Replace the deck's files in an existing folder (LAMMPS outputs are removed).
    lmp : str
        The LAMMPS executable to detect the version from.

    Returns
    -------
    Deck

    Raises
    ------
    LammpsExportError
        For what the deck cannot express: an end time that is not a whole number of
        steps, a LAMMPS older than :data:`MIN_VERSION` or without GRANULAR, a bad
        ``dt`` or ``every``, an existing deck without ``overwrite``, a damped case for
        a LAMMPS whose damping differs (:func:`_check_damping_version`).
    """
    system = build_system(case)
    try:
        dt = check_dt(dt, system)  # LAMMPS runs the same Verlet: the same step limit
    except ValueError as err:
        raise LammpsExportError(str(err)) from None
    version = _target_version(lammps_version, lmp)
    _check_damping_version(case, version)
    n = system.n
    steps, end_source = _run_steps(case, system, dt)
    if every is None:
        every = max(1, math.ceil(n * (steps + 1) / DEFAULT_DUMP_ROWS))
    elif isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise LammpsExportError(f"`every` must be an integer >= 1 (steps), got {every!r}")
    folder = Path(directory)
    if folder.exists() and not folder.is_dir():
        raise LammpsExportError(f"cannot write the deck: {folder} exists and is not a folder")
    existing = [name for name in DECK_FILES.values() if (folder / name).exists()]
    if existing and not overwrite:
        raise LammpsExportError(
            f"{folder} already holds {', '.join(existing)}; pass --overwrite to replace them"
        )
    if not folder.parent.is_dir():
        raise LammpsExportError(f"cannot write {folder}: folder {folder.parent} does not exist")
    folder.mkdir(exist_ok=True)
    for name in existing:
        (folder / name).unlink()

    types, kinds = _grain_types(case)
    x0 = _positions(system)
    wall_x = _wall_position(system, float(x0[0]))
    r_max = float(system.radius.max())
    end_time = steps * dt
    # room for the chain to fly apart: no grain outruns sqrt(2 E / m_min) + g t
    e0 = max(initial_energy(system), 0.0)
    v_bound = math.sqrt(2.0 * e0 / float(system.mass.min())) + system.gravity * end_time
    travel = v_bound * end_time
    xlo = -2.0 * r_max - (0.0 if system.wall else 2.0 * travel)
    xhi = float(x0[-1] + system.radius[-1]) + 2.0 * travel + 4.0 * r_max
    skin = 0.1 * float(system.radius.min())
    half = 2.0 * r_max + skin

    # stiffnesses: pair of types -> k, R*
    pairs: dict[tuple[int, int], tuple[float, float]] = {}
    for t, (_m, r, e, nu) in enumerate(kinds, 1):
        y = e / (1.0 - nu**2)
        pairs[(t, t)] = ((4.0 / 3.0) * (y / 2.0) * math.sqrt(r / 2.0), r / 2.0)
    for j in range(1, n):
        a, b = sorted((types[j - 1], types[j]))
        r_eff = system.radius[j - 1] * system.radius[j] / (system.radius[j - 1] + system.radius[j])
        pairs[(a, b)] = (float(system.stiffness[j]), float(r_eff))
    k0 = float(system.stiffness[0])
    e_wall = _lammps_modulus(k0, float(system.radius[0]))
    target = version.label if version is not None else "unknown (no lmp found)"

    # data file: exact doubles
    data = [
        f"hertzode {__version__}: {case.title}",
        "",
        f"{n} atoms",
        f"{len(kinds)} atom types",
        "",
        f"{xlo!r} {xhi!r} xlo xhi",
        f"{-half!r} {half!r} ylo yhi",
        f"{-half!r} {half!r} zlo zhi",
        "",
        "Atoms # sphere",
        "",
    ]
    for i in range(n):
        m, r = float(system.mass[i]), float(system.radius[i])
        dens = m / (4.0 / 3.0 * math.pi * r**3)
        data.append(f"{i + 1} {types[i]} {2.0 * r!r} {dens!r} {float(x0[i])!r} 0.0 0.0")
    data += ["", "Velocities", ""]
    for i in range(n):
        data.append(f"{i + 1} {float(system.velocity0[i])!r} 0.0 0.0 0.0 0.0 0.0")
    _write_text(folder / DECK_FILES["data"], "\n".join(data) + "\n")

    damping = case.damping
    pair_model, pair_c = _damping_words(damping.model, damping.coefficient, damping.limit)
    wall_model, wall_c = _damping_words(damping.model, damping.wall, damping.limit)
    lines = [
        f"# LAMMPS input written by hertzode {__version__}: {case.title}",
        f"# target LAMMPS: {target}; run here with: lmp -in {DECK_FILES['input']}",
        f"# {n} grains, dt = {dt!r} s, {steps} steps (end {end_time!r} s, from the "
        f"{end_source}), dump every {every} steps",
        "#",
        "# Stiffness conventions: nu = 0 is passed to every contact, so LAMMPS's pair",
        "#   k = (4/3) E/(2 (1 - nu^2)) sqrt(R*) and its wall",
        f"#   k0 = {version.wall_formula if version else '(4/3) E/(2 (1 - nu)) sqrt(R1)'}"
        " (this version)",
        "#   both equal (4/3) (E/2) sqrt(R*); E = (3/2) k / sqrt(R*) reproduces hertzode's k.",
        "#   Poisson's ratio enters nothing else (no tangential force).",
        _damping_comment(damping),
        "",
        "units si",
        "atom_style sphere",
        "dimension 3",
        "boundary f f f",
        "atom_modify map array",
        f"read_data {DECK_FILES['data']}",
    ]
    for t, (m, r, e, nu) in enumerate(kinds, 1):
        lines.append(
            f"set type {t} mass {m!r}  # grain type {t}: R = {r!r} m, E = {e!r} Pa, nu = {nu!r}"
        )
    lines += ["", "pair_style granular"]
    for (a, b), (k, r_eff) in sorted(pairs.items()):
        lines.append(f"# types {a}-{b}: expected k = {k!r} N/m^1.5 (R* = {r_eff!r} m)")
        lines.append(
            f"pair_coeff {a} {b} hertz/material {_lammps_modulus(k, r_eff)!r} {pair_c!r} 0.0 "
            f"{pair_model}"
        )
    if system.wall:
        lines += [
            "",
            "group wallgrain id 1",
            f"# wall at x = 0 against grain 1: expected k0 = {k0!r} N/m^1.5 (R1 = "
            f"{float(system.radius[0])!r} m)",
            f"fix wall wallgrain wall/gran granular hertz/material {e_wall!r} {wall_c!r} 0.0 "
            f"{wall_model} xplane {wall_x!r} NULL",
        ]
    else:
        lines += ["", "# no wall ([wall] none = true): x = 0 is grain 1's surface at t = 0"]
    lines += ["fix hold all setforce NULL 0.0 0.0"]
    if system.gravity > 0:
        lines.append(f"fix gravity all gravity {system.gravity!r} vector -1.0 0.0 0.0")
    lines += [
        "fix integrate all nve",
        "comm_modify vel yes",
        f"neighbor {skin!r} bin",
        "neigh_modify delay 0 every 1 check yes",
        "run_style verlet",
        f"timestep {dt!r}",
        f"dump traj all custom {every} {DECK_FILES['dump']} id x vx fx",
        "dump_modify traj sort id format float %.17g",
        f"thermo {steps}",
        f"run {steps}",
        f"write_dump all custom {DECK_FILES['final']} id x vx fx modify sort id format float %.17g",
        "",
    ]
    _write_text(folder / DECK_FILES["input"], "\n".join(lines))
    meta = {
        "format": META_FORMAT,
        "format_version": 1,
        "hertzode_version": __version__,
        "title": case.title,
        "case_json": case_to_json(case),
        "case_toml": case.source_text,
        "dt": dt,
        "steps": steps,
        "every": every,
        "end_time": end_time,
        "end_source": end_source,
        "lammps_version_target": target,
        "types": types,
        "expected_k0": k0,
        "expected_pair_stiffness": [[a, b, k] for (a, b), (k, _r) in sorted(pairs.items())],
        "stiffness": [float(k) for k in system.stiffness],
        "wall_x": wall_x,
        "input_sha256": hashlib.sha256(
            (folder / DECK_FILES["input"]).read_bytes() + (folder / DECK_FILES["data"]).read_bytes()
        ).hexdigest(),
    }
    _write_text(folder / DECK_FILES["meta"], json.dumps(meta, indent=1) + "\n")
    return Deck(folder, steps, every, dt, end_time, end_source, target, tuple(types))
