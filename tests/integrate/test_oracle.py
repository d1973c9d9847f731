"""hertzode's reference against an independent integrator (``tests/oracle.py``).

The oracle shares nothing with hertzode but the chain's parameters (masses, radii,
stiffnesses, initial state from :func:`hertzode.model.build_system`, whose formulas
``tests/model/test_validation.py`` checks): another state, another method (explicit DOP853),
its own event location and precursor handling.  Its own error, measured by changing its
rtol and atol and by running Radau instead, is quoted with each test; every bound below
is the sum of both errors with a margin of about 1.5 to 3, and each was chosen so that
the failure it guards against (quoted) would fail it.
"""

from __future__ import annotations

import numpy as np
import pytest

from case_factory import steel_chain
from event_checks import (
    CLOSE,
    FORCE_MAXIMUM,
    OPEN,
    alternation_error,
    assert_alternates,
    assert_same_events,
    first_difference,
    time_tolerance,
)
from hertzode.api import solve_reference
from hertzode.model import build_system
from hertzode.model.params import (
    STEEL,
    Case,
    Chain,
    Grain,
    InitialState,
    Material,
    OutputOptions,
    ReferenceOptions,
    Wall,
)
from oracle import Oracle, crossing


def oracle_of(case: Case) -> Oracle:
    return Oracle.from_system(build_system(case))


def final_error(case: Case, ds, **solve) -> tuple[float, dict]:
    """Largest final-velocity difference from the oracle, in units of the largest
    initial speed, and the oracle's run."""
    s = build_system(case)
    got = oracle_of(case).solve(**solve)
    return float(np.abs(ds.final_velocity.values - got["v_end"]).max() / s.v_ref), got


def same_events(case: Case, ds, accuracy: float, got: dict) -> None:
    """hertzode's events (``ds``) and the oracle's (``got``) agree contact by contact,
    in kind and within :func:`event_checks.time_tolerance` for ``accuracy`` v0
    (measured on the chains of this module: at most 0.22 of it), and each list is
    consistent.  The tolerance comes from a run with event states (the same steps)."""
    out = OutputOptions(times=(0.0,), event_states=True)
    with_states = solve_reference(case.replace(output=out))
    np.testing.assert_array_equal(with_states.event_time.values, ds.event_time.values)
    assert_alternates(ds)
    assert_alternates(got["events"])
    tol = time_tolerance(with_states, build_system(case), accuracy)
    assert_same_events(ds, got["events"], tol=tol, names=("hertzode", "oracle"))


def test_paper_chain_default_tolerance():
    """20 barely touching grains, steel wall, the default rtol 1e-12: measured 1.1e-12
    v0 from the oracle (whose own error is 1.6e-13; docs, "Accuracy")."""
    case = steel_chain(20, output=OutputOptions(times=(0.0,)))
    ds = solve_reference(case)
    err, got = final_error(case, ds, rtol=3e-14, atol_fac=1e-5)
    assert err < 3e-12
    same_events(case, ds, 3e-12, got)


@pytest.mark.parametrize(
    ("label", "case", "bound"),
    [
        (
            # measured 7.5e-13 (the oracle's own: 2.4e-13)
            "impurity-light",
            steel_chain(
                10, wall=Wall(stiffness=2e9), impurity=(4, 0.3), output=OutputOptions(times=(0.0,))
            ),
            3e-12,
        ),
        (
            # gaps and per-grain speeds: measured 4.8e-13 (the oracle's own: 6.9e-13)
            "gapped-speeds",
            steel_chain(
                6,
                wall=Wall(rigid=True),
                impurity=(2, 3.0),
                initial=InitialState(velocity=(0.1, 0.12, 0.1, 0.05, 0.3, 0.1), gap=1e-7),
                output=OutputOptions(times=(0.0,)),
            ),
            3e-12,
        ),
    ],
)
def test_other_chains(label, case, bound):
    ds = solve_reference(case)
    err, got = final_error(case, ds, rtol=3e-14, atol_fac=1e-4)
    assert err < bound, label
    same_events(case, ds, bound, got)


def test_contacts_that_close_again_after_opening():
    """100 grains, a 1000-times heavier grain at the wall and a 1000-times lighter one at
    the free end, rigid wall: 4616 events, many contacts opening and closing again.

    Measured 7.3e-12 v0 from the oracle (its own error 3e-12) and the same end; the
    same events contact by contact, each within :func:`event_checks.time_tolerance` for
    the velocity bound 2e-11 v0 (measured: at most 0.13 of it at 7.3e-12, so about 0.05
    here).  The oracle once missed a closing right after an opening (its restart state
    had z a hair above 0): it let two grains pass through each other, never ended and
    was 2.1 v0 off; once its restart landed a hair on the wrong side of z = 0 and logged
    an opening and a closing at one instant.  Both are failures this test guards against.
    """
    chain = (
        Chain.mono(100, 5e-3, STEEL)
        .with_impurity(1, mass_ratio=1e3)
        .with_impurity(100, mass_ratio=1e-3)
    )
    case = Case(
        chain=chain,
        wall=Wall(rigid=True),
        initial=InitialState(velocity=0.1),
        output=OutputOptions(times=(0.0,), event_states=True),
    )
    ds = solve_reference(case)
    s = build_system(case)
    got = oracle_of(case).solve(rtol=3e-14, atol_fac=1e-4)
    assert got["ended"] and ds.attrs["collision_ended"] == 1
    assert_alternates(ds)
    assert_alternates(got["events"])
    tol = time_tolerance(ds, s, 2e-11)
    assert_same_events(ds, got["events"], tol=tol, names=("hertzode", "oracle"))
    assert abs(got["t_end"] - ds.attrs["end_time"]) < 1e-9 * ds.attrs["end_time"]
    assert float(np.abs(ds.final_velocity.values - got["v_end"]).max() / s.v_ref) < 2e-11


def test_the_event_checks_find_what_they_look_for():
    """The consistency check names the contact and the instants of a repeated or
    simultaneous switch (the oracle's old spurious pair: open and close at one instant,
    then a second close), and the comparison the first contact that differs."""
    t1, t2, t3 = 1.237621330447344e-3, 1.2376903302985e-3, 1.24e-3
    good = [(t1, 86, OPEN), (t2, 86, CLOSE), (t3, 86, FORCE_MAXIMUM), (t3, 3, CLOSE)]
    assert alternation_error(good) is None
    spurious = [(t1, 86, OPEN), (t1, 86, CLOSE), (t2, 86, CLOSE)]
    assert alternation_error(spurious) == (
        f"contact 86: close at {t1!r} s at the instant of its open"
    )
    assert alternation_error([(t1, 86, OPEN), (t2, 86, OPEN)]) == (
        f"contact 86: open at {t2!r} s follows a open at {t1!r} s"
    )
    assert "force maximum" in alternation_error([(t1, 5, OPEN), (t2, 5, FORCE_MAXIMUM)])
    assert alternation_error([(t1, 5, CLOSE)], initially_closed=[True] * 6) is not None
    # the comparison: equal within the tolerance, then a time, a kind, a missing event
    assert first_difference(good, good, tol=0.0) is None
    moved = [(t1, 86, OPEN), (t2 + 1e-12, 86, CLOSE), (t3, 86, FORCE_MAXIMUM), (t3, 3, CLOSE)]
    assert first_difference(good, moved, tol=2e-12) is None
    assert first_difference(good, moved, tol=1e-13).startswith("contact 86, event 1: a has close")
    swapped = [(t1, 86, OPEN), (t2, 86, CLOSE), (t3, 86, FORCE_MAXIMUM), (t3, 3, OPEN)]
    assert first_difference(good, swapped, tol=1.0).startswith("contact 3, event 0")
    assert first_difference(good, good[:3], tol=1.0, names=("x", "y")) == (
        f"contact 3: x has 1 events, y has 0; the first that y lacks is x's close at {t3!r} s"
    )


def test_the_oracles_restart_is_on_the_new_side():
    """:func:`oracle.crossing` keeps its bracket: the time it returns is on the side of
    the step's end, even where the function is flat at 0 over many floats or the secant
    would land outside the bracket."""
    for f, a, b in [
        (lambda t: 1.0 - t, 0.0, 3.0),  # opening-like: >= 0 then < 0
        (lambda t: t - 1.0 - 1e-17, 0.0, 3.0),
        (lambda t: (t - 1.0) ** 3, 0.0, 2.0),  # flat at the root
        (lambda t: -1e-300 if t < 0.7 else 1e300, 0.0, 1.0),  # a step
    ]:
        fa, fb = f(a), f(b)
        t, ft = crossing(f, a, fa, b, fb)
        assert (ft >= 0) == (fb >= 0) and ft == f(t)
        before = np.nextafter(t, a)
        assert (f(before) >= 0) == (fa >= 0), (t, before)


def test_rtol_below_the_default_tightens_the_absolute_tolerances():
    """CVODE's rtol sits on its floor (2.5e-16) from 21 grains at the default rtol, so an
    rtol of 1e-13 once changed nothing there: on 30 grains with a 1000-times lighter
    grain at the free end and a soft wall (k0 = 1e-3 k_g), both gave 1.56e-9 v0 from
    the oracle.  The absolute tolerances now go on shrinking with rtol below the default:
    measured 7.7e-10 at rtol 1e-13 (the oracle's own error 5.5e-11; the chain amplifies a
    1e-12 v0 change of one initial speed to 4.4e-9 v0)."""
    from hertzode.integrate.reference import CVODE_RTOL_FLOOR, tolerances

    kg = build_system(steel_chain(2, wall=Wall(rigid=True))).k_grain
    case = steel_chain(
        30,
        wall=Wall(stiffness=1e-3 * kg),
        impurity=(30, 1e-3),
        output=OutputOptions(times=(0.0,)),
    )
    s = build_system(case)
    tight = case.replace(reference=ReferenceOptions(rtol=1e-13))
    r12, r13 = tolerances(s, case.reference), tolerances(s, tight.reference)
    assert r12[0] == r13[0] == CVODE_RTOL_FLOOR
    np.testing.assert_allclose(np.array(r13[1:]), np.array(r12[1:]) / 10, rtol=1e-12)
    got = oracle_of(case).solve(rtol=3e-14, atol_fac=1e-4)
    errors = [
        float(np.abs(solve_reference(c).final_velocity.values - got["v_end"]).max() / s.v_ref)
        for c in (case, tight)
    ]
    assert errors[1] < 1.1e-9 and errors[1] < 0.7 * errors[0], errors


def bouncing(end_time: float, output: OutputOptions) -> Case:
    """Three grains on a soft wall under strong gravity (g = 1e3 m/s^2), slightly
    precompressed, arriving at 0.01 m/s: many bounces."""
    return steel_chain(
        3,
        wall=Wall(stiffness=1e9),
        initial=InitialState(velocity=0.01, overlap=1e-8),
        gravity=1e3,
        end_time=end_time,
        output=output,
    )


def test_gravity_many_bounces():
    """Three grains bouncing on a wall under strong gravity for 57 time scales.

    Before the velocity anchor moved with the motion (hertzode.integrate.reference,
    ``reanchor``), the velocity state grew as g t while the velocities stayed small,
    CVODE's relative tolerance loosened with it, and the error was 8.4e-10 v0; it is
    4.7e-11 now (the oracle's own error: 3.6e-12, DOP853 against Radau; restarting
    CVODE at every anchor move instead of shifting its history gave 5.9e-12 at rtol
    1e-12 and 4.5e-11 at 1e-13).  This run amplifies a change of 1e-12 in v0 into
    2.8e-11 in the final velocities, so at CVODE's floor the result varies by a few
    1e-11: the bound is set above that.
    """
    case = bouncing(1e-3, OutputOptions(times=(0.0,)))
    ds = solve_reference(case)
    assert ds.attrs["count_reanchors"] > 0
    assert final_error(case, ds, rtol=3e-14, t_end=1e-3, atol_fac=1e-4)[0] < 2e-10
    # and the error grows with rtol (measured 1.0e-9 at rtol 1e-10)
    loose = solve_reference(case.replace(reference=ReferenceOptions(rtol=1e-10)))
    assert final_error(case, loose, rtol=3e-14, t_end=1e-3, atol_fac=1e-4)[0] > 1e-10


def test_grains_at_rest_and_moving_away():
    """Per-grain speeds of 0 (at rest) and < 0 (moving away from the wall), touching
    and gapped: measured 9.9e-13 v0 from the oracle.  The touching pair whose grains
    move apart starts open, so no opening is logged at t ~ 0 (it was, at 2.9e-20 s)."""
    case = steel_chain(
        5,
        initial=InitialState(velocity=(0.1, 0.1, -0.05, 0.0, 0.1), gap=(0.0, 0.0, 2e-7, 0.0)),
        output=OutputOptions(times=(0.0,)),
    )
    ds = solve_reference(case)
    assert ds.attrs["collision_ended"] == 1
    early = ds.event_time.values < 1e-9
    assert not early.any(), ds.event_time.values[early]
    err, got = final_error(case, ds, rtol=3e-14, atol_fac=1e-4)
    assert err < 3e-12
    same_events(case, ds, 3e-12, got)


def test_gravity_event_states_and_samples_use_the_system_anchor():
    """Under gravity the driver moves its velocity anchor; every state it hands out
    (samples, event states, the end) must be measured from the system's own.  A state
    left in the moved anchor would be off by up to several v0 (the anchor moves by v0 at
    a time), so energy (kinetic + elastic + m g x) at every sample and every event
    state, recomputed from the Dataset, must stay within 1e-9 of the initial energy
    (measured: 4.5e-16 and 3.0e-16; an event state left in the moved anchor fails this
    by orders of magnitude, checked by mutation), and the event states must match the
    run's own samples taken at the event times (measured: bit-identical)."""
    from hertzode.model import energy

    case = bouncing(5e-4, OutputOptions(samples=200, event_states=True))
    s = build_system(case)
    ds = solve_reference(case)
    assert ds.attrs["count_reanchors"] > 5
    e0 = float(ds.energy.values[0])
    e_samples = energy(s, ds.velocity.values, ds.overlap.values, ds.position.values)
    e_events = energy(
        s, ds.event_velocity.values, ds.event_overlap.values, ds.event_position.values
    )
    assert np.max(np.abs(e_samples - e0)) < 1e-9 * abs(e0)
    assert np.max(np.abs(e_events - e0)) < 1e-9 * abs(e0)
    # the same run sampled at its own event times gives the event states
    times = tuple(float(t) for t in ds.event_time.values[:20])
    again = solve_reference(case.replace(output=OutputOptions(times=times)))
    got = again.velocity.values
    np.testing.assert_allclose(got, ds.event_velocity.values[:20], rtol=0, atol=1e-12 * 0.01)


ALUMINIUM = Material(density=2.7e3, youngs_modulus=70e9, poisson_ratio=0.33, name="aluminium")
BRASS = Material(density=8.5e3, youngs_modulus=100e9, poisson_ratio=0.34, name="brass")


def random_case(rng: np.random.Generator, gravity: bool) -> Case:
    """1 to 6 grains of mixed sizes (2-8 mm) and materials; steel, rigid or given walls
    (1e8 to 3e10 N/m^1.5); per-grain speeds, half the time some at rest or moving away;
    gaps, a wall gap or precompression; under gravity (1 to 1e3 m/s^2) an end time of 5
    to 60 time scales."""
    n = int(rng.integers(1, 7))
    grains = tuple(
        Grain.sphere(
            float(rng.uniform(2e-3, 8e-3)), (STEEL, ALUMINIUM, BRASS)[int(rng.integers(3))]
        )
        for _ in range(n)
    )
    wall = (
        Wall(material=STEEL),
        Wall(rigid=True),
        Wall(stiffness=float(10 ** rng.uniform(8, 10.5))),
    )[int(rng.integers(3))]
    speeds = rng.uniform(-0.05, 0.2, n)
    if rng.random() < 0.5:
        speeds = np.abs(speeds) + 0.01
    speeds = tuple(float(v) for v in speeds)
    if n > 1 and rng.random() < 0.3:
        initial = InitialState(
            velocity=speeds, overlap=tuple(float(o) for o in rng.uniform(0, 1e-7, n - 1))
        )
    else:
        gaps = np.where(rng.random(n - 1) < 0.3, rng.uniform(0, 2e-7, n - 1), 0.0)
        initial = InitialState(
            velocity=speeds,
            gap=tuple(float(g) for g in gaps) if n > 1 else 0.0,
            wall_gap=float(rng.choice([0.0, 1e-7])),
        )
    case = Case(chain=Chain(grains), wall=wall, initial=initial, output=OutputOptions(times=(0.0,)))
    if gravity:
        scale = build_system(case).time_scale
        case = case.replace(
            gravity=float(10 ** rng.uniform(0, 3)), end_time=float(rng.uniform(5, 60)) * scale
        )
    return case


@pytest.mark.parametrize("gravity", [False, True], ids=["free", "gravity"])
def test_random_chains(gravity):
    """12 random chains each (fixed seed; the generator is above).  The bound is 1e-11
    v0 plus twice the oracle's own error (its change from rtol 1e-13, atol x 10 to the
    run compared with); the events agree contact by contact within the time tolerance
    of that bound (measured: at most 0.22 of it).  Measured on 400 such chains without
    gravity: at most 8.0e-12 (the oracle's own there 4.8e-11); on 100 under gravity: at
    most 1.6e-11 (own 8.7e-12)."""
    rng = np.random.default_rng(20261213 + gravity)
    for k in range(12):
        case = random_case(rng, gravity)
        ds = solve_reference(case)
        s = build_system(case)
        oracle = oracle_of(case)
        run = oracle.solve(rtol=3e-14, atol_fac=1e-4, t_end=case.end_time)
        tight = run["v_end"]
        loose = oracle.solve(rtol=1e-13, atol_fac=1e-3, t_end=case.end_time)["v_end"]
        own = np.abs(tight - loose).max() / s.v_ref
        err = np.abs(ds.final_velocity.values - tight).max() / s.v_ref
        assert err < 1e-11 + 2 * own, (k, err, own, case)
        same_events(case, ds, 1e-11 + 2 * own, run)
