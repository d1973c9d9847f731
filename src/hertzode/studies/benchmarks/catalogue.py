"""The built-in benchmarks: the published normal-impact tests of DEM codes.

Each benchmark is a case file in this package's ``cases/`` folder (``cases/benchmarks/``
of the repository is the same folder), so that a user can read it, copy it and edit
it, and a kind of answer that :mod:`.checks` computes from the case itself: editing a
material changes the closed-form answer with it.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from ...io.cases import CaseError, case_from_text, load_case
from ...model.params import Case

__all__ = ["BENCHMARKS", "Benchmark", "BenchmarkError", "get_benchmark"]

CHUNG_OOI = (
    "Y. C. Chung and J. Y. Ooi, Benchmark tests for verifying discrete element "
    "modelling codes at particle impact level, Granular Matter 13, 643-656 (2011)"
)
MFIX = "MFIX's DEM verification problems (MFIX Verification and Validation Manual)"

#: The kinds of answer (:mod:`.checks`)
KINDS = ("impact", "restitution", "drop", "bounces")


class BenchmarkError(ValueError):
    """An unknown benchmark, or a run that is not of the benchmark's case."""


@dataclass(frozen=True)
class Benchmark:
    """One benchmark.

    Attributes
    ----------
    name : str
        Its name, and that of its case file ``cases/NAME.toml``.
    kind : str
        ``"impact"`` (an undamped impact: the Hertz closed forms), ``"restitution"``
        (an impact damped for ``restitution``: the rebound speed), ``"drop"`` (a
        grain dropped under gravity: first contact, largest overlap, rebound) or
        ``"bounces"`` (the heights of its bounces).
    source : str
        Where the test is published.
    restitution : float, optional
        The coefficient of restitution its damping is set for (None: undamped).
    bounces : int
        For ``"bounces"``: how many bounce heights are checked.
    """

    name: str
    kind: str
    source: str
    restitution: float | None = None
    bounces: int = 0

    @property
    def case_file(self) -> Path:
        """The built-in case file."""
        return Path(str(resources.files(__package__) / "cases" / f"{self.name}.toml"))

    def case(self, path: str | Path | None = None) -> Case:
        """The benchmark's case: the built-in file, or the file at ``path`` (edited)."""
        if path is not None:
            return load_case(path)
        try:
            return case_from_text(self.case_file.read_text(encoding="utf-8"))
        except CaseError as err:  # pragma: no cover - the built-in files are tested
            raise CaseError(f"{self.case_file}: {err}") from err


def _catalogue() -> dict[str, Benchmark]:
    out = [
        Benchmark("chung-ooi-1-glass", "impact", CHUNG_OOI),
        Benchmark("chung-ooi-1-limestone", "impact", CHUNG_OOI),
        Benchmark("chung-ooi-2-aluminium", "impact", CHUNG_OOI),
        Benchmark("chung-ooi-2-magnesium", "impact", CHUNG_OOI),
    ]
    for material in ("alumina", "cast-iron"):
        for e in (0.2, 0.4, 0.6, 0.8):
            out.append(Benchmark(f"chung-ooi-3-{material}-e{e}", "restitution", CHUNG_OOI, e))
        out.append(Benchmark(f"chung-ooi-3-{material}-e1.0", "impact", CHUNG_OOI))
    out += [
        Benchmark("mfix-dem01", "drop", MFIX),
        Benchmark("mfix-dem01-damped", "drop", MFIX, 0.9),
        Benchmark("mfix-dem02", "bounces", MFIX, 0.9, bounces=4),
    ]
    return {b.name: b for b in out}


#: name -> :class:`Benchmark`, in the order ``hertzode benchmark list`` shows them
BENCHMARKS: dict[str, Benchmark] = _catalogue()


def get_benchmark(name: str) -> Benchmark:
    """The benchmark called ``name``; :class:`BenchmarkError` names the known ones."""
    try:
        return BENCHMARKS[name]
    except KeyError:
        raise BenchmarkError(
            f"unknown benchmark {name!r}; the benchmarks are: {', '.join(BENCHMARKS)} "
            "(hertzode benchmark list)"
        ) from None
