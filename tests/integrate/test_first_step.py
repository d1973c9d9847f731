"""CVODE's first step after a restart, kept above the resolution of the time
(:mod:`hertzode.integrate.cvode.first_step`).

CVODE picks the first step after CVodeReInit itself; where its two bounds cross it takes
their geometric mean, which for hertzode's restarts (rows starting at 0 at a finite
rate) can fall below the spacing of doubles at t: CVODE then warns ``t + h = t``.  The
tests check that :func:`cvode_first_step` is CVODE's own choice (against
CVodeGetActualInitStep), that a restart step is given only where that choice would not
move t, and that a chain whose clusters restart late (t = 0.3 s) runs without the
warning and with the direct backend's openings and closings.
"""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

from hertzode.integrate.cvode import direct
from hertzode.integrate.cvode.first_step import (
    RESOLVED_ULPS,
    cvode_first_step,
    restart_step,
    ulp,
)
from hertzode.integrate.cvode.sundials import CV_ONE_STEP
from hertzode.integrate.events import CLOSE, OPEN
from hertzode.integrate.reference import integrate_reference
from hertzode.model.params import (
    STEEL,
    Case,
    Chain,
    Grain,
    InitialState,
    Material,
    ReferenceOptions,
    Wall,
)
from hertzode.model.system import build_system, rhs

ALUMINIUM = Material(density=2.7e3, youngs_modulus=70e9, poisson_ratio=0.33, name="aluminium")
RTOL = 2.5e-16
#: the absolute tolerances of the pair's rows: impulse (N s), then overlap (m) and
#: velocity (m/s) of each grain
ATOL = np.array([1.3e-20, 2.4e-22, 2.5e-17, 2.4e-22, 2.5e-17])
WARNING = "t + h = t"


def pair_solver(t0, overlap, speed):
    """A CVODE for two steel grains restarted at ``t0`` (hertzode's state: velocities
    relative to their anchors, so both velocity rows start at 0): the contact between
    them at ``overlap`` (m), the second grain approaching at ``speed`` (m/s); the wall
    contact is a boundary without force.  Returns the solver, its state and rates."""
    chain = Chain.mono(2, 5e-3, STEEL)
    system = build_system(
        Case(chain=chain, wall=Wall(material=STEEL), initial=InitialState(velocity=0.1))
    )
    anchor = np.array([0.0, -speed])
    closed = np.array([0.0, 1.0])
    params = direct.pack_params(system.mass, system.stiffness, closed, anchor, 0.0)
    y0 = np.zeros(5)
    y0[3] = overlap
    cv = direct.DirectCVODE(params, 5, method="Adams", rtol=RTOL, atol=ATOL, t0=t0, y0=y0,
                            nonlinear_solver="fixedpoint")  # fmt: skip
    ydot = np.empty(5)
    rhs(t0, y0, ydot, system.mass, system.stiffness, closed, anchor, 0.0, system.mass, 0)
    return cv, y0, ydot


def first_step_taken(cv, t_out):
    """One CVODE step towards ``t_out``; the first step CVODE actually took, s."""
    t = ctypes.c_double()
    assert cv.lib["CVode"](cv.mem, t_out, cv.y, ctypes.byref(t), CV_ONE_STEP) >= 0
    h0 = ctypes.c_double()
    assert cv.lib["CVodeGetActualInitStep"](cv.mem, ctypes.byref(h0)) == 0
    return h0.value


@pytest.mark.parametrize("t0", [0.2, 2.719])
def test_cvodes_own_first_step_is_computed_as_cvode_computes_it(t0, capfd):
    """Where CVODE's bounds cross, :func:`cvode_first_step` is its first step: the same
    formula, so equal to round-off (1e-12 relative; it is a square root of products of
    the state's rows, each to one rounding)."""
    cv, y0, ydot = pair_solver(t0, 1e-7, 1e-3)
    t_out = t0 + 1.0
    predicted = cvode_first_step(t0, t_out, y0, ydot, RTOL, ATOL)
    taken = first_step_taken(cv, t_out)
    cv.close()
    assert predicted > 0.0
    assert taken == pytest.approx(predicted, rel=1e-12)
    # measured: 4.6e-17 s at 0.2 s (above its 2.8e-17 s resolution), 8.1e-17 s at 2.719 s
    # (below its 4.4e-16 s: CVODE warns)
    assert (WARNING in capfd.readouterr().err) == (taken < 0.5 * ulp(t0))


def test_no_restart_step_where_cvodes_own_moves_t():
    """The rule: 0 (CVODE's own choice) where CVODE's step is at least two units in
    the last place of t or where its bounds do not cross, else :data:`RESOLVED_ULPS`
    of them.  Measured: at t = 1e-3 s CVODE's step is far above 2 ulp(t); at 0.2 s
    (4.6e-17 s) and 2.719 s (8.1e-17 s) below it."""
    for t0 in (1e-3, 0.2, 2.719):
        cv, y0, ydot = pair_solver(t0, 1e-7, 1e-3)
        cv.close()
        own = cvode_first_step(t0, t0 + 1.0, y0, ydot, RTOL, ATOL)
        given = restart_step(t0, t0 + 1.0, y0, ydot, RTOL, ATOL)
        if own == 0.0 or own >= 2.0 * ulp(t0):
            assert given == 0.0
        else:
            assert given == RESOLVED_ULPS * ulp(t0)
    # nothing moves (no overlap, no approach): the bounds do not cross
    cv, y0, ydot = pair_solver(1e-3, 0.0, 0.0)
    cv.close()
    assert cvode_first_step(1e-3, 1.001, y0, ydot, RTOL, ATOL) == 0.0


def test_the_restart_step_is_taken_and_t_moves(capfd):
    """Given :func:`restart_step` (CVodeSetInitStep), CVODE's first step at t = 2.719 s
    is 4 ulp(t) and it does not warn; without it (the control) it warns."""
    t0 = 2.719
    for give in (False, True):
        cv, y0, ydot = pair_solver(t0, 1e-7, 1e-3)
        h = restart_step(t0, t0 + 1.0, y0, ydot, RTOL, ATOL)
        assert h == RESOLVED_ULPS * ulp(t0)
        if give:
            assert cv.lib["CVodeSetInitStep"](cv.mem, h) == 0
        taken = first_step_taken(cv, t0 + 1.0)
        cv.close()
        err = capfd.readouterr().err
        assert (WARNING in err) == (not give), err
        if give:
            assert taken == h


def test_clusters_restarting_late_run_without_the_warning(capfd):
    """50 grains, 5 mm steel and 4 mm aluminium alternating, on a steel wall at 0.1 m/s:
    clusters restart at t = 0.2985 s, where CVODE's own first step (about 2e-17 s) would
    not move t (it warned there twice).  The run is silent and has the direct
    backend's openings and closings contact by contact."""
    steel, aluminium = Grain.sphere(5e-3, STEEL), Grain.sphere(4e-3, ALUMINIUM)
    grains = tuple(steel if i % 2 == 0 else aluminium for i in range(50))
    system = build_system(
        Case(chain=Chain(grains), wall=Wall(material=STEEL), initial=InitialState(velocity=0.1))
    )
    clusters = integrate_reference(system, ReferenceOptions(backend="clusters"), end_time=None)
    assert WARNING not in capfd.readouterr().err
    assert clusters.t_end > 0.29  # (the restarts the warning came from are near the end)
    ref = integrate_reference(system, ReferenceOptions(backend="direct"), end_time=None)
    sequences = []
    for raw in (clusters, ref):
        keep = (raw.event_kind == CLOSE) | (raw.event_kind == OPEN)
        order = np.lexsort((raw.event_time[keep], raw.event_contact[keep]))
        contacts, kinds = raw.event_contact[keep][order], raw.event_kind[keep][order]
        sequences.append(list(zip(contacts.tolist(), kinds.tolist(), strict=True)))
    assert sequences[0] == sequences[1]
