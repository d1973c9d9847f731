"""``hertzode restitution``: e(v) of a damped contact, grain 1 of a case on its wall,
or the binary collision of its grains 1 and 2.

For every case and impact speed, grain 1 alone hits the case's wall with the case's
damping (:mod:`hertzode.model.damping`) and the reference gives its rebound speed;
the table holds e, the contact time, the largest force, the energy dissipated and the
known form of the model (:mod:`hertzode.studies.analysis.impact`) where there is
one.

A binary collision (``pair``: grains 1 and 2 meeting at a relative speed v, no wall)
is the same problem for their relative motion: with z = R_1 + R_2 - |x_2 - x_1|,
m_eff z'' = -k z^(3/2) - a z^p z', where m_eff, k and a are the pair's (a =
c m_eff sqrt(R_eff) etc., with the pair's m_eff and R_eff).  That is one grain of mass
m_eff and radius R_eff on a wall of stiffness k with the same damping coefficient
(whose wall contact's m_eff and R_eff are the grain's own), exactly: :func:`pair_case`
builds it, and e is the ratio of the relative speeds after and before.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import xarray as xr

from ..api import solve_reference
from ..io.archive import check_output
from ..io.cases import load_case
from ..model.chain import Chain, Grain, Wall
from ..model.damping import RESTITUTION_MODELS, Damping
from ..model.initial import InitialState
from ..model.options import OutputOptions
from ..model.params import Case
from ..model.system import build_system
from . import plot
from .analysis import linear_damping_restitution, restitution, viscoelastic_restitution
from .analysis.events import wall_maxima
from .cf import write_table

__all__ = ["VARIABLES", "pair_case", "restitution_table", "run_restitution", "single_grain"]

#: The table's variables on (case, speed): units and long names.
VARIABLES = {
    "restitution": {"units": "1", "long_name": "rebound speed over impact speed"},
    "restitution_theory": {"units": "1", "long_name": "known form or target e (NaN: none)"},
    "contact_time": {"units": "s", "long_name": "time from the impact to the opening"},
    "max_force": {"units": "N", "long_name": "largest wall-force maximum"},
    "energy_dissipated": {"units": "J", "long_name": "energy the contact dissipated"},
}


def single_grain(case: Case, speed: float, **changes) -> Case:
    """Grain 1 of ``case`` alone on its wall at ``speed`` (m/s, > 0), with its damping
    and reference options, to the end of the collision; ``changes`` replace more fields
    of the case (``chain``, ``wall``, ``damping``, ``title``)."""
    if not speed > 0.0:
        raise ValueError(f"`speeds` must be > 0 m/s, got {speed!r}")
    fields = {
        "chain": Chain(case.chain.grains[:1]),
        "initial": InitialState(velocity=float(speed)),
        "gravity": 0.0,
        "end_time": None,
        "output": OutputOptions(samples=2),
        "title": f"{case.title}: grain 1 at {speed:g} m/s",
    }
    return case.replace(**(fields | changes))


def pair_case(case: Case, speed: float) -> Case:
    """The binary collision of grains 1 and 2 of ``case`` at the relative speed
    ``speed`` (m/s, > 0), as the one-grain problem of their relative motion (module
    docstring): a grain of the pair's reduced mass and radius on a wall of the pair's
    stiffness, with the case's damping (its pair coefficient, also on that wall)."""
    if len(case.chain) < 2:
        raise ValueError(f"a binary collision needs 2 grains in the case, got {len(case.chain)}")
    system = build_system(
        case.replace(chain=Chain(case.chain.grains[:2]), initial=InitialState(velocity=speed))
    )
    (m1, m2), (r1, r2) = system.mass, system.radius
    g = case.chain.grains[0]
    grain = Grain(
        mass=m1 / (m1 + m2) * m2, radius=r1 / (r1 + r2) * r2,
        youngs_modulus=g.youngs_modulus, poisson_ratio=g.poisson_ratio,
    )  # fmt: skip
    d = case.damping
    damping = Damping(d.model, d.coefficient, limit=d.limit) if d.active else d
    return single_grain(
        case, speed, chain=Chain((grain,)), wall=Wall(stiffness=float(system.stiffness[1])),
        damping=damping, title=f"{case.title}: grains 1 and 2 at {speed:g} m/s",
    )  # fmt: skip


def _theory(case: Case, speed: float) -> float:
    """The weak-damping e of the case's model at ``speed``, NaN where none is known."""
    system = build_system(single_grain(case, speed))
    m, k, a = float(system.mass[0]), float(system.stiffness[0]), float(system.damping[0])
    model = case.damping.model
    if model == "coeff_restitution" and not case.damping.limit:
        return case.damping.wall  # the e it is given, which it gives (measured to 3e-13)
    if case.damping.limit or model in ("none", *RESTITUTION_MODELS):
        return 1.0 if model == "none" else np.nan
    if model == "viscoelastic":
        return viscoelastic_restitution(a, m, k, speed)
    return linear_damping_restitution(a, m, k, speed)  # velocity, mass_velocity: eta = a


def restitution_table(
    cases: Sequence[Case],
    speeds: Sequence[float],
    *,
    names: Sequence[str] | None = None,
    pair: bool = False,
    log: Callable[[str], None] | None = None,
) -> xr.Dataset:
    """e(v) of grain 1 of each case on its wall, or of its grains 1 and 2 colliding.

    Parameters
    ----------
    cases : sequence of Case
        Each with its ``[damping]`` (any model, ``limit`` too).
    speeds : sequence of float
        Impact speeds, m/s, > 0.
    names : sequence of str, optional
        A label per case (default: its title).
    pair : bool
        The binary collision of grains 1 and 2 at the relative speed v (:func:`pair_case`)
        instead of grain 1 on the wall.
    log : callable, optional
        Called with a line per run.

    Returns
    -------
    xarray.Dataset
        On (case, speed): ``restitution`` (1), ``restitution_theory`` (1, NaN where no
        form is known), ``contact_time`` (s), ``max_force`` (N), ``energy_dissipated``
        (J); ``damping_model`` and ``damping_coefficient`` on case.
    """
    speeds = np.asarray(speeds, dtype=np.float64)
    if speeds.ndim != 1 or speeds.size == 0:
        raise ValueError(f"`speeds` must be a list of speeds in m/s, got {speeds.tolist()!r}")
    shape = (len(cases), speeds.size)
    e, theory, contact, force, lost = (np.full(shape, np.nan) for _ in range(5))
    for i, case in enumerate(cases):
        for j, v in enumerate(speeds):
            problem = (pair_case if pair else single_grain)(case, float(v))
            ds = solve_reference(problem)
            e[i, j] = restitution(ds)
            theory[i, j] = _theory(problem, float(v))
            kinds, contacts = ds["event_kind"].values, ds["event_contact"].values
            opened = ds["event_time"].values[(kinds == 2) & (contacts == 0)]
            contact[i, j] = float(opened[0]) if opened.size else np.nan
            maxima = wall_maxima(ds)
            force[i, j] = float(maxima.force.max()) if maxima.force.size else np.nan
            lost[i, j] = float(ds.attrs.get("energy_dissipated", 0.0))
            if log is not None:
                log(f"{case.damping.model:>13} v = {v:<8g} m/s  e = {e[i, j]:.9f}")
    labels = list(names) if names is not None else [c.title for c in cases]
    per_run = {name: (("case", "speed"), values, VARIABLES[name]) for name, values in (
        ("restitution", e), ("restitution_theory", theory), ("contact_time", contact),
        ("max_force", force), ("energy_dissipated", lost),
    )}  # fmt: skip
    return xr.Dataset(
        {
            **per_run,
            "damping_model": (
                ("case",),
                np.array([c.damping.model for c in cases]),
                {"units": "1", "long_name": "damping model"},
            ),
            "damping_coefficient": (
                ("case",),
                np.array([c.damping.coefficient for c in cases]),
                {"units": "1", "long_name": "damping coefficient c, in the model's unit"},
            ),
            "damping_limit": (
                ("case",),
                np.array([int(c.damping.limit) for c in cases], np.int8),
                {"units": "1", "long_name": "1 if a net attractive force is set to 0"},
            ),
        },
        coords={
            "case": ("case", np.array(labels), {"units": "1", "long_name": "case"}),
            "speed": ("speed", speeds, {"units": "m s-1", "long_name": "impact speed"}),
        },
        attrs={
            "title": "restitution of "
            + ("grains 1 and 2 colliding" if pair else "grain 1 on the wall")
            + " against the impact speed",
            "collision": "pair" if pair else "wall",
        },
    )


def run_restitution(
    case_files: Sequence[str | Path],
    speeds: Sequence[float],
    output: str | Path,
    *,
    overwrite: bool = False,
    pair: bool = False,
    log: Callable[[str], None] | None = None,
    figure_format: str = "png",
) -> dict[str, Path]:
    """The study in a folder: ``restitution.nc`` and the figure ``restitution.FORMAT``.

    Returns
    -------
    dict of str to Path
        ``{"table": ..., "figure": ...}``.
    """
    folder = Path(output)
    cases = [load_case(f) for f in case_files]
    paths = {"table": folder / "restitution.nc", "figure": folder / f"restitution.{figure_format}"}
    folder.mkdir(parents=True, exist_ok=True)
    for path in paths.values():
        check_output(path, overwrite=overwrite)
    start = time.perf_counter()
    names = [Path(f).stem for f in case_files]
    table = restitution_table(cases, speeds, names=names, pair=pair, log=log)
    write_table(table, paths["table"], {"method": "restitution",
                                        "solve_seconds": time.perf_counter() - start},
                overwrite=overwrite)  # fmt: skip
    saved = plot.save_figures({"restitution": plot.restitution_figure(table)}, folder,
                              fmt=figure_format, overwrite=overwrite)  # fmt: skip
    paths["figure"] = saved["restitution"]
    return paths
