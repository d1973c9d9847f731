"""The paper's study (Ma et al. 2017) regenerated with the reference integrator.

:func:`run_paper` (``hertzode paper --output DIR [--quick]``) answers the paper's
questions for steel grains (d = 5 mm, v0 = 0.1 m/s) and writes, in ``DIR``:

``first_maximum.nc``
    F_A against the chain length N (dims ``stiffness_ratio`` x ``n_grains``), and per
    wall stiffness k0/kg (dim ``stiffness_ratio``): ``n_max_simulated`` (the shortest
    chain whose F_A is the long-chain F_A within 1e-6,
    :func:`hertzode.studies.analysis.n_max_simulated`), ``n_max_theory`` (Eq. 7 with the
    measured ``v_max``), tau_0 simulated and from Eq. (2), the leading wave's speed and
    Nesterenko's.
``light_impurity.nc``, ``heavy_impurity.nc``
    F_A and F_B (:func:`hertzode.studies.analysis.collision_forces`) of a 20-grain chain on a
    steel wall against the impurity's mass ratio (at position 5) and against its
    position (at mass ratio 0.5, resp. 2).
``damped.nc``
    F_A, the centre-of-mass restitution and the dissipated share against N for a few
    viscoelastic damping coefficients (:func:`damped_study`).
``runs/*.nc``
    Three full results (mono, light, heavy impurity at grain 5) as archives.
``tables.md``
    The tables in markdown.

Every run uses the reference integrator at its default rtol = 1e-12; runs that only
need events sample t = 0 alone (events are exact and one pass is cheapest); runs are
sequential.  Measured on the 2-core development machine: the full study takes about
32 s (about 150 runs, up to 102 grains), ``--quick`` about 5 s.

The package: :mod:`.grid` (the chains and grids), :mod:`.study` (the computations),
:mod:`.damped` (the damped chains), :mod:`.run` (:func:`run_paper`, the files).
"""

from .damped import DAMPED_COEFFICIENTS, DAMPED_MODEL, damped_study
from .grid import (
    DIAMETER,
    FULL,
    NMAX_RTOL,
    QUICK,
    V0,
    StudyGrid,
    grain_stiffness,
    paper_case,
)
from .run import OUTPUTS, markdown_tables, run_paper
from .study import first_maximum_study, impurity_study

__all__ = [
    "DAMPED_COEFFICIENTS",
    "DAMPED_MODEL",
    "DIAMETER",
    "FULL",
    "NMAX_RTOL",
    "OUTPUTS",
    "QUICK",
    "V0",
    "StudyGrid",
    "damped_study",
    "first_maximum_study",
    "grain_stiffness",
    "impurity_study",
    "markdown_tables",
    "paper_case",
    "run_paper",
]
