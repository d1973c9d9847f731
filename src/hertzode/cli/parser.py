"""The argument parser of ``hertzode``: subcommands, their options, ``--help`` with examples.

Standard library only (and the version string of the already imported package), so that
``hertzode --help`` and ``hertzode COMMAND --help`` answer without loading numba,
scikit-sundae or xarray.
"""

from __future__ import annotations

import argparse
import textwrap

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

_RAW = argparse.RawDescriptionHelpFormatter


def output_options(
    output: str,
    *,
    required: bool = True,
    metavar: str | None = None,
    overwrite: str = "replace an existing output",
    quiet: str = "no summary",
) -> argparse.ArgumentParser:
    """The parent parser of every subcommand that writes: ``-o/--output``, ``--overwrite``
    and ``-q/--quiet``, under "output options" in its help.

    The options and their destinations are the same everywhere; what differs is only
    what the help says they write or silence (``output``, ``overwrite``, ``quiet``),
    whether ``--output`` is ``required`` (``compare`` writes a file only if asked) and
    its ``metavar``.
    """
    parent = argparse.ArgumentParser(add_help=False)
    group = parent.add_argument_group("output options")
    group.add_argument("-o", "--output", required=required, metavar=metavar, help=output)
    group.add_argument("--overwrite", action="store_true", help=overwrite)
    group.add_argument("-q", "--quiet", action="store_true", help=quiet)
    return parent


def _command(
    sub, name: str, *, writes: argparse.ArgumentParser | None = None, **kwargs
) -> argparse.ArgumentParser:
    """Subcommand ``name`` of the subparsers ``sub``, its help laid out as written
    (examples keep their lines); ``writes``: its :func:`output_options`, if it writes.
    ``kwargs`` go to ``add_parser`` (``help``, ``description``, ``epilog``)."""
    parents = [writes] if writes is not None else []
    return sub.add_parser(name, formatter_class=_RAW, parents=parents, **kwargs)


def build_parser() -> argparse.ArgumentParser:
    """The ``hertzode`` parser; the subcommand's name is in ``command``."""
    p = argparse.ArgumentParser(
        prog="hertzode",
        description=(
            "High-accuracy reference solutions for a chain of Hertzian spheres colliding "
            "with a static wall (CVODE with located contact events)."
        ),
        epilog=EXAMPLES,
        formatter_class=_RAW,
    )
    p.add_argument("--version", action="version", version=f"hertzode {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    _add_run(sub)
    _add_compare(sub)
    _add_verify(sub)
    _add_paper(sub)
    _add_restitution(sub)
    _add_plot(sub)
    _add_sweep(sub)
    _add_lammps(sub)
    _add_benchmark(sub)
    return p


def _add_run(sub) -> None:
    run = _command(
        sub,
        "run",
        help="integrate a case file and write the result as netCDF",
        description="Integrate a case with the CVODE reference integrator.",
        epilog=EXAMPLES,
        writes=output_options(
            "netCDF file to write",
            overwrite="replace an existing output (if interrupted, the old file is kept "
            "and the run so far goes to NAME.partial.EXT, or NAME.partial-2.EXT ... if "
            "that is taken)",
            quiet="no progress, no summary",
        ),
    )
    run.add_argument("case", nargs="?", help="case file (TOML), e.g. cases/paper/mono-steel.toml")
    run.add_argument(
        "--from-archive",
        metavar="FILE.nc",
        help="re-run the case recorded in an archive, as recorded (with --method: the "
        "reference by default)",
    )
    run.add_argument("--rtol", type=float, help="relative tolerance (overrides the case)")
    run.add_argument(
        "--backend",
        choices=("auto", "sksundae", "direct", "clusters"),
        help="how CVODE is called: scikit-sundae (Newton only), or ctypes with a compiled "
        "right-hand side and step loop (fixed-point iteration by default; bit-identical to "
        "scikit-sundae with nonlinear_solver = 'newton'); clusters: the direct backend's "
        "CVODE, one per cluster of grains in contact (faster on long chains that break "
        "up; every case the direct backend takes); default auto: clusters on long chains, "
        "direct on shorter ones (the summary says which and why)",
    )
    run.add_argument("--end", type=float, help="end time in s (overrides the case)")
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


def _add_compare(sub) -> None:
    cmp_ = _command(
        sub,
        "compare",
        help="measure Verlet (or any result) against the reference",
        description=(
            "Solve a case with the reference and measure another trajectory against it: "
            "Verlet at each --dt (with the observed order of convergence), or a result "
            "file given with --against."
        ),
        epilog=EXAMPLES,
        writes=output_options("netCDF file for the report", required=False, quiet="no table"),
    )
    cmp_.add_argument("case", help="case file (TOML)")
    cmp_.add_argument(
        "--dt", type=float, action="append", help="a Verlet step in s; repeat for a sweep"
    )
    cmp_.add_argument("--against", help="a result file (netCDF, hertzode layout) to measure")
    cmp_.add_argument("--reference", help="a reference result file to use instead of solving")


def _add_verify(sub) -> None:
    ver = _command(
        sub,
        "verify",
        help="check an archive's checksums and re-run its case",
        description=(
            "Check every variable's checksum, then re-run the embedded case and compare it "
            "with the stored data within the stored error estimates. Exit status 0 if "
            "everything agrees, 1 if not, 2 if the file cannot be read."
        ),
        epilog="examples:\n  hertzode verify mono.nc\n  hertzode verify --no-rerun mono.nc\n",
    )
    ver.add_argument("file", help="a netCDF file written by hertzode")
    ver.add_argument("--no-rerun", action="store_true", help="check the checksums only")


def _add_paper(sub) -> None:
    pap = _command(
        sub,
        "paper",
        help="regenerate the study of Ma et al. (2017): netCDF tables and markdown",
        description=(
            "Regenerate the paper's study with the reference integrator: F_A against N, "
            "n_max simulated and from Eq. (7), light and heavy impurities, tau_0."
        ),
        epilog="examples:\n  hertzode paper --output paper-out\n  hertzode paper -o ci --quick\n",
        writes=output_options(
            "folder to write (created)",
            overwrite="replace existing files",
            quiet="no progress, no tables",
        ),
    )
    pap.add_argument("--quick", action="store_true", help="reduced grid (CI, a few seconds)")


def _add_restitution(sub) -> None:
    res = _command(
        sub,
        "restitution",
        help="e(v) of a damped contact: grain 1 of each case alone on its wall",
        description=(
            "For each case file and impact speed, grain 1 alone hits the case's wall with "
            "the case's [damping]; writes restitution.nc (e, its weak-damping form, the "
            "contact time, the largest force, the energy dissipated) and a figure."
        ),
        epilog=(
            "examples:\n  hertzode restitution cases/damped/*.toml --speeds 0.01 0.1 1 "
            "--output restitution\n"
            "  hertzode restitution cases/damped/viscoelastic.toml --speeds 0.001 0.01 0.1 "
            "-o ve --format svg\n"
        ),
        writes=output_options(
            "folder to write (created)", overwrite="replace existing files", quiet="no table"
        ),
    )
    res.add_argument("cases", nargs="+", help="case files (TOML) with a [damping] table")
    res.add_argument(
        "--speeds", type=float, nargs="+", required=True, help="impact speeds, m/s, > 0"
    )
    res.add_argument(
        "--pair", action="store_true",
        help="the binary collision of grains 1 and 2 (relative speed) instead of the wall",
    )  # fmt: skip
    res.add_argument("--format", choices=("png", "svg"), default="png", help="default png")


def _add_plot(sub) -> None:
    plo = _command(
        sub,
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
        writes=output_options(
            "folder for the figures (created)",
            overwrite="replace existing figures",
            quiet="do not list the files",
        ),
    )
    plo.add_argument("file", help="a netCDF file written by hertzode (run, compare, paper)")
    plo.add_argument("--format", choices=("png", "svg"), default="png", help="default png")
    plo.add_argument("--grains", help="grains of the velocity figure, e.g. 1,2,5 (1 = wall)")


def _add_sweep(sub) -> None:
    swp = _command(
        sub,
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
        writes=output_options(
            "folder to write (created)",
            overwrite="replace the summary of another sweep in the output folder",
            quiet="no progress, no summary",
        ),
    )
    swp.add_argument("sweep", help="sweep file (TOML), e.g. cases/sweeps/first-maximum.toml")
    where = swp.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local worker processes (default: cores)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler")


def _add_lammps(sub) -> None:
    """The ``lammps`` command group: ``export`` a deck, ``import`` LAMMPS's output; the
    group's subcommand is in ``lammps_command``."""
    lam = _command(
        sub,
        "lammps",
        help="check LAMMPS against the reference: export an input deck, import its output",
        description=(
            "Write a LAMMPS input deck that integrates a case's physics exactly (velocity "
            "Verlet, Hertz contacts of the case's stiffnesses and damping, no friction), "
            "or read what LAMMPS wrote into a result file for `hertzode compare --against`."
        ),
        epilog=LAMMPS_EXAMPLES,
    )
    lsub = lam.add_subparsers(dest="lammps_command", metavar="COMMAND")
    exp = _command(
        lsub,
        "export",
        help="write a LAMMPS input deck for a case",
        description=(
            "Write DIR/in.hertzode, DIR/chain.data and DIR/hertzode-lammps.json. Run LAMMPS "
            "there (cd DIR && lmp -in in.hertzode), then `hertzode lammps import DIR`. "
            "Without [time] end the run lasts past the collision's end (found with "
            "hertzode's Verlet at the same dt)."
        ),
        epilog=LAMMPS_EXAMPLES,
        writes=output_options(
            "folder to write", metavar="DIR", overwrite="replace an existing deck"
        ),
    )
    exp.add_argument("case", help="case file (TOML), e.g. cases/paper/mono-steel.toml")
    exp.add_argument("--dt", type=float, default=1e-8, help="step in s (default 1e-8)")
    exp.add_argument(
        "--lammps-version",
        metavar="VERSION",
        help="LAMMPS to target, e.g. '29 Sep 2021' (default: that of lmp on PATH)",
    )
    exp.add_argument("--every", type=int, help="dump every N steps (default 1, more for long runs)")
    imp = _command(
        lsub,
        "import",
        help="read a LAMMPS run of an exported deck into a result file",
        description=(
            "Read DIR/dump.hertzode, DIR/final.dump and DIR/log.lammps into the standard "
            "result layout (method lammps, the LAMMPS version recorded), with contact "
            "events located between the dumped samples."
        ),
        epilog=LAMMPS_EXAMPLES,
        writes=output_options("netCDF file to write"),
    )
    imp.add_argument("directory", metavar="DIR", help="the deck's folder, after LAMMPS ran")
    imp.add_argument("--case", help="the case file (default: the case recorded in the deck)")


BENCHMARK_EXAMPLES = textwrap.dedent(
    """\
    examples:
      hertzode benchmark list
      hertzode benchmark run chung-ooi-1-glass
      hertzode benchmark run all
      hertzode benchmark run chung-ooi-2-aluminium --case my-aluminium.toml
      hertzode lammps export cases/benchmarks/chung-ooi-1-glass.toml --output glass-lammps
      (cd glass-lammps && lmp -in in.hertzode)
      hertzode lammps import glass-lammps --output glass-lammps.nc
      hertzode benchmark compare chung-ooi-1-glass glass-lammps.nc

    exit status: 0 every check within its tolerance, 1 a check outside it, 2 bad input
    """
)


def _add_benchmark(sub) -> None:
    """The ``benchmark`` command group: ``list``, ``run``, ``compare``; the group's
    subcommand is in ``benchmark_command``."""
    ben = _command(
        sub,
        "benchmark",
        help="the published DEM impact tests (Chung & Ooi, MFIX) with their exact answers",
        description=(
            "Built-in cases of the normal-impact tests DEM codes are verified with, each "
            "with the answer its test publishes or theory gives: Chung & Ooi (2011) tests "
            "1-3 and MFIX's DEM01 and DEM02. Their case files are in cases/benchmarks/."
        ),
        epilog=BENCHMARK_EXAMPLES,
    )
    bsub = ben.add_subparsers(dest="benchmark_command", metavar="COMMAND")
    _command(
        bsub,
        "list",
        help="list the benchmarks",
        description="Each benchmark's name, title and source.",
        epilog=BENCHMARK_EXAMPLES,
    )
    run = _command(
        bsub,
        "run",
        help="solve benchmarks with the reference and check their answers",
        description=(
            "Solve each benchmark's case with the reference and print, for each "
            "quantity, hertzode's value, the expected one and their difference."
        ),
        epilog=BENCHMARK_EXAMPLES,
    )
    run.add_argument("names", nargs="+", metavar="NAME", help="benchmark names, or all")
    run.add_argument("--case", help="an edited copy of the benchmark's case file (one NAME)")
    cmp_ = _command(
        bsub,
        "compare",
        help="check another code's run of a benchmark (e.g. a LAMMPS import)",
        description=(
            "Read RUN.nc (a result in hertzode's layout: hertzode lammps import, "
            "hertzode run --method verlet) and print its values of the benchmark's "
            "quantities beside the reference's and the expected ones."
        ),
        epilog=BENCHMARK_EXAMPLES,
    )
    cmp_.add_argument("name", metavar="NAME", help="the benchmark")
    cmp_.add_argument("run", metavar="RUN.nc", help="the run to check")
    cmp_.add_argument("--case", help="the edited case file the run was made from")
