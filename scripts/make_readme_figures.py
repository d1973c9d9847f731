"""Regenerate the README's figures from the committed case files.

Runs ``cases/paper/light-impurity.toml`` (20 steel grains, a grain of half the mass at
position 5, steel wall, 2000 samples) with the reference integrator and writes

* ``docs/figures/wall-force.png``: the wall force with its maxima, F_A and F_B;
* ``docs/figures/spacetime.png``: the contact forces along the chain against time.

Usage (from anywhere; needs ``pip install -e ".[plot]"``)::

    python scripts/make_readme_figures.py
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "paper" / "light-impurity.toml"
OUT = ROOT / "docs" / "figures"


def main() -> int:
    """Solve the case and write the two PNGs; print their paths."""
    from hertzode.api import solve_reference
    from hertzode.io.cases import load_case
    from hertzode.studies import plot

    ds = solve_reference(load_case(CASE))
    figures = {
        "wall-force": plot.wall_force_figure(ds),
        "spacetime": plot.spacetime_figure(ds),
    }
    OUT.mkdir(parents=True, exist_ok=True)
    for path in plot.save_figures(figures, OUT, fmt="png", dpi=110).values():
        print(path.relative_to(ROOT))
    return 0


if __name__ == "__main__":
    sys.exit(main())
