"""The paper's chains (steel grains, d = 5 mm, v0 = 0.1 m/s) and the grids of the study."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...model.params import STEEL, Case, Chain, InitialState, OutputOptions, Wall
from ...model.system import build_system

DIAMETER = 5.0e-3
V0 = 0.1
NMAX_RTOL = 1e-6


@dataclass(frozen=True)
class StudyGrid:
    """What the study computes.

    Attributes
    ----------
    stiffness_ratios : tuple of float
        Wall stiffnesses k0 / k_g.
    lengths : tuple of int
        Chain lengths of the F_A table.
    max_length : int
        Longest chain tried while looking for n_max.
    wave_length : int
        Chain length of the sampled runs that measure v_max and the wave speed.
    impurity_length, impurity_position : int
        Chain and default impurity position of the impurity studies.
    light_ratios, heavy_ratios : tuple of float
        Impurity mass ratios m_1 / m.
    light_ratio, heavy_ratio : float
        Mass ratio used when the position varies.
    positions : tuple of int
        Impurity positions (1 = at the wall).
    damped_lengths : tuple of int
        Chain lengths of the damped study (:mod:`hertzode.studies.paper.damped`).
    archives : bool
        Also write three full results under ``runs/``.
    """

    stiffness_ratios: tuple[float, ...]
    lengths: tuple[int, ...]
    max_length: int
    wave_length: int
    impurity_length: int
    impurity_position: int
    light_ratios: tuple[float, ...]
    heavy_ratios: tuple[float, ...]
    light_ratio: float
    heavy_ratio: float
    positions: tuple[int, ...]
    damped_lengths: tuple[int, ...] = (1, 2, 3, 5, 10, 20, 40)
    archives: bool = True


FULL = StudyGrid(
    stiffness_ratios=tuple(float(x) for x in np.geomspace(0.01, 100.0, 9)),
    lengths=(*range(1, 13), 20),
    max_length=240,
    wave_length=20,
    impurity_length=20,
    impurity_position=5,
    light_ratios=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0),
    heavy_ratios=(1.0, 1.25, 1.5, 2.0, 3.0, 5.0, 10.0),
    light_ratio=0.5,
    heavy_ratio=2.0,
    positions=tuple(range(1, 20)),
)

QUICK = StudyGrid(
    stiffness_ratios=(0.1, 1.0, 10.0),
    lengths=(1, 2, 3, 4, 6, 12),
    max_length=60,
    wave_length=20,
    impurity_length=20,
    impurity_position=5,
    light_ratios=(0.25, 0.5, 1.0),
    heavy_ratios=(1.0, 2.0, 4.0),
    light_ratio=0.5,
    heavy_ratio=2.0,
    positions=(2, 5, 8),
    damped_lengths=(1, 5, 20),
    archives=False,
)


def grain_stiffness() -> float:
    """k_g of two of the paper's steel grains, N/m^1.5 (about 5.1e9)."""
    return float(build_system(paper_case(2, wall=Wall(material=STEEL))).k_grain)


def paper_case(
    n: int,
    *,
    wall: Wall | None = None,
    stiffness_ratio: float | None = None,
    impurity: tuple[int, float] | None = None,
    v0: float = V0,
    output: OutputOptions | None = None,
    end_time: float | None = None,
) -> Case:
    """A chain of ``n`` of the paper's steel grains (d = 5 mm) hitting a wall at ``v0``.

    Parameters
    ----------
    n : int
        Number of grains.
    wall : Wall, optional
        The wall; or give ``stiffness_ratio`` k0 / k_g.  Default: a steel wall.
    impurity : (position, mass_ratio), optional
        One grain of another mass.
    v0 : float
        Impact speed, m/s.
    output : OutputOptions, optional
        Default: sample t = 0 only (events are all that is needed).
    end_time : float, optional
        End of the run, s (default: the end of the collision).
    """
    if wall is not None and stiffness_ratio is not None:
        raise ValueError("give `wall` or `stiffness_ratio`, not both")
    chain = Chain.mono(n, DIAMETER, STEEL)
    if stiffness_ratio is not None:
        if not (math.isfinite(stiffness_ratio) and stiffness_ratio > 0):
            raise ValueError(f"`stiffness_ratio` must be finite and > 0, got {stiffness_ratio!r}")
        k_g = build_system(
            Case(
                chain=Chain.mono(2, DIAMETER, STEEL),
                wall=Wall(rigid=True),
                initial=InitialState(velocity=v0),
            )
        ).k_grain
        wall = Wall(stiffness=stiffness_ratio * k_g)
    if wall is None:
        wall = Wall(material=STEEL)
    if impurity is not None:
        chain = chain.with_impurity(int(impurity[0]), mass_ratio=float(impurity[1]))
    return Case(
        chain=chain,
        wall=wall,
        initial=InitialState(velocity=v0),
        output=output if output is not None else OutputOptions(times=(0.0,)),
        end_time=end_time,
        title=f"hertzode paper study: N = {n}",
    )
