"""Checks of netCDF metadata shared by the archive, comparison, sweep and paper tests."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np


def float_attributes_without_units(attrs: Mapping) -> list[str]:
    """Global attributes holding a float but no ``<name>_units`` companion string.

    netCDF attributes carry no units, so hertzode writes the units of each dimensional
    one beside it (:data:`hertzode.io.archive.ATTRIBUTE_UNITS`); integers are counts and
    flags, strings describe themselves.
    """

    def is_float(v) -> bool:
        return isinstance(v, float | np.floating) or (
            isinstance(v, np.ndarray) and v.dtype.kind == "f"
        )

    return [
        k for k, v in attrs.items() if is_float(v) and not isinstance(attrs.get(f"{k}_units"), str)
    ]
