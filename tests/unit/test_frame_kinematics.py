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


@pytest.mark.parametrize("rate_exponent", [0.0, 0.3])
def test_geometric_ramp_is_smooth_and_rate_bounded(rate_exponent):
    from drapesim.amplitudes import GeometricRamp, smooth_step

    ramp = GeometricRamp(40.0, 0.05, 0.8, rate_exponent)
    t = np.linspace(0.0, ramp.duration_s, 40001)
    a = np.array([ramp(x) for x in t])
    v = np.gradient(a, t)
    acc = np.gradient(v, t)
    assert a[0] == 0.0 and a[-1] == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.diff(a) >= -1e-15)
    # zero velocity and acceleration at both ends (within the finite differences)
    assert abs(v[0]) < 1e-3 and abs(v[-1]) < 1e-3
    assert abs(acc[2]) < 2.0 and abs(acc[-3]) < 2.0
    # once a has reached its start level the relative rate never exceeds R·(a/a₁)^q
    late = a >= ramp.start_level
    bound = 40.0 * (a[late] / ramp.start_level) ** rate_exponent
    assert (v[late] / a[late] / bound).max() <= 1 + 1e-6
    assert smooth_step(0.5) == 0.5 and smooth_step(-1) == 0 and smooth_step(2) == 1


@pytest.mark.parametrize("stop_level, rate_exponent", [(0.8, 0.0), (0.5, 0.0), (0.7, 0.3),
                                                      (0.5, 1.0)])
def test_geometric_ramp_derivative_matches_finite_differences(stop_level, rate_exponent):
    from drapesim.amplitudes import GeometricRamp

    ramp = GeometricRamp(30.0, 0.05, stop_level, rate_exponent)
    h = 1e-7
    for t in np.linspace(1e-4, ramp.duration_s - 1e-4, 57):
        fd = (ramp(t + h) - ramp(t - h)) / (2 * h)
        # (round-off of the central difference: about 1e-16 / h)
        assert ramp.derivative_per_s(t) == pytest.approx(fd, rel=1e-6, abs=1e-7)
    assert ramp.derivative_per_s(-1.0) == 0.0
    assert ramp.derivative_per_s(ramp.duration_s + 1.0) == 0.0


@pytest.mark.parametrize("rate_exponent", [0.0, 0.3, 1.0])
def test_geometric_ramp_acceleration_is_continuous(rate_exponent):
    # a ∈ C²: the acceleration just before and after each junction of the three pieces
    # agrees to the finite differences' accuracy; the growth has ρ = R·(a/a₁)^q; the
    # stop ends at a = 1 with zero speed
    from drapesim.amplitudes import GeometricRamp

    ramp = GeometricRamp(20.0, 0.1, 0.7, rate_exponent)
    h = 1e-7

    def acceleration(t):
        return (ramp.derivative_per_s(t + h) - ramp.derivative_per_s(t - h)) / (2 * h)

    t1 = ramp.start_duration_s
    t2 = t1 + ramp.growth_duration_s
    for t in (t1, t2):
        # (6h apart, the jerk alone moves it by about 2e-4; a junction that kept only
        # the speed continuous would jump by q/(1 + q) of it)
        before, after = acceleration(t - 3 * h), acceleration(t + 3 * h)
        assert after == pytest.approx(before, rel=1e-3)
    a, rate = ramp.value_and_rate(t2 - 1e-9)
    assert a == pytest.approx(0.7, rel=1e-6)
    assert rate / a == pytest.approx(20.0 * 7.0**rate_exponent, rel=1e-6)
    assert ramp(ramp.duration_s) == pytest.approx(1.0, abs=1e-12)
    assert ramp.derivative_per_s(ramp.duration_s - 1e-9) == pytest.approx(0.0, abs=1e-6)
