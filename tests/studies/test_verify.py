"""compare / convergence / error_estimate against injected errors and hand computations."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from case_factory import V0, steel_chain
from cf_checks import float_attributes_without_units
from hertzode.api import solve_reference, solve_verlet
from hertzode.cli import main
from hertzode.integrate.events import FORCE_MAXIMUM, OPEN
from hertzode.io.archive import write_archive
from hertzode.io.cases import load_case
from hertzode.model.params import STEEL, Case, Chain, InitialState, OutputOptions, Wall
from hertzode.studies.verify import (
    VerletStepError,
    check_reference,
    check_same_system,
    check_verlet_steps,
    compare,
    compare_case,
    contact_forces_at,
    convergence,
    error_estimate,
    error_estimate_to_archive,
    wall_force_at,
    write_report,
)


@pytest.fixture(scope="module")
def case() -> Case:
    return steel_chain(5, output=OutputOptions(samples=401))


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
    other["force"].values[:] *= 1.0 + eps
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
    assert float(r["largest_contact_force_error_relative"]) == pytest.approx(eps, rel=1e-8)
    np.testing.assert_allclose(
        r["contact_force_error"].values, eps * ref["force"].values, rtol=1e-8, atol=0.0
    )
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


def test_wall_force_between_samples_is_a_hermite_of_the_overlap(case, ref):
    # an exact run sampled 20 times more coarsely than the reference: the only error
    # left is the interpolation's.  A cubic Hermite of z0 from (z0, -v1) errs by
    # h^4 max|d4 z0/dt4| / 384, where the linear interpolant of the sampled force errs
    # by h^2 max|F''| / 8: at these spacings (h = T_end / 20, then / 40) the Hermite
    # must win by a wide margin and shrink about 16 times when h halves (measured:
    # 1.7e-3 of the peak force against 6.5e-2 linear, 38 times; ratio 15.1).
    coarse = solve_reference(case.replace(output=OutputOptions(samples=21)))
    r = compare(ref, coarse)
    assert r.attrs["wall_force_interpolated"] == 1
    assert "cubic Hermite" in r.attrs["wall_force_interpolation"]
    hermite = float(r["largest_wall_force_error_relative"])
    grid = ref["time"].values
    linear = np.interp(grid, coarse["time"].values, coarse["wall_force"].values)
    linear_err = np.abs(linear - ref["wall_force"].values).max() / ref["wall_force"].values.max()
    assert linear_err > 20 * hermite, (hermite, linear_err)
    # on the samples themselves it is the sampled force, to round-off
    f = wall_force_at(coarse, coarse["time"].values)
    np.testing.assert_allclose(f, coarse["wall_force"].values, rtol=1e-12, atol=1e-12 * f.max())
    # and it converges at fourth order: 2x denser samples, about 16x smaller error
    finer = solve_reference(case.replace(output=OutputOptions(samples=41)))
    ratio = hermite / float(compare(ref, finer)["largest_wall_force_error_relative"])
    assert 10 < ratio < 25, ratio


def test_contact_forces_between_samples_are_hermites_of_the_overlaps(case, ref):
    """Every contact's force on another grid: the contact law on a cubic Hermite of its
    overlap (rates v_j - v_(j+1)), as the wall's.  The run is exact, so the error is the
    interpolation's: with samples 20 times coarser than the reference's it must beat the
    linear interpolant of the sampled forces by a wide margin (measured: 3.0e-3 of the
    peak against 0.10, 34 times) and shrink at about fourth order when the spacing
    halves (measured 13.5 times; linear: 3 times); at the run's own samples it is the
    sampled force to round-off."""
    coarse = solve_reference(case.replace(output=OutputOptions(samples=21)))
    r = compare(ref, coarse)
    assert "cubic Hermite" in r.attrs["contact_force_interpolation"]
    hermite = float(r["largest_contact_force_error_relative"])
    grid, f_ref = ref["time"].values, ref["force"].values
    linear = np.stack(
        [np.interp(grid, coarse["time"].values, f) for f in coarse["force"].values.T], axis=-1
    )
    assert np.abs(linear - f_ref).max() / np.abs(f_ref).max() > 20 * hermite
    f = contact_forces_at(coarse, coarse["time"].values)
    peak = np.abs(coarse["force"].values).max()
    np.testing.assert_allclose(f, coarse["force"].values, rtol=0, atol=1e-12 * peak)
    finer = solve_reference(case.replace(output=OutputOptions(samples=41)))
    ratio = hermite / float(compare(ref, finer)["largest_contact_force_error_relative"])
    assert 8 < ratio < 25, ratio


def test_free_chain_comparisons_measure_the_contact_forces():
    """Two glass spheres meeting at +-10 m/s without a wall (Chung & Ooi test 1): the
    wall's errors are NaN (no wall force), the contact force's is measured and
    converges at Verlet's second order (measured 2.001; 7.0e-8 of the peak force at
    dt = 1e-8 s).  Bounds: order within 0.1 of 2, error below 1e-6 of the peak."""
    case = load_case(Path(__file__).parents[2] / "cases" / "benchmarks" / "chung-ooi-1-glass.toml")
    r = convergence(case, (2e-8, 1e-8))
    assert np.isnan(r["largest_wall_force_error_relative"].values).all()
    err = r["largest_contact_force_error_relative"].values
    assert np.isfinite(err).all() and 0 < err[-1] < 1e-6
    assert float(r["observed_order_contact_force"]) == pytest.approx(2.0, abs=0.1)
    # the absent wall's column is no force in either run; the pair's contact has the peak
    ref = solve_reference(case)
    one = compare(ref, solve_verlet(case, dt=1e-8))
    assert np.abs(one["contact_force_error"].values[:, 0]).max() == 0.0
    assert one.attrs["peak_contact_force"] == np.abs(ref["force"].values[:, 1]).max() > 0


def test_a_wall_force_that_does_not_follow_from_the_overlap_is_measured_as_recorded(case, ref):
    # the force rebuilt from the overlap must not hide a recorded force that is wrong:
    # 1 % too large on another grid reads 1 % (linear in the recorded force), as on the
    # same grid
    coarse = solve_reference(case.replace(output=OutputOptions(samples=201)))
    wrong = coarse.copy()
    wrong["wall_force"] = coarse["wall_force"] * 1.01
    r = compare(ref, wrong)
    assert r.attrs["wall_force_interpolation"].startswith("linear in the recorded wall force")
    assert float(r["largest_wall_force_error_relative"]) == pytest.approx(0.01, rel=0.05)
    assert "cubic Hermite" in compare(ref, coarse).attrs["wall_force_interpolation"]
    # and the contact forces the same way
    wrong["force"] = coarse["force"] * 1.01
    r = compare(ref, wrong)
    assert r.attrs["contact_force_interpolation"].startswith("linear in the recorded contact")
    assert float(r["largest_contact_force_error_relative"]) == pytest.approx(0.01, rel=0.05)


def test_wall_force_at_refuses_what_it_cannot_interpolate(ref):
    t = ref["time"].values
    with pytest.raises(ValueError, match=r"times must lie within the samples \[0\.0, "):
        wall_force_at(ref, np.array([t[-1] * 1.5]))
    with pytest.raises(ValueError, match="`overlap` is needed to interpolate the wall force"):
        wall_force_at(ref.drop_vars("overlap"), t[:3])
    backwards = ref.isel(time=slice(None, None, -1))
    with pytest.raises(ValueError, match="`time` must hold two or more increasing sample"):
        wall_force_at(backwards, t[:3])
    with pytest.raises(ValueError, match="got 1"):
        wall_force_at(ref.isel(time=[0]), t[:1])


def test_compare_interpolates_other_grids(ref):
    """On another sample grid the other run is interpolated onto the reference's."""
    # 3997 points: no point of the reference's 401 falls on the other grid (with 4001,
    # every tenth would, and the error would be round-off or exactly zero)
    other = ref.interp(time=np.linspace(0, float(ref["time"][-1]), 3997))
    r = compare(ref, other)
    assert r.attrs["wall_force_interpolated"] == 1
    # ``other`` is the reference's samples interpolated linearly by xarray onto a 10x
    # finer grid, so its own error is that of linear interpolation (h = T_end/400):
    # h^2 max|F''| / 8 ~ 1e-3 of the peak; and > 0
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
    # rtol = 1e-12: the reference's final velocities are within ~2e-11 v0 (docs, "Accuracy"), so the
    # difference from the rtol = 1e-11 run is below 1e-9 v0 and positive
    est = ds["final_velocity_error"].values / V0
    assert 0 < est.max() < 1e-9
    # the reference's error grows about linearly with rtol (order 1 within 0.5)
    assert ds.attrs["observed_tolerance_order"] == pytest.approx(1.0, abs=0.5)


def test_convergence_and_error_estimate_files_give_their_units(
    small_case, tmp_path, keep_numpy_errstate
):
    # the CLI's convergence report and --error-estimate archive: every float global
    # attribute (arrays included) has its units beside it
    conv, est = tmp_path / "conv.nc", tmp_path / "est.nc"
    assert main(["compare", str(small_case), "--dt", "4e-8", "--dt", "2e-8", "-o", str(conv)]) == 0
    assert main(["run", str(small_case), "--error-estimate", "-o", str(est), "-q"]) == 0
    for f in (conv, est):
        with xr.open_dataset(f) as ds:
            assert float_attributes_without_units(ds.attrs) == [], f.name
    with xr.open_dataset(est) as ds:
        assert ds.attrs["error_estimate_rtols_units"] == "1"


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


# ------------------------------------------------------------------ same system
def _variants(case: Case) -> dict[str, tuple[Case, str]]:
    """Cases that differ from ``case`` in one physical input, and the item that names it."""
    n = len(case.chain)
    speeds = [V0] * n
    speeds[3] = 0.9 * V0
    return {
        "mass": (
            case.replace(chain=case.chain.with_impurity(2, mass_ratio=0.5)),
            "mass of grain 2",
        ),
        "wall": (case.replace(wall=Wall(rigid=True)), "stiffness of contact 0 (the wall)"),
        "velocity": (
            case.replace(initial=InitialState(tuple(speeds))),
            "initial_velocity of grain 4",
        ),
        "gap": (
            case.replace(initial=InitialState(V0, gap=(0.0, 1e-7, 0.0, 0.0))),
            "initial_overlap of contact 2",
        ),
        "gravity": (case.replace(gravity=9.81, end_time=2e-4), "gravity"),
    }


@pytest.mark.parametrize("what", ["mass", "wall", "velocity", "gap", "gravity"])
def test_compare_refuses_another_system(ref, case, what):
    """Same number of grains, one physical input changed: compare must refuse, naming it.

    Before this check a light-impurity run measured against a mono-dispersed reference
    reported errors of 1e-1 and no complaint.
    """
    other_case, item = _variants(case)[what]
    other = solve_reference(other_case)
    with pytest.raises(ValueError, match=re.escape(item)):
        compare(ref, other)
    with pytest.raises(ValueError, match=re.escape(item)):
        check_reference(ref, other_case)
    with pytest.raises(ValueError, match=re.escape(item)):
        convergence(other_case, (2e-8, 1e-8), reference=ref)


def test_compare_accepts_the_same_system_from_another_integrator(ref, case):
    """Verlet on the same case is the same system: the check lets it through."""
    run = solve_verlet(case.replace(output=OutputOptions(times=tuple(ref["time"].values))), 1e-8)
    check_same_system(ref, run)
    check_reference(ref, case)
    assert float(compare(ref, run)["largest_final_velocity_error"]) < 1e-4


def test_check_reference_refuses_verlet_and_partial_runs(ref, case):
    run = solve_verlet(case, 1e-8)
    with pytest.raises(ValueError, match="got method 'verlet'"):
        check_reference(run, case)
    partial = ref.copy()
    partial.attrs = {**ref.attrs, "complete": 0}
    with pytest.raises(ValueError, match="partial run"):
        check_reference(partial, case)


def test_cli_compare_refuses_mismatched_files(ref, case, tmp_path, capsys):
    root = Path(__file__).resolve().parents[2] / "cases" / "paper"
    mono = tmp_path / "mono.nc"
    write_archive(solve_reference(load_case(root / "mono-steel.toml")), mono)
    light = tmp_path / "light.nc"
    write_archive(solve_reference(load_case(root / "light-impurity.toml")), light)
    verlet = tmp_path / "verlet.nc"
    write_archive(solve_verlet(load_case(root / "mono-steel.toml"), 1e-8), verlet)
    for argv, words in [
        (["--against", str(light)], "mass of grain"),
        (["--against", str(verlet), "--reference", str(verlet)], "got method 'verlet'"),
        (["--dt", "2e-8", "--dt", "1e-8", "--reference", str(light)], "mass of grain"),
    ]:
        assert main(["compare", str(root / "mono-steel.toml"), *argv]) == 2, argv
        err = capsys.readouterr().err
        assert words in err and "Traceback" not in err, err
    rigid = root / "mono-rigid.toml"
    assert (
        main(["compare", str(rigid), "--dt", "2e-8", "--dt", "1e-8", "--reference", str(mono)]) == 2
    )
    assert "stiffness of contact 0 (the wall)" in capsys.readouterr().err
    # the right pair is accepted, and the report records what it compared
    out = tmp_path / "report.nc"
    assert (
        main(
            [
                "compare",
                str(root / "mono-steel.toml"),
                "--against",
                str(verlet),
                "--reference",
                str(mono),
                "-o",
                str(out),
                "-q",
            ]
        )
        == 0
    )
    with xr.open_dataset(out) as rep:
        a = rep.attrs
        assert a["reference_input_sha256"] == xr.open_dataset(mono).attrs["input_sha256"]
        assert a["other_input_sha256"] == xr.open_dataset(verlet).attrs["input_sha256"]
        assert "case_json" in a
        assert float_attributes_without_units(a) == []
        assert a["v0_units"] == "m s-1" and a["peak_wall_force_units"] == "N"


def test_verlet_steps_are_checked_against_the_case_before_any_solve(case):
    check_verlet_steps(case, [1e-8, None])  # None: the default step
    with pytest.raises(VerletStepError) as info:
        check_verlet_steps(case, [1e-8, 1e-5, 1.0])
    assert info.value.dt == 1e-5
    assert info.value.reason.startswith("`dt` must be < T/10")
    assert str(info.value).startswith("`dt` = 1e-05: `dt` must be < T/10")


def test_compare_case_measures_a_result_or_verlet(case, ref):
    r = compare_case(case, against=ref, reference=ref)
    assert float(r["largest_final_velocity_error"]) == 0.0
    with pytest.raises(ValueError, match="one of two"):
        compare_case(case, reference=ref)
    with pytest.raises(ValueError, match="one of two"):
        compare_case(case, dts=[2e-8, 1e-8], against=ref, reference=ref)
    other = case.replace(initial=InitialState(2 * V0))
    with pytest.raises(ValueError, match="another system"):
        compare_case(other, against=ref, reference=ref)


def test_report_and_error_estimate_files(case, ref, tmp_path):
    report = compare_case(case, against=ref, reference=ref)
    path = write_report(report, tmp_path / "report.nc")
    with xr.open_dataset(path) as ds:
        assert ds.attrs["method"] == "compare" and "input_sha256" in ds.attrs
        assert float(ds["largest_final_velocity_error"]) == 0.0
    est = error_estimate_to_archive(
        case, tmp_path / "est.nc", (10.0,), attrs={"derived_from": "x.nc"}
    )
    with xr.open_dataset(tmp_path / "est.nc") as ds:
        assert ds.attrs["derived_from"] == "x.nc"
        np.testing.assert_array_equal(ds["event_time_error"].values, est["event_time_error"].values)
