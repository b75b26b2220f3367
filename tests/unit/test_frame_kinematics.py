"""Picture-frame kinematics (spec §2) against its power identity and its inverses."""

from __future__ import annotations

import numpy as np
import pytest

from drapesim import frame_kinematics as fk

L_FRAME = 145.0
L_FABRIC = 110.0


def test_power_identity():
    # F·ḋ / L_fabric² = F_norm·cos γ·γ̇: the identity the shear moment rests on (spec §3)
    d = np.linspace(1.0, 80.0, 40)
    force = 50.0 + 0.3 * d
    h = 1e-6
    gamma = fk.frame_shear_rad(d, L_FRAME)
    dgamma_dd = (fk.frame_shear_rad(d + h, L_FRAME) - fk.frame_shear_rad(d - h, L_FRAME)) / (2 * h)
    power_per_area = force / (L_FABRIC * 1e-3) ** 2  # per unit ḋ [m/s]
    fnorm = fk.normalised_force_N_per_m(force, d, L_FRAME, L_FABRIC)
    np.testing.assert_allclose(power_per_area, fnorm * np.cos(gamma) * dgamma_dd * 1e3,
                               rtol=1e-7)


def test_inverses_and_limits():
    gamma = np.linspace(0.0, 1.2, 13)
    d = fk.displacement_for_shear_mm(gamma, L_FRAME)
    np.testing.assert_allclose(fk.frame_shear_rad(d, L_FRAME), gamma, atol=1e-12)
    force = fk.force_for_normalised_N(900.0, d, L_FRAME, L_FABRIC)
    np.testing.assert_allclose(fk.normalised_force_N_per_m(force, d, L_FRAME, L_FABRIC), 900.0)
    assert fk.frame_angle_rad(0.0, L_FRAME) == pytest.approx(np.pi / 2)
    assert fk.frame_angle_rad(fk.max_displacement_mm(L_FRAME), L_FRAME) == pytest.approx(
        0.0, abs=1e-6)
    # undeformed: F_norm = F/(2 cos 45°)·L_frame/L_fabric²
    assert fk.normalised_force_N_per_m(10.0, 0.0, L_FRAME, L_FABRIC) == pytest.approx(
        10.0 / np.sqrt(2) * L_FRAME / L_FABRIC**2 * 1000)
