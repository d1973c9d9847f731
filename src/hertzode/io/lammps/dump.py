"""Reading LAMMPS text dumps of columns ``id x vx fx``."""

from __future__ import annotations

import dataclasses
import io
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd

from .version import LammpsError

__all__ = ["Dump", "read_dump"]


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
