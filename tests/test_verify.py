"""compare / convergence / error_estimate against injected errors and hand computations."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from hertzode.events import FORCE_MAXIMUM, OPEN
from hertzode.params import STEEL, Case, Chain, InitialState, OutputOptions, Wall
from hertzode.reference import solve_reference
from hertzode.verify import compare, convergence, error_estimate

V0 = 0.1


@pytest.fixture(scope="module")
def case() -> Case:
    return Case(
        chain=Chain.mono(5, 5e-3, STEEL),
        wall=Wall(material=STEEL),
        initial=InitialState(V0),
        output=OutputOptions(samples=401),
    )


@pytest.fixture(scope="module")
def ref(case):
    return solve_reference(case)


def test_compare_with_itself_is_zero(ref):
    r = compare(ref, ref)
    for name in ("largest_final_velocity_error", "largest_wall_force_error"):
        assert float(r[name]) == 0.0
    assert r.attrs["wall_force_interpolated"] == 0


def test_compare_reports_injected_errors(ref):
    other = ref.copy(deep=True)
    dv, eps, shift = 3e-7, 2e-6, 1.5e-9
    other["final_velocity"].values[2] += dv
    other["wall_force"].values[:] *= 1.0 + eps
    kinds = other["event_kind"].values
    wall_max = (kinds == FORCE_MAXIMUM) & (other["event_contact"].values == 0)
    other["event_time"].values[wall_max] += shift
    other["event_force"].values[wall_max] *= 1.0 + eps
    opens = np.flatnonzero(kinds == OPEN)
    other["event_time"].values[opens[1]] -= 4 * shift
    r = compare(ref, other)
    peak = float(ref["wall_force"].max())
    t_scale = ref.attrs["time_scale"]
    # exact up to the round-off of the injection (1 ulp of the injected quantities)
    assert float(r["largest_final_velocity_error"]) == pytest.approx(dv / V0, rel=1e-8)
    assert r["final_velocity_error"].values[2] == pytest.approx(dv, rel=1e-8)
    assert float(r["largest_wall_force_error_relative"]) == pytest.approx(eps, rel=1e-8)
    np.testing.assert_allclose(r["wall_maximum_time_error"].values, shift, rtol=1e-6)
    fmax = ref["event_force"].values[wall_max]
    np.testing.assert_allclose(r["wall_maximum_force_error"].values, eps * fmax, rtol=1e-8)
    assert float(r["largest_wall_maximum_force_error"]) == pytest.approx(
        eps * fmax.max() / peak, rel=1e-8
    )
    assert float(r["largest_contact_event_time_error"]) == pytest.approx(
        4 * shift / t_scale, rel=1e-6
    )
    err = r["contact_event_time_error"].values
    assert np.count_nonzero(err) == 1 and err[np.flatnonzero(err)[0]] == pytest.approx(-4 * shift)


def test_compare_interpolates_other_grids(ref):
    """On another sample grid the other run is interpolated linearly onto the reference's."""
    # 3997 points: no point of the reference's 401 falls on the other grid (with 4001,
    # every tenth would, and the error would be round-off or exactly zero)
    other = ref.interp(time=np.linspace(0, float(ref["time"][-1]), 3997))
    r = compare(ref, other)
    assert r.attrs["wall_force_interpolated"] == 1
    # linear interpolation of a 10x finer grid: error <= h^2 max|F''| / 8 with
    # h = T_end/4000; F'' <~ F*/T^2 -> about 1e-3 of the peak; and > 0
    assert 0 < float(r["largest_wall_force_error_relative"]) < 1e-2


def test_convergence_orders_and_richardson(case, ref):
    dts = (4e-8, 2e-8, 1e-8)
    r = convergence(case, dts, reference=ref)
    np.testing.assert_array_equal(r["dt"].values, dts)
    errs = r["largest_final_velocity_error"].values
    # the fitted order, recomputed here from the two ratios of the errors
    orders = np.log2(errs[:-1] / errs[1:])
    assert float(r["observed_order_final_velocity"]) == pytest.approx(orders.mean(), abs=0.01)
    for name in r.data_vars:
        if "order" in name:
            # every measured error of Verlet converges at second order (within 0.1)
            assert float(r[name]) == pytest.approx(2.0, abs=0.1), name
    # Richardson with ratio 2: v_R = v_h + (v_h - v_2h)/3, computed here by hand
    v = r["final_velocity"].values
    np.testing.assert_allclose(
        r["richardson_final_velocity"].values, v[2] + (v[2] - v[1]) / 3, rtol=1e-14
    )
    # its estimate of the finest run's error matches the true one within 1 %
    # (the next term is O(dt^4), 1e-6 times smaller, or round-off)
    assert float(r["richardson_error_estimate"]) == pytest.approx(errs[-1], rel=0.01)


def test_error_estimate_links_ancillary_variables(case):
    ds = error_estimate(case, (10.0, 100.0))
    for var, anc in (
        ("final_velocity", "final_velocity_error"),
        ("wall_force", "wall_force_error"),
        ("event_time", "event_time_error"),
    ):
        assert ds[var].attrs["ancillary_variables"] == anc
        assert ds[anc].dims == ds[var].dims
    # rtol = 1e-12: the reference's final velocities are within ~2e-11 v0 (README), so the
    # difference from the rtol = 1e-11 run is below 1e-9 v0 and positive
    est = ds["final_velocity_error"].values / V0
    assert 0 < est.max() < 1e-9
    # the reference's error grows about linearly with rtol (order 1 within 0.5)
    assert ds.attrs["observed_tolerance_order"] == pytest.approx(1.0, abs=0.5)


@pytest.mark.parametrize(
    ("dts", "match"),
    [
        ((1e-8,), "`dts` must hold at least 2 steps, got 1"),
        ((1e-8, -1.0), "`dt` must be finite and > 0, got -1.0"),
        ((1e-8, math.nan), "`dt` must be finite and > 0, got nan"),
        ((1e-8, 1e-8), "`dts` must hold distinct steps"),
    ],
)
def test_convergence_bad_steps(case, ref, dts, match):
    with pytest.raises(ValueError, match=re.escape(match)):
        convergence(case, dts, reference=ref)


def test_compare_bad_inputs(ref, case):
    other = solve_reference(case.replace(chain=Chain.mono(4, 5e-3, STEEL)))
    with pytest.raises(ValueError, match="`other_ds` has 4 grains but `reference_ds` has 5"):
        compare(ref, other)
    with pytest.raises(ValueError, match="is not a hertzode result"):
        compare(ref, ref.drop_vars("final_velocity"))
    with pytest.raises(ValueError, match=re.escape("`factors` must be finite and > 1, got 0.5")):
        error_estimate(case, (0.5,))
