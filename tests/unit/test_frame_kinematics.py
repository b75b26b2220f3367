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


def test_geometric_ramp_is_smooth_and_rate_bounded():
    from drapesim.amplitudes import GeometricRamp, smooth_step

    ramp = GeometricRamp(40.0)
    t = np.linspace(0.0, ramp.duration_s, 40001)
    a = np.array([ramp(x) for x in t])
    v = np.gradient(a, t)
    acc = np.gradient(v, t)
    assert a[0] == 0.0 and a[-1] == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.diff(a) >= -1e-15)
    # zero velocity and acceleration at both ends (within the finite differences)
    assert abs(v[0]) < 1e-3 and abs(v[-1]) < 1e-3
    assert abs(acc[2]) < 2.0 and abs(acc[-3]) < 2.0
    # the relative rate never exceeds R once a has reached its start level
    late = a >= ramp.start_level
    assert (v[late] / a[late]).max() <= 40.0 * (1 + 1e-6)
    assert smooth_step(0.5) == 0.5 and smooth_step(-1) == 0 and smooth_step(2) == 1


@pytest.mark.parametrize("stop_level", [0.8, 0.5])
def test_geometric_ramp_derivative_matches_finite_differences(stop_level):
    from drapesim.amplitudes import GeometricRamp

    ramp = GeometricRamp(30.0, 0.05, stop_level)
    h = 1e-7
    for t in np.linspace(1e-4, ramp.duration_s - 1e-4, 57):
        fd = (ramp(t + h) - ramp(t - h)) / (2 * h)
        # (round-off of the central difference: about 1e-16 / h)
        assert ramp.derivative_per_s(t) == pytest.approx(fd, rel=1e-6, abs=1e-7)
    assert ramp.derivative_per_s(-1.0) == 0.0
    assert ramp.derivative_per_s(ramp.duration_s + 1.0) == 0.0
