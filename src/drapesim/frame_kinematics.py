"""Picture-frame kinematics and normalisation (spec §2).

A pin-jointed square frame of side L_frame (hinge to hinge) is pulled along one diagonal
by the cross-head displacement d. All lengths here are in mm, forces in N, angles in rad,
normalised forces in N/m.
"""

from __future__ import annotations

import numpy as np

_INV_SQRT2 = 1.0 / np.sqrt(2.0)


def max_displacement_mm(frame_length_mm: float) -> float:
    """Cross-head travel at which the frame closes completely (θ = 0), mm."""
    return 2.0 * frame_length_mm * (1.0 - _INV_SQRT2)


def frame_angle_rad(displacement_mm, frame_length_mm: float):
    """Frame angle θ = 2·arccos(1/√2 + d/(2·L_frame)), rad (π/2 undeformed)."""
    arg = _INV_SQRT2 + np.asarray(displacement_mm, dtype=float) / (2.0 * frame_length_mm)
    return 2.0 * np.arccos(arg)


def frame_shear_rad(displacement_mm, frame_length_mm: float):
    """Frame shear angle γ_f = π/2 − θ, rad (≥ 0 for d ≥ 0; exactly 0 at d = 0, where
    π/2 − 2·arccos(1/√2) would leave a round-off of either sign)."""
    d = np.asarray(displacement_mm, dtype=float)
    shear = 0.5 * np.pi - frame_angle_rad(d, frame_length_mm)
    return np.where(d == 0.0, 0.0, shear)


def displacement_for_shear_mm(shear_rad, frame_length_mm: float):
    """Inverse of :func:`frame_shear_rad`: cross-head displacement for a frame shear, mm."""
    theta = 0.5 * np.pi - np.asarray(shear_rad, dtype=float)
    return 2.0 * frame_length_mm * (np.cos(0.5 * theta) - _INV_SQRT2)


def normalised_force_N_per_m(force_N, displacement_mm, frame_length_mm: float,
                             fabric_length_mm: float):
    """F_norm = F/(2·cos(θ/2)) · L_frame / L_fabric² (eq. 1), converted to N/m."""
    theta = frame_angle_rad(displacement_mm, frame_length_mm)
    shear_force_N = np.asarray(force_N, dtype=float) / (2.0 * np.cos(0.5 * theta))
    return shear_force_N * frame_length_mm / fabric_length_mm**2 * 1000.0


def force_for_normalised_N(fnorm_N_per_m, displacement_mm, frame_length_mm: float,
                           fabric_length_mm: float):
    """Inverse of :func:`normalised_force_N_per_m`: cross-head force, N."""
    theta = frame_angle_rad(displacement_mm, frame_length_mm)
    shear_force_N = (np.asarray(fnorm_N_per_m, dtype=float) / 1000.0
                     * fabric_length_mm**2 / frame_length_mm)
    return shear_force_N * 2.0 * np.cos(0.5 * theta)
