"""One CVODE per cluster of grains in contact: the ``"clusters"`` backend.

A *cluster* is a run of grains joined by closed contacts (the grain next to the wall
with the wall contact too, open or closed).  Each cluster has its own CVODE (the direct
backend's: the same compiled right-hand side and tolerances, the method and corrector
asked for, Adams with fixed-point iteration by default, and the fast paths that go with
them, :mod:`hertzode.integrate.cvode.direct`); a single grain away from the wall moves in
closed form.  Only the grains of a cluster pay for its steps: in a long
chain that breaks into debris, most contact events change a cluster of a few grains,
and a single CVODE for the whole chain would shorten the steps of every grain at each.

Events, with the direct backend's definitions (:mod:`hertzode.integrate.events`):

* a contact inside a cluster *opens* when its overlap falls to ``-eps_open``; the time
  is located on the cluster's interpolant where the overlap crosses zero (or
  ``-eps_open`` if it was already below zero at the step's start), and the cluster is
  split there into two (each restarted: ``CVodeReInit``);
* the contact between two clusters *closes* where its overlap crosses zero upward:
  candidates need an overlap above :data:`EPS_CLOSE` at the end of the interval both
  clusters have covered (their gap is a difference of displacements, good to about
  rtol times the displacements, not a state variable), then the crossing of zero is
  located on both interpolants and the two are joined into one;
* the wall contact opens and closes inside the wall's cluster with the same
  thresholds, restarting it;
* a force maximum of a contact inside a cluster is located as the direct backend
  locates it, without a restart.

Inside a cluster every force is k max(z, 0)^(3/2), so a contact that has opened by less
than ``eps_open`` carries no force, exactly as the direct backend's open mode.

Scheduling: the cluster whose next step starts earliest takes it (an indexed heap of
start times and pending events), so every cluster's last step covers the time every
other has reached: no closing between two is found after one of them has moved beyond
it, and events are taken in time order.  Samples are assembled when every cluster has
reached the sample time.  The whole loop runs in compiled code
(:func:`hertzode.integrate.cvode.clusters.scheduler.run`) over a pool of CVODE memories;
it returns to Python for a memory of a size the pool lacks (created once, then reused
through ``CVodeReInit``), for each sample, about every quarter second (progress,
Ctrl-C), and when the collision may be over.

Memories above :data:`PAD` grains hold a multiple of it: the grains beyond the
cluster's own carry no force and do not move, with a tolerance so large that their
weight in CVODE's norm is about 1e-300, and the others' tolerances are scaled by
``sqrt((2 n + 1) / (2 n_mem + 1))``, so that CVODE's norm (a root mean square over the
memory's length) is the norm of the cluster's own components.

States at events (``[output] event_states``): the whole chain's state, assembled from
every cluster's interpolant (:func:`~.state.assemble`) at the event's time, once every
cluster has reached that time and none has stepped beyond it: an opening or closing as
it is taken, a force maximum (found inside one cluster's step, maybe ahead of the
others) once the scheduler's lowest key reaches its time.

Gravity: every memory's right-hand side has the gravity word, and its velocity anchor
is the cluster's velocities at its start plus g times that time, the model's convention
(velocity ``v0 - g t + u``, :mod:`~.state`); a free grain falls in closed form, so that
closings between two free grains stay linear in time (both fall alike) and those of a
free grain with a cluster are found on the free grain's parabola.  As on the direct
backend the anchors move onto the velocities once a velocity state drifts more than
v_ref from its anchor (:func:`~.step.reanchor`), and the collision never ends by itself:
a run under gravity stops at its end time, so the scheduler does not stop for the end
test.

The modules, from the bottom up: :mod:`~.layout` (constants, the columns of the
engine's arrays), :mod:`~.heap` (the scheduler's queue), :mod:`~.state` (a cluster's
state inside its last step), :mod:`~.boundaries` (closings between clusters),
:mod:`~.lifecycle` (clusters made and retired, the memory pool, the event log),
:mod:`~.step` (one step of a cluster), :mod:`~.scheduler` (the compiled loop) and
:mod:`~.engine` (:class:`ClusterEngine`, the Python side).
"""

from __future__ import annotations

from .engine import ClusterEngine
from .layout import (
    DONE,
    EPS_CLOSE,
    FAILED,
    FLUSH_EVENTS,
    MAYBE_OVER,
    MAYBE_OVER_SOLVERS,
    NEED_MEMORY,
    PAD,
    PAUSE,
    SAMPLE,
    TENT_LIST,
)

__all__ = [
    "DONE",
    "EPS_CLOSE",
    "FAILED",
    "FLUSH_EVENTS",
    "MAYBE_OVER",
    "MAYBE_OVER_SOLVERS",
    "NEED_MEMORY",
    "PAD",
    "PAUSE",
    "SAMPLE",
    "TENT_LIST",
    "ClusterEngine",
]
