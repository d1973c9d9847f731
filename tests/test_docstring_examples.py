"""The Examples sections of the main entry points' docstrings run and print what they say.

Each example prints rounded values (F_A to 5 figures, Verlet's error to 2), so that
they hold on any platform; the values themselves are checked to full accuracy by the
tests of each layer.
"""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: the modules whose docstrings carry examples
MODULES = ["hertzode.api", "hertzode.io.cases", "hertzode.studies.verify.compare"]


def _examples():
    finder = doctest.DocTestFinder(exclude_empty=True)
    for name in MODULES:
        for test in finder.find(importlib.import_module(name)):
            if test.examples:
                yield pytest.param(test, id=test.name)


EXAMPLES = list(_examples())


def test_the_main_entry_points_have_examples():
    names = {p.values[0].name for p in EXAMPLES}
    assert {
        "hertzode.api.solve_reference",
        "hertzode.api.solve_verlet",
        "hertzode.io.cases.load_case",
        "hertzode.studies.verify.compare.compare",
    } <= names


@pytest.mark.parametrize("test", EXAMPLES)
def test_docstring_example(test, monkeypatch):
    monkeypatch.chdir(ROOT)  # the examples read cases/ from the repository's root
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)
    out: list[str] = []
    runner.run(test, out=out.append)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, "".join(out)
    assert result.attempted > 0
