"""Force maxima inside one CVODE step: a turn of the closing speed that its values at the
step's ends do not show (:mod:`hertzode.integrate.events`, "A force maximum can also lie
inside one step").

The data file ``tests/data/shallow-dips-2000.npz`` holds two states of the 2000-grain
barely touching steel chain on a steel wall (v0 = 0.1 m/s; the clusters backend at rtol
1e-12, sampled at ``start_time``): 30 us before a shallow dip of the force of contact 74
(at 38.8855 ms: the force falls to a minimum, rises by 1.7e-8 N for 0.21 us and falls
again) and of contact 82 (at 35.8787 ms: 7e-10 N, 0.05 us).  They are initial conditions
here, nothing more: each run starts from one and is judged against the oracle
(``tests/oracle.py``, scipy's DOP853) started from the same state.  Before the scan
looked at the closing speeds' rates, every backend missed both maxima from these states.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from case_factory import steel_chain
from hertzode.integrate import events as ev
from hertzode.integrate.cvode.clusters.step import _scan_hits
from hertzode.integrate.reference import integrate_reference
from hertzode.model import build_system
from hertzode.model.params import ReferenceOptions
from oracle import Oracle

DIPS = Path(__file__).parents[1] / "data" / "shallow-dips-2000.npz"
#: each run: 40 us from the state (the dip 30 us in)
WINDOW = 40e-6
EPS = 1e-12  # eps_track, and eps_speed below (the scan's thresholds)


def _scan(z0, s0, r0, z1, s1, r1, armed):
    n = z0.size
    out = [np.zeros(3 * n, dtype=np.int64) for _ in range(3)]
    nc = ev.scan_step(
        z0, s0, r0, z1, s1, r1, np.ones(n, dtype=np.int8), armed, 1e-15, EPS, EPS, *out
    )  # fmt: skip
    return {int(c): int(r) for c, r in zip(out[0][:nc], out[2][:nc], strict=True)}


def test_the_scan_sees_turns_of_the_closing_speed_inside_a_step():
    """Six closed, tracked contacts (z = 1 um): a sign change of s at the step's ends
    (armed), a top inside (s < 0 at both ends, its rate + then -), a bottom inside on an
    armed contact (s > 0 at both ends, rate - then +), the same bottom on a contact armed
    only by this step's end (no candidate: it was not armed before the bottom), a top of
    a contact below eps_track, and a contact whose rate keeps its sign.  The clusters
    engine's scan flags the same contacts."""
    z = np.full(6, 1e-6)
    z[4] = 0.5 * EPS
    s0 = np.array([1e-3, -1e-3, 1e-3, 1e-3, -1e-3, -1e-3])
    s1 = np.array([-1e-3, -1e-3, 1e-3, 1e-3, -1e-3, -2e-3])
    r0 = np.array([-1.0, 1.0, -1.0, -1.0, 1.0, -1.0])
    r1 = np.array([-1.0, -1.0, 1.0, 1.0, -1.0, -1.0])
    armed = np.array([1, 0, 1, 0, 0, 0], dtype=np.int8)
    armed_c = armed.copy()
    got = _scan(z, s0, r0, z.copy(), s1, r1, armed)
    assert got == {0: ev.ROOT_SPEED, 1: ev.ROOT_SPEED_AFTER_TOP, 2: ev.ROOT_SPEED_BEFORE_BOTTOM}
    # contact 3 is armed now, by its speed at the step's end: a bottom in the next step
    # would count
    assert armed.tolist() == [1, 0, 1, ev.ARMED_NOW, 0, 0]
    assert _scan(z, s0, r0, z.copy(), s1, r1, armed) == got | {3: ev.ROOT_SPEED_BEFORE_BOTTOM}
    hitf = np.zeros(6, dtype=np.int8)
    hits = _scan_hits(z, s0, r0, z.copy(), s1, r1, armed_c, hitf, 1e-15, EPS, EPS)
    assert hits == 3 and hitf.tolist() == [1, 1, 1, 0, 0, 0]


def _quadratic(t0, c, w, sign):
    """s(t) = sign (c - w (t - t0)^2) and its rate: a top of height c (sign 1) or a
    bottom of depth -c (sign -1) at t0."""

    def f(t):
        return sign * (c - w * (t - t0) ** 2), sign * (-2.0 * w * (t - t0)), None

    return f


@pytest.mark.parametrize("top", [True, False])
def test_the_turn_is_located_and_the_maximum_is_the_speeds_root_beside_it(top):
    """On s = +-(c - w (t - 0.3)^2) in the step (0, 1): the turn gives a point on the
    maximum's side, from which the driver's Newton finds the root of s after the top
    (0.3 + sqrt(c / w)) or before the bottom (0.3 - sqrt(c / w)) to 1e-15, the
    precision of its stopping rule."""
    c, w = 1e-3, 2.0
    f = _quadratic(0.3, c, w, 1.0 if top else -1.0)
    got = ev.locate_turn(f, 0.0, 1.0, top, armed=True, eps_speed=EPS)
    assert got is not None
    t, s, _, _ = got
    assert (s > 0.0) if top else (s <= 0.0)
    a, b = (t, 1.0) if top else (0.0, t)
    fa, da, _ = f(a)
    fb, db, _ = f(b)
    root, _ = ev.locate_root_newton(f, a, fa, da, b, fb, db)
    expect = 0.3 + math.sqrt(c / w) if top else 0.3 - math.sqrt(c / w)
    assert abs(root - expect) < 1e-15


def test_turns_that_make_no_maximum():
    """A top that stays below 0, a top above 0 but below eps_speed on a contact not
    armed (round-off flicker, as the module docstring's arming rule), a bottom above 0:
    none.  The same small top on an armed contact counts."""
    below = _quadratic(0.3, -1e-3, 2.0, 1.0)
    assert ev.locate_turn(below, 0.0, 1.0, True, armed=True, eps_speed=EPS) is None
    small = _quadratic(0.3, 0.5 * EPS, 2.0, 1.0)
    assert ev.locate_turn(small, 0.0, 1.0, True, armed=False, eps_speed=EPS) is None
    assert ev.locate_turn(small, 0.0, 1.0, True, armed=True, eps_speed=EPS) is not None
    above = _quadratic(0.3, -1e-3, 2.0, -1.0)  # s = 1e-3 + 2 (t - 0.3)^2 > 0
    assert ev.locate_turn(above, 0.0, 1.0, False, armed=True, eps_speed=EPS) is None


@pytest.fixture(scope="module")
def dips():
    """The two states as systems of the 2000-grain chain, with their contact and the
    oracle's run over the window (DOP853 at rtol 1e-13, 62 and 78 steps)."""
    data = np.load(DIPS)
    base = build_system(steel_chain(2000))
    out = []
    for k in range(2):
        system = dataclasses.replace(
            base, overlap0=data["overlap"][k].copy(), velocity0=data["velocity"][k].copy()
        )
        oracle = Oracle.from_system(system).solve(rtol=1e-13, t_end=WINDOW)
        out.append((system, int(data["contact"][k]), oracle))
    return out


@pytest.mark.parametrize("backend", ["direct", "clusters", "sksundae"])
def test_shallow_dips_of_a_long_chain_are_found_at_the_oracles_time(dips, backend, monkeypatch):
    """From each state every backend logs the dip's force maximum, within 1e-14 s of the
    oracle's (measured: at most 8.2e-16 s; the dips' positive closing speed lasts
    2e-7 and 5e-8 s), and the oracle's events in the window, kind by kind and contact by
    contact.  On the Python driver's path (scikit-sundae) the maximum comes from a turn
    located inside a step (:func:`hertzode.integrate.events.locate_turn`)."""
    turns = []
    locate = ev.locate_turn

    def counted(*args, **kwargs):
        got = locate(*args, **kwargs)
        turns.append(got is not None)
        return got

    monkeypatch.setattr(ev, "locate_turn", counted)
    for system, j, oracle in dips:
        turns.clear()
        raw = integrate_reference(system, ReferenceOptions(backend=backend), end_time=WINDOW)
        t, c, k = raw.event_time, raw.event_contact, raw.event_kind
        o_t = np.array([e[0] for e in oracle["events"]])
        o_c = np.array([e[1] for e in oracle["events"]])
        o_k = np.array([e[2] for e in oracle["events"]])
        for kind in (ev.CLOSE, ev.OPEN, ev.FORCE_MAXIMUM):
            np.testing.assert_array_equal(np.sort(c[k == kind]), np.sort(o_c[o_k == kind]))
        mine = t[(c == j) & (k == ev.FORCE_MAXIMUM)]
        theirs = o_t[(o_c == j) & (o_k == ev.FORCE_MAXIMUM)]
        assert mine.size == theirs.size == 1, (mine, theirs)
        assert abs(mine[0] - theirs[0]) < 1e-14
        if backend == "sksundae":
            assert any(turns)
