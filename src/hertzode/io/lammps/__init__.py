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
  linear_nohistory 0 0``: no damping (a damped case: below), no tangential force, so
  no torque and rotation never couples; ``fix nve`` is then translational velocity
  Verlet (``run_style verlet``), the same kick-drift-kick scheme as
  :mod:`hertzode.integrate.verlet`.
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

Damped contacts
---------------
A case's ``[damping]`` is written as ``damping MODEL`` after ``hertz/material E c 0``,
with the case's coefficient c for the grain pairs and the wall's own on ``fix
wall/gran`` (for ``tsuji`` the restitution e: LAMMPS converts it to alpha(e) itself).
LAMMPS 29 Sep 2021's damping is hertzode's term for term (``PairGranular::compute``,
``FixWallGran::granular`` with m_eff = m_1 and R_eff = R_1 for the flat wall), and its
forces are computed between ``fix nve``'s half kicks, from the half-step velocities, as
:mod:`hertzode.integrate.verlet` does by default.  ``fix wall/gran`` counts a grain at
exactly R_1 as a contact, so a damped deck puts the wall a few ulps of R_1 behind x = 0
when grain 1 starts touching it (where hertzode's contact law has no force yet).

What the deck cannot express (refused with :class:`LammpsExportError`): an end time
that is not a whole number of steps (LAMMPS cannot shorten its last step as
:mod:`hertzode.integrate.verlet` does), LAMMPS versions older than :data:`MIN_VERSION`,
and damped cases for LAMMPS older than :data:`DAMPED_MIN_VERSION` or, for ``tsuji``, from
the 2023 rewrite of its granular package on (its Tsuji factor carries sqrt(2)).

Reading back
------------
LAMMPS dumps ``id x vx fx`` every ``every`` steps (``dump.hertzode``) and the final
step (``final.dump``); the log gives the version and the loop time.  Overlaps come from
the dumped positions (as LAMMPS computes them), velocities relative to free flight from
``vx``, the wall impulse from the momentum balance ``J = sum m v - sum m v(0) + g t sum
m`` (Verlet's discrete momentum balance holds exactly), and LAMMPS's own forces ``fx``
are checked against the case's Hertz forces at every sample.  Contact events are
located between the dumped samples by the detector :mod:`hertzode.integrate.verlet` runs
between its steps (:mod:`hertzode.integrate.step_events`): on cubic Hermite interpolants
of (z, dz/dt) and of the closing speed and its rate (from ``fx / m``), with the same
hysteresis threshold, raised to 64 ulps of the absolute positions (LAMMPS's overlaps are
differences of positions near 0.1 m).

Modules
-------
:mod:`~hertzode.io.lammps.version` the LAMMPS releases, :mod:`~hertzode.io.lammps.deck`
the deck, :mod:`~hertzode.io.lammps.dump` LAMMPS's dumps, :mod:`~hertzode.io.lammps.run`
running LAMMPS and reading its run back.
"""

from .deck import DECK_FILES, DEFAULT_DUMP_ROWS, META_FORMAT, Deck, LammpsExportError, write_deck
from .dump import Dump, read_dump
from .run import FORCE_CHECK_TOLERANCE, read_run, run_lammps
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
    "DAMPED_MIN_VERSION",
    "DECK_FILES",
    "DEFAULT_DUMP_ROWS",
    "FORCE_CHECK_TOLERANCE",
    "META_FORMAT",
    "MIN_VERSION",
    "NEW_WALL_FORMULA",
    "Deck",
    "Dump",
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
