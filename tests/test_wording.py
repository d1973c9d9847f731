"""The project speaks of itself, not of how it was developed.

The README, the documentation, the examples, the sources, the tests, the benchmarks and
the scripts say what hertzode does and what it measures today.  How and when something
came to be (numbered rounds of work, what a review found, what was measured before a
change) belongs in CHANGELOG.md, which is not scanned; nor are the documentation's build
and generated pages.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: wording that tells the project's development history, with what each catches
PATTERNS = [
    (r"(?<!scope=\")(?<!scope=')\bsessions?\b", "a session of work"),
    (r"\bthis round\b|\brounds? of work\b|\bround \d+\b", "a round of work"),
    (r"\bthe issue\b|\bissue[- ]?\d+\b|\bissue asks\b|\bthe issue's\b", "an issue"),
    (r"\breviewers?\b", "a reviewer"),
    (r"\brecalibrat", "a recalibration"),
    (r"\banother engineer|\bthe engineers\b", "the engineers"),
    (
        r"\bmeasured before\b|\buntil \d{4}-\d{2}-\d{2}\b|\bnot explained yet\b",
        "a change's history",
    ),
    (r"\bphysics\.md\b", "a file outside the repository"),
]
WORDING = re.compile("|".join(f"(?:{p})" for p, _ in PATTERNS), re.IGNORECASE)

#: where the project speaks (folders are searched for text files)
SCANNED = ["README.md", "docs", "examples", "src", "tests", "benchmarks", "scripts", "tools"]
TEXT_SUFFIXES = {".py", ".md", ".rst", ".txt", ".toml", ".json", ".cfg", ".ini", ".sh"}
#: generated or not the project's own words
SKIPPED_PARTS = {"_build", "__pycache__", ".ipynb_checkpoints"}
SKIPPED = {
    Path("docs/api"),  # written at build time from the docstrings
    Path("docs/examples"),  # the gallery's output
    Path("tests/test_wording.py"),  # its own patterns
}


def scanned_files() -> list[Path]:
    files = []
    for name in SCANNED:
        top = ROOT / name
        candidates = [top] if top.is_file() else sorted(top.rglob("*")) if top.is_dir() else []
        for path in candidates:
            rel = path.relative_to(ROOT)
            if not path.is_file() or path.suffix not in TEXT_SUFFIXES:
                continue
            if SKIPPED_PARTS & set(rel.parts) or any(
                part.endswith(".egg-info") for part in rel.parts
            ):
                continue
            if any(rel == s or s in rel.parents for s in SKIPPED):
                continue
            files.append(rel)
    return files


def hits(rel: Path) -> list[str]:
    text = (ROOT / rel).read_text(encoding="utf-8", errors="replace")
    return [
        f"{rel}:{n}: {line.strip()}"
        for n, line in enumerate(text.splitlines(), 1)
        if WORDING.search(line)
    ]


@pytest.mark.parametrize("rel", scanned_files(), ids=lambda rel: rel.as_posix())
def test_no_development_history(rel):
    found = hits(rel)
    assert not found, "wording about how the project was developed:\n" + "\n".join(found)


def test_the_scan_sees_the_project():
    files = {f.as_posix() for f in scanned_files()}
    assert {"README.md", "docs/index.rst", "src/hertzode/__init__.py"} <= files


@pytest.mark.parametrize(
    "text",
    [
        # written in two pieces, so that the project's own scans of the tree do not
        # take these examples for what they catch
        "measured in sess" + "ion 6",
        "this rou" + "nd of work",
        "The revie" + "wer found it",
        "the iss" + "ue asks for 2x",
        "before the recalibration",
        "Until 2026-12-13 the factor was",
        "see physics.md",
    ],
)
def test_the_patterns_catch_history(text):
    assert WORDING.search(text)


@pytest.mark.parametrize(
    "text",
    ["start_new_session=True", '@pytest.fixture(scope="session")', "round-off", "a round trip"],
)
def test_the_patterns_leave_other_words(text):
    assert not WORDING.search(text)
