"""The published normal-impact tests of DEM codes, with their exact answers.

``hertzode benchmark list | run NAME | compare NAME RUN.nc`` (:func:`run_benchmark`,
:func:`compare_benchmark`): each benchmark is a case file (:mod:`.catalogue`) and the
answer its test publishes or theory gives (:mod:`.checks`).

* Chung & Ooi (2011), tests 1-3: two spheres colliding without a wall (glass,
  limestone), a sphere on a rigid plane (aluminium and magnesium alloys), a damped
  impact for e = 0.2 .. 1 (alumina, cast iron);
* MFIX's DEM01 (a sphere dropped under gravity, with and without damping) and DEM02
  (its bounce heights), with a Hertz contact where MFIX's use a linear spring.
"""

from __future__ import annotations

from pathlib import Path

import xarray as xr

from ...api import solve_reference
from ...io.dataset import check_layout
from ..verify.system import check_same_system
from .catalogue import BENCHMARKS, Benchmark, BenchmarkError, get_benchmark
from .checks import EXACT, Check, checks, measure

__all__ = [
    "BENCHMARKS",
    "EXACT",
    "Benchmark",
    "BenchmarkError",
    "Check",
    "checks",
    "compare_benchmark",
    "format_checks",
    "get_benchmark",
    "measure",
    "run_benchmark",
]


def run_benchmark(name: str, case_file: str | Path | None = None) -> tuple[list[Check], xr.Dataset]:
    """Solve benchmark ``name`` with the reference and check its answers.

    Parameters
    ----------
    name : str
        A key of :data:`BENCHMARKS`.
    case_file : str or Path, optional
        An edited copy of its case file (default: the built-in one); the expected
        values are computed from it.

    Returns
    -------
    checks : list of Check
    result : xarray.Dataset
        The reference's result.
    """
    b = get_benchmark(name)
    case = b.case(case_file)
    ds = solve_reference(case)
    return checks(b, case, ds), ds


def compare_benchmark(
    name: str, run: xr.Dataset, case_file: str | Path | None = None
) -> tuple[list[Check], list[Check]]:
    """Check another code's run of benchmark ``name`` (a result in hertzode's layout,
    e.g. from ``hertzode lammps import``), beside hertzode's reference.

    Returns
    -------
    run_checks, reference_checks : list of Check
        The same quantities, for ``run`` and for the reference.

    Raises
    ------
    BenchmarkError
        If ``run`` is not a run of the benchmark's case (other grains, wall, speeds).
    """
    b = get_benchmark(name)
    case = b.case(case_file)
    check_layout(run)
    ref = solve_reference(case)
    try:
        check_same_system(ref, run)
    except ValueError as err:
        raise BenchmarkError(f"the run is not of benchmark {name!r}: {err}") from err
    return checks(b, case, run), checks(b, case, ref)


def format_checks(rows: list[Check], reference: list[Check] | None = None) -> str:
    """A table, one row per check: quantity, value, expected, difference, relative
    difference, tolerance (``FAIL`` beside it if outside), basis.

    With ``reference`` (the reference's checks of the same quantities, for a run
    another code made) the reference's value stands beside the run's, and no
    tolerance: the run's difference is what is measured.
    """
    head = ["quantity", "value"] + (["reference"] if reference else []) + [
        "expected", "difference", "relative",
    ] + ([] if reference else ["tolerance"]) + ["basis"]  # fmt: skip
    lines = []
    for i, r in enumerate(rows):
        cells = [f"{r.quantity} ({r.unit})", f"{r.value:.12g}"]
        if reference:
            cells.append(f"{reference[i].value:.12g}")
        cells += [f"{r.expected:.12g}", f"{r.difference:.3e}", f"{r.relative:.2e}"]
        if not reference:
            cells.append(f"{r.tolerance:.0e}" + ("" if r.passed else " FAIL"))
        cells.append(r.basis)
        lines.append(cells)
    widths = [max(len(c) for c in col) for col in zip(head, *lines, strict=True)]
    out = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))]
    out += ["  ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True)) for cells in lines]
    return "\n".join(line.rstrip() for line in out)
