"""Running LAMMPS on a deck, and reading its run back into the result layout."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import xarray as xr

from ...integrate.run import RawRun
from ...integrate.step_events import contact_thresholds, sampled_events
from ...integrate.verlet import EVENT_THRESHOLD
from ...model.params import Case
from ...model.system import System, build_system, collision_over, forces_of
from ..cases import case_from_json, case_to_json
from ..dataset import build_dataset
from .deck import DECK_FILES, META_FORMAT
from .dump import Dump, read_dump
from .version import LammpsError, LammpsVersion, parse_version

__all__ = ["FORCE_CHECK_TOLERANCE", "read_run", "run_lammps"]

#: Largest LAMMPS-vs-case force difference accepted on import, relative to the peak force.
FORCE_CHECK_TOLERANCE = 1e-7


def run_lammps(directory: str | Path, *, lmp: str = "lmp", timeout: float | None = None) -> float:
    """Run LAMMPS on the deck in ``directory``; returns the wall-clock seconds.

    Raises
    ------
    LammpsError
        If ``lmp`` is not found or LAMMPS fails (its ERROR line is quoted).
    """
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
    if not isinstance(meta, dict) or meta.get("format") != META_FORMAT:
        raise LammpsError(f"{path}: not a hertzode deck description (format field)")
    return meta


def _check_same_case(system: System, deck_system: System, folder: Path) -> None:
    fields = {
        "mass": "mass",
        "radius": "radius",
        "stiffness": "stiffness",
        "damping": "damping prefactor",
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
            what = "contact" if name in ("stiffness", "damping", "overlap0") else "grain"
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


def _show_damping(case: Case) -> str:
    d = case.damping
    if not d.active:
        return "model 'none'"
    return f"model {d.model!r}, coefficient {d.coefficient!r}, wall {d.wall!r}"


def _force_velocities(dump: Dump, mass: np.ndarray, dt: float) -> np.ndarray:
    """The velocities LAMMPS's forces of each dumped step were computed with, m/s.

    ``fix nve`` computes the forces between its two half kicks, so a dumped step's
    forces ``fx`` saw v(t + dt/2) = v(t + dt) - (dt/2) fx / m (undone here, to round-off
    of v); the forces of step 0 are those of LAMMPS's setup, with v(0).  Shape
    (n_samples, N).
    """
    v = dump.vx - (0.5 * dt) * dump.fx / mass[None, :]
    first = dump.steps == 0
    v[first] = dump.vx[first]
    return v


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
        of LAMMPS's forces from the case's contact forces over the samples, relative to
        the peak force; a damped contact's with the velocities LAMMPS used, see
        :func:`_force_velocities`) and ``event_detection``.

    Raises
    ------
    LammpsError
        For a folder without a deck, a failed or unfinished LAMMPS run, a malformed or
        truncated dump (file and line named), a case that is not the deck's, or LAMMPS
        forces that disagree with the case's stiffnesses or damping.
    """
    folder = Path(directory)
    meta = _read_meta(folder)
    deck_case = case_from_json(meta["case_json"], meta.get("case_toml", ""))
    if case is None:
        case = deck_case
    system = build_system(case)
    if case.damping != deck_case.damping:
        raise LammpsError(
            f"the case differs from the one the deck in {folder} was written for: "
            f"`[damping]` is {_show_damping(case)}, the deck's is {_show_damping(deck_case)}"
        )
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
    if system.wall:
        z[:, 0] = r[0] - (x[:, 0] - float(meta.get("wall_x", 0.0)))  # as fix wall/gran
    else:
        z[:, 0] = system.overlap0[0]  # no wall: contact 0 far open, as the reference's
    z[:, 1:] = (r[:-1] + r[1:])[None, :] - (x[:, 1:] - x[:, :-1])
    v = dump.vx
    acc = dump.fx / system.mass[None, :]
    g = system.gravity

    # LAMMPS's own forces against the case's contact law, damped with the velocities
    # LAMMPS computed them from: v(0) at step 0 (its setup), else the half-step
    # velocities v - (dt/2) fx / m, undone from the dumped end-of-step ones
    fc = forces_of(system, z, _force_velocities(dump, system.mass, dt))
    f_case = fc - np.concatenate((fc[:, 1:], np.zeros((t.size, 1))), axis=1)
    f_case = f_case - g * system.mass[None, :]
    peak = max(float(np.abs(fc).max()), 1e-300)
    force_check = float(np.abs(dump.fx - f_case).max()) / peak
    if force_check > FORCE_CHECK_TOLERANCE:
        s, j = np.unravel_index(int(np.argmax(np.abs(dump.fx - f_case))), f_case.shape)
        damped = f" (damped: [damping] model {case.damping.model!r})" if system.damped else ""
        raise LammpsError(
            f"LAMMPS's forces in {folder / DECK_FILES['dump']} differ from the case's Hertz "
            f"forces{damped} by {force_check:.3e} of the peak force (grain {j + 1} at step "
            f"{int(dump.steps[s])}: {float(dump.fx[s, j])!r} N against {float(f_case[s, j])!r} N): "
            "the deck does not give the case's stiffnesses or damping"
        )

    y = np.empty((t.size, system.n_state))
    mom = (system.mass[None, :] * v).sum(axis=1)
    y[:, 0] = mom - float((system.mass * system.velocity0).sum()) + g * t * system.mass.sum()
    y[:, 1::2] = z
    y[:, 2::2] = v - (system.velocity0[None, :] - g * t[:, None])

    s = np.empty_like(z)
    s[:, 0] = -v[:, 0]
    s[:, 1:] = v[:, :-1] - v[:, 1:]
    # the threshold scales with the absolute positions, LAMMPS's overlaps being their
    # differences
    eps = contact_thresholds(EVENT_THRESHOLD * system.length_scale, np.abs(x).max(axis=0)[None], 0)
    ended = g == 0.0 and collision_over(v[-1], z[-1], wall=system.wall)
    # contact modes at t = 0 as the reference's (model.initial_closed), within eps: a
    # touching pair whose grains move apart starts open
    closed0 = ((z[0] > eps) | ((z[0] >= -eps) & (s[0] >= 0.0))).astype(np.int8)
    et, ec, ek, ef = sampled_events(
        t, np.ascontiguousarray(z), s, acc, system.stiffness, eps, closed0, ended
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
