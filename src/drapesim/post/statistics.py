"""Summary statistics of shear-angle fields (no kernels imported: the drape and the
report use them without loading numba)."""

from __future__ import annotations

import numpy as np


def shear_statistics(shear_deg: np.ndarray) -> dict:
    """The summary's shear figures of a set of elements (degrees, signed)."""
    if shear_deg.size == 0:
        return {k: 0.0 for k in ("max_positive", "max_negative", "p5", "p25", "median",
                                 "p75", "p95")}
    p = np.percentile(shear_deg, [5, 25, 50, 75, 95])
    return {"max_positive": float(shear_deg.max()), "max_negative": float(shear_deg.min()),
            "p5": float(p[0]), "p25": float(p[1]), "median": float(p[2]),
            "p75": float(p[3]), "p95": float(p[4])}
