"""One function per subcommand: check the input, call the library, print, return the exit status.

Wiring only: the physics is in the layers below.  Every function takes the parsed
arguments and returns 0 on success; bad input raises :class:`BadInput` (or the
library's own errors), which :func:`hertzode.cli.main.main` turns into exit status 2.
This module imports the whole library, so ``main`` imports it only after parsing.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..api import run_to_archive
from ..integrate.run import RunInterrupted
from ..integrate.verlet import DEFAULT_DT
from ..io.archive import (
    check_output,
    check_output_folder,
    open_archive,
    partial_path,
    write_archive,
)
from ..io.cases import load_case
from ..io.lammps import DECK_FILES, LammpsError, LammpsExportError, read_run, write_deck
from ..io.progress import Progress
from ..studies import plot
from ..studies.audit import audit_archive, case_from_archive
from ..studies.benchmarks import (
    BENCHMARKS,
    BenchmarkError,
    compare_benchmark,
    format_checks,
    get_benchmark,
    run_benchmark,
)
from ..studies.paper import run_paper
from ..studies.restitution import run_restitution
from ..studies.sweep import FAILED, sweep
from ..studies.verify import (
    VerletStepError,
    check_verlet_steps,
    compare_case,
    error_estimate_to_archive,
    write_report,
)
from .summaries import report_table, result_summary


class BadInput(Exception):
    """Input that cannot be used (options, files): its message goes to stderr, exit 2."""


def _raise_on_sigterm(signum, frame):
    """SIGTERM ends a run as Ctrl-C does, so that what it has is kept."""
    raise KeyboardInterrupt


# ------------------------------------------------------------------ run
def cmd_run(args: argparse.Namespace) -> int:
    out = check_output(
        args.output,
        overwrite=args.overwrite,
        option="--output",
        inputs=(args.case, args.from_archive),
    )
    case, derived = _load(args)
    try:
        if args.rtol is not None:
            case = case.replace(reference=replace(case.reference, rtol=args.rtol))
        if args.backend is not None:
            case = case.replace(reference=replace(case.reference, backend=args.backend))
        if args.end is not None:
            case = case.replace(end_time=args.end)
    except ValueError as err:
        raise BadInput(str(err)) from err
    method, dt, estimate = args.method, args.dt, args.error_estimate
    if dt is not None and method != "verlet":
        raise BadInput("--dt applies to --method verlet only")
    for flag, value in (("--rtol", args.rtol), ("--backend", args.backend)):
        if value is not None and method != "reference":
            raise BadInput(f"{flag} applies to --method reference only (Verlet has a fixed step)")
    if method == "verlet":
        _check_verlet_steps(case, [dt])
    if estimate and method != "reference":
        raise BadInput("--error-estimate applies to --method reference only")
    if out.exists() and method == "reference" and not estimate:
        # where an interrupted run would go (a free name: this checks its folder)
        check_output(partial_path(out), overwrite=True, option="--output (its partial file)")
    progress = Progress(enabled=False if args.quiet else None)

    before = _identity(out)
    previous = signal.signal(signal.SIGTERM, _raise_on_sigterm)
    try:
        if estimate:
            ds = _run_error_estimate(case, out, args.overwrite, derived)
        else:
            ds = run_to_archive(
                case,
                out,
                method=method,
                dt=dt,
                overwrite=args.overwrite,
                progress=progress,
                attrs=derived,
            )
    except RunInterrupted as stop:
        progress.close()
        if stop.path is None:  # --error-estimate: one of its runs was interrupted
            print(f"hertzode: interrupted; {_not_written(out, before)}", file=sys.stderr)
            return 130
        t = stop.result.attrs["end_time"]
        kept = f"; {out} is unchanged" if stop.path != out else ""
        print(
            f"hertzode: interrupted at t = {t:.9g} s; {stop.path} holds the run up to there "
            f"(attribute complete = 0){kept}",
            file=sys.stderr,
        )
        return 130
    except KeyboardInterrupt:
        progress.close()
        print(f"hertzode: interrupted; {_not_written(out, before)}", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
        progress.close()
    if not args.quiet:
        print(result_summary(ds))
        if estimate:
            print(
                "error estimate   final velocity "
                f"{ds.attrs['largest_final_velocity_error_estimate']:.3e} v0 (largest), "
                f"event times {np.nanmax(ds['event_time_error'].values, initial=0.0):.3e} s"
            )
        print(f"written          {out}")
    return 0


def _load(args: argparse.Namespace):
    """The case to run, and the provenance attributes of a re-run from an archive
    (``derived_from``: its file name, ``derived_from_input_sha256``; empty for a case
    file)."""
    if (args.case is None) == (args.from_archive is None):
        raise BadInput("give a case file or --from-archive FILE.nc (one of the two)")
    if args.case is not None:
        return load_case(args.case), {}
    try:
        # the case exactly as recorded (its case_json and input_sha256 stay the same);
        # settings it left to hertzode ("auto") are resolved again where it runs
        source = open_archive(args.from_archive)
        case = case_from_archive(source)
    except ValueError as err:
        raise BadInput(f"{args.from_archive}: {err}") from err
    derived = {
        "derived_from": Path(args.from_archive).name,
        "derived_from_input_sha256": str(source.attrs.get("input_sha256", "unknown")),
    }
    return case, derived


def _check_verlet_steps(case, dts) -> None:
    """Every Verlet step (None: the default) against the case, before any solve; a
    refusal names the option."""
    try:
        check_verlet_steps(case, dts)
    except VerletStepError as err:
        given = err.dt is not None
        where = f"--dt {err.dt!r}" if given else f"the default --dt ({DEFAULT_DT!r} s)"
        raise BadInput(f"{where}: {err.reason}") from err


def _identity(path: Path) -> tuple | None:
    """What tells a file from its replacement: device, inode, size, modification time."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


def _not_written(out: Path, before: tuple | None) -> str:
    """What an interruption that wrote no partial file left of ``out``, in words."""
    after = _identity(out)
    if after is not None and after != before:
        return f"{out} was written completely just before the interruption"
    state = "is unchanged" if before is not None else "was not created"
    return (
        f"nothing was written ({out} {state}; --method verlet and --error-estimate write "
        "their file at the end only)"
    )


def _run_error_estimate(case, out, overwrite: bool, attrs: dict[str, str]):
    """The reference at rtol, rtol*10, rtol*100 with error estimates, written to ``out``
    with the extra global attributes ``attrs`` (a re-run's provenance)."""
    try:
        return error_estimate_to_archive(case, out, (10.0, 100.0), overwrite=overwrite, attrs=attrs)
    except ValueError as err:
        raise BadInput(str(err)) from err


# ------------------------------------------------------------------ compare
def cmd_compare(args: argparse.Namespace) -> int:
    if (args.dt is None) == (args.against is None):
        raise BadInput("give either --dt (two or more) or --against RESULT.nc")
    if args.dt is not None and len(args.dt) < 2:
        raise BadInput(
            "`--dt` must be given at least twice (a convergence study needs two or more "
            f"steps), got it once: --dt {args.dt[0]:g}"
        )
    if args.dt is not None and len(set(args.dt)) != len(args.dt):
        raise BadInput(
            "`--dt` must be given distinct steps, got " + " ".join(f"--dt {dt:g}" for dt in args.dt)
        )
    if args.output:
        check_output(
            args.output,
            overwrite=args.overwrite,
            option="--output",
            inputs=(args.case, args.against, args.reference),
        )
    case = load_case(args.case)
    if args.dt is not None:
        _check_verlet_steps(case, args.dt)
    ref = open_archive(args.reference) if args.reference else None
    other = open_archive(args.against) if args.against is not None else None
    try:
        report = compare_case(case, dts=args.dt, against=other, reference=ref)
    except ValueError as err:
        raise BadInput(str(err)) from err
    if args.output:
        write_report(report, args.output, overwrite=args.overwrite)
    if not args.quiet:
        print(report_table(report))
        if args.output:
            print(f"written {args.output}")
    return 0


# ------------------------------------------------------------------ verify, paper, plot
def cmd_verify(args: argparse.Namespace) -> int:
    report = audit_archive(args.file, rerun=not args.no_rerun)
    print(report)
    return 0 if report.ok else 1


def cmd_paper(args: argparse.Namespace) -> int:
    check_output_folder(args.output, option="--output")
    log = None if args.quiet else (lambda line: print(line, file=sys.stderr))
    start = time.perf_counter()
    try:
        paths = run_paper(args.output, quick=args.quick, overwrite=args.overwrite, log=log)
    except ValueError as err:
        raise BadInput(str(err)) from err
    if not args.quiet:
        print(paths["tables.md"].read_text(encoding="utf-8"))
        print(f"written {args.output} ({time.perf_counter() - start:.1f} s)")
    return 0


def cmd_restitution(args: argparse.Namespace) -> int:
    check_output_folder(args.output, option="--output")
    for name in args.cases:
        if not Path(name).is_file():
            raise BadInput(f"no such case file: {name}")
    bad = [v for v in args.speeds if not v > 0.0]
    if bad:
        raise BadInput(f"--speeds must be > 0 m/s, got {bad[0]!r}")
    log = None if args.quiet else (lambda line: print(line, file=sys.stderr))
    try:
        paths = run_restitution(
            args.cases, args.speeds, args.output, overwrite=args.overwrite, pair=args.pair,
            log=log, figure_format=args.format,
        )  # fmt: skip
    except ValueError as err:  # CaseError included
        raise BadInput(str(err)) from err
    if not args.quiet:
        for p in paths.values():
            print(f"written {p}")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    path = Path(args.file)
    if not path.is_file():
        raise BadInput(f"no such file: {path}")
    check_output_folder(args.output, option="--output")
    grains = None
    if args.grains is not None:
        try:
            grains = [int(g) for g in args.grains.split(",") if g.strip()]
        except ValueError:
            raise BadInput(
                f"--grains must be grain numbers like 1,2,5, got {args.grains!r}"
            ) from None
    ds = open_archive(path, result=False)
    try:
        figures = plot.figures_for(ds, grains=grains)
        paths = plot.save_figures(
            figures, args.output, fmt=args.format, prefix=f"{path.stem}-", overwrite=args.overwrite
        )
    except ValueError as err:
        raise BadInput(f"{path}: {err}") from err
    if not args.quiet:
        for p in paths.values():
            print(f"written {p}")
    return 0


# ------------------------------------------------------------------ sweep
def cmd_sweep(args: argparse.Namespace) -> int:
    check_output_folder(args.output, option="--output")
    start = time.perf_counter()
    previous = signal.signal(signal.SIGTERM, _raise_on_sigterm)
    try:
        ds = sweep(
            args.sweep,
            args.output,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=False if args.quiet else None,
            overwrite=args.overwrite,
        )
    except ValueError as err:
        raise BadInput(str(err)) from err
    except KeyboardInterrupt:
        print(
            f"hertzode: sweep interrupted; every finished point is kept in {args.output}/points"
            " (summary.nc marks the rest missing): run the same command again to finish",
            file=sys.stderr,
        )
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    a = ds.attrs
    if not args.quiet:
        print(
            f"{a['n_points']} points: {a['n_ok']} ok, {a['n_failed']} failed, "
            f"{a['n_missing']} missing ({time.perf_counter() - start:.1f} s)"
        )
        status, message = ds["status"].values.ravel(), ds["message"].values.ravel()
        for m in message[status == FAILED]:
            print(f"failed: {m}")
        print(f"written {args.output}/summary.nc")
    return 1 if a["n_failed"] else 0


# ------------------------------------------------------------------ lammps
def cmd_lammps(args: argparse.Namespace) -> int:
    if args.lammps_command is None:
        raise BadInput("give a lammps command: export or import (hertzode lammps -h)")
    command = _lammps_export if args.lammps_command == "export" else _lammps_import
    try:
        return command(args)
    except (LammpsError, LammpsExportError) as err:
        raise BadInput(str(err)) from err


def _lammps_export(args: argparse.Namespace) -> int:
    check_output_folder(args.output, option="--output")
    case = load_case(args.case)
    deck = write_deck(
        case,
        args.output,
        dt=args.dt,
        lammps_version=args.lammps_version,
        every=args.every,
        overwrite=args.overwrite,
    )
    if not args.quiet:
        print(
            f"written {deck.input} ({deck.steps} steps of dt = {deck.dt:g} s, end "
            f"{deck.end_time:.9g} s from the {deck.end_source}; dump every {deck.every}"
            f" steps; LAMMPS {deck.version})\n"
            f"run it:  cd {deck.directory} && lmp -in {deck.input.name}\n"
            f"then:    hertzode lammps import {deck.directory} --output RUN.nc"
        )
    return 0


def _lammps_import(args: argparse.Namespace) -> int:
    deck = Path(args.directory)
    out = check_output(
        args.output,
        overwrite=args.overwrite,
        option="--output",
        inputs=(args.case, *(deck / name for name in DECK_FILES.values())),
    )
    case = load_case(args.case) if args.case else None
    ds = read_run(deck, case)
    write_archive(ds, out, overwrite=args.overwrite)
    if not args.quiet:
        print(result_summary(ds))
        print(
            f"LAMMPS           {ds.attrs['lammps_version']}; its forces agree with the "
            f"case's to {ds.attrs['lammps_force_check']:.1e} of the peak force"
        )
        print(f"written          {out}")
    return 0


#: subcommand name -> its function
# ------------------------------------------------------------------ benchmark
def cmd_benchmark(args: argparse.Namespace) -> int:
    if args.benchmark_command is None:
        raise BadInput("give a benchmark command: list, run or compare (hertzode benchmark -h)")
    try:
        if args.benchmark_command == "list":
            for b in BENCHMARKS.values():
                print(f"{b.name:28s} {b.case().title}")
            return 0
        if args.benchmark_command == "run":
            names = list(BENCHMARKS) if args.names == ["all"] else args.names
            if args.case is not None and len(names) != 1:
                raise BadInput("--case applies to one benchmark NAME")
            for name in names:
                get_benchmark(name)  # every name checked before anything runs
            failed = 0
            for name in names:
                rows, ds = run_benchmark(name, args.case)
                print(f"{name}: {ds.attrs['title']}\n{format_checks(rows)}\n")
                failed += sum(not r.passed for r in rows)
            if failed:
                print(f"{failed} check(s) outside their tolerance", file=sys.stderr)
            return 1 if failed else 0
        path = Path(args.run)
        if not path.is_file():
            raise BadInput(f"RUN.nc: {path} is not a file")
        run = open_archive(path)
        rows, ref = compare_benchmark(args.name, run, args.case)
        print(f"{args.name}: {path} ({run.attrs.get('method', 'unknown')}) beside the reference")
        print(format_checks(rows, ref))
        return 0
    except BenchmarkError as err:
        raise BadInput(str(err)) from err


COMMANDS = {
    "run": cmd_run,
    "verify": cmd_verify,
    "compare": cmd_compare,
    "paper": cmd_paper,
    "restitution": cmd_restitution,
    "lammps": cmd_lammps,
    "plot": cmd_plot,
    "sweep": cmd_sweep,
    "benchmark": cmd_benchmark,
}
