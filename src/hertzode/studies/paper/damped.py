"""The paper's chains with damped contacts: F_A and the chain's restitution against N.

The same steel chains on a steel wall at v0 = 0.1 m/s as the first-maximum study, with
``viscoelastic`` damping (LAMMPS's default model) of a few coefficients: how much the
damping lowers the first wall-force maximum F_A, and the centre-of-mass restitution
and the share of the energy dissipated as the chain grows.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import xarray as xr

from ...api import solve_reference
from ...model.damping import CF_UNITS, Damping
from .. import analysis as an
from .grid import paper_case

__all__ = ["DAMPED_COEFFICIENTS", "DAMPED_MODEL", "damped_study"]

#: The damping model of the study and its coefficients c, 1/(m s) (0: undamped)
DAMPED_MODEL = "viscoelastic"
DAMPED_COEFFICIENTS = (0.0, 1e7, 1e8, 1e9)


def damped_study(
    lengths: Sequence[int],
    coefficients: Sequence[float] = DAMPED_COEFFICIENTS,
    *,
    model: str = DAMPED_MODEL,
    log: Callable[[str], None] | None = None,
) -> xr.Dataset:
    """F_A, the centre-of-mass restitution and the dissipated share against N.

    Parameters
    ----------
    lengths : sequence of int
        Chain lengths N.
    coefficients : sequence of float
        The damping coefficients c of ``model`` (0: the undamped chain).
    model : str
        A damping model of :mod:`hertzode.model.damping`.
    log : callable, optional
        Called with a line per coefficient.

    Returns
    -------
    xarray.Dataset
        On (damping_coefficient, n_grains): ``F_A`` (N), ``restitution``
        (:func:`hertzode.studies.analysis.com_restitution`), ``dissipated_share`` (of
        the initial energy) and ``end_time`` (s, the end of the collision).
    """
    shape = (len(coefficients), len(lengths))
    fa, e, share, end = (np.full(shape, np.nan) for _ in range(4))
    for i, c in enumerate(coefficients):
        damping = Damping(model, float(c)) if c > 0 else Damping()
        for j, n in enumerate(lengths):
            ds = solve_reference(paper_case(int(n)).replace(damping=damping))
            maxima = an.wall_maxima(ds)
            fa[i, j] = float(maxima.force[0]) if maxima.force.size else np.nan
            e[i, j] = an.com_restitution(ds)
            share[i, j] = float(ds.attrs.get("energy_dissipated", 0.0)) / ds.attrs["initial_energy"]
            end[i, j] = float(ds.attrs["end_time"])
        if log is not None:
            log(f"damped study: {model} c = {c:g} done")
    dims = ("damping_coefficient", "n_grains")
    return xr.Dataset(
        {
            "F_A": (dims, fa, {"units": "N", "long_name": "first wall-force maximum"}),
            "restitution": (dims, e, {"units": "1", "long_name": "centre-of-mass restitution"}),
            "dissipated_share": (
                dims, share, {"units": "1", "long_name": "energy dissipated over E(0)"},
            ),
            "end_time": (dims, end, {"units": "s", "long_name": "end of the collision"}),
        },
        coords={
            "damping_coefficient": (
                "damping_coefficient", np.asarray(coefficients, dtype=np.float64),
                {"units": CF_UNITS[model], "long_name": f"{model} damping coefficient c"},
            ),
            "n_grains": (
                "n_grains", np.asarray(lengths, dtype=np.int64),
                {"units": "1", "long_name": "number of grains N"},
            ),
        },
        attrs={"title": f"the paper's chains with {model} damping", "damping_model": model},
    )  # fmt: skip
