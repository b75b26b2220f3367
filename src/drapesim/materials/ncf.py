"""NCF with a pillar stitch: yarn-rotation polynomial + bilinear stitch with damage (spec §3)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from drapesim.materials.base import ShearLaw, StitchLaw


def ncf_law(yarn_coefficients_N_per_m: Sequence[float], stitch: StitchLaw) -> ShearLaw:
    """F_norm = sign(γ)·Σ_k c_k |γ|^k + F_stitch(γ, γ_max): the yarn rotation odd in γ
    (the same in both shear directions, kernels.laws.poly_value), the stitch only in
    positive shear.

    Parameters
    ----------
    yarn_coefficients_N_per_m
        c_1..c_n of the yarn-rotation polynomial in |γ| (no constant term), N/m.
    stitch
        The stitch law; it acts only in positive shear and damages irreversibly.
    """
    coeffs = np.asarray(yarn_coefficients_N_per_m, dtype=np.float64)
    if coeffs.ndim != 1 or coeffs.size == 0:
        raise ValueError("the yarn-rotation polynomial needs at least one coefficient")
    return ShearLaw(kind="ncf", poly_N_per_m=coeffs, stitch=stitch)


def section_to_law(section) -> ShearLaw:
    """Build the law from a validated ``[shear]`` section of a material file."""
    st = section.stitch
    return ncf_law(section.yarn_rotation.coefficients_N_per_m,
                   StitchLaw(st.slack_rad, st.damage_onset_rad, st.failure_rad,
                             st.peak_N_per_m))


def law_to_section(law: ShearLaw) -> dict:
    """The ``[shear]`` table of a material file for an NCF law."""
    st = law.stitch
    return {
        "law": "ncf",
        "yarn_rotation": {"coefficients_N_per_m": [float(c) for c in law.poly_N_per_m]},
        "stitch": {"slack_rad": st.slack_rad, "damage_onset_rad": st.damage_onset_rad,
                   "failure_rad": st.failure_rad, "peak_N_per_m": st.peak_N_per_m},
    }
