"""Woven fabric: symmetric shear response, F_norm odd in γ (spec §3)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from drapesim.materials.base import ShearLaw


def woven_law(odd_coefficients_N_per_m: Sequence[float]) -> ShearLaw:
    """F_norm = a_1 γ + a_3 γ³ + a_5 γ⁵ + … with the user's a_1, a_3, a_5, … in N/m."""
    odd = np.asarray(odd_coefficients_N_per_m, dtype=np.float64)
    if odd.ndim != 1 or odd.size == 0:
        raise ValueError("a woven law needs at least one odd coefficient")
    poly = np.zeros(2 * odd.size - 1)
    poly[0::2] = odd
    return ShearLaw(kind="woven", poly_N_per_m=poly)


def section_to_law(section) -> ShearLaw:
    return woven_law(section.odd_coefficients_N_per_m)


def law_to_section(law: ShearLaw) -> dict:
    return {"law": "woven",
            "odd_coefficients_N_per_m": [float(c) for c in law.poly_N_per_m[0::2]]}
