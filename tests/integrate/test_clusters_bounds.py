"""The speed bounds of the "clusters" backend, and the closing searches they skip.

A cluster away from the wall conserves its momentum and energy between its events, so
its end grains keep within speed bounds fixed when it is made
(:func:`~hertzode.integrate.cvode.clusters.lifecycle.speed_bounds`); a contact between
two clusters that those bounds keep open is not searched for its closing after every
step.  The bounds are checked against an independent integrator (scipy's DOP853 on
tests/oracle.py's equations), and the skip against the same run with every search made:
the skip only leaves out searches that would have found the contact open, so the two
runs must agree bit for bit, on any machine.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from case_factory import steel_chain
from hertzode.api import solve_reference
from hertzode.integrate.cvode.clusters import ClusterEngine
from hertzode.integrate.cvode.clusters.lifecycle import BOUND_SLACK, speed_bounds
from hertzode.model import build_system
from hertzode.model.params import InitialState, OutputOptions, ReferenceOptions
from oracle import Oracle


def test_two_grains_bounds_in_closed_form():
    """Two equal grains: V = (v1 + v2) / 2 and internal energy m (v1 - v2)^2 / 4, so the
    bounds are V -/+ |v1 - v2| / sqrt(2) (the grains themselves reach V -/+ |v1 - v2|/2),
    widened by the slack (relative 1e-9: compared to 1e-15)."""
    m = np.full(4, 2.0)
    k = np.full(4, 1e10)
    v = np.array([0.3, -0.1])
    lo, hi = speed_bounds(1, 2, v, np.zeros(1), m, k)
    vc, w = 0.1, 0.4 / math.sqrt(2.0)
    whole = 0.5 * 2.0 * (0.3**2 + 0.1**2)
    internal = 2.0 * 0.4**2 / 4.0  # m (v1 - v2)^2 / 4, J
    w_slack = math.sqrt(2.0 * (internal + BOUND_SLACK * whole) / 2.0)
    assert w_slack > w
    assert lo == pytest.approx(vc - w_slack - BOUND_SLACK * vc, rel=1e-15)
    assert hi == pytest.approx(vc + w_slack + BOUND_SLACK * vc, rel=1e-15)
    # one grain moves at its velocity: the bounds are that velocity exactly
    assert speed_bounds(2, 1, np.array([0.25]), np.zeros(0), m, k) == (0.25, 0.25)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bounds_hold_along_a_free_cluster(seed):
    """Five steel grains away from the wall, pressed together and moving apart and
    together at random speeds, integrated by DOP853 (rtol 1e-12) over 40 contact times:
    the first grain's velocity never falls below the lower bound, the last grain's never
    rises above the upper one (margin: 1e-12 v0, the integrator's own error), and each
    bound is reached to within a factor 3 of its width (the bound is not vacuous)."""
    rng = np.random.default_rng(seed)
    case = steel_chain(6)
    s = build_system(case)
    n = 5
    m, k = s.mass[1:], s.stiffness[1:].copy()
    v = rng.normal(0.0, 0.1, n)
    z = np.abs(rng.normal(0.0, 1e-7, n - 1))
    lo, hi = speed_bounds(0, n, v, z, m, k)  # (grain a = 0 of these arrays)
    # the oracle's layout: contact 0 is the (absent) wall, far open
    orc = Oracle(m, s.radius[1:], np.concatenate([[0.0], k[1:]]), v,
                 np.concatenate([[-1.0], z]), wall=False)  # fmt: skip
    closed = np.ones(n, dtype=bool)
    closed[0] = False
    f = orc.rhs_factory(closed)
    t_end = 40 * s.time_scale
    sol = solve_ivp(f, (0.0, t_end), orc.initial_y(), method="DOP853", rtol=1e-12,
                    atol=1e-22, dense_output=True)  # fmt: skip
    assert sol.success
    vel = np.array([orc.velocities(y) for y in sol.sol(np.linspace(0, t_end, 20001)).T])
    v_ref = 0.1
    assert vel[:, 0].min() >= lo - 1e-12 * v_ref
    assert vel[:, -1].max() <= hi + 1e-12 * v_ref
    vc = np.sum(m * v) / np.sum(m)
    assert vc - vel[:, 0].min() >= (vc - lo) / 3.0
    assert vel[:, -1].max() - vc >= (hi - vc) / 3.0


CHAINS = {
    # breaks into debris from the wall side: clusters of a few grains separate, meet
    "touching-120": steel_chain(120),
    # gaps and mixed speeds: clusters close on one another across gaps
    "gapped-mixed-60": steel_chain(60).replace(
        initial=InitialState(velocity=tuple(0.1 + 0.05 * (7 * i % 5) for i in range(60)), gap=1e-7)
    ),
}


def _run(case):
    return solve_reference(
        case.replace(
            reference=ReferenceOptions(backend="clusters"), output=OutputOptions(samples=200)
        )
    )


@pytest.mark.parametrize("name", list(CHAINS))
def test_skipped_searches_change_nothing(name, monkeypatch):
    """The same run with every closing search made (``SKIP_GAP`` infinite) and with the
    searches the bounds allow skipped: events, samples and final state equal bit for
    bit, and at least 15 % of the interpolations saved (measured: 21 % on the
    120-grain chain, 58 % on the gapped one)."""
    case = CHAINS[name]
    monkeypatch.setattr(ClusterEngine, "SKIP_GAP", math.inf)
    every = _run(case)
    monkeypatch.undo()
    assert ClusterEngine.SKIP_GAP == 1e-10
    skipping = _run(case)
    for var in ("event_time", "event_contact", "event_kind", "event_force", "velocity",
                "overlap", "final_velocity", "final_position", "wall_impulse"):  # fmt: skip
        np.testing.assert_array_equal(skipping[var].values, every[var].values, err_msg=var)
    assert skipping.attrs["count_steps"] == every.attrs["count_steps"]
    assert skipping.attrs["count_events"] == every.attrs["count_events"]
    saved = 1.0 - skipping.attrs["count_interpolations"] / every.attrs["count_interpolations"]
    assert saved >= 0.15, saved
