"""The LAMMPS to target: releases by date, ``lmp -h`` detection, and the error of a
LAMMPS that cannot be read or used."""

from __future__ import annotations

import dataclasses
import datetime as _dt
import re
import shutil
import subprocess

__all__ = [
    "DAMPED_MIN_VERSION",
    "MIN_VERSION",
    "NEW_WALL_FORMULA",
    "LammpsError",
    "LammpsVersion",
    "detect_lammps",
    "parse_version",
]

#: Oldest LAMMPS the deck targets: pair granular, fix wall/gran granular, damping velocity.
MIN_VERSION = _dt.date(2020, 10, 29)

#: From this version on the granular wall uses 1 - nu^2 (only stated; the deck's nu = 0).
NEW_WALL_FORMULA = _dt.date(2023, 2, 8)

#: Oldest LAMMPS a damped deck targets: the release its damping was checked against (an
#: older ``fix wall/gran`` has no mass_velocity and uses Tsuji's e unconverted).
DAMPED_MIN_VERSION = _dt.date(2021, 9, 29)

_MONTHS = {
    m: i for i, m in enumerate(("Jan Feb Mar Apr May Jun Jul Aug Sep Oct Nov Dec").split(), 1)
}


class LammpsError(ValueError):
    """LAMMPS output that cannot be read, or a LAMMPS that cannot be used."""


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
