"""LAMMPS in and out: write an input deck for a case, read LAMMPS's output back.

A real DEM code measured against the reference: :func:`write_deck` writes a LAMMPS
input deck that integrates exactly the case's physics with LAMMPS's velocity Verlet,
and :func:`read_run` turns what LAMMPS wrote into the standard result layout
(:mod:`hertzode.io.dataset`, ``method = "lammps"``), so that
:func:`hertzode.studies.verify.compare` (``hertzode compare CASE --against RUN.nc``) reports
LAMMPS's error against the reference.

The deck
--------
``in.hertzode`` (the input script), ``chain.data`` (atoms and velocities) and
``hertzode-lammps.json`` (what the importer needs: the case, dt, steps, expected
stiffnesses).  Run it in its folder: ``cd DIR && lmp -in in.hertzode``.

* ``units si``, ``atom_style sphere``; atom ``i`` is grain ``i``; one atom type per
  distinct grain (mass, radius, E, nu); masses set exactly with ``set type t mass``.
* Positions and velocities written with ``repr`` (shortest round-trip digits), so
  LAMMPS starts from hertzode's initial state bit for bit.
* ``pair_style granular`` with ``hertz/material E 0 0 damping velocity tangential
  linear_nohistory 0 0``: no damping, no tangential force, so no torque and rotation
  never couples; ``fix nve`` is then translational velocity Verlet (``run_style
  verlet``), the same kick-drift-kick scheme as :mod:`hertzode.integrate.verlet`.
* ``fix wall/gran`` (granular, the same model) on grain 1 for the wall at ``x = 0``,
  ``fix setforce NULL 0 0`` to hold the motion on the x axis, ``fix gravity`` with the
  case's gravity (along ``-x``).

Stiffness conventions
---------------------
hertzode's pair stiffness is ``k = (4/3) Yi Yj/(Yi+Yj) sqrt(R*)`` with ``Y = E/(1-nu^2)``
and ``R* = Ri Rj/(Ri+Rj)``; the wall's is ``k0`` (given, or from the wall's material).

* LAMMPS's grain pair (``pair_coeff i j hertz/material E eta nu``, every version):
  ``k = (4/3) E/(2 (1-nu^2)) sqrt(R*)`` with the E and nu given to that pair.
* LAMMPS's wall (``fix wall/gran granular hertz/material E eta nu``):
  ``k0 = (4/3) E/(2 (1-nu)) sqrt(R1)`` in 29 Sep 2021 (Debian 12; measured), and
  ``(4/3) E/(2 (1-nu^2)) sqrt(R1)`` after the 2023 rewrite of the granular package.

The deck passes ``nu = 0`` to every contact, where all of these agree, and the modulus
``E = (3/2) k / sqrt(R*)`` (``R* = R1`` for the wall): LAMMPS then reproduces the case's
``k0`` and every ``k`` to round-off in every version, and the deck states the
stiffnesses it expects in comments.  Poisson's ratio enters nothing else with zero
damping and zero tangential force.

What the deck cannot express (refused with :class:`LammpsExportError`): an end time
that is not a whole number of steps (LAMMPS cannot shorten its last step as
:mod:`hertzode.integrate.verlet` does) and LAMMPS versions older than :data:`MIN_VERSION`.

Reading back
------------
LAMMPS dumps ``id x vx fx`` every ``every`` steps (``dump.hertzode``) and the final
step (``final.dump``); the log gives the version and the loop time.  Overlaps come from
the dumped positions (as LAMMPS computes them), velocities relative to free flight from
``vx``, the wall impulse from the momentum balance ``J = sum m v - sum m v(0) + g t sum
m`` (Verlet's discrete momentum balance holds exactly), and LAMMPS's own forces ``fx``
are checked against the case's Hertz forces at every sample.  Contact events are
located between the dumped samples as :mod:`hertzode.integrate.verlet` locates them between
steps: on cubic Hermite interpolants of (z, dz/dt) and of the closing speed and its
rate (from ``fx / m``), with the same hysteresis threshold, raised to 64 ulps of the
absolute positions (LAMMPS's overlaps are differences of positions near 0.1 m).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import numba
import numpy as np
import xarray as xr

from .. import __version__
from ..integrate.events import CLOSE, FORCE_MAXIMUM, OPEN
from ..integrate.run import RawRun
from ..integrate.verlet import (
    DEFAULT_DT,
    EVENT_THRESHOLD,
    _hermite,
    _hermite_root,
    check_dt,
    integrate_verlet,
)
from ..model.contact import hertz_force
from ..model.params import Case
from ..model.system import System, build_system, collision_over
from .cases import case_to_json
from .dataset import build_dataset

__all__ = [
    "DECK_FILES",
    "MIN_VERSION",
    "Deck",
    "LammpsError",
    "LammpsExportError",
    "LammpsVersion",
    "detect_lammps",
    "parse_version",
    "read_dump",
    "read_run",
    "run_lammps",
    "write_deck",
]

#: Oldest LAMMPS the deck targets: pair granular, fix wall/gran granular, damping velocity.
MIN_VERSION = _dt.date(2020, 10, 29)

#: From this version on the granular wall uses 1 - nu^2 (only stated; the deck's nu = 0).
NEW_WALL_FORMULA = _dt.date(2023, 2, 8)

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

#: Largest LAMMPS-vs-case force difference accepted on import, relative to the peak force.
FORCE_CHECK_TOLERANCE = 1e-7

_ULP_FACTOR = 64.0 * 2.220446049250313e-16
_META_FORMAT = "hertzode-lammps-deck"
_MONTHS = {
    m: i for i, m in enumerate(("Jan Feb Mar Apr May Jun Jul Aug Sep Oct Nov Dec").split(), 1)
}


class LammpsError(ValueError):
    """LAMMPS output that cannot be read, or a LAMMPS that cannot be used."""


class LammpsExportError(ValueError):
    """A case (or a target version) the LAMMPS deck cannot express."""


# ------------------------------------------------------------------ versions
@dataclasses.dataclass(frozen=True)
class LammpsVersion:
    """A LAMMPS release.

    Attributes
    ----------
    date : datetime.date
        The release date LAMMPS names itself by.
    label : str
        As LAMMPS prints it, e.g. ``"29 Sep 2021 - Update 2"``.
    """

    date: _dt.date
    label: str

    @property
    def wall_formula(self) -> str:
        """LAMMPS's granular hertz/material wall stiffness in this version."""
        if self.date >= NEW_WALL_FORMULA:
            return "(4/3) E/(2 (1 - nu^2)) sqrt(R1)"
        return "(4/3) E/(2 (1 - nu)) sqrt(R1)"


def parse_version(text: str) -> LammpsVersion:
    """Parse a LAMMPS version: ``"29 Sep 2021"``, ``"29Sep2021"``, ``"2021-09-29"``, ...

    Also accepts ``lmp -h`` banners and log first lines (``"LAMMPS (29 Sep 2021 -
    Update 2)"``) and ``stable_29Sep2021_update2``.

    Raises
    ------
    LammpsError
        If no date can be found in ``text``.
    """
    s = str(text).strip()
    m = re.search(r"(\d{4})-(\d{2})-(\d{2})", s)
    if m:
        try:
            d = _dt.date(int(m[1]), int(m[2]), int(m[3]))
        except ValueError:
            raise LammpsError(f"not a LAMMPS version date: {text!r}") from None
        return LammpsVersion(d, s)
    m = re.search(r"(\d{1,2})\s*([A-Z][a-z]{2})[a-z]*\s*(\d{4})((?:\s*-\s*Update\s*\d+)?)", s)
    if m is None:
        m2 = re.search(r"(\d{1,2})([A-Z][a-z]{2})(\d{4})(_update\d+)?", s)
        if m2 is None:
            raise LammpsError(
                f"cannot read a LAMMPS version from {text!r}; give it as e.g. '29 Sep 2021' "
                "or '2021-09-29'"
            )
        m = m2
    month = _MONTHS.get(m[2])
    if month is None:
        raise LammpsError(f"unknown month {m[2]!r} in LAMMPS version {text!r}")
    try:
        d = _dt.date(int(m[3]), month, int(m[1]))
    except ValueError:
        raise LammpsError(f"not a LAMMPS version date: {text!r}") from None
    label = f"{int(m[1])} {m[2]} {m[3]}"
    upd = re.search(r"update\s*(\d+)", s[m.start() :], flags=re.IGNORECASE)
    if upd:
        label += f" - Update {upd[1]}"
    return LammpsVersion(d, label)


def detect_lammps(lmp: str = "lmp") -> tuple[LammpsVersion, tuple[str, ...]]:
    """Version and installed packages of the LAMMPS executable ``lmp`` (``lmp -h``).

    Raises
    ------
    LammpsError
        If ``lmp`` is not found, fails, or prints no version.
    """
    exe = shutil.which(lmp)
    if exe is None:
        raise LammpsError(
            f"LAMMPS executable {lmp!r} not found on PATH; install LAMMPS or give --lammps-version"
        )
    try:
        r = subprocess.run([exe, "-h"], capture_output=True, text=True, timeout=60, check=False)
    except (OSError, subprocess.SubprocessError) as err:
        raise LammpsError(f"cannot run {exe} -h: {err}") from err
    out = r.stdout
    m = re.search(r"Parallel Simulator\s*-\s*(.+)", out)
    if m is None:
        raise LammpsError(f"{exe} -h printed no LAMMPS version")
    version = parse_version(m[1])
    pk = re.search(r"Installed packages:\s*\n(.*?)\n\s*\n", out, flags=re.DOTALL)
    packages = tuple(pk[1].split()) if pk else ()
    return version, packages


# ------------------------------------------------------------------ deck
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


def _check_dt(dt) -> float:
    try:
        v = float(dt)
    except (TypeError, ValueError):
        raise LammpsExportError(f"`dt` must be a number, got {dt!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise LammpsExportError(f"`dt` must be finite and > 0, got {dt!r}")
    return v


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


def _positions(system: System) -> np.ndarray:
    r = system.radius
    z = system.overlap0
    spacing = np.empty_like(z)
    spacing[0] = r[0] - z[0]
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


def _write_text(path: Path, text: str) -> None:
    """One file of the deck, atomically (:func:`hertzode.io.archive.write_atomic`)."""
    from .archive import write_atomic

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
        ``dt`` or ``every``, an existing deck without ``overwrite``.
    """
    dt = _check_dt(dt)
    version = _target_version(lammps_version, lmp)
    system = build_system(case)
    try:
        check_dt(dt, system)  # LAMMPS runs the same Verlet: the same step limit
    except ValueError as err:
        raise LammpsExportError(str(err)) from None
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
    r_max = float(system.radius.max())
    end_time = steps * dt
    # room for the chain to fly apart: no grain outruns sqrt(2 E / m_min) + g t
    from ..integrate.run import initial_energy

    e0 = max(initial_energy(system), 0.0)
    v_bound = math.sqrt(2.0 * e0 / float(system.mass.min())) + system.gravity * end_time
    travel = v_bound * end_time
    xlo = -2.0 * r_max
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

    model = "damping velocity tangential linear_nohistory 0 0"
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
        "#   Poisson's ratio enters nothing else: no damping, no tangential force.",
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
            f"pair_coeff {a} {b} hertz/material {_lammps_modulus(k, r_eff)!r} 0.0 0.0 {model}"
        )
    lines += [
        "",
        "group wallgrain id 1",
        f"# wall at x = 0 against grain 1: expected k0 = {k0!r} N/m^1.5 (R1 = "
        f"{float(system.radius[0])!r} m)",
        f"fix wall wallgrain wall/gran granular hertz/material {e_wall!r} 0.0 0.0 {model} "
        "xplane 0.0 NULL",
        "fix hold all setforce NULL 0.0 0.0",
    ]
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
        "format": _META_FORMAT,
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
        "input_sha256": hashlib.sha256(
            (folder / DECK_FILES["input"]).read_bytes() + (folder / DECK_FILES["data"]).read_bytes()
        ).hexdigest(),
    }
    _write_text(folder / DECK_FILES["meta"], json.dumps(meta, indent=1) + "\n")
    return Deck(folder, steps, every, dt, end_time, end_source, target, tuple(types))


def run_lammps(directory: str | Path, *, lmp: str = "lmp", timeout: float | None = None) -> float:
    """Run LAMMPS on the deck in ``directory``; returns the wall-clock seconds.

    Raises
    ------
    LammpsError
        If ``lmp`` is not found or LAMMPS fails (its ERROR line is quoted).
    """
    import time

    exe = shutil.which(lmp)
    if exe is None:
        raise LammpsError(f"LAMMPS executable {lmp!r} not found on PATH")
    folder = Path(directory)
    start = time.perf_counter()
    r = subprocess.run(
        [exe, "-in", DECK_FILES["input"], "-log", DECK_FILES["log"], "-screen", "none"],
        cwd=folder,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )
    seconds = time.perf_counter() - start
    if r.returncode != 0:
        err = _log_error(folder / DECK_FILES["log"]) or (r.stderr or r.stdout).strip()[-500:]
        raise LammpsError(f"LAMMPS failed in {folder} (exit status {r.returncode}): {err}")
    return seconds


# ------------------------------------------------------------------ reading
@dataclasses.dataclass
class Dump:
    """Snapshots of a LAMMPS ``custom`` dump with columns ``id x vx fx``.

    Attributes
    ----------
    steps : ndarray of int64, shape (n_snapshots,)
    x, vx, fx : ndarray, shape (n_snapshots, N)
        Rows ordered by atom id.
    """

    steps: np.ndarray
    x: np.ndarray
    vx: np.ndarray
    fx: np.ndarray


_COLUMNS = ("id", "x", "vx", "fx")


def read_dump(path: str | Path, n_atoms: int) -> Dump:
    """Read a LAMMPS text dump of ``n_atoms`` atoms with columns ``id x vx fx``.

    Raises
    ------
    LammpsError
        For a missing, malformed or truncated file; the message names the file and
        the line (1-based).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise LammpsError(f"{path}: no such file (did LAMMPS run in this folder?)") from None
    except (OSError, UnicodeDecodeError) as err:
        raise LammpsError(f"{path}: cannot read: {err}") from err
    lines = text.split("\n")
    if not text:
        raise LammpsError(f"{path}: empty dump (LAMMPS wrote nothing)")
    if lines[-1] != "":
        raise LammpsError(
            f"{path}, line {len(lines)}: the file ends inside this line (truncated: LAMMPS "
            f"ends every line with a newline), got {lines[-1]!r}"
        )
    lines.pop()
    snap = 9 + n_atoms
    steps: list[int] = []
    rows: list[str] = []
    first_rows: list[int] = []
    i = 0

    def need(k: int, what: str) -> str:
        if k >= len(lines):
            raise LammpsError(
                f"{path}, line {k + 1}: the file ends early (truncated): expected {what}"
            )
        return lines[k]

    while i < len(lines):
        start = i
        for off, want in ((0, "ITEM: TIMESTEP"), (2, "ITEM: NUMBER OF ATOMS")):
            got = need(start + off, f"'{want}'").strip()
            if got != want:
                raise LammpsError(f"{path}, line {start + off + 1}: expected '{want}', got {got!r}")
        tok = need(start + 1, "a timestep").strip()
        try:
            step = int(tok)
        except ValueError:
            raise LammpsError(
                f"{path}, line {start + 2}: expected a timestep (integer), got {tok!r}"
            ) from None
        if steps and step <= steps[-1]:
            raise LammpsError(
                f"{path}, line {start + 2}: timestep {step} does not follow {steps[-1]}"
            )
        tok = need(start + 3, "the number of atoms").strip()
        if tok != str(n_atoms):
            raise LammpsError(
                f"{path}, line {start + 4}: expected {n_atoms} atoms (the case's grains), "
                f"got {tok!r}"
            )
        got = need(start + 4, "'ITEM: BOX BOUNDS'")
        if not got.startswith("ITEM: BOX BOUNDS"):
            raise LammpsError(f"{path}, line {start + 5}: expected 'ITEM: BOX BOUNDS', got {got!r}")
        got = need(start + 8, "'ITEM: ATOMS id x vx fx'")
        if got.split() != ["ITEM:", "ATOMS", *_COLUMNS]:
            raise LammpsError(
                f"{path}, line {start + 9}: expected 'ITEM: ATOMS id x vx fx', got {got!r}"
            )
        if start + snap > len(lines):
            raise LammpsError(
                f"{path}, line {len(lines) + 1}: the file ends inside the snapshot of step "
                f"{step} (truncated): {len(lines) - start - 9} of {n_atoms} atom rows"
            )
        first_rows.append(start + 9)
        rows.extend(lines[start + 9 : start + snap])
        steps.append(step)
        i = start + snap
    table = _parse_rows(rows)
    ok = table is not None and table.shape == (len(rows), 4) and bool(np.isfinite(table).all())
    if not ok:
        for s, row0 in enumerate(first_rows):
            for k in range(n_atoms):
                line = lines[row0 + k]
                parts = line.split()
                try:
                    vals = [float(p) for p in parts]
                except ValueError:
                    vals = []
                if len(vals) != 4 or not all(math.isfinite(v) for v in vals):
                    raise LammpsError(
                        f"{path}, line {row0 + k + 1}: expected 4 finite numbers "
                        f"(id x vx fx) in the snapshot of step {steps[s]}, got {line!r}"
                    )
        table = np.array([[float(p) for p in r.split()] for r in rows], dtype=np.float64)
    table = table.reshape(len(steps), n_atoms, 4)
    ids = table[:, :, 0]
    want = np.arange(1, n_atoms + 1)
    bad = np.nonzero((ids != want[None, :]).any(axis=1))[0]
    if bad.size:
        s = int(bad[0])
        k = int(np.nonzero(ids[s] != want)[0][0])
        raise LammpsError(
            f"{path}, line {first_rows[s] + k + 1}: expected atom id {k + 1} (rows sorted "
            f"by id, dump_modify sort id), got {lines[first_rows[s] + k]!r}"
        )
    return Dump(
        steps=np.array(steps, dtype=np.int64),
        x=np.ascontiguousarray(table[:, :, 1]),
        vx=np.ascontiguousarray(table[:, :, 2]),
        fx=np.ascontiguousarray(table[:, :, 3]),
    )


def _parse_rows(rows: list[str]) -> np.ndarray | None:
    """Rows of 4 numbers as an array (pandas' C parser, round-trip exact), or None."""
    import io

    import pandas as pd

    if not rows:
        return np.empty((0, 4))
    # pandas before 3.1 rounds in its default float parser (up to ~1e-12 relative);
    # 3.1 parses round-trip exact by default and deprecates asking for it
    major_minor = tuple(int(re.match(r"\d+", part)[0]) for part in pd.__version__.split(".")[:2])
    exact = {} if major_minor >= (3, 1) else {"float_precision": "round_trip"}
    try:
        frame = pd.read_csv(
            io.StringIO("\n".join(rows)),
            sep=" ",
            header=None,
            dtype=np.float64,
            engine="c",
            skipinitialspace=True,
            **exact,
        )
    except (ValueError, pd.errors.ParserError):
        return None
    return frame.to_numpy(dtype=np.float64)


def _log_error(path: Path) -> str | None:
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return None
    for line in text.splitlines():
        if line.startswith("ERROR"):
            return line.strip()
    return None


def _read_log(path: Path) -> tuple[LammpsVersion, float, int]:
    """Version, loop seconds and steps of a LAMMPS log."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        raise LammpsError(
            f"{path}: no such file; run LAMMPS in the deck's folder with its default log "
            "(lmp -in in.hertzode)"
        ) from None
    lines = text.splitlines()
    if not lines or not lines[0].startswith("LAMMPS ("):
        raise LammpsError(
            f"{path}, line 1: expected 'LAMMPS (<version>)', got {lines[0] if lines else ''!r}"
        )
    version = parse_version(lines[0][len("LAMMPS (") :].rstrip(")"))
    for no, line in enumerate(lines, 1):
        if line.startswith("ERROR"):
            raise LammpsError(f"{path}, line {no}: LAMMPS stopped: {line.strip()}")
    loops = [
        (no, re.match(r"Loop time of (\S+) on \d+ procs for (\d+) steps", line))
        for no, line in enumerate(lines, 1)
    ]
    loops = [(no, m) for no, m in loops if m]
    if not loops:
        raise LammpsError(f"{path}: the run did not finish (no 'Loop time' line)")
    _no, m = loops[-1]
    return version, float(m[1]), int(m[2])


def _read_meta(folder: Path) -> dict:
    path = folder / DECK_FILES["meta"]
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise LammpsError(
            f"{path}: no such file; {folder} does not hold a deck written by "
            "`hertzode lammps export`"
        ) from None
    except (OSError, ValueError) as err:
        raise LammpsError(f"{path}: not a hertzode deck description: {err}") from err
    if not isinstance(meta, dict) or meta.get("format") != _META_FORMAT:
        raise LammpsError(f"{path}: not a hertzode deck description (format field)")
    return meta


def _check_same_case(system: System, deck_system: System, folder: Path) -> None:
    fields = {
        "mass": "mass",
        "radius": "radius",
        "stiffness": "stiffness",
        "velocity0": "initial velocity",
        "overlap0": "initial overlap",
    }
    for name, label in fields.items():
        a, b = getattr(system, name), getattr(deck_system, name)
        if a.shape != b.shape:
            raise LammpsError(
                f"the case has {a.size} grains but the deck in {folder} was written for {b.size}"
            )
        diff = np.nonzero(a != b)[0]
        if diff.size:
            i = int(diff[0])
            what = "contact" if name in ("stiffness", "overlap0") else "grain"
            idx = i if what == "contact" else i + 1
            raise LammpsError(
                f"the case differs from the one the deck in {folder} was written for: "
                f"the {label} of {what} {idx} is {float(a[i])!r}, the deck's is {float(b[i])!r}"
            )
    if system.gravity != deck_system.gravity:
        raise LammpsError(
            f"the case differs from the one the deck in {folder} was written for: `gravity` "
            f"is {system.gravity!r}, the deck's is {deck_system.gravity!r}"
        )


@numba.njit(cache=True)
def _sample_events(t, Z, S, C, stiffness, eps, closed0, ended):
    """Contact events between samples; see the module docstring and hertzode.integrate.verlet."""
    ns, n = Z.shape
    cap = 64 + 4 * n
    ev_t = np.empty(cap)
    ev_c = np.empty(cap, dtype=np.int64)
    ev_k = np.empty(cap, dtype=np.int64)
    ev_f = np.empty(cap)
    m = 0
    state = closed0.copy()
    pending = np.full(n, np.nan)
    zpeak = np.maximum(Z[0], 0.0)
    for i in range(1, ns):
        h = t[i] - t[i - 1]
        for j in range(n):
            if m + 3 > ev_t.size:
                ev_t = np.concatenate((ev_t, np.empty(ev_t.size)))
                ev_c = np.concatenate((ev_c, np.empty(ev_c.size, dtype=np.int64)))
                ev_k = np.concatenate((ev_k, np.empty(ev_k.size, dtype=np.int64)))
                ev_f = np.concatenate((ev_f, np.empty(ev_f.size)))
            z0 = Z[i - 1, j]
            z1 = Z[i, j]
            s0 = S[i - 1, j]
            s1 = S[i, j]
            e = eps[j]
            if state[j] == 1:
                if z1 > zpeak[j]:
                    zpeak[j] = z1
                if z0 >= 0.0 and z1 < 0.0:
                    pending[j] = t[i - 1] + h * _hermite_root(z0, s0, z1, s1, h)
                elif z1 >= 0.0:
                    pending[j] = np.nan
                if s0 > 0.0 and s1 <= 0.0 and max(z0, z1) > e:
                    th = _hermite_root(s0, C[i - 1, j], s1, C[i, j], h)
                    zm = _hermite(z0, s0, z1, s1, h, th)
                    ev_t[m] = t[i - 1] + h * th
                    ev_c[m] = j
                    ev_k[m] = FORCE_MAXIMUM
                    ev_f[m] = hertz_force(stiffness[j], zm)
                    m += 1
                if z1 < 0.0 and pending[j] == pending[j] and z1 <= -e:
                    ev_t[m] = pending[j]
                    ev_c[m] = j
                    ev_k[m] = OPEN
                    ev_f[m] = 0.0
                    m += 1
                    state[j] = 0
                    pending[j] = np.nan
            else:
                if z0 < 0.0 and z1 >= 0.0:
                    pending[j] = t[i - 1] + h * _hermite_root(z0, s0, z1, s1, h)
                elif z1 < 0.0:
                    pending[j] = np.nan
                if z1 > 0.0 and pending[j] == pending[j] and z1 >= e:
                    ev_t[m] = pending[j]
                    ev_c[m] = j
                    ev_k[m] = CLOSE
                    ev_f[m] = 0.0
                    m += 1
                    state[j] = 1
                    zpeak[j] = z1
                    pending[j] = np.nan
    if ended:
        for j in range(n):
            if m + 1 > ev_t.size:
                break
            if state[j] == 1 and pending[j] == pending[j] and zpeak[j] > eps[j]:
                ev_t[m] = pending[j]
                ev_c[m] = j
                ev_k[m] = OPEN
                ev_f[m] = 0.0
                m += 1
    return ev_t[:m], ev_c[:m], ev_k[:m], ev_f[:m]


def read_run(directory: str | Path, case: Case | None = None) -> xr.Dataset:
    """Read a LAMMPS run of a deck written by :func:`write_deck` into a result Dataset.

    Parameters
    ----------
    directory : str or Path
        The deck's folder, after ``lmp -in in.hertzode`` ran there.
    case : Case, optional
        The case; it must be the deck's (checked grain by grain).  Default: the case
        recorded in the deck.

    Returns
    -------
    xarray.Dataset
        The standard layout, ``method = "lammps"``, with attributes ``dt``,
        ``lammps_version``, ``dump_every``, ``lammps_force_check`` (largest difference
        of LAMMPS's forces from the case's Hertz forces over the samples, relative to
        the peak force) and ``event_detection``.

    Raises
    ------
    LammpsError
        For a folder without a deck, a failed or unfinished LAMMPS run, a malformed or
        truncated dump (file and line named), a case that is not the deck's, or LAMMPS
        forces that disagree with the case's stiffnesses.
    """
    from .cases import case_from_json

    folder = Path(directory)
    meta = _read_meta(folder)
    deck_case = case_from_json(meta["case_json"], meta.get("case_toml", ""))
    if case is None:
        case = deck_case
    system = build_system(case)
    _check_same_case(system, build_system(deck_case), folder)
    n = system.n
    dt = float(meta["dt"])
    steps = int(meta["steps"])
    version, loop_seconds, loop_steps = _read_log(folder / DECK_FILES["log"])
    if loop_steps != steps:
        raise LammpsError(
            f"{folder / DECK_FILES['log']}: LAMMPS ran {loop_steps} steps, the deck asks "
            f"for {steps}"
        )
    dump = read_dump(folder / DECK_FILES["dump"], n)
    final = read_dump(folder / DECK_FILES["final"], n)
    if final.steps.size != 1 or int(final.steps[0]) != steps:
        raise LammpsError(
            f"{folder / DECK_FILES['final']}: expected one snapshot of step {steps}, got "
            f"steps {final.steps.tolist()}"
        )
    if dump.steps[0] != 0:
        raise LammpsError(
            f"{folder / DECK_FILES['dump']}, line 2: the first snapshot must be step 0, "
            f"got {int(dump.steps[0])}"
        )
    if dump.steps[-1] > steps:
        raise LammpsError(
            f"{folder / DECK_FILES['dump']}: step {int(dump.steps[-1])} is past the run's "
            f"{steps} steps"
        )
    if dump.steps[-1] != steps:
        dump = Dump(
            np.append(dump.steps, final.steps),
            np.vstack((dump.x, final.x)),
            np.vstack((dump.vx, final.vx)),
            np.vstack((dump.fx, final.fx)),
        )
    t = dump.steps.astype(np.float64) * dt
    r = system.radius
    x = dump.x
    z = np.empty_like(x)
    z[:, 0] = r[0] - x[:, 0]
    z[:, 1:] = (r[:-1] + r[1:])[None, :] - (x[:, 1:] - x[:, :-1])
    v = dump.vx
    acc = dump.fx / system.mass[None, :]
    g = system.gravity

    # LAMMPS's own forces against the case's Hertz forces
    fc = np.where(z > 0.0, system.stiffness[None, :] * np.maximum(z, 0.0) ** 1.5, 0.0)
    f_case = fc - np.concatenate((fc[:, 1:], np.zeros((t.size, 1))), axis=1)
    f_case = f_case - g * system.mass[None, :]
    peak = max(float(np.abs(fc).max()), 1e-300)
    force_check = float(np.abs(dump.fx - f_case).max()) / peak
    if force_check > FORCE_CHECK_TOLERANCE:
        s, j = np.unravel_index(int(np.argmax(np.abs(dump.fx - f_case))), f_case.shape)
        raise LammpsError(
            f"LAMMPS's forces in {folder / DECK_FILES['dump']} differ from the case's Hertz "
            f"forces by {force_check:.3e} of the peak force (grain {j + 1} at step "
            f"{int(dump.steps[s])}: {float(dump.fx[s, j])!r} N against {float(f_case[s, j])!r} N): "
            "the deck "
            "does not give the case's stiffnesses"
        )

    y = np.empty((t.size, system.n_state))
    mom = (system.mass[None, :] * v).sum(axis=1)
    y[:, 0] = mom - float((system.mass * system.velocity0).sum()) + g * t * system.mass.sum()
    y[:, 1::2] = z
    y[:, 2::2] = v - (system.velocity0[None, :] - g * t[:, None])

    s = np.empty_like(z)
    s[:, 0] = -v[:, 0]
    s[:, 1:] = v[:, :-1] - v[:, 1:]
    c = np.empty_like(z)
    c[:, 0] = -acc[:, 0]
    c[:, 1:] = acc[:, :-1] - acc[:, 1:]
    xa = np.abs(x).max(axis=0)
    xpair = np.empty(n)
    xpair[0] = xa[0]
    xpair[1:] = np.maximum(xa[:-1], xa[1:])
    eps = np.maximum(EVENT_THRESHOLD * system.length_scale, _ULP_FACTOR * xpair)
    ended = g == 0.0 and collision_over(v[-1], z[-1])
    # contact modes at t = 0 as the reference's (model.initial_closed), within eps: a
    # touching pair whose grains move apart starts open
    closed0 = ((z[0] > eps) | ((z[0] >= -eps) & (s[0] >= 0.0))).astype(np.int8)
    et, ec, ek, ef = _sample_events(
        t, np.ascontiguousarray(z), s, c, system.stiffness, eps, closed0, ended
    )
    order = np.lexsort((ec, et))
    raw = RawRun(
        t=t,
        y=y,
        event_time=et[order],
        event_contact=ec[order],
        event_kind=ek[order].astype(np.int8),
        event_force=ef[order],
        event_y=None,
        t_end=float(steps * dt),
        y_end=y[-1].copy(),
        collision_ended=bool(ended),
        counters={"steps": steps, "events": int(et.size), "samples": int(t.size)},
        solve_seconds=loop_seconds,
    )
    attrs = {
        "dt": dt,
        "scheme": "LAMMPS run_style verlet with fix nve (velocity Verlet, kick-drift-kick)",
        "lammps_version": version.label,
        "lammps_version_target": str(meta.get("lammps_version_target", "unknown")),
        "dump_every": int(meta["every"]),
        "lammps_force_check": force_check,
        "lammps_deck_sha256": str(meta.get("input_sha256", "")),
        "end_source": str(meta.get("end_source", "")),
        "event_detection": (
            "from the dumped samples: cubic Hermite interpolants of overlaps (z, dz/dt) and "
            "closing speeds (from vx and fx/m), hysteresis threshold max(1e-12 L, 64 ulp(x))"
        ),
        "event_threshold": float(eps.max()),
        "case_json": case_to_json(case),
        "case_toml": case.source_text,
    }
    return build_dataset(system, raw, method="lammps", title=case.title, solver_attrs=attrs)
