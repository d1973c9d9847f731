"""Parameter sweeps on Dask: results, failures, resuming, lost workers, bad axes."""

from __future__ import annotations

import logging
import os
import signal
import socket
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from case_factory import MONO, ROOT
from cf_checks import float_attributes_without_units
from hertzode.api import run_to_archive, solve_reference
from hertzode.cli import main
from hertzode.io.archive import open_archive
from hertzode.io.cases import case_from_dict, case_from_text, case_to_json
from hertzode.studies import analysis
from hertzode.studies.sweep import (
    FAILED,
    MISSING,
    OK,
    TEST_KILL_ENV,
    SweepError,
    load_sweep,
    sweep,
    sweep_from_dict,
)
from hertzode.studies.sweep.run import outcome

pytest.importorskip("distributed")


# Each point below takes a few hundredths of a second.
BASE = {
    "title": "tiny",
    "grains": {"count": 2, "diameter": 5e-3, "material": "steel"},
    "wall": {"material": "steel"},
    "initial": {"velocity": 0.1},
    "output": {"samples": 20},
}


# Points whose worker the test hook kills (see test_killed_worker_is_retried_or_recorded),
# and one whose worker it kills after the point's archive is written, every time
KILL_ALWAYS, KILL_ONCE = "initial.velocity=0.103", "initial.velocity=0.104"
KILL_WRITTEN = "initial.velocity=0.106"
HOOK: dict[str, Path] = {}


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    """A shared 2-worker cluster (workers start once for the module); its address."""
    import dask
    from distributed import LocalCluster

    marker = tmp_path_factory.mktemp("hook") / "killed-once"
    old = os.environ.get(TEST_KILL_ENV)
    os.environ[TEST_KILL_ENV] = f"{KILL_ALWAYS},{KILL_ONCE}@{marker},written:{KILL_WRITTEN}"
    try:
        with (
            dask.config.set(
                {
                    # as the sweep's own local cluster: every lost worker reaches the
                    # sweep, which retries the point (ALLOWED_FAILURES)
                    "distributed.scheduler.allowed-failures": 0,
                    "distributed.scheduler.worker-saturation": 1.0,
                    # the cluster drops a worker for good (closes its nanny) if, this
                    # long after the worker died, no worker of its name is connected:
                    # with the default 15 s a worker killed twice in a row by the test
                    # hook (the second time while its first restart is under way) is
                    # gone, and its points queue on the other worker or never run
                    "distributed.deploy.lost-worker-timeout": "1h",
                }
            ),
            LocalCluster(
                n_workers=2,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                scheduler_kwargs={"dashboard_address": ":0"},  # not 8787, as the CLI's
                silence_logs=logging.ERROR,
            ) as cluster,
        ):
            HOOK["marker"] = marker
            yield cluster.scheduler_address
    finally:
        if old is None:
            os.environ.pop(TEST_KILL_ENV, None)
        else:
            os.environ[TEST_KILL_ENV] = old


@pytest.fixture(autouse=True)
def _keep_numpy_errstate():
    old = np.geterr()
    yield
    np.seterr(**old)


def spec(**axes) -> dict:
    return {"base": BASE, "axes": {k.replace("__", "."): v for k, v in axes.items()}}


def stamps(folder: Path) -> dict[str, tuple[int, int]]:
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in folder.glob("*.nc")}


def write_sweep(tmp_path: Path, counts) -> Path:
    base = tmp_path / "base.toml"
    base.write_text(
        MONO.read_text(encoding="utf-8").replace("samples = 2000", "samples = 20"),
        encoding="utf-8",
    )
    path = tmp_path / "s.toml"
    path.write_text(f'base = "base.toml"\n[axes]\n"grains.count" = {list(counts)}\n')
    return path


def wait_for_a_point(proc: subprocess.Popen, points: Path, timeout: float = 600.0) -> None:
    """Until the sweep run by ``proc`` has written its first point into ``points``.

    Fails if the sweep ends first; ``timeout`` (s) is a safety net only."""
    deadline = time.monotonic() + timeout
    while not list(points.glob("*.nc")):
        if proc.poll() is not None:
            pytest.fail(f"the sweep ended (exit {proc.returncode}) before writing any point")
        if time.monotonic() > deadline:
            pytest.fail(f"the sweep wrote no point within {timeout:.0f} s")
        time.sleep(0.01)


def cli_command(path: Path, out: Path, *extra: str) -> list[str]:
    """``hertzode sweep PATH -o OUT --workers 1`` in a fresh interpreter."""
    head = [sys.executable, "-m", "hertzode.cli", "sweep"]
    return [*head, str(path), "-o", str(out), "--workers", "1", *extra]


# ------------------------------------------------------------------ results
@pytest.mark.slow
def test_two_workers_match_single_runs(tmp_path):
    counts = [1, 2, 3, 5]
    ds = sweep(spec(grains__count=counts), tmp_path / "out", workers=2)
    assert ds.sizes == {"grains.count": 4}
    assert list(ds["grains.count"].values) == counts
    assert (ds["status"].values == OK).all()
    for n in counts:
        data = {**BASE, "grains": {**BASE["grains"], "count": n}}
        single = solve_reference(case_from_dict(data))
        point = ds.sel({"grains.count": n})
        assert float(point["F_A"]) == analysis.F_A(single)
        assert float(point["wall_leave_time"]) == analysis.wall_leave_time(single)
        assert float(point["energy_error"]) == single.attrs["energy_error"]
        assert np.isnan(point["F_B"])  # mono-dispersed: no F_B
        archive = tmp_path / "out" / str(point["file"].values)
        assert archive.is_file()
    on_disk = xr.open_dataset(tmp_path / "out" / "summary.nc")
    with on_disk:
        np.testing.assert_array_equal(on_disk["F_A"].values, ds["F_A"].values)
        assert on_disk["status"].attrs["flag_meanings"] == "ok failed missing"
        assert list(on_disk["status"].attrs["flag_values"]) == [OK, FAILED, MISSING]
    assert not list((tmp_path / "out").glob(".*.part"))


@pytest.mark.slow
def test_zip_mode_fixed_chain_has_final_velocities(tmp_path, scheduler):
    s = spec(initial__velocity=[0.1, 0.2], wall__stiffness=[7.2e9, 1e10])
    s["mode"] = "zip"
    ds = sweep(s, tmp_path / "out", scheduler=scheduler)
    assert ds["F_A"].dims == ("point",)
    assert list(ds["wall.stiffness"].values) == [7.2e9, 1e10]
    assert ds["final_velocity"].dims == ("point", "grain")
    data = {**BASE, "wall": {"stiffness": 1e10}, "initial": {"velocity": 0.2}}
    single = solve_reference(case_from_dict(data))
    np.testing.assert_array_equal(ds["final_velocity"].values[1], single["final_velocity"].values)


def test_invalid_point_is_recorded_and_the_others_finish(tmp_path, scheduler):
    out = tmp_path / "out"
    ds = sweep(spec(wall__stiffness=[7.2e9, -1.0, 1e10]), out, scheduler=scheduler)
    assert list(ds["status"].values) == [OK, FAILED, OK]
    msg = str(ds["message"].values[1])
    assert "stiffness" in msg and "-1" in msg
    assert np.isnan(ds["F_A"].values[1]) and np.isfinite(ds["F_A"].values[[0, 2]]).all()
    assert len(list((out / "points").glob("*.nc"))) == 2
    assert ds.attrs["n_failed"] == 1 and ds.attrs["n_ok"] == 2


def test_cli_exit_status_one_when_a_point_fails(tmp_path, capsys, scheduler):
    path = write_sweep(tmp_path, [2])
    path.write_text(path.read_text() + '"wall.stiffness" = [7.2e9, -5.0]\n')
    args = ["sweep", str(path), "-o", str(tmp_path / "o"), "--scheduler", scheduler]
    assert main([*args, "-q"]) == 1
    assert main(args) == 1
    out = capsys.readouterr().out
    assert "2 points: 1 ok, 1 failed" in out and "stiffness" in out


# ------------------------------------------------------------------ resuming
@pytest.mark.slow
def test_killed_sweep_resumes_without_rerunning_finished_points(tmp_path, scheduler):
    counts = list(range(1, 17))
    path = write_sweep(tmp_path, counts)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        cli_command(path, out, "-q"),
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_for_a_point(proc, out / "points")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the CLI, its scheduler and its workers
        proc.wait()
    before = stamps(out / "points")
    assert 1 <= len(before) < len(counts)
    ds = sweep(path, out, scheduler=scheduler)
    assert (ds["status"].values == OK).all()
    after = stamps(out / "points")
    assert len(after) == len(counts)
    assert {k: after[k] for k in before} == before  # nothing finished was run again
    assert not list((out / "points").glob(".*"))  # no partial file left behind
    # delete one point: only that one runs
    victim = out / str(ds.sel({"grains.count": 7})["file"].values)
    victim.unlink()
    ds2 = sweep(path, out, scheduler=scheduler)
    again = stamps(out / "points")
    assert victim.is_file()
    assert {k: v for k, v in again.items() if k != victim.name} == {
        k: v for k, v in after.items() if k != victim.name
    }
    np.testing.assert_array_equal(ds2["F_A"].values, ds["F_A"].values)


@pytest.mark.slow
def test_ctrl_c_keeps_finished_points_and_writes_the_summary(tmp_path):
    path = write_sweep(tmp_path, list(range(1, 17)))
    out = tmp_path / "out"
    # dask's default HTTP port taken (another cluster, a notebook): no warning about it
    busy = socket.socket()
    try:
        busy.bind(("", 8787))
        busy.listen()
    except OSError:
        pass  # taken already: the same situation
    proc = subprocess.Popen(
        cli_command(path, out),
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        # not SIGINT ignored, as a child of a background job (nohup, `&`) would inherit
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        wait_for_a_point(proc, out / "points")
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
        try:
            _, err = proc.communicate(timeout=600)  # a safety net only
        except subprocess.TimeoutExpired:
            pytest.fail("the sweep did not end within 600 s of Ctrl-C")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130
    busy.close()
    assert "run the same command again" in err and "Traceback" not in err
    assert "already in use" not in err, err
    with xr.open_dataset(out / "summary.nc") as ds:
        assert ds.attrs["n_missing"] > 0 and ds.attrs["complete"] == 0
        ok = ds["status"].values == OK
        assert ok.sum() == ds.attrs["n_ok"]  # points whose result reached the sweep
        for f in ds["file"].values[ok]:
            assert (out / str(f)).is_file()
    # a point written just before the interruption is on disk even if not yet counted
    assert len(list((out / "points").glob("*.nc"))) >= max(1, int(ok.sum()))


def test_incomplete_or_foreign_archive_is_rerun(tmp_path, scheduler):
    out = tmp_path / "out"
    ds = sweep(spec(grains__count=[2, 3]), out, scheduler=scheduler)
    a, b = (out / str(f) for f in ds["file"].values)
    b.write_bytes(b"not netCDF")  # a damaged file under a point's name
    st_a = a.stat()
    ds2 = sweep(spec(grains__count=[2, 3]), out, scheduler=scheduler)
    assert (ds2["status"].values == OK).all()
    assert (a.stat().st_ino, a.stat().st_mtime_ns) == (st_a.st_ino, st_a.st_mtime_ns)
    assert float(ds2["F_A"].values[1]) == float(ds["F_A"].values[1])


# ------------------------------------------------------------------ lost workers
@pytest.mark.slow
def test_killed_worker_is_retried_or_recorded(tmp_path, scheduler):
    # the hook kills the worker of KILL_ALWAYS on every attempt (ALLOWED_FAILURES = 1:
    # two deaths, then failed), and that of KILL_ONCE once (the retry succeeds); a point
    # queued on a worker that another point killed is retried, not charged
    speeds = [0.102, 0.103, 0.104, 0.105]
    ds = sweep(spec(initial__velocity=speeds), tmp_path / "out", scheduler=scheduler)
    speed = ds["initial.velocity"].values.tolist()
    status = dict(zip(speed, ds["status"].values, strict=True))
    messages = dict(zip(speed, ds["message"].values.tolist(), strict=True))
    assert status == {0.102: OK, 0.103: FAILED, 0.104: OK, 0.105: OK}, messages
    assert HOOK["marker"].is_file()
    msg = str(ds.sel({"initial.velocity": 0.103})["message"].values)
    assert "KilledWorker" in msg and "died 2 times while running the point" in msg
    assert len(list((tmp_path / "out" / "points").glob("*.nc"))) == 3


@pytest.mark.slow
def test_point_queued_behind_a_worker_killer_is_not_charged(tmp_path, monkeypatch):
    # one worker and no scheduler-side queuing: both points are sent to the worker at
    # once, KILL_ALWAYS runs first and kills it on each of its ALLOWED_FAILURES + 1
    # attempts; Dask charges each death to the queued point too, the sweep retries it
    # uncharged (it had not started)
    import dask
    from distributed import LocalCluster

    monkeypatch.setenv(TEST_KILL_ENV, KILL_ALWAYS)
    config = {
        "distributed.scheduler.allowed-failures": 0,
        "distributed.scheduler.worker-saturation": "inf",
        "distributed.deploy.lost-worker-timeout": "1h",
    }
    with (
        dask.config.set(config),
        LocalCluster(
            n_workers=1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            scheduler_kwargs={"dashboard_address": ":0"},
            silence_logs=logging.CRITICAL,
        ) as cluster,
    ):
        ds = sweep(
            spec(initial__velocity=[0.103, 0.102]),
            tmp_path / "out",
            scheduler=cluster.scheduler_address,
        )
    speeds, status = ds["initial.velocity"].values.tolist(), ds["status"].values.tolist()
    assert dict(zip(speeds, status, strict=True)) == {0.103: FAILED, 0.102: OK}, ds["message"]
    assert not list((tmp_path / "out" / "points").glob(".*"))  # start markers removed


@pytest.mark.slow
def test_point_written_before_its_worker_died_is_done(tmp_path, scheduler):
    # the hook kills the worker of KILL_WRITTEN after the point's archive is written, on
    # every attempt: Dask gives up (KilledWorker), and the archive is the point's result
    ds = sweep(spec(initial__velocity=[0.102, 0.106]), tmp_path / "out", scheduler=scheduler)
    assert ds["status"].values.tolist() == [OK, OK], ds["message"].values
    assert ds["message"].values.tolist() == ["", ""]
    point = sweep_from_dict(spec(initial__velocity=[0.106])).points()[0]
    assert str(ds["file"].values[1]) == f"points/{point.filename}"
    with open_archive(tmp_path / "out" / "points" / point.filename) as written:
        assert written.attrs["case_json"] == point.case_json
    direct = solve_reference(point.case)
    assert float(ds["F_A"].values[1]) == analysis.F_A(direct)
    assert ds["final_velocity"].values[1].tolist() == direct["final_velocity"].values.tolist()


class KilledWorker(Exception):
    """Stands for distributed's exception of a task whose worker died every time."""


class Task:
    """A completed Dask future as :func:`outcome` sees it."""

    def __init__(self, status: str, error: Exception | None = None):
        self.status, self.error = status, error

    def result(self):
        if self.error is None:
            raise AssertionError("the result of a lost task was awaited")
        raise self.error


def test_a_task_lost_after_its_point_was_written_is_read_from_the_archive(tmp_path):
    (point,) = sweep_from_dict(spec(initial__velocity=[0.1])).points()
    ds = run_to_archive(point.case, tmp_path / point.filename)
    # lost: its worker died while holding the finished result; Dask recomputes it
    r = outcome(Task("lost"), point, tmp_path)
    assert r["status"] == OK and r["message"] == ""
    assert (
        r["F_A"] == analysis.F_A(ds) and r["final_velocity"] == ds["final_velocity"].values.tolist()
    )
    r = outcome(Task("error", KilledWorker("gone")), point, tmp_path)
    assert r["status"] == OK and r["F_A"] == analysis.F_A(ds)
    # no archive: the exception raised by the task is the point's failure
    r = outcome(Task("error", KilledWorker("gone")), point, tmp_path / "elsewhere")
    assert r["status"] == FAILED
    assert r["message"].startswith("KilledWorker: gone") and "worker process died" in r["message"]


# ------------------------------------------------------------------ bad axes
@pytest.mark.parametrize(
    ("axes", "words"),
    [
        ({"grains.colour": [1]}, ["grains.colour", "unknown key", "known keys"]),
        ({"shape.count": [1]}, ["shape.count", "unknown section"]),
        ({"count": [1]}, ["count", "section.key"]),
        ({"grains.count": []}, ["grains.count", "empty"]),
        ({"grains.count": [1, 2.5]}, ["grains.count", "value 2 of 2", "integer"]),
        ({"wall.stiffness": ["hard"]}, ["wall.stiffness", "number"]),
        ({"grains.count": {"linspace": [1, 10], "num": 3}}, ["grains.count", "integers"]),
        ({"wall.stiffness": {"geomspace": [0, 1e9], "num": 3}}, ["wall.stiffness", "geomspace"]),
        ({"wall.stiffness": {"linspace": [1, 2], "num": 0}}, ["wall.stiffness", "`num`"]),
        ({"wall.stiffness": {"logspace": [1, 2], "num": 2}}, ["wall.stiffness", "linspace"]),
        ({"wall.stiffness": 7.2e9}, ["wall.stiffness", "list"]),
        ({"grains.count": [2, 2]}, ["grains.count", "twice"]),
        ({"impurity.mass_ratio": [0.5]}, ["impurity.mass_ratio", "0 [[impurity]]"]),
        ({"wall.stiffness": [1e9], "wall.material": ["steel"]}, ["two ways"]),
        ({}, ["at least one axis"]),
    ],
)
def test_invalid_axes_are_rejected_before_anything_runs(tmp_path, axes, words):
    out = tmp_path / "out"
    with pytest.raises(SweepError) as info:
        sweep({"base": BASE, "axes": axes}, out)
    for w in words:
        assert w in str(info.value)
    assert not out.exists()


def test_invalid_sweep_shape_is_rejected(tmp_path):
    with pytest.raises(SweepError, match=r"zip.*one length"):
        sweep_from_dict(
            {"base": BASE, "mode": "zip", "axes": {"grains.count": [1, 2], "initial.gap": [0]}}
        )
    with pytest.raises(SweepError, match="`mode` must be one of"):
        sweep_from_dict({"base": BASE, "mode": "grid", "axes": {"grains.count": [1]}})
    with pytest.raises(SweepError, match=r"unknown key.*`axis`"):
        sweep_from_dict({"base": BASE, "axis": {"grains.count": [1]}})
    path = tmp_path / "s.toml"
    path.write_text('base = "nowhere.toml"\n[axes]\n"grains.count" = [1]\n')
    assert main(["sweep", str(path), "-o", str(tmp_path / "o"), "-q"]) == 2
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------ building points
def test_axis_replaces_the_way_the_base_gives_a_quantity():
    s = sweep_from_dict(spec(wall__stiffness=[7.2e9]))
    (p,) = s.points()
    assert p.case.wall.kind == "stiffness" and p.case.wall.stiffness == 7.2e9
    # a property of a preset: the preset is expanded, then the property changed
    (p,) = sweep_from_dict(spec(wall__youngs_modulus=[100e9])).points()
    assert p.case.wall.material.youngs_modulus == 100e9
    assert p.case.wall.material.poisson_ratio == 0.28
    (p,) = sweep_from_dict(spec(grains__density=[8000.0])).points()
    g = p.case.chain.grains[0]
    assert g.youngs_modulus == 200e9 and g.mass == pytest.approx(8000 * np.pi * 5e-3**3 / 6)
    # the points' TOML text rebuilds the same case
    assert case_to_json(case_from_text(p.case.source_text)) == p.case_json


def test_impurity_axes_and_example_file():
    base = {**BASE, "impurity": [{"position": 1, "mass_ratio": 0.5}, {"position": 2, "mass": 1e-4}]}
    s = sweep_from_dict({"base": base, "axes": {"impurity.1.mass_ratio": [2.0]}})
    (p,) = s.points()
    m0 = p.case.chain.grains[0].mass / 0.5
    assert p.case.chain.grains[1].mass == pytest.approx(2.0 * m0)
    s = sweep_from_dict({"base": base, "axes": {"impurity.mass": [1e-4, 2e-4]}})
    assert [pt.case.chain.grains[0].mass for pt in s.points()] == [1e-4, 2e-4]
    ex = load_sweep(ROOT / "cases" / "sweeps" / "first-maximum.toml")
    assert ex.shape == (6, 9) and ex.mode == "product"
    k = ex.axes[1].values
    assert k[0] == 7.2e7 and k[-1] == 7.2e11 and k[4] == 7.2e9
    assert tomllib.loads(ex.text)["base"] == "../paper/mono-steel.toml"
    points = ex.points()
    assert all(pt.case is not None for pt in points)
    assert len({pt.filename for pt in points}) == 54


def test_sweep_summary_figure(tmp_path, scheduler):
    """The figure of a sweep summary: F_A against N per wall stiffness, n_max marked."""
    pytest.importorskip("matplotlib")
    from hertzode.studies import analysis, plot

    ds = sweep(
        spec(grains__count=[1, 2, 3, 4, 6], wall__stiffness=[7.2e8, 7.2e9]),
        tmp_path / "out",
        scheduler=scheduler,
    )
    table = analysis.first_maximum_from_sweep(ds)
    # n_max from the sweep equals n_max computed here from the same F_A(N) series
    for j, k0 in enumerate(ds["wall.stiffness"].values):
        fa = ds["F_A"].sel({"wall.stiffness": k0}).values
        want = analysis.n_max_simulated(ds["grains.count"].values, fa)
        got = table["n_max_simulated"].values[j]
        assert (np.isnan(got) and want is None) or got == want
    figs = plot.figures_for(ds)
    assert figs.keys() == {"first-maximum"}
    left, _ = figs["first-maximum"].axes
    assert left.get_xlabel() == "chain length $N$ (grains)"
    assert left.get_ylabel() == "first wall-force maximum $F_A$ (N)"
    stars = [ln for ln in left.get_lines() if ln.get_gid() == "n-max-simulated"]
    n_sim = table["n_max_simulated"].values
    np.testing.assert_array_equal(stars[0].get_xdata(), n_sim[np.isfinite(n_sim)])


@pytest.mark.slow
def test_another_sweep_into_the_same_folder_is_refused(tmp_path, scheduler):
    """A second, different sweep must not silently replace the first one's summary."""
    out = tmp_path / "out"
    first = sweep(spec(grains__count=[1, 2]), out, scheduler=scheduler)
    # the same sweep again resumes (nothing to run) and is accepted
    again = sweep(spec(grains__count=[1, 2]), out, scheduler=scheduler)
    np.testing.assert_array_equal(again["F_A"].values, first["F_A"].values)
    before = (out / "summary.nc").read_bytes()  # (the resumed sweep rewrote it)
    with pytest.raises(SweepError, match="holds another sweep") as err:
        sweep(spec(grains__count=[1, 3]), out, scheduler=scheduler)
    assert "--overwrite" in str(err.value)
    assert (out / "summary.nc").read_bytes() == before
    replaced = sweep(spec(grains__count=[1, 3]), out, scheduler=scheduler, overwrite=True)
    assert list(replaced["grains.count"].values) == [1, 3]
    # the CLI: exit 2, the summary untouched
    after = (out / "summary.nc").read_bytes()
    other = write_sweep(tmp_path, [2, 5])
    r = subprocess.run(
        cli_command(other, out, "-q"), capture_output=True, text=True, timeout=600
    )  # (a safety net only: the refusal comes before any worker starts)
    assert r.returncode == 2 and "holds another sweep" in r.stderr, r.stderr
    assert (out / "summary.nc").read_bytes() == after


def test_summary_coordinates_carry_units(tmp_path, scheduler):
    s = spec(initial__velocity=[0.1, 0.2], wall__stiffness=[7.2e9, 1e10])
    s["mode"] = "zip"
    ds = sweep(s, tmp_path / "out", scheduler=scheduler)
    assert ds["wall.stiffness"].attrs["units"] == "N m-1.5"
    assert ds["initial.velocity"].attrs["units"] == "m s-1"
    with xr.open_dataset(tmp_path / "out" / "summary.nc") as on_disk:
        assert float_attributes_without_units(on_disk.attrs) == []
    counts = sweep(spec(grains__count=[1, 2]), tmp_path / "out2", scheduler=scheduler)
    assert counts["grains.count"].attrs["units"] == "1"
