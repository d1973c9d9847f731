"""Command-line interface: wiring only, no physics.

Exit status: 0 on success, 2 on bad input (case file, options, existing output),
1 when a run fails.  Messages go to stderr; summaries to stdout.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from . import __version__

EXAMPLES = textwrap.dedent(
    """\
    examples:
      hertzode run cases/paper/mono-steel.toml --output mono.nc
      hertzode run cases/paper/light-impurity.toml --output light.nc --rtol 1e-13
      hertzode run cases/paper/mono-rigid.toml --output rigid.nc --end 2e-4 --overwrite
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
    run.add_argument("case", help="case file (TOML), e.g. cases/paper/mono-steel.toml")
    run.add_argument("-o", "--output", required=True, help="netCDF file to write")
    run.add_argument("--overwrite", action="store_true", help="replace an existing output")
    run.add_argument("--rtol", type=float, help="relative tolerance (overrides the case)")
    run.add_argument("--end", type=float, help="end time in s (overrides the case)")
    run.add_argument("-q", "--quiet", action="store_true", help="no progress, no summary")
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
        f"{ds.attrs['count_steps']} steps, {ds.attrs['count_rhs_calls']} rhs calls",
    ]
    return "\n".join(lines)


def _cmd_run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .archive import write_archive
    from .cases import load_case
    from .progress import Progress
    from .reference import solve_reference

    case = load_case(args.case)
    if args.rtol is not None or args.end is not None:
        try:
            if args.rtol is not None:
                case = case.replace(reference=replace(case.reference, rtol=args.rtol))
            if args.end is not None:
                case = case.replace(end_time=args.end)
        except ValueError as err:
            raise _BadInput(str(err)) from err
    out = Path(args.output)
    if out.exists() and not args.overwrite:
        raise _BadInput(f"{out} exists; pass --overwrite to replace it")
    progress = Progress(enabled=False if args.quiet else None)
    try:
        ds = solve_reference(case, progress=progress)
    finally:
        progress.close()
    write_archive(ds, out, overwrite=args.overwrite)
    if not args.quiet:
        print(_summary(ds))
        print(f"written          {out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hertzode`` console script."""
    from .cases import CaseError
    from .reference import ReferenceSolverError

    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    np.seterr(all="ignore")
    try:
        return {"run": _cmd_run}[args.command](args)
    except (CaseError, _BadInput) as err:
        print(f"hertzode: error: {err}", file=sys.stderr)
        return 2
    except ReferenceSolverError as err:
        print(f"hertzode: the run failed: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("hertzode: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
