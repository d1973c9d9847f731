"""Running a sweep on Dask: one task per point, each writing the point's archive.

dask and distributed are optional (``pip install "hertzode[sweep]"``): :func:`_dask`
imports them, the one place that does, when a sweep runs.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
import uuid
from collections.abc import Iterator, Mapping
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import xarray as xr

from ...api import run_to_archive
from ...io.archive import remove_stale_parts
from ...io.cases import case_from_json
from ...io.outputs import HOST
from ...io.progress import SweepProgress
from .spec import Point, SweepError, SweepSpec, load_sweep, sweep_from_dict
from .summary import (
    FAILED,
    OK,
    build_summary,
    check_same_sweep,
    point_scalars,
    read_done,
    write_summary,
)

#: Times a point may kill the worker running it and be tried again before it is
#: recorded as failed.  hertzode counts these itself: Dask charges a dead worker to
#: every task assigned to it, queued bystanders too, while hertzode charges only the
#: point that had started (its start marker, :func:`_start_marker`, is on disk).  The
#: local cluster's ``distributed.scheduler.allowed-failures`` is 0 so that every death
#: reaches the sweep; a cluster given by address retries first with its own setting.
ALLOWED_FAILURES = 1
#: Times a point may be tried again after a worker died that it had not started on
#: (it was queued there): not its fault, but bounded, so that a cluster whose workers
#: keep dying cannot loop forever.
ALLOWED_BYSTANDER_RETRIES = 10
#: How long the local cluster waits for a dead worker's restart before it drops the
#: worker for good (``distributed.deploy.lost-worker-timeout``, default 15 s): a point
#: that crashes its worker twice in a row must not cost the sweep a worker.
LOST_WORKER_TIMEOUT = "1h"
#: Environment variable read by workers, for tests only: comma-separated
#: ``[STAGE:]NAME[@MARKER]`` items; each kills (SIGKILL) the worker process running the
#: point called NAME (:attr:`Point.name`) at STAGE: ``start`` (the default, before
#: solving) or ``written`` (after its archive is written, before the task returns);
#: only once if a MARKER file path is given (the marker is created before the kill).
TEST_KILL_ENV = "HERTZODE_SWEEP_TEST_KILL"


def _test_hook(name: str, stage: str) -> None:
    """Kill this worker if :data:`TEST_KILL_ENV` names point ``name`` at ``stage``."""
    for item in os.environ.get(TEST_KILL_ENV, "").split(","):
        target, _, marker = item.partition("@")
        when, _, pattern = target.rpartition(":")
        if pattern != name or (when or "start") != stage:
            continue
        if marker:
            if os.path.exists(marker):
                continue
            Path(marker).touch()
        os.kill(os.getpid(), signal.SIGKILL)


def _start_marker(path: Path, attempt: str, pid: int) -> Path:
    """The empty file that says attempt ``attempt`` (8 hex digits) of the point archived
    at ``path`` has started, made by worker process ``pid`` of this host.

    Named as a temporary file of ``path`` (``.NAME.HOST-PID-XXXXXXXX.part``), so that
    :func:`~hertzode.io.outputs.remove_stale_parts` removes it once that process is
    gone.
    """
    return path.with_name(f".{path.name}.{HOST}-{pid}-{attempt}.part")


def _take_start_markers(path: Path, attempt: str) -> bool:
    """Whether attempt ``attempt`` of the point archived at ``path`` had started (a
    worker of any host made its :func:`_start_marker`); the markers found are removed."""
    head, tail = f".{path.name}.", f"-{attempt}.part"
    found = False
    with contextlib.suppress(OSError):
        for entry in os.scandir(path.parent):
            if entry.name.startswith(head) and entry.name.endswith(tail):
                found = True
                Path(entry.path).unlink(missing_ok=True)
    return found


def _solve_point(
    case_json: str, source_text: str, path: str, name: str, attempt: str
) -> dict[str, Any]:
    """Task run by a worker: solve one point straight into its archive."""
    marker = _start_marker(Path(path), attempt, os.getpid())
    marker.touch()
    try:
        _test_hook(name, "start")
        try:
            case = case_from_json(case_json, source_text)
            ds = run_to_archive(case, path, overwrite=True)
            out = point_scalars(ds)
        except Exception as err:  # a failing point is a result, not a crash
            return {"status": FAILED, "message": f"{type(err).__name__}: {err}"}
        _test_hook(name, "written")
        out.update(status=OK, message="")
        return out
    finally:
        marker.unlink(missing_ok=True)


# ------------------------------------------------------------------ running
def _dask() -> SimpleNamespace:
    """dask's config, distributed's Client, LocalCluster and as_completed.

    The one import of dask and distributed: they are optional (``hertzode[sweep]``) and
    slow to import, so they load when a sweep runs, not with this module.
    """
    import dask
    from distributed import Client, LocalCluster, as_completed

    return SimpleNamespace(
        config=dask.config, Client=Client, LocalCluster=LocalCluster, as_completed=as_completed
    )


@contextlib.contextmanager
def _client(workers: int | None, scheduler: str | None, n_tasks: int) -> Iterator[Any]:
    dk = _dask()
    if scheduler is not None:
        try:
            client = dk.Client(scheduler)
        except (OSError, TimeoutError, ValueError) as err:
            raise SweepError(f"`scheduler`: cannot connect to {scheduler!r}: {err}") from err
        with client:
            yield client
        return
    n = workers if workers is not None else (os.cpu_count() or 1)
    with (
        dk.config.set(
            {
                # every lost worker reaches the sweep, which retries (ALLOWED_FAILURES)
                "distributed.scheduler.allowed-failures": 0,
                "distributed.scheduler.worker-saturation": 1.0,
                "distributed.deploy.lost-worker-timeout": LOST_WORKER_TIMEOUT,
            }
        ),
        dk.LocalCluster(
            n_workers=max(1, min(n, n_tasks)),
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            # the scheduler's HTTP routes (health, metrics) listen anyway, by default on
            # 8787: a free port instead, so a second sweep or a notebook's cluster on
            # 8787 makes no "Port 8787 is already in use" warning
            scheduler_kwargs={"dashboard_address": ":0"},
            # workers log a traceback when a heartbeat finds the scheduler gone (at the
            # shutdown after Ctrl-C): not for the user; failed points are reported by
            # the sweep itself (summary `status` and `message`)
            silence_logs=logging.CRITICAL,
            preload=[__name__],
        ) as cluster,
        dk.Client(cluster) as client,
    ):
        yield client


def dask_setup(worker: Any) -> None:
    """Worker preload of the local cluster: leave Ctrl-C to the sweep's own process.

    A Ctrl-C in a terminal reaches the whole process group; the workers ignore it and
    are shut down by the sweep, which keeps every finished point and writes the summary.
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _describe(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}"
    if type(exc).__name__ == "KilledWorker":
        text += " (the worker process died while running the point)"
    return text


def outcome(fut: Any, point: Point, points_dir: Path) -> dict[str, Any]:
    """The summary's entry of a point from its completed task ``fut``.

    The task's own result if it has one.  A point that fails returns its failure as a
    result (:func:`_solve_point`), so an exception raised by ``fut.result()`` is
    Dask's: the worker died (``KilledWorker``), the task was cancelled.  A worker may
    also die after the point's archive was written, or while it holds the finished
    result (the task is then ``lost`` and recomputed): the point's archive on disk,
    written atomically and complete, is its result then (:func:`read_done`).  Only
    when there is none is the point recorded failed, with Dask's exception.
    """
    path = points_dir / point.filename
    if fut.status != "finished":
        done = read_done(path, point.case_json)
        if done is not None:
            return done
    try:
        return fut.result()
    except Exception as exc:  # e.g. KilledWorker, CancelledError
        done = read_done(path, point.case_json)
        return done if done is not None else {"status": FAILED, "message": _describe(exc)}


def _killed(fut: Any) -> bool:
    """Whether the task ``fut`` ended because its worker died (Dask's ``KilledWorker``)."""
    return fut.status == "error" and type(fut.exception()).__name__ == "KilledWorker"


def _run(
    todo: dict[str, Point],
    points_dir: Path,
    results: dict[str, dict],
    *,
    workers: int | None,
    scheduler: str | None,
    bar: SweepProgress,
) -> None:
    """Solve the points ``todo`` (by digest) on Dask, filling ``results`` as they end.

    A point whose worker died is tried again: at most :data:`ALLOWED_FAILURES` times if
    it had started (it may be what kills the worker), at most
    :data:`ALLOWED_BYSTANDER_RETRIES` times if it was only queued there.
    """
    started = dict.fromkeys(todo, 0)
    queued = dict.fromkeys(todo, 0)
    with _client(workers, scheduler, len(todo)) as client:
        futures: dict[Any, tuple[str, str]] = {}

        def submit(digest: str) -> Any:
            p = todo[digest]
            attempt = uuid.uuid4().hex[:8]
            fut = client.submit(
                _solve_point,
                p.case_json,
                p.case.source_text,
                str((points_dir / p.filename).resolve()),
                p.name,
                attempt,
                key=f"hertzode-point-{digest[:12]}-{attempt}",
                pure=False,
            )
            futures[fut] = (digest, attempt)
            return fut

        pending = _dask().as_completed([submit(d) for d in todo])
        try:
            for fut in pending:
                digest, attempt = futures.pop(fut)
                p = todo[digest]
                if _killed(fut) and read_done(points_dir / p.filename, p.case_json) is None:
                    if _take_start_markers(points_dir / p.filename, attempt):
                        started[digest] += 1
                    else:
                        queued[digest] += 1
                    if (
                        started[digest] <= ALLOWED_FAILURES
                        and queued[digest] <= ALLOWED_BYSTANDER_RETRIES
                    ):
                        fut.release()
                        pending.add(submit(digest))
                        continue
                r = outcome(fut, p, points_dir)
                if r["status"] == FAILED and started[digest] + queued[digest] > 0:
                    r["message"] += (
                        f"; tried {started[digest] + queued[digest] + 1} times, the worker "
                        f"died {started[digest]} times while running the point"
                    )
                results[digest] = r
                bar.update(r["status"] != OK)
                fut.release()
        except BaseException:
            client.cancel(list(futures))
            raise


def sweep(
    sweep_file_or_spec: str | Path | Mapping | SweepSpec,
    output_dir: str | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool | None = None,
    overwrite: bool = False,
) -> xr.Dataset:
    """Run a parameter sweep on Dask and write its summary.

    Parameters
    ----------
    sweep_file_or_spec : str, Path, mapping or SweepSpec
        A sweep file, a mapping as :func:`sweep_from_dict` takes (a relative ``base``
        is then relative to the current folder), or a validated spec.
    output_dir : str or Path
        Folder to write (created): ``points/*.nc`` (one archive per point) and
        ``summary.nc``.  Points already finished there are not run again.
    workers : int, optional
        Worker processes of the local cluster (default: the machine's cores, at most
        one per point to run).  Not with ``scheduler``.
    scheduler : str, optional
        Address of a running ``dask.distributed`` scheduler, e.g.
        ``"tcp://10.0.0.5:8786"``; its workers need hertzode and the output folder at
        the same path.
    progress : bool, optional
        Draw a progress line on stderr; default: when stderr is a terminal.
    overwrite : bool
        Replace a ``summary.nc`` of another sweep in ``output_dir``.  Without it such a
        folder is refused before anything runs (a folder holding this same sweep is
        resumed).  The points of both sweeps stay in ``points/``, each named by the
        hash of its case, so a point common to both is not run twice.

    Returns
    -------
    xarray.Dataset
        The summary, as written to ``output_dir/summary.nc``.

    Raises
    ------
    SweepError
        An invalid sweep (nothing is written), or bad ``workers``/``scheduler``.
    KeyboardInterrupt
        After writing the summary of what finished (the rest is ``missing``).
    """
    if isinstance(sweep_file_or_spec, SweepSpec):
        spec = sweep_file_or_spec
    elif isinstance(sweep_file_or_spec, str | Path):
        spec = load_sweep(sweep_file_or_spec)
    elif isinstance(sweep_file_or_spec, Mapping):
        spec = sweep_from_dict(sweep_file_or_spec)
    else:
        raise SweepError(
            f"a sweep is a file path, a mapping or a SweepSpec, got {type(sweep_file_or_spec)}"
        )
    if workers is not None and scheduler is not None:
        raise SweepError("give `workers` (a local cluster) or `scheduler`, not both")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise SweepError(f"`workers` must be an integer >= 1, got {workers!r}")
    points = spec.points()
    out = Path(output_dir)
    if out.exists() and not out.is_dir():
        raise SweepError(f"the output folder {out} (--output) exists and is not a folder")
    if not overwrite:
        check_same_sweep(spec, out / "summary.nc")
    points_dir = out / "points"
    points_dir.mkdir(parents=True, exist_ok=True)
    # left by killed workers of this host (a live writer's file, another run of this
    # sweep or a worker on another host, is left alone)
    remove_stale_parts(points_dir)
    results: dict[str, dict] = {}
    todo: dict[str, Point] = {}
    for p in points:
        if p.case is None or p.digest in results or p.digest in todo:
            continue
        done = read_done(points_dir / p.filename, p.case_json)
        if done is not None:
            results[p.digest] = done
        else:
            todo[p.digest] = p
    bar = SweepProgress(len(todo), len(results), sys.stderr, progress)
    try:
        if todo:
            _run(todo, points_dir, results, workers=workers, scheduler=scheduler, bar=bar)
    finally:
        bar.close()
        summary = build_summary(spec, points, results)
        write_summary(summary, out / "summary.nc")
    return summary
