"""The "clusters" backend (one CVODE per cluster of grains in contact) against the direct
backend (one CVODE for the whole chain), conservation laws and its own refusals.

Both integrate the same equations with the same tolerances but take different steps, so
they agree to the tolerance, not bit for bit.  Measured on the chains below (rtol 1e-12):
the same events in the same order on every chain; final velocities within 8e-12 v0;
event times within 8.4e-11 T on the well-conditioned chains.  Late, slow re-collisions
are ill-conditioned: there the direct backend itself moves by up to 3.8e-8 T between
rtol 1e-12 and 1e-13, and the clusters backend is closer to the tighter run than the
direct one (1.1e-8 T).  So event times are checked against the direct backend's own
error, estimated by its run at rtol 1e-13.
"""

from __future__ import annotations

import numpy as np
import pytest

from case_factory import D
from case_factory import steel_chain as mono
from event_checks import (
    CLOSE,
    FORCE_MAXIMUM,
    OPEN,
    assert_alternates,
    assert_same_events,
    by_contact,
    time_differences,
)
from hertzode.api import solve_reference
from hertzode.integrate.reference import ReferenceSolverError
from hertzode.integrate.run import RunInterrupted
from hertzode.io.cases import load_case
from hertzode.model import build_system, momentum
from hertzode.model.params import (
    STEEL,
    Case,
    Chain,
    InitialState,
    OutputOptions,
    ReferenceOptions,
    Wall,
)
from hertzode.model.system import energy

CHAINS = {
    "mono-20": mono(20),
    "light-rigid": Case(
        chain=Chain.mono(12, D, STEEL).with_impurity(1, mass_ratio=0.05),
        wall=Wall(rigid=True),
        initial=InitialState(velocity=0.1),
    ),
    "precompressed": Case(
        chain=Chain.mono(20, D, STEEL),
        wall=Wall(material=STEEL),
        initial=InitialState(velocity=0.1, overlap=1e-7, wall_overlap=1e-7),
    ),
    "impure-gapped": Case(
        chain=Chain.mono(6, D, STEEL).with_impurity(3, mass_ratio=0.4),
        wall=Wall(stiffness=2e9),
        initial=InitialState(velocity=(0.1, 0.12, 0.1, 0.1, 0.3, 0.1), gap=1e-7),
    ),
    # slow late re-collisions: ill-conditioned event times (module docstring)
    "heavy-soft-gapped": Case(
        chain=Chain.mono(12, D, STEEL).with_impurity(2, mass_ratio=20.0),
        wall=Wall(stiffness=1e8),
        initial=InitialState(velocity=(0.1, 0.3, 0.1, 0.05, 0.1, 0.2) * 2, gap=2e-7),
    ),
    # grain 1 leaves the wall, grain 3 comes in: the wall closes and two contacts open at
    # the same instant (the openings must not be lost behind the wall's restart)
    "simultaneous": Case(
        chain=Chain.mono(3, D, STEEL),
        wall=Wall(material=STEEL),
        initial=InitialState(velocity=(-0.1, 0.0, 0.1)),
    ),
    # above PAD = 32 grains: padded memories with scaled tolerances
    "mono-70": mono(70),
}


def run(case, backend, rtol=1e-12, **output):
    out = OutputOptions(**output) if output else OutputOptions(samples=40)
    return solve_reference(
        case.replace(reference=ReferenceOptions(backend=backend, rtol=rtol), output=out)
    )


@pytest.fixture(scope="module", params=list(CHAINS))
def pair(request):
    case = CHAINS[request.param]
    direct = run(case, "direct")
    times = tuple(direct.time.values)  # 40 samples over the direct run, for all three
    return (
        request.param,
        case,
        direct,
        run(case, "clusters", times=times),
        run(case, "direct", rtol=1e-13, times=times),
    )


def test_same_events_contact_by_contact(pair):
    """The same kinds in the same order on every contact, each list consistent (the
    order across contacts may differ at round-off ties)."""
    _, _, d, c, _ = pair
    assert_same_events(d, c, tol=np.inf, names=("direct", "clusters"))
    assert_alternates(c)
    assert c.attrs["collision_ended"] == d.attrs["collision_ended"] == 1


def test_event_times_within_the_direct_backends_own_error(pair):
    """|clusters - direct| <= 3 |direct(1e-12) - direct(1e-13)| + 2e-10 T per event,
    matched contact by contact: the backends differ by no more than the direct backend's
    own error (the floor: 2.4x the largest difference measured on the well-conditioned
    chains, 8.4e-11 T)."""
    _, case, d, c, tight = pair
    T = build_system(case).time_scale
    assert_same_events(d, tight, tol=np.inf, names=("direct", "direct at rtol 1e-13"))
    own = time_differences(d, tight)
    assert_same_events(d, c, tol=3.0 * own + 2e-10 * T, names=("direct", "clusters"))
    # the end of the collision is an event: the same end
    assert abs(c.attrs["end_time"] - d.attrs["end_time"]) <= 3.0 * own.max() + 2e-10 * T


def test_final_velocities_and_samples_agree(pair):
    """Final velocities within 2e-11 v0 (2.5x the largest measured difference, 7.9e-12,
    and below the direct backend's own error of 2.8e-11 on the heavy-impurity chain);
    sampled velocities, which a time shift of an ill-conditioned event moves by
    (acceleration x shift), within 10x the direct backend's own sample error + 1e-10 v0."""
    _, case, d, c, tight = pair
    v = build_system(case).v_ref
    np.testing.assert_allclose(c.final_velocity.values, d.final_velocity.values, atol=2e-11 * v)
    assert c.sizes["time"] == d.sizes["time"]
    np.testing.assert_array_equal(c.time.values, d.time.values)
    own = np.abs(d.velocity.values - tight.velocity.values).max()
    assert np.abs(c.velocity.values - d.velocity.values).max() <= 10 * own + 1e-10 * v
    own_z = np.abs(d.overlap.values - tight.overlap.values).max()
    assert np.abs(c.overlap.values - d.overlap.values).max() <= 10 * own_z + 1e-17


def test_energy_and_momentum(pair):
    """Energy, recomputed from every sample, conserved to 1e-11 of the initial energy
    (the run's own energy_error measured <= 6.2e-13); the momentum change is the wall
    impulse (the state's y[0], carried from cluster to cluster) to 1e-11 of sum m |v0|."""
    _, case, _, c, _ = pair
    s = build_system(case)
    m, k, z = c.mass.values, c.stiffness.values, c.overlap.values
    e0 = (
        0.5 * (s.mass * s.velocity0**2).sum()
        + (0.4 * s.stiffness * np.maximum(s.overlap0, 0) ** 2.5).sum()
    )
    e = 0.5 * (m * c.velocity.values**2).sum(axis=1) + (0.4 * k * np.maximum(z, 0) ** 2.5).sum(
        axis=1
    )
    assert np.abs(e - e0).max() / e0 < 1e-11
    assert abs(c.attrs["energy_error"]) < 1e-11
    # (the last sample is at the direct run's end: after the collision, within 1e-13 s)
    dp = momentum(s, c.final_velocity.values) - momentum(s, s.velocity0)
    scale = (s.mass * np.abs(s.velocity0)).sum()  # (the total momentum may be 0)
    assert abs(dp - float(c.wall_impulse.values[-1])) <= 1e-11 * scale


def test_result_records_the_backend(pair):
    _, _, _, c, _ = pair
    assert c.attrs["cvode_backend"] == "clusters"
    assert c.attrs["cvode_nonlinear_solver"] == "fixedpoint"
    assert "one CVODE per cluster" in c.attrs["cvode_fast_paths"]
    assert c.attrs["count_cvode_memories"] >= 1
    assert c.attrs["count_steps"] > 0 and c.attrs["count_rhs_calls"] >= c.attrs["count_steps"]


def matched_rows(a, b) -> tuple[np.ndarray, np.ndarray]:
    """Rows of event tables ``a`` and ``b`` matched contact by contact (the k-th event of
    each contact in each), for tables :func:`assert_same_events` found alike."""
    kinds = (CLOSE, OPEN, FORCE_MAXIMUM)
    sa, sb = by_contact(a, kinds), by_contact(b, kinds)
    pairs = [(x[2], y[2]) for j in sa for x, y in zip(sa[j], sb[j], strict=True)]
    ra, rb = np.array(pairs).T
    return ra, rb


@pytest.mark.parametrize("name", ["mono-20", "impure-gapped", "simultaneous", "mono-70"])
def test_event_states_match_direct(name):
    """``[output] event_states``: the state at every event, assembled from every
    cluster's interpolant at the event's time, is the direct backend's there within the
    tolerance of the samples (10x the direct backend's own error + 1e-10 v0 in
    velocity, 10x + 1e-17 m in overlap); at an opening or closing the contact's overlap
    is zero there (within 1e-17 m: the overlap between two clusters is a difference of
    displacements); the rest of the run is unchanged."""
    case = CHAINS[name]
    out = {"times": (0.0,), "event_states": True}
    d, c = run(case, "direct", **out), run(case, "clusters", **out)
    tight = run(case, "direct", rtol=1e-13, **out)
    plain = run(case, "clusters", times=(0.0,))
    T, v = build_system(case).time_scale, build_system(case).v_ref
    assert_same_events(d, c, tol=1e-8 * T, names=("direct", "clusters"))
    assert_same_events(d, tight, tol=1e-8 * T, names=("direct", "direct at rtol 1e-13"))
    for key in ("event_time", "event_contact", "event_kind", "event_force", "final_velocity"):
        np.testing.assert_array_equal(c[key].values, plain[key].values)
    rd, rc = matched_rows(d, c)
    rd2, rt = matched_rows(d, tight)
    assert (rd2 == rd).all()
    for field, floor in (("event_velocity", 1e-10 * v), ("event_overlap", 1e-17)):
        assert not np.isnan(c[field].values).any()
        own = np.abs(d[field].values[rd] - tight[field].values[rt]).max()
        diff = np.abs(d[field].values[rd] - c[field].values[rc]).max()
        assert diff <= 10 * own + floor, (field, diff, own)
    z = c.event_overlap.values[np.arange(c.sizes["event"]), c.event_contact.values]
    assert (np.abs(z[c.event_kind.values != FORCE_MAXIMUM]) <= 1e-17).all()


@pytest.mark.parametrize(
    "method, solver", [("BDF", "newton"), ("Adams", "newton"), ("BDF", "fixedpoint")]
)
@pytest.mark.parametrize("name", ["mono-20", "impure-gapped", "mono-70"])
def test_bdf_and_newton_match_direct(name, method, solver):
    """Every cluster's CVODE with the method and corrector asked for (BDF of order 5
    at most; Newton with the band solver, in padded memories too): the direct
    backend's events with the same options, within 3x its own error + 2e-10 T, and its
    final velocities within 2e-11 v0, as for the default options."""
    case = CHAINS[name]

    def with_options(backend, rtol=1e-12):
        ref = ReferenceOptions(backend=backend, rtol=rtol, method=method, nonlinear_solver=solver)
        return solve_reference(case.replace(reference=ref, output=OutputOptions(times=(0.0,))))

    d, c, tight = with_options("direct"), with_options("clusters"), with_options("direct", 1e-13)
    s = build_system(case)
    assert c.attrs["cvode_method"] == method and c.attrs["cvode_nonlinear_solver"] == solver
    assert c.attrs["cvode_max_order"] == (5 if method == "BDF" else 8)
    assert_same_events(d, tight, tol=np.inf, names=("direct", "direct at rtol 1e-13"))
    own = time_differences(d, tight)
    assert_same_events(d, c, tol=3.0 * own + 2e-10 * s.time_scale, names=("direct", "clusters"))
    assert_alternates(c)
    assert c.attrs["collision_ended"] == d.attrs["collision_ended"] == 1
    np.testing.assert_allclose(
        c.final_velocity.values, d.final_velocity.values, atol=2e-11 * s.v_ref
    )


#: Chains under gravity (9.81 m/s^2): the paper's chain; grains at rest or slow above the
#: wall, falling onto it and onto each other across gaps; two impurities, gapped
GRAVITY_CHAINS = {
    "mono-20": mono(20, gravity=9.81, end_time=2e-3),
    "falling": Case(
        chain=Chain.mono(6, D, STEEL),
        wall=Wall(material=STEEL),
        initial=InitialState(velocity=(0.0, 0.01, 0.0, 0.02, 0.0, 0.0), gap=2e-7, wall_gap=1e-6),
        gravity=9.81,
        end_time=3e-3,
    ),
    "impure-gapped": Case(
        chain=Chain.mono(12, D, STEEL)
        .with_impurity(3, mass_ratio=0.3)
        .with_impurity(8, mass_ratio=3),
        wall=Wall(material=STEEL),
        initial=InitialState(velocity=0.1, gap=1e-7),
        gravity=9.81,
        end_time=2e-3,
    ),
}


@pytest.mark.parametrize(
    "name, method",
    [("mono-20", "Adams"), ("falling", "Adams"), ("impure-gapped", "Adams"), ("falling", "BDF")],
)
def test_gravity_matches_direct(name, method):
    """Under gravity free grains fall in closed form and every cluster's CVODE has the
    gravity word: the direct backend's events (3x its own error + 2e-10 T), final
    velocities (10x its own error + 2e-11 v0), samples and states at events (10x its own
    error + 1e-10 v0, + 1e-17 m), and the energy with its potential part (m g x)
    conserved as well as there (1e-11 of the kinetic energy at v0); the collision never
    ends by itself, the run stops at its end time."""
    case = GRAVITY_CHAINS[name]
    out = OutputOptions(interval=2e-5, event_states=True)

    def with_options(backend, rtol=1e-12):
        ref = ReferenceOptions(backend=backend, rtol=rtol, method=method)
        return solve_reference(case.replace(reference=ref, output=out))

    d, c, tight = with_options("direct"), with_options("clusters"), with_options("direct", 1e-13)
    s = build_system(case)
    T, v = s.time_scale, s.v_ref
    assert c.attrs["collision_ended"] == d.attrs["collision_ended"] == 0
    assert c.attrs["end_time"] == d.attrs["end_time"] == case.end_time
    assert c.attrs["count_reanchors"] >= 0
    assert_same_events(d, tight, tol=np.inf, names=("direct", "direct at rtol 1e-13"))
    own = time_differences(d, tight)
    assert_same_events(d, c, tol=3.0 * own + 2e-10 * T, names=("direct", "clusters"))
    assert_alternates(c)
    own_v = np.abs(d.final_velocity.values - tight.final_velocity.values).max()
    np.testing.assert_allclose(
        c.final_velocity.values, d.final_velocity.values, atol=10 * own_v + 2e-11 * v
    )
    np.testing.assert_array_equal(c.time.values, d.time.values)
    for field, floor in (("velocity", 1e-10 * v), ("overlap", 1e-17)):
        own = np.abs(d[field].values - tight[field].values).max()
        assert np.abs(c[field].values - d[field].values).max() <= 10 * own + floor, field
    rd, rc = matched_rows(d, c)
    rd2, rt = matched_rows(d, tight)
    assert (rd2 == rd).all()
    for field, floor in (("event_velocity", 1e-10 * v), ("event_overlap", 1e-17)):
        own = np.abs(d[field].values[rd] - tight[field].values[rt]).max()
        diff = np.abs(d[field].values[rd] - c[field].values[rc]).max()
        assert diff <= 10 * own + floor, (field, diff, own)
    kinetic = 0.5 * (s.mass * v**2).sum()
    e0 = energy(s, s.velocity0[None], s.overlap0[None], c.position.values[:1])[0]
    for ds in (c, d):
        e = energy(s, ds.velocity.values, ds.overlap.values, ds.position.values)
        assert np.abs(e - e0).max() <= 1e-11 * kinetic


def test_end_time_and_interval_samples_match_direct():
    """An end time inside the collision, samples on an interval (free flight after the
    end is not involved): the same samples within the tolerance, the same events."""
    case = mono(40, end_time=4e-4)
    d = run(case, "direct", interval=1e-5)
    c = run(case, "clusters", interval=1e-5)
    assert c.attrs["collision_ended"] == d.attrs["collision_ended"] == 0
    assert c.attrs["end_time"] == d.attrs["end_time"] == 4e-4
    np.testing.assert_array_equal(c.time.values, d.time.values)
    np.testing.assert_allclose(c.velocity.values, d.velocity.values, atol=1e-10 * 0.1)
    np.testing.assert_allclose(c.final_velocity.values, d.final_velocity.values, atol=2e-11 * 0.1)
    # well conditioned: event times within 2e-10 T (2.4x the largest measured difference)
    T = build_system(case).time_scale
    assert_same_events(d, c, tol=2e-10 * T, names=("direct", "clusters"))


def test_free_flight_after_the_end_and_grains_that_never_meet():
    """Samples after the collision's end are free flight, as on the direct backend; a
    chain whose grains all move apart ends at t = 0 without a step."""
    case = mono(5)
    d = run(case, "direct", times=(0.0, 1e-4, 5e-4, 1e-3))
    c = run(case, "clusters", times=(0.0, 1e-4, 5e-4, 1e-3))
    np.testing.assert_allclose(c.overlap.values, d.overlap.values, atol=1e-17, rtol=1e-9)
    np.testing.assert_allclose(c.velocity.values, d.velocity.values, atol=1e-11 * 0.1)
    # (velocities toward the wall: grain 1 at rest at the wall, the others moving away)
    apart = Case(chain=Chain.mono(3, D, STEEL), wall=Wall(material=STEEL),
                 initial=InitialState(velocity=(0.0, -0.1, -0.2)))  # fmt: skip
    a = run(apart, "clusters", times=(0.0,))
    assert a.attrs["end_time"] == 0.0 and a.attrs["count_steps"] == 0
    assert a.attrs["collision_ended"] == 1


def test_runs_what_the_direct_backend_runs():
    """Gravity, states at events, BDF and Newton: every case the direct backend takes is
    taken, when the case is made and by the integrator on a System (no Case)."""
    from hertzode.integrate.reference import integrate_reference
    from hertzode.model.backends import BACKENDS, unsupported

    direct, clusters = BACKENDS["direct"], BACKENDS["clusters"]
    assert (clusters.gravity, clusters.event_states) == (direct.gravity, direct.event_states)
    assert clusters.methods == direct.methods
    assert clusters.nonlinear_solvers == direct.nonlinear_solvers
    for method in ("Adams", "BDF"):
        for solver in ("fixedpoint", "newton", "auto"):
            ask = dict(gravity=9.81, event_states=True, method=method, nonlinear_solver=solver)
            assert unsupported("clusters", **ask) == []
            mono(3, gravity=9.81, end_time=1e-4).replace(
                reference=ReferenceOptions(backend="clusters", method=method,
                                           nonlinear_solver=solver),
                output=OutputOptions(event_states=True),
            )  # fmt: skip
    system = build_system(mono(3, gravity=9.81, end_time=1e-5))
    raw = integrate_reference(
        system, ReferenceOptions(backend="clusters"), end_time=1e-5, event_states=True
    )
    assert raw.t_end == 1e-5 and not raw.collision_ended
    assert raw.event_y is not None and raw.event_y.shape == (raw.event_time.size, 7)
    with pytest.raises(ValueError, match="a run under gravity needs an end time"):
        integrate_reference(system, ReferenceOptions(backend="clusters"), end_time=None)


def test_unknown_backend_names_the_choices():
    with pytest.raises(ValueError, match="'direct' or 'clusters', got 'cluster'"):
        ReferenceOptions(backend="cluster")


def test_interrupt_keeps_the_run_so_far(monkeypatch):
    """Ctrl-C (a KeyboardInterrupt when the compiled loop hands over to Python, here at
    its 100th return) ends the run with everything up to the time all clusters reached:
    events and samples no later than the partial run's end, which is inside the run."""
    from hertzode.integrate.cvode import clusters as _clusters

    real = _clusters.ClusterEngine.advance
    calls = []

    def interrupting(self, t_sample):
        calls.append(t_sample)
        if len(calls) == 100:
            raise KeyboardInterrupt
        return real(self, t_sample)

    monkeypatch.setattr(_clusters.ClusterEngine, "advance", interrupting)
    case = mono(200).replace(
        reference=ReferenceOptions(backend="clusters"), output=OutputOptions(interval=2e-5)
    )
    with pytest.raises(RunInterrupted) as info:
        solve_reference(case)
    ds = info.value.result
    assert ds.attrs["complete"] == 0
    t_end = ds.attrs["end_time"]
    assert 1e-3 < t_end < 6.3e-3
    assert ds.sizes["time"] >= 90
    assert (ds.event_time.values <= t_end).all() and ds.sizes["event"] > 0
    assert (ds.time.values <= t_end).all()
    # the partial run is the complete run's beginning
    full = solve_reference(case.replace(end_time=t_end))
    np.testing.assert_allclose(ds.velocity.values, full.velocity.values[: ds.sizes["time"]],
                               atol=1e-10 * 0.1)  # fmt: skip


def test_command_line_backend_clusters(tmp_path, small_case, keep_numpy_errstate, capsys):
    """`hertzode run --backend clusters` writes an archive that says so, with the events
    and final velocities of the default backend's archive (within the tolerance)."""
    import xarray as xr

    from hertzode.cli import main

    outs = {}
    for backend in ("direct", "clusters"):
        out = tmp_path / f"{backend}.nc"
        assert main(["run", str(small_case), "-o", str(out), "-q", "--backend", backend]) == 0
        outs[backend] = xr.load_dataset(out)
    d, c = outs["direct"], outs["clusters"]
    assert c.attrs["cvode_backend"] == "clusters"
    T = build_system(load_case(small_case)).time_scale
    assert_same_events(d, c, tol=2e-10 * T, names=("direct", "clusters"))
    np.testing.assert_allclose(c.final_velocity.values, d.final_velocity.values, atol=2e-12)
    # under gravity too, with states at events
    heavy = tmp_path / "gravity.toml"
    text = small_case.read_text(encoding="utf-8")
    heavy.write_text(text + "\n[forces]\ngravity = 9.81\n[time]\nend = 1e-4\n", encoding="utf-8")
    out = tmp_path / "g.nc"
    assert main(["run", str(heavy), "-o", str(out), "-q", "--backend", "clusters"]) == 0
    g = xr.load_dataset(out)
    assert g.attrs["cvode_backend"] == "clusters" and g.attrs["end_time"] == 1e-4


# ------------------------------------------------ regressions (each of these failed once)
def test_touching_pair_moving_off_together_ends_the_run():
    """Grains 2 and 3 touch (overlap 0) and move away at the same speed: their contact
    starts closed and never opens, yet the collision is over once grain 1 has left the
    wall; the run must end there, as on the direct backend."""
    case = Case(chain=Chain.mono(3, D, STEEL), wall=Wall(material=STEEL),
                initial=InitialState(velocity=(0.1, -0.2, -0.2)))  # fmt: skip
    d = run(case, "direct", times=(0.0,))
    c = run(case, "clusters", times=(0.0,))
    assert c.attrs["collision_ended"] == d.attrs["collision_ended"] == 1
    T = build_system(case).time_scale
    assert abs(c.attrs["end_time"] - d.attrs["end_time"]) < 1e-10 * T
    assert_same_events(d, c, tol=1e-10 * T, names=("direct", "clusters"))


def test_max_events_holds_when_the_run_ends_at_its_end_time():
    case = mono(20, end_time=2.5e-4)
    for backend in ("direct", "clusters"):
        with pytest.raises(ReferenceSolverError, match="more than max_events = 5"):
            solve_reference(case.replace(reference=ReferenceOptions(backend=backend, max_events=5),
                                         output=OutputOptions(times=(0.0,))))  # fmt: skip


def test_an_event_at_the_end_time_is_kept():
    """Two free grains meet exactly at the end time (gap 1e-7 m closed at 0.1 m/s in
    1e-6 s): the direct backend logs the closing at t <= end, so must this one."""
    case = Case(chain=Chain.mono(4, D, STEEL), wall=Wall(material=STEEL),
                initial=InitialState(velocity=(0, 0, 0, 0.1), gap=1e-7), end_time=1e-6)  # fmt: skip
    d = run(case, "direct", times=(0.0, 1e-6))
    c = run(case, "clusters", times=(0.0, 1e-6))
    assert d.sizes["event"] == 1
    assert_same_events(d, c, tol=1e-12 * 1e-6, names=("direct", "clusters"))


def test_interrupt_right_after_a_sample_keeps_it(monkeypatch):
    """Ctrl-C between the compiled loop's handing over a sample and its taking: the
    sample lies inside the partial run and is kept."""
    from hertzode.integrate.cvode import clusters as _clusters

    real = _clusters.ClusterEngine.advance
    returned = []

    def interrupting(self, t_sample):
        out = real(self, t_sample)
        returned.append(out)
        if len(returned) == 5:
            raise KeyboardInterrupt
        return out

    monkeypatch.setattr(_clusters.ClusterEngine, "advance", interrupting)
    case = Case(chain=Chain.mono(10, D, STEEL), wall=Wall(material=STEEL),
                initial=InitialState(velocity=0.1, gap=1e-7))  # fmt: skip
    case = case.replace(reference=ReferenceOptions(backend="clusters"),
                        output=OutputOptions(interval=3e-6))  # fmt: skip
    with pytest.raises(RunInterrupted) as info:
        solve_reference(case)
    ds = info.value.result
    status, t = returned[-1]
    assert status == _clusters.SAMPLE
    assert t in ds.time.values and ds.attrs["end_time"] >= t
