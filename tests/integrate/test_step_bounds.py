"""CVODE's fixed-step bounds (:attr:`DirectCVODE.FIXED_STEP_BOUNDS`): after a successful
step, Adams with fixed-point iteration lets its step grow as soon as it may grow by 10 %,
where SUNDIALS keeps it until it may grow 1.5 times.  Fewer steps, the same accuracy: the
oracle (``tests/oracle.py``) is the judge of the second."""

from __future__ import annotations

import numpy as np
import pytest

from case_factory import steel_chain
from hertzode.api import solve_reference
from hertzode.integrate.cvode.callbacks import pack_params
from hertzode.integrate.cvode.solver import DirectCVODE
from hertzode.model import build_system
from hertzode.model.params import OutputOptions, ReferenceOptions
from oracle import Oracle

#: SUNDIALS' own bounds (CVodeSetEtaFixedStepBounds' defaults)
SUNDIALS_BOUNDS = (0.0, 1.5)


@pytest.fixture(scope="module")
def chain60():
    """60 barely touching steel grains on a steel wall to their end, and the oracle's
    final velocities (DOP853 at rtol 3e-14: its own error about 1e-13 v0 here)."""
    case = steel_chain(60, output=OutputOptions(times=(0.0,)))
    got = Oracle.from_system(build_system(case)).solve(rtol=3e-14, atol_fac=1e-4)
    return case, got["v_end"]


@pytest.mark.parametrize("backend", ["direct", "clusters"])
def test_the_bounds_save_steps_at_the_oracles_distance(monkeypatch, chain60, backend):
    """With hertzode's bounds the chain takes 0.866 (direct) and 0.823 (clusters) of the
    steps it takes with SUNDIALS' own, measured: at most 0.92 is asserted (a 10 % saving
    would not be worth a changed default).  The final velocities are 3e-13 v0 apart and
    each within 3e-12 v0 of the oracle (the bound of ``test_oracle``'s 20-grain chain at
    the default rtol, where 1.1e-12 is measured)."""
    case, v_oracle = chain60
    case = case.replace(reference=ReferenceOptions(backend=backend))
    ds = solve_reference(case)
    monkeypatch.setattr(DirectCVODE, "FIXED_STEP_BOUNDS", SUNDIALS_BOUNDS)
    ds_sundials = solve_reference(case)
    steps, steps_sundials = ds.attrs["count_steps"], ds_sundials.attrs["count_steps"]
    assert steps <= 0.92 * steps_sundials, (steps, steps_sundials)
    v0 = build_system(case).v_ref
    for run in (ds, ds_sundials):
        assert np.abs(run.final_velocity.values - v_oracle).max() / v0 < 3e-12
        assert run.attrs["energy_error"] < 1e-10
    np.testing.assert_array_equal(ds.event_contact.values, ds_sundials.event_contact.values)
    np.testing.assert_array_equal(ds.event_kind.values, ds_sundials.event_kind.values)


def test_the_bounds_are_hertzodes_for_fixed_point_adams_only():
    """Newton keeps SUNDIALS' bounds (its Jacobian is set up again when the step changes);
    an explicit choice wins."""
    n = 2
    params = pack_params(np.ones(n), np.ones(n), np.zeros(n), np.zeros(n), 0.0)
    common = dict(rtol=1e-10, atol=np.full(2 * n + 1, 1e-12), t0=0.0, y0=np.zeros(2 * n + 1),
                  max_order=5)  # fmt: skip
    adams = DirectCVODE(params, 2 * n + 1, method="Adams", nonlinear_solver="fixedpoint",
                        **common)  # fmt: skip
    assert adams.fixed_step_bounds == DirectCVODE.FIXED_STEP_BOUNDS == (0.0, 1.1)
    for method in ("Adams", "BDF"):
        newton = DirectCVODE(params, 2 * n + 1, method=method, nonlinear_solver="newton",
                             **common)  # fmt: skip
        assert newton.fixed_step_bounds is None
    chosen = DirectCVODE(params, 2 * n + 1, method="BDF", nonlinear_solver="newton",
                         fixed_step_bounds=(0.0, 1.2), **common)  # fmt: skip
    assert chosen.fixed_step_bounds == (0.0, 1.2)
