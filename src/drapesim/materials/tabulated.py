"""Tabulated shear law: the user's (γ, F_norm) points of both signs, monotone-interpolated."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.interpolate import PchipInterpolator

from drapesim.materials.base import ShearLaw


def tabulated_law(gamma_rad: Sequence[float], fnorm_N_per_m: Sequence[float]) -> ShearLaw:
    """Shape-preserving (PCHIP) cubic through the points; linear beyond the end points.

    The points must have strictly increasing γ spanning both signs, so that positive and
    negative shear (which differ for an NCF) are both given by the user.
    """
    x = np.asarray(gamma_rad, dtype=np.float64)
    y = np.asarray(fnorm_N_per_m, dtype=np.float64)
    if x.ndim != 1 or x.shape != y.shape or x.size < 3:
        raise ValueError("a tabulated law needs at least 3 (γ, F_norm) points of equal count")
    if np.any(np.diff(x) <= 0.0):
        raise ValueError("tabulated γ must increase strictly")
    if not (x[0] < 0.0 < x[-1]):
        raise ValueError("tabulated γ must span negative and positive shear")
    slopes = PchipInterpolator(x, y).derivative()(x)
    return ShearLaw(kind="tabulated", table_gamma_rad=x, table_fnorm_N_per_m=y,
                    table_slope_N_per_m=np.asarray(slopes, dtype=np.float64))


def section_to_law(section) -> ShearLaw:
    return tabulated_law(section.gamma_rad, section.fnorm_N_per_m)


def law_to_section(law: ShearLaw) -> dict:
    return {"law": "tabulated",
            "gamma_rad": [float(v) for v in law.table_gamma_rad],
            "fnorm_N_per_m": [float(v) for v in law.table_fnorm_N_per_m]}
