"""Numbers do not move: today's results against those stored in tests/data/fingerprints.npz.

The stored results were computed by hertzode 0.1 (the flat layout, commit 0e65c07) with
``python tests/fingerprint.py``.  On the platform they were computed on (same numpy,
numba, llvmlite, SUNDIALS library, CPU and C library) every event time, force and final
velocity and the step count must be the same bits.  On another platform rounding may
differ, so the events must agree contact by contact within the time an error of 1e-10 v0
in the velocities moves them (:func:`event_checks.time_tolerance`; the cases run at
rtol 1e-10 or tighter, whose measured velocity error is below 1e-11 v0), and the final
velocities within 1e-9 v0.
"""

from __future__ import annotations

import numpy as np
import pytest

from event_checks import assert_same_events, time_tolerance
from fingerprint import FIELDS, cases, fingerprint, load, platform_key
from hertzode import solve_reference
from hertzode.model import build_system

KEY, STORED = load()
CASES = cases()
SAME_PLATFORM = platform_key() == KEY


def test_stored_cases_are_the_cases_run():
    assert sorted(STORED) == sorted(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_results_match_the_stored_ones(name):
    case = CASES[name]
    ds = solve_reference(case)
    now, before = fingerprint(ds), STORED[name]
    if SAME_PLATFORM:
        for v in (*FIELDS, "count_steps"):
            assert now[v].dtype == before[v].dtype, v
            assert now[v].tobytes() == before[v].tobytes(), f"{name}: {v} is not bit-identical"
        return
    system = build_system(case)
    stored_events = {
        "event_time": before["event_time"],
        "event_contact": before["event_contact"],
        "event_kind": before["event_kind"],
    }
    assert_same_events(
        ds,
        _Table(stored_events),
        tol=time_tolerance(ds, system, 1e-10),
        names=("today", "stored"),
    )
    v0 = system.v_ref
    np.testing.assert_allclose(
        now["final_velocity"], before["final_velocity"], rtol=0, atol=1e-9 * v0
    )


class _Table(dict):
    """A mapping of event arrays that :func:`event_checks.event_rows` reads as a Dataset."""

    data_vars = ()

    def __getitem__(self, key):
        return _Values(dict.__getitem__(self, key))


class _Values:
    def __init__(self, values):
        self.values = values
