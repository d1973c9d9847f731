"""Command-line interface: wiring only, no physics.

Exit status: 0 on success, 2 on bad input (case file, options, an output that cannot or
must not be written: all checked before computing), 1 when a run fails or a file cannot be
written at the end (disk full; nothing is left half-written), 130 when interrupted.
Messages go to stderr; summaries to stdout.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from .. import __version__

EXAMPLES = textwrap.dedent(
    """\
    examples:
      hertzode run cases/paper/mono-steel.toml --output mono.nc
      hertzode run cases/paper/light-impurity.toml --output light.nc --rtol 1e-13
      hertzode run cases/paper/mono-rigid.toml --output rigid.nc --end 2e-4 --overwrite
      hertzode run cases/paper/mono-steel.toml --output mono-verlet.nc --method verlet --dt 1e-8
      hertzode run cases/paper/mono-steel.toml --output mono.nc --error-estimate
      hertzode compare cases/paper/mono-steel.toml --dt 4e-8 --dt 2e-8 --dt 1e-8 --output conv.nc
      hertzode compare cases/paper/mono-steel.toml --against mono-verlet.nc
      hertzode run --from-archive mono.nc --output mono-again.nc
      hertzode verify mono.nc
      hertzode plot mono.nc --output figures
    """
)


LAMMPS_EXAMPLES = textwrap.dedent(
    """\
    examples:
      hertzode lammps export cases/paper/mono-steel.toml --output mono-lammps --dt 1e-8
      (cd mono-lammps && lmp -in in.hertzode)
      hertzode lammps import mono-lammps --output mono-lammps.nc
      hertzode compare cases/paper/mono-steel.toml --against mono-lammps.nc
    """
)


class _BadInput(Exception):
    pass


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="hertzode",
        description=(
            "High-accuracy reference solutions for a chain of Hertzian spheres colliding "
            "with a static wall (CVODE with located contact events)."
        ),
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"hertzode {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    run = sub.add_parser(
        "run",
        help="integrate a case file and write the result as netCDF",
        description="Integrate a case with the CVODE reference integrator.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    run.add_argument("case", nargs="?", help="case file (TOML), e.g. cases/paper/mono-steel.toml")
    run.add_argument(
        "--from-archive",
        metavar="FILE.nc",
        help="re-run the case recorded in an archive, as recorded (with --method: the "
        "reference by default)",
    )
    run.add_argument("-o", "--output", required=True, help="netCDF file to write")
    run.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing output (if interrupted, the old file is kept and the run so "
        "far goes to NAME.partial.EXT, or NAME.partial-2.EXT ... if that is taken)",
    )
    run.add_argument("--rtol", type=float, help="relative tolerance (overrides the case)")
    run.add_argument(
        "--backend",
        choices=("auto", "sksundae", "direct", "clusters"),
        help="how CVODE is called: scikit-sundae (Newton only), or ctypes with a compiled "
        "right-hand side and step loop (fixed-point iteration by default; bit-identical to "
        "scikit-sundae with nonlinear_solver = 'newton'); clusters: the direct backend's "
        "CVODE, one per cluster of grains in contact (faster on long chains that break "
        "up; no gravity, no event states); default auto = direct when available",
    )
    run.add_argument("--end", type=float, help="end time in s (overrides the case)")
    run.add_argument("-q", "--quiet", action="store_true", help="no progress, no summary")
    run.add_argument(
        "--method",
        choices=("reference", "verlet"),
        default="reference",
        help="integrator: the CVODE reference (default) or the paper's velocity Verlet",
    )
    run.add_argument("--dt", type=float, help="Verlet step in s (default 1e-8, the paper's)")
    run.add_argument(
        "--error-estimate",
        action="store_true",
        help="also run the reference at rtol*10 and rtol*100 and store error estimates "
        "(final_velocity_error, wall_force_error, event_time_error)",
    )
    cmp_ = sub.add_parser(
        "compare",
        help="measure Verlet (or any result) against the reference",
        description=(
            "Solve a case with the reference and measure another trajectory against it: "
            "Verlet at each --dt (with the observed order of convergence), or a result "
            "file given with --against."
        ),
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    cmp_.add_argument("case", help="case file (TOML)")
    cmp_.add_argument(
        "--dt", type=float, action="append", help="a Verlet step in s; repeat for a sweep"
    )
    cmp_.add_argument("--against", help="a result file (netCDF, hertzode layout) to measure")
    cmp_.add_argument("--reference", help="a reference result file to use instead of solving")
    cmp_.add_argument("-o", "--output", help="netCDF file for the report")
    cmp_.add_argument("--overwrite", action="store_true", help="replace an existing output")
    cmp_.add_argument("-q", "--quiet", action="store_true", help="no table")
    ver = sub.add_parser(
        "verify",
        help="check an archive's checksums and re-run its case",
        description=(
            "Check every variable's checksum, then re-run the embedded case and compare it "
            "with the stored data within the stored error estimates. Exit status 0 if "
            "everything agrees, 1 if not, 2 if the file cannot be read."
        ),
        epilog="examples:\n  hertzode verify mono.nc\n  hertzode verify --no-rerun mono.nc\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ver.add_argument("file", help="a netCDF file written by hertzode")
    ver.add_argument("--no-rerun", action="store_true", help="check the checksums only")
    pap = sub.add_parser(
        "paper",
        help="regenerate the study of Ma et al. (2017): netCDF tables and markdown",
        description=(
            "Regenerate the paper's study with the reference integrator: F_A against N, "
            "n_max simulated and from Eq. (7), light and heavy impurities, tau_0."
        ),
        epilog="examples:\n  hertzode paper --output paper-out\n  hertzode paper -o ci --quick\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    pap.add_argument("-o", "--output", required=True, help="folder to write (created)")
    pap.add_argument("--quick", action="store_true", help="reduced grid (CI, a few seconds)")
    pap.add_argument("--overwrite", action="store_true", help="replace existing files")
    pap.add_argument("-q", "--quiet", action="store_true", help="no progress, no tables")
    plo = sub.add_parser(
        "plot",
        help="draw the figures of a result, a comparison report or a paper table",
        description=(
            "Draw figures from a netCDF file written by hertzode: for a run the wall force "
            "with its maxima, a space-time map of the contact forces and grain velocities; "
            "for a convergence report the errors against dt; for first_maximum.nc of "
            "`hertzode paper` F_A against N with n_max. Files are DIR/STEM-NAME.FORMAT."
        ),
        epilog=(
            "examples:\n  hertzode plot mono.nc --output figures\n"
            "  hertzode plot conv.nc -o figures --format svg\n"
            "  hertzode plot light.nc -o figures --grains 1,5,20\n"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    plo.add_argument("file", help="a netCDF file written by hertzode (run, compare, paper)")
    plo.add_argument("-o", "--output", required=True, help="folder for the figures (created)")
    plo.add_argument("--format", choices=("png", "svg"), default="png", help="default png")
    plo.add_argument("--grains", help="grains of the velocity figure, e.g. 1,2,5 (1 = wall)")
    plo.add_argument("--overwrite", action="store_true", help="replace existing figures")
    plo.add_argument("-q", "--quiet", action="store_true", help="do not list the files")
    swp = sub.add_parser(
        "sweep",
        help="run a parameter sweep of a case on Dask (local cores or a cluster)",
        description=(
            "Run every point of a sweep file (a base case and axes of case keys) as one "
            "task on a dask.distributed cluster: a local cluster of --workers processes "
            "(default: the machine's cores), or the cluster of --scheduler. Each point is "
            "archived under DIR/points/ as soon as it finishes; DIR/summary.nc holds F_A, "
            "F_B, their times, the wall leave time, final velocities, energy error, run "
            "time and status of every point. Re-running runs only failed and missing "
            "points. Exit status 0 if every point ran, 1 if any failed, 2 on bad input."
        ),
        epilog=(
            "examples:\n"
            "  hertzode sweep cases/sweeps/first-maximum.toml --output first-maximum\n"
            "  hertzode sweep cases/sweeps/first-maximum.toml -o fm --workers 4\n"
            "  hertzode sweep cases/sweeps/first-maximum.toml -o fm --scheduler tcp://host:8786\n"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    swp.add_argument("sweep", help="sweep file (TOML), e.g. cases/sweeps/first-maximum.toml")
    swp.add_argument("-o", "--output", required=True, help="folder to write (created)")
    swp_where = swp.add_mutually_exclusive_group()
    swp_where.add_argument("--workers", type=int, help="local worker processes (default: cores)")
    swp_where.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler")
    swp.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the summary of another sweep in the output folder",
    )
    swp.add_argument("-q", "--quiet", action="store_true", help="no progress, no summary")
    _add_lammps_parser(sub)
    return p


def _summary(ds) -> str:
    kinds = ds["event_kind"].values
    lines = [
        f"title            {ds.attrs['title']}",
        f"grains           N = {ds.attrs['n_grains']}",
        f"wall             k0 = {ds.attrs['k0']:.6g} N/m^1.5, k0/kg = {ds.attrs['k0_over_kg']:.6g}",
        f"end time         {ds.attrs['end_time']:.12g} s "
        f"({'collision over' if ds.attrs['collision_ended'] else 'end time reached'})",
        f"events           {kinds.size} ({int((kinds == 1).sum())} close, "
        f"{int((kinds == 2).sum())} open, {int((kinds == 3).sum())} force maxima)",
        f"largest F_wall   {ds.attrs['largest_wall_force']:.12g} N at "
        f"{ds.attrs['largest_wall_force_time']:.12g} s",
        f"energy error     {ds.attrs['energy_error']:.3e} (relative)",
        f"solve time       {ds.attrs['solve_seconds']:.3f} s, "
        f"{ds.attrs.get('count_steps', '?')} steps"
        + (
            f", {ds.attrs['count_rhs_calls']} rhs calls"
            if "count_rhs_calls" in ds.attrs
            else f" of dt = {ds.attrs.get('dt', float('nan')):.6g} s"
        ),
    ]
    return "\n".join(lines)


def _load(args: argparse.Namespace):
    """The case to run, and the provenance attributes of a re-run from an archive
    (``derived_from``: its file name, ``derived_from_input_sha256``; empty for a case
    file)."""
    from ..io.archive import open_archive
    from ..io.cases import load_case
    from ..studies.audit import case_from_archive

    if (args.case is None) == (args.from_archive is None):
        raise _BadInput("give a case file or --from-archive FILE.nc (one of the two)")
    if args.case is not None:
        return load_case(args.case), {}
    try:
        # the case exactly as recorded (its case_json and input_sha256 stay the same);
        # settings it left to hertzode ("auto") are resolved again where it runs
        source = open_archive(args.from_archive)
        case = case_from_archive(source)
    except ValueError as err:
        raise _BadInput(f"{args.from_archive}: {err}") from err
    derived = {
        "derived_from": Path(args.from_archive).name,
        "derived_from_input_sha256": str(source.attrs.get("input_sha256", "unknown")),
    }
    return case, derived


def _cmd_run(args: argparse.Namespace) -> int:
    import signal

    from ..api import run_to_archive
    from ..integrate.run import RunInterrupted
    from ..io.archive import check_output, partial_path
    from ..io.progress import Progress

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
        if getattr(args, "backend", None) is not None:
            case = case.replace(reference=replace(case.reference, backend=args.backend))
        if args.end is not None:
            case = case.replace(end_time=args.end)
    except ValueError as err:
        raise _BadInput(str(err)) from err
    method = getattr(args, "method", "reference")
    dt = getattr(args, "dt", None)
    estimate = getattr(args, "error_estimate", False)
    if dt is not None and method != "verlet":
        raise _BadInput("--dt applies to --method verlet only")
    for flag, value in (("--rtol", args.rtol), ("--backend", getattr(args, "backend", None))):
        if value is not None and method != "reference":
            raise _BadInput(f"{flag} applies to --method reference only (Verlet has a fixed step)")
    if dt is not None and not (np.isfinite(dt) and dt > 0):
        raise _BadInput(f"`dt` must be finite and > 0, got {dt!r}")
    if method == "verlet":
        _check_verlet_steps(case, [dt], given=dt is not None)
    if estimate and method != "reference":
        raise _BadInput("--error-estimate applies to --method reference only")
    if out.exists() and method == "reference" and not estimate:
        # where an interrupted run would go (a free name: this checks its folder)
        check_output(partial_path(out), overwrite=True, option="--output (its partial file)")
    progress = Progress(enabled=False if args.quiet else None)

    def on_term(signum, frame):
        raise KeyboardInterrupt

    before = _identity(out)
    previous = signal.signal(signal.SIGTERM, on_term)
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
        print(_summary(ds))
        if estimate:
            print(
                "error estimate   final velocity "
                f"{ds.attrs['largest_final_velocity_error_estimate']:.3e} v0 (largest), "
                f"event times {np.nanmax(ds['event_time_error'].values, initial=0.0):.3e} s"
            )
        print(f"written          {out}")
    return 0


def _check_verlet_steps(case, dts, *, given: bool = True) -> None:
    """Every Verlet step against the case's collision time scale, before any solve."""
    from ..integrate.verlet import DEFAULT_DT, check_dt
    from ..model.system import build_system

    system = build_system(case)
    for dt in dts:
        try:
            check_dt(DEFAULT_DT if dt is None else dt, system)
        except ValueError as err:
            where = f"--dt {dt!r}" if given else f"the default --dt ({DEFAULT_DT!r} s)"
            raise _BadInput(f"{where}: {err}") from err


def _identity(path: Path) -> tuple | None:
    """What tells a file from its replacement: device, inode, size, modification time."""
    import os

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
    from ..io.archive import write_archive
    from ..studies.verify import error_estimate

    try:
        ds = error_estimate(case, (10.0, 100.0))
    except ValueError as err:
        raise _BadInput(str(err)) from err
    ds.attrs.update(attrs)
    write_archive(ds, out, overwrite=overwrite)
    return ds


def _write_report(report, path, overwrite: bool) -> None:
    """Write a comparison report as netCDF, atomically (temporary file, then rename)."""
    from ..io.archive import global_attributes, write_netcdf

    out = report.copy()
    out.attrs = global_attributes({**report.attrs, "method": "compare"})
    write_netcdf(out, path, overwrite=overwrite)


def _report_table(report) -> str:
    """The errors of a comparison or convergence report, one line each."""
    from ..studies.verify import ERROR_METRICS

    names = list(ERROR_METRICS)
    short = [n.removeprefix("largest_") for n in names]
    if "dt" in report.dims:
        lines = [f"{'dt [s]':>10} " + " ".join(f"{n:>33}" for n in short)]
        for i, dt in enumerate(report["dt"].values):
            row = " ".join(f"{float(report[n].values[i]):33.3e}" for n in names)
            lines.append(f"{dt:10.3e} {row}")
        lines.append(
            f"{'order':>10} " + " ".join(f"{float(report[ERROR_METRICS[n]]):33.3f}" for n in names)
        )
        lines.append(
            f"Richardson (order {report.attrs['richardson_order']:g}) final velocity: error "
            f"{float(report['richardson_final_velocity_error']):.3e} v0; estimated error of "
            f"the smallest step {float(report['richardson_error_estimate']):.3e} v0"
        )
        lines.append("errors: velocity / v0, force / peak wall force, time / T")
        return "\n".join(lines)
    return "\n".join(f"{n:<34} {float(report[m]):.3e}" for n, m in zip(short, names, strict=True))


def _cmd_compare(args: argparse.Namespace) -> int:
    from ..api import solve_reference
    from ..io.archive import check_output, open_archive
    from ..io.cases import load_case
    from ..studies.verify import check_reference, compare, convergence

    if (args.dt is None) == (args.against is None):
        raise _BadInput("give either --dt (two or more) or --against RESULT.nc")
    if args.dt is not None and len(args.dt) < 2:
        raise _BadInput(
            "`--dt` must be given at least twice (a convergence study needs two or more "
            f"steps), got it once: --dt {args.dt[0]:g}"
        )
    if args.dt is not None and len(set(args.dt)) != len(args.dt):
        raise _BadInput(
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
    try:
        ref = open_archive(args.reference) if args.reference else None
        if args.against is not None:
            other = open_archive(args.against)
            if ref is None:
                ref = solve_reference(case)
            else:
                check_reference(ref, case)  # (convergence checks its own)
            report = compare(ref, other)
        else:
            report = convergence(case, args.dt, reference=ref)
    except ValueError as err:
        raise _BadInput(str(err)) from err
    if args.output:
        _write_report(report, args.output, args.overwrite)
    if not args.quiet:
        print(_report_table(report))
        if args.output:
            print(f"written {args.output}")
    return 0


def _cmd_verify(args: argparse.Namespace) -> int:
    from ..studies.audit import audit_archive

    report = audit_archive(args.file, rerun=not args.no_rerun)
    print(report)
    return 0 if report.ok else 1


def _cmd_paper(args: argparse.Namespace) -> int:
    import time

    from ..io.archive import check_output_folder
    from ..studies.paper import run_paper

    check_output_folder(args.output, option="--output")
    log = None if args.quiet else (lambda line: print(line, file=sys.stderr))
    start = time.perf_counter()
    try:
        paths = run_paper(args.output, quick=args.quick, overwrite=args.overwrite, log=log)
    except ValueError as err:
        raise _BadInput(str(err)) from err
    if not args.quiet:
        print(paths["tables.md"].read_text(encoding="utf-8"))
        print(f"written {args.output} ({time.perf_counter() - start:.1f} s)")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from pathlib import Path

    import xarray as xr

    from ..io.archive import check_output_folder

    path = Path(args.file)
    if not path.is_file():
        raise _BadInput(f"no such file: {path}")
    check_output_folder(args.output, option="--output")
    grains = None
    if args.grains is not None:
        try:
            grains = [int(g) for g in args.grains.split(",") if g.strip()]
        except ValueError:
            raise _BadInput(
                f"--grains must be grain numbers like 1,2,5, got {args.grains!r}"
            ) from None
    try:
        from ..studies import plot
    except ImportError as err:  # pragma: no cover - matplotlib is an optional extra
        raise _BadInput(f'{err}; install it with pip install "hertzode[plot]"') from err
    try:
        with xr.open_dataset(
            path, engine="netcdf4", decode_times=False, decode_timedelta=False
        ) as ds:
            ds = ds.load()
    except (OSError, ValueError) as err:
        raise _BadInput(f"{path} is not a readable netCDF file: {err}") from err
    try:
        figures = plot.figures_for(ds, grains=grains)
        paths = plot.save_figures(
            figures, args.output, fmt=args.format, prefix=f"{path.stem}-", overwrite=args.overwrite
        )
    except ValueError as err:
        raise _BadInput(f"{path}: {err}") from err
    if not args.quiet:
        for p in paths.values():
            print(f"written {p}")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    import signal
    import time

    from ..io.archive import check_output_folder

    try:
        from ..studies.sweep import FAILED, sweep
    except ImportError as err:  # pragma: no cover - dask is an optional extra
        raise _BadInput(f'{err}; install it with pip install "hertzode[sweep]"') from err

    def on_term(signum, frame):
        raise KeyboardInterrupt

    check_output_folder(args.output, option="--output")
    start = time.perf_counter()
    previous = signal.signal(signal.SIGTERM, on_term)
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
        raise _BadInput(str(err)) from err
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


def _add_lammps_parser(sub) -> None:
    """The ``lammps`` command group: ``export`` a deck, ``import`` LAMMPS's output."""
    lam = sub.add_parser(
        "lammps",
        help="check LAMMPS against the reference: export an input deck, import its output",
        description=(
            "Write a LAMMPS input deck that integrates a case's physics exactly (velocity "
            "Verlet, Hertz contacts of the case's stiffnesses, no damping, no friction), "
            "or read what LAMMPS wrote into a result file for `hertzode compare --against`."
        ),
        epilog=LAMMPS_EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    lsub = lam.add_subparsers(dest="lammps_command", metavar="COMMAND")
    exp = lsub.add_parser(
        "export",
        help="write a LAMMPS input deck for a case",
        description=(
            "Write DIR/in.hertzode, DIR/chain.data and DIR/hertzode-lammps.json. Run LAMMPS "
            "there (cd DIR && lmp -in in.hertzode), then `hertzode lammps import DIR`. "
            "Without [time] end the run lasts past the collision's end (found with "
            "hertzode's Verlet at the same dt)."
        ),
        epilog=LAMMPS_EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    exp.add_argument("case", help="case file (TOML), e.g. cases/paper/mono-steel.toml")
    exp.add_argument("-o", "--output", required=True, metavar="DIR", help="folder to write")
    exp.add_argument("--dt", type=float, default=1e-8, help="step in s (default 1e-8)")
    exp.add_argument(
        "--lammps-version",
        metavar="VERSION",
        help="LAMMPS to target, e.g. '29 Sep 2021' (default: that of lmp on PATH)",
    )
    exp.add_argument("--every", type=int, help="dump every N steps (default 1, more for long runs)")
    exp.add_argument("--overwrite", action="store_true", help="replace an existing deck")
    exp.add_argument("-q", "--quiet", action="store_true", help="no summary")
    imp = lsub.add_parser(
        "import",
        help="read a LAMMPS run of an exported deck into a result file",
        description=(
            "Read DIR/dump.hertzode, DIR/final.dump and DIR/log.lammps into the standard "
            "result layout (method lammps, the LAMMPS version recorded), with contact "
            "events located between the dumped samples."
        ),
        epilog=LAMMPS_EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    imp.add_argument("directory", metavar="DIR", help="the deck's folder, after LAMMPS ran")
    imp.add_argument("--case", help="the case file (default: the case recorded in the deck)")
    imp.add_argument("-o", "--output", required=True, help="netCDF file to write")
    imp.add_argument("--overwrite", action="store_true", help="replace an existing output")
    imp.add_argument("-q", "--quiet", action="store_true", help="no summary")


def _cmd_lammps(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..io.archive import check_output, check_output_folder
    from ..io.cases import load_case
    from ..io.lammps import DECK_FILES, LammpsError, LammpsExportError, read_run, write_deck

    if args.lammps_command is None:
        raise _BadInput("give a lammps command: export or import (hertzode lammps -h)")
    try:
        if args.lammps_command == "export":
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
        from ..io.archive import write_archive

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
    except (LammpsError, LammpsExportError) as err:
        raise _BadInput(str(err)) from err
    if not args.quiet:
        print(_summary(ds))
        print(
            f"LAMMPS           {ds.attrs['lammps_version']}; its forces agree with the "
            f"case's to {ds.attrs['lammps_force_check']:.1e} of the peak force"
        )
        print(f"written          {out}")
    return 0


def _show_case_warnings() -> None:
    """Print warnings about the case (HertzValidityWarning) as one line each on stderr,
    ``hertzode: warning: ...``, once, whatever filter is in force: they are messages to
    the user, not source locations.  Other warnings keep Python's display."""
    import warnings

    from ..model.params import HertzValidityWarning

    show_other = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, HertzValidityWarning):
            print(f"hertzode: warning: {message}", file=sys.stderr)
        else:
            show_other(message, category, filename, lineno, file, line)

    warnings.simplefilter("default", HertzValidityWarning)
    warnings.showwarning = show


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hertzode`` console script."""
    from ..integrate.reference import ReferenceSolverError
    from ..integrate.verlet import VerletError
    from ..io.archive import ArchiveError, ArchiveWriteError
    from ..io.cases import CaseError

    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    np.seterr(all="ignore")
    _show_case_warnings()
    try:
        return {
            "run": _cmd_run,
            "verify": _cmd_verify,
            "compare": _cmd_compare,
            "paper": _cmd_paper,
            "lammps": _cmd_lammps,
            "plot": _cmd_plot,
            "sweep": _cmd_sweep,
        }[args.command](args)
    except ArchiveWriteError as err:  # checked before computing, failed at the end
        print(f"hertzode: error: {err}", file=sys.stderr)
        return 1
    except (CaseError, ArchiveError, _BadInput) as err:
        print(f"hertzode: error: {err}", file=sys.stderr)
        return 2
    except (ReferenceSolverError, VerletError) as err:
        print(f"hertzode: the run failed: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("hertzode: interrupted", file=sys.stderr)
        return 130
    except OSError as err:  # e.g. a folder that could not be created after the checks
        print(f"hertzode: error: {err}", file=sys.stderr)
        return 1
