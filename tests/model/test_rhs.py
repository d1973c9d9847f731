"""The chain's right-hand side against the equations written out in numpy."""

from __future__ import annotations

import numpy as np
import pytest

from hertzode.model.system import VECTOR_RHS_MIN, _rhs_running, _rhs_vectorised, rhs


def rhs_numpy(t, y, mass, stiffness, closed, velocity0, gravity):
    """dy/dt of the state layout of :mod:`hertzode.model`, one numpy expression per
    equation: F_j = k_j z_j^(3/2) on closed contacts with z_j > 0, the wall impulse
    rate F_0, dz_0/dt = -(v_1(0) - g t + u_1), dz_j/dt = (v_j(0) - v_(j+1)(0)) + (u_j -
    u_(j+1)), du_j/dt = (F_j - F_(j+1)) / m_j with F_N = 0."""
    n = mass.size
    z, u = y[1::2], y[2::2]
    zpos = np.where(z > 0.0, z, 0.0)
    force = np.where((closed != 0) & (z > 0.0), stiffness * zpos * np.sqrt(zpos), 0.0)
    force_next = np.append(force[1:], 0.0)
    out = np.empty(2 * n + 1)
    out[0] = force[0]
    out[1] = -(velocity0[0] - gravity * t + u[0])
    out[3::2] = (velocity0[:-1] - velocity0[1:]) + (u[:-1] - u[1:])
    out[2::2] = (force - force_next) / mass
    return out


def random_chain(n, rng):
    """A state with every case of a contact: compressed, just touching (+0.0 and
    -0.0), open with a gap, open with an overlap crept above zero, the smallest
    subnormal overlap; masses and stiffnesses over many decades (impurities)."""
    mass = 10.0 ** rng.uniform(-6, 0, n)
    stiffness = 10.0 ** rng.uniform(6, 12, n)
    velocity0 = rng.choice([0.0, 0.1, -0.3], n)
    y = rng.standard_normal(2 * n + 1) * 1e-3
    y[1::2] = rng.choice([1.0, -1.0, 0.0], n) * 10.0 ** rng.uniform(-12, -5, n)
    special = rng.random(n) < 0.3
    y[1::2][special] = rng.choice([0.0, -0.0, 5e-324, 1e-300], special.sum())
    closed = (rng.random(n) < 0.8).astype(np.int8)
    return y, mass, stiffness, closed, velocity0


@pytest.mark.parametrize("n", [1, 2, 3, 5, VECTOR_RHS_MIN - 1, VECTOR_RHS_MIN, 29, 200, 2001])
def test_rhs_is_the_chain_equations_bit_for_bit(n):
    """Both loops of :func:`rhs` (the running one below VECTOR_RHS_MIN grains, the
    vectorised one from there) must give exactly the floating-point numbers of the
    equations written out in numpy: the same IEEE operations in the same order, so the
    tolerance is zero, and a reordered sum or a reciprocal multiplication would show."""
    rng = np.random.default_rng(n)
    for trial in range(5):
        y, mass, stiffness, closed, velocity0 = random_chain(n, rng)
        gravity = (0.0, 9.81)[trial % 2]
        want = rhs_numpy(0.25, y, mass, stiffness, closed, velocity0, gravity)
        loops = [rhs] + ([_rhs_running, _rhs_vectorised] if n >= 3 else [_rhs_running])
        for f in loops:
            got = np.full(2 * n + 1, np.nan)
            undamped = (mass, 0) if f is rhs else ()  # (damping not read with law 0)
            f(0.25, y, got, mass, stiffness, closed, velocity0, gravity, *undamped)
            np.testing.assert_array_equal(
                got.view(np.uint64), want.view(np.uint64), err_msg=f"{f.__name__}, {trial=}"
            )


@pytest.mark.parametrize("law", [1, 2, 3, 5, 6, 7])
@pytest.mark.parametrize("n", [1, 2, 5, 40])
def test_damped_rhs_is_the_chain_equations(n, law):
    """A damped chain's right-hand side against the equations in numpy: F_j = k_j
    z^(3/2) + a_j z^p w_j (p = 0, 1/2, 1/4 for law 1, 2, 3; with the limit bit 4,
    max(F, 0)) on closed contacts with z > 0, w_j = dz_j/dt.  To 4 ulps of the largest
    force term (z^(1/4) is two square roots in the compiled law, ** 0.25 here)."""
    rng = np.random.default_rng(7 * n + law)
    y, mass, stiffness, closed, velocity0 = random_chain(n, rng)
    damping = 10.0 ** rng.uniform(-3, 3, n)
    want = rhs_numpy(0.25, y, mass, stiffness, closed, velocity0, 9.81)
    w = want[1::2]
    z = y[1::2]
    on = (closed != 0) & (z > 0.0)
    zpos = np.where(on, z, 0.0)
    power = {1: 0.0, 2: 0.5, 3: 0.25}[law & 3]
    elastic = stiffness * zpos * np.sqrt(zpos)
    force = np.where(on, elastic + damping * zpos**power * w, 0.0)
    if law & 4:
        force = np.maximum(force, 0.0)
    want[0] = force[0]
    want[2::2] = (force - np.append(force[1:], 0.0)) / mass
    got = np.full(2 * n + 1, np.nan)
    rhs(0.25, y, got, mass, stiffness, closed, velocity0, 9.81, damping, law)
    scale = np.abs(np.concatenate([elastic, damping * zpos**power * np.abs(w)])).max()
    np.testing.assert_array_equal(got[1::2], want[1::2])  # the closing speeds: exact
    assert np.abs(got[0] - want[0]) <= 4 * np.spacing(scale)
    assert np.all(np.abs(got[2::2] - want[2::2]) * mass <= 8 * np.spacing(scale))
