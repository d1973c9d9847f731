"""Figures of results, comparison reports and the paper's tables (matplotlib, optional).

Every function takes a Dataset and returns a new :class:`matplotlib.figure.Figure` on an
Agg canvas, with constrained layout; nothing touches pyplot's global state, so figures
are garbage-collected like any object and never pop up.  matplotlib is imported inside
the functions: install it with ``pip install "hertzode[plot]"``.

=============================  ==========================================================
function                       what it draws
=============================  ==========================================================
:func:`wall_force_figure`      wall force against time, every maximum (event table)
                               marked, F_A and F_B labelled, openings of grain 1 marked
:func:`spacetime_figure`       contact force against contact index and time, with the
                               contact openings on top
:func:`velocity_figure`        velocities of a few grains against time, and the final
                               velocity profile along the chain
:func:`comparison_figure`      wall-force error against time, event-time errors
                               (a :func:`hertzode.studies.verify.compare` report)
:func:`convergence_figure`     errors against the Verlet step, log-log, fitted slopes
                               (a :func:`hertzode.studies.verify.convergence` report)
:func:`first_maximum_figure`   F_A against N per wall stiffness, n_max marked
                               (``first_maximum.nc`` of :func:`hertzode.studies.paper.run_paper`)
:func:`impurity_figure`        F_A and F_B against the impurity's mass and position
                               (``light_impurity.nc``, ``heavy_impurity.nc``)
:func:`damped_figure`          F_A and the centre-of-mass restitution against N per
                               damping coefficient (``damped.nc``)
:func:`restitution_figure`     e and 1 - e against the impact speed, with the
                               weak-damping forms (``hertzode restitution``)
=============================  ==========================================================

:func:`dataset_kind` tells which of these a Dataset is, :func:`figures_for` makes all
figures that fit it, and :func:`save_figures` writes them (``hertzode plot``).

The package: :mod:`.canvas` (the one import of matplotlib, helpers), :mod:`.kinds`
(:func:`dataset_kind`), :mod:`.results`, :mod:`.reports` and :mod:`.tables` (the
figures of each kind), :mod:`.save` (:func:`figures_for`, :func:`save_figures`).
"""

from .canvas import has_matplotlib
from .kinds import dataset_kind, default_grains
from .reports import comparison_figure, convergence_figure
from .restitution import restitution_figure
from .results import spacetime_figure, velocity_figure, wall_force_figure
from .save import FORMATS, figures_for, save_figures
from .tables import damped_figure, first_maximum_figure, impurity_figure, sweep_figure

__all__ = [
    "FORMATS",
    "comparison_figure",
    "convergence_figure",
    "damped_figure",
    "dataset_kind",
    "default_grains",
    "figures_for",
    "first_maximum_figure",
    "has_matplotlib",
    "impurity_figure",
    "restitution_figure",
    "save_figures",
    "spacetime_figure",
    "sweep_figure",
    "velocity_figure",
    "wall_force_figure",
]
