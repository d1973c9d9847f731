"""Property tests: conservation laws and the end of the collision on random short chains.

Tolerances.  The reference integrator hands CVODE ``3e-4 * rtol`` (CVODE_SAFETY) and its
global error is measured at 1e-12 to 4e-12 relative at the default rtol = 1e-12.  Energy and
momentum are not built into the method, so their drift is of the size of that error;
every check below allows 1e-9 (relative to the initial energy, the initial momentum or
the largest initial speed): far above the expected error, so the tests do not flake
on random chains (whose errors reached 6e-11 in robustness runs), yet ten thousand times
below what a lost event or a step across the z^(3/2) kink costs (1e-5 and worse at these
tolerances).

Set HERTZODE_HYPOTHESIS_EXAMPLES to run more examples (default 25).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from case_factory import D, steel_chain
from hertzode.api import solve_reference
from hertzode.integrate.events import CLOSE, FORCE_MAXIMUM, OPEN
from hertzode.model import build_system, initial_closed
from hertzode.model.params import STEEL, Case, Chain, InitialState, OutputOptions, Wall

Y_STEEL = STEEL.youngs_modulus / (1.0 - STEEL.poisson_ratio**2)
KG_STEEL = (4.0 / 3.0) * (Y_STEEL / 2.0) * math.sqrt(D / 4.0)
MAX_EXAMPLES = int(os.environ.get("HERTZODE_HYPOTHESIS_EXAMPLES", "25"))

TOL = 1e-9  # see the module docstring


def log_uniform(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(math.log(lo), math.log(hi)).map(math.exp)


@st.composite
def cases(draw) -> Case:
    n = draw(st.integers(1, 6))
    impurities = draw(
        st.lists(
            st.tuples(
                st.integers(1, n),
                log_uniform(0.2, 5.0),
                st.none() | st.floats(1e-3, 5e-3),
            ),
            max_size=n,
            unique_by=lambda imp: imp[0],
        )
    )
    chain = Chain.mono(n, D, STEEL)
    for position, ratio, diameter in impurities:
        radius = None if diameter is None else diameter / 2
        chain = chain.with_impurity(position, mass_ratio=ratio, radius=radius)
    k0 = draw(log_uniform(0.05, 20.0)) * KG_STEEL
    speed = draw(log_uniform(0.01, 1.0) | st.lists(log_uniform(0.01, 1.0), min_size=n, max_size=n))
    return Case(
        chain=chain,
        wall=Wall(stiffness=k0),
        initial=InitialState(velocity=speed),
        output=OutputOptions(samples=50),
        title="hypothesis",
    )


def closing_speeds0(system) -> np.ndarray:
    """dz_j/dt at t = 0, written out here: -v_1 for the wall, v_(j-1) - v_j between grains."""
    v = system.velocity0
    return np.concatenate([[-v[0]], v[:-1] - v[1:]])


def elastic_energy(stiffness: np.ndarray, overlap: np.ndarray) -> np.ndarray:
    z = np.where(overlap > 0.0, overlap, 0.0)
    return (0.4 * stiffness * z**2.5).sum(axis=-1)


@pytest.fixture(scope="module", autouse=True)
def _compile_once():
    # numba kernels compile (or load from cache) on first use: keep that out of the
    # first example's timing.
    solve_reference(steel_chain(2, wall=Wall(rigid=True), output=OutputOptions(samples=2)))


@settings(max_examples=MAX_EXAMPLES, deadline=None)
@given(case=cases())
def test_conservation_and_end_of_collision(case):
    system = build_system(case)
    ds = solve_reference(case)
    m = system.mass
    speeds = -system.velocity0
    v_max = speeds.max()

    # the run ends by itself, and on its last sample
    assert ds.attrs["collision_ended"] == 1
    assert ds.sizes["time"] == 50
    assert ds.time.values[0] == 0.0
    assert ds.time.values[-1] == ds.attrs["end_time"]

    # energy, as the library reports it and recomputed here
    assert ds.attrs["energy_error"] < TOL
    e0 = 0.5 * (m * speeds**2).sum()
    v = ds.velocity.values
    e = 0.5 * (m * v**2).sum(axis=1) + elastic_energy(ds.stiffness.values, ds.overlap.values)
    assert np.max(np.abs(e - e0)) <= TOL * e0
    vf = ds.final_velocity.values
    assert abs(0.5 * (m * vf**2).sum() - e0) <= TOL * e0  # all contacts open at the end

    # momentum change = wall impulse
    p0 = (m * system.velocity0).sum()
    np.testing.assert_array_equal(v[0], system.velocity0)
    p_end = (m * vf).sum()
    assert abs(p_end - p0 - float(ds.wall_impulse.values[-1])) <= TOL * abs(p0)
    p = (m * v).sum(axis=1)
    assert np.all(np.abs(p - p0 - ds.wall_impulse.values) <= TOL * abs(p0))
    assert np.all(np.diff(ds.wall_impulse.values) >= 0.0)  # the wall only pushes

    # no pair can meet again: grain 1 leaves, velocities non-decreasing away from the wall
    assert vf[0] >= -TOL * v_max
    assert np.all(np.diff(vf) >= -TOL * v_max)

    # the event table: in time order, and per contact open/close alternate, starting
    # closed where the grains touch (every overlap starts at exactly 0) and do not move
    # apart, open where they do (such a pair is never loaded: no event at t = 0+), and
    # ending open
    t_ev = ds.event_time.values
    kinds = ds.event_kind.values
    contacts = ds.event_contact.values
    assert np.all(np.diff(t_ev) >= 0.0)
    assert np.all((t_ev >= 0.0) & (t_ev <= ds.attrs["end_time"]))
    assert set(np.unique(kinds)) <= {CLOSE, OPEN, FORCE_MAXIMUM}
    start_closed = initial_closed(system)
    assert np.array_equal(start_closed, (closing_speeds0(system) >= 0.0).astype(np.int8))
    for j in range(system.n):
        closed = bool(start_closed[j])
        for kind in kinds[contacts == j]:
            if kind == OPEN:
                assert closed, f"contact {j} opened twice"
                closed = False
            elif kind == CLOSE:
                assert not closed, f"contact {j} closed twice"
                closed = True
            else:
                assert closed, f"force maximum of open contact {j}"
        assert not closed, f"contact {j} still closed at the end"
    # force maxima carry the contact's Hertz force, which is positive
    fmax = ds.event_force.values[kinds == FORCE_MAXIMUM]
    assert np.all(fmax > 0.0)
    assert ds.attrs["largest_wall_force"] >= ds.wall_force.values.max() * (1.0 - TOL)
