"""Velocity Verlet on damped chains: the two damping velocities and their observed orders.

The cases are ``cases/damped/*.toml``: the paper's 20-grain steel chain at 0.1 m/s, one
damping model each.  The reference (rtol 1e-12) is accurate to about 1e-11 v0
(``tests/integrate/test_damped.py``), at least 1e3 times below every Verlet error
measured here, so it stands in for the exact solution.  What is measured
(``benchmarks/damped_verlet_order.py``, final velocities, largest error over v0, steps
4e-8 s down to 1.25e-9 s; least-squares slopes of log error against log dt):

* ``damping_velocity = "half_step"`` (LAMMPS's): first order for every model (slopes
  0.99 to 1.07).  The damping force takes a closing speed O(dt) off the one at the new
  positions, and that bias dominates: at dt = 1e-8 s it is 20 to 140 times the error
  of ``"implicit"``.
* ``"implicit"`` (v(t + dt), solved): second order for ``viscoelastic`` (2.04), but
  first order for ``velocity`` and ``mass_velocity`` (0.99) and about 1.4 for ``tsuji``
  with scatter.  The contact law itself is not smooth where a contact closes or opens:
  eta(z) w = a z^p w jumps by a w at z = 0 for p = 0, and grows as z^(1/4) for tsuji,
  so the step that straddles a closing or an opening commits an impulse error of
  order a w dt^(1 + p), of a size that depends on where in the step the crossing falls.
  A fixed-step scheme cannot do better there without locating the crossing.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from case_factory import CASES, V0, steel_chain
from hertzode.api import solve_reference, solve_verlet
from hertzode.integrate.verlet import DAMPING_VELOCITIES, integrate_verlet
from hertzode.io.cases import load_case
from hertzode.model import Damping, build_system
from hertzode.model.params import OutputOptions

MODELS = ("velocity", "mass_velocity", "viscoelastic", "tsuji")


def damped_case(model: str):
    case = load_case(CASES / "damped" / f"{model.replace('_', '-')}.toml")
    return case.replace(output=OutputOptions(times=(0.0,)))


@pytest.fixture(scope="module")
def references():
    """The reference's final velocities of each damped case (rtol 1e-12)."""
    return {m: solve_reference(damped_case(m))["final_velocity"].values for m in MODELS}


def errors(model: str, ref: np.ndarray, dts, variant: str) -> list[float]:
    case = damped_case(model)
    return [
        float(np.abs(solve_verlet(case, dt, damping_velocity=variant)["final_velocity"].values
                     - ref).max()) / V0
        for dt in dts
    ]  # fmt: skip


def fitted_order(dts, errs) -> float:
    """The least-squares slope of log(error) against log(dt)."""
    return float(np.polyfit(np.log(dts), np.log(errs), 1)[0])


# --------------------------------------------------------------------- the observed orders
@pytest.mark.parametrize("model", ["viscoelastic", "tsuji"])
def test_half_step_is_first_order(references, model):
    """LAMMPS's half-step damping velocity: order 1 from dt = 4e-8, 2e-8, 1e-8 s.

    Measured 1.02 for both models (each ratio within 0.05 of 1): the O(dt) bias of the
    closing speed is 20 to 140 times the other errors, so the fit stays within +-0.2 of
    1; a second-order scheme would give 2."""
    dts = (4e-8, 2e-8, 1e-8)
    errs = errors(model, references[model], dts, "half_step")
    assert abs(fitted_order(dts, errs) - 1.0) <= 0.2
    assert errs[-1] < 2e-4  # measured 4.5e-5 (viscoelastic), 1.4e-4 (tsuji) at 1e-8 s


def test_implicit_is_second_order_for_viscoelastic(references):
    """v(t + dt) in the damping force: order 2 where the law is smooth enough (p = 1/2).

    Five steps, 4e-8 s to 2.5e-9 s: measured 2.02.  Single ratios scatter (1.86, 1.90,
    2.58, 1.35) from the random phase of the crossings (module docstring), which three
    steps would not average; +-0.2 around 2 is outside anything first order gives."""
    dts = (4e-8, 2e-8, 1e-8, 5e-9, 2.5e-9)
    errs = errors("viscoelastic", references["viscoelastic"], dts, "implicit")
    assert abs(fitted_order(dts, errs) - 2.0) <= 0.2
    half = errors("viscoelastic", references["viscoelastic"], (1e-8,), "half_step")[0]
    assert errs[2] < half / 20  # measured 6.9e-7 against 4.5e-5


@pytest.mark.parametrize("model", ["velocity", "mass_velocity"])
@pytest.mark.parametrize("variant", DAMPING_VELOCITIES)
def test_a_jump_at_zero_overlap_is_first_order(references, model, variant):
    """p = 0: the damping force jumps by a w where a contact closes or opens, and both
    damping velocities are first order.  Five steps, 4e-8 s to 2.5e-9 s: measured 0.95
    (velocity, half_step 1.03); the step straddling a crossing scatters single ratios
    (0.6 to 1.8), five steps bring the fit within +-0.2 of 1."""
    dts = (4e-8, 2e-8, 1e-8, 5e-9, 2.5e-9)
    errs = errors(model, references[model], dts, variant)
    assert abs(fitted_order(dts, errs) - 1.0) <= 0.2


def test_implicit_tsuji_is_between(references):
    """p = 1/4: between the first order of a jump and the second of a smooth law.
    Measured 1.37 from five steps (theory for the crossing term alone: 1 + p = 1.25);
    asserted in [1.1, 1.7], and below the half-step error at every step (measured 30 to
    100 times below)."""
    dts = (4e-8, 2e-8, 1e-8, 5e-9, 2.5e-9)
    errs = errors("tsuji", references["tsuji"], dts, "implicit")
    assert 1.1 <= fitted_order(dts, errs) <= 1.7
    half = errors("tsuji", references["tsuji"], dts, "half_step")
    assert all(e < h / 10 for e, h in zip(errs, half, strict=True))


# --------------------------------------------------------------------- the scheme itself
def test_undamped_runs_are_the_same_scheme_for_both():
    """Without damping the option changes nothing, bit for bit."""
    system = build_system(steel_chain(6))
    a = integrate_verlet(system, 1e-8, end_time=None, damping_velocity="half_step")
    b = integrate_verlet(system, 1e-8, end_time=None, damping_velocity="implicit")
    assert np.array_equal(a.y_end, b.y_end) and np.array_equal(a.event_time, b.event_time)


@pytest.mark.parametrize("variant", DAMPING_VELOCITIES)
def test_damped_momentum_balance_and_dissipation(variant):
    """The wall impulse is the momentum change to round-off (the trapezoid rule of the
    wall force is Verlet's discrete momentum balance, damped or not), and the chain
    leaves with less energy than it came with."""
    case = steel_chain(5, damping=Damping("mass_velocity", 5e3))
    ds = solve_verlet(case, 1e-8, damping_velocity=variant)
    assert ds.attrs["damping_velocity"] == variant
    mom = (ds["mass"] * ds["velocity"]).sum("grain").values
    assert np.allclose(ds["wall_impulse"].values, mom - mom[0], rtol=0, atol=1e-15)
    m = ds["mass"].values
    e_out = 0.5 * float((m * ds["final_velocity"].values ** 2).sum())
    assert e_out < 0.99 * float(ds.attrs["initial_energy"])


def test_half_step_is_lammps_step_for_step():
    """One step by hand, as LAMMPS's fix nve and pair granular do it: the force after
    the drift from the half-step velocities, then the second half kick.  Grain 1 on the
    wall, 2 N s/m of velocity damping: the kernel's velocity after one step is that,
    to 2 ulps."""
    case = steel_chain(1, damping=Damping("velocity", 2.0), end_time=1e-8)
    system = build_system(case)
    k, a, m, v0 = system.stiffness[0], system.damping[0], system.mass[0], system.velocity0[0]
    dt = 1e-8
    f0 = a * (-v0) if system.overlap0[0] > 0 else 0.0  # touching: no force at z = 0
    vh = v0 + 0.5 * dt * f0 / m
    z = system.overlap0[0] - dt * vh
    f1 = k * z * math.sqrt(z) + a * (-vh)
    v1 = vh + 0.5 * dt * f1 / m
    raw = integrate_verlet(system, dt, end_time=dt)
    v_kernel = raw.y_end[2] + system.velocity0[0]
    assert abs(v_kernel - v1) <= 2 * np.spacing(abs(v1))


def test_a_bad_damping_velocity_is_refused():
    system = build_system(steel_chain(2, damping=Damping("velocity", 1.0)))
    with pytest.raises(ValueError, match=r"`damping_velocity` must be 'half_step' or "
                                         r"'implicit', got 'full'"):  # fmt: skip
        integrate_verlet(system, 1e-8, end_time=None, damping_velocity="full")
