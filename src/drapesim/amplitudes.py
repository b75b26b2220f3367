"""Smooth amplitudes of prescribed motions: zero velocity and acceleration at both ends
(spec §4)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np


def smooth_step(s: float) -> float:
    """Quintic 10s³ − 15s⁴ + 6s⁵ for s in [0, 1] (0 before, 1 after)."""
    if s <= 0.0:
        return 0.0
    if s >= 1.0:
        return 1.0
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def _quintic_coefficients(duration: float, end_value: float, end_rate: float,
                          end_accel: float) -> np.ndarray:
    """c_0..c_5 of p(t) with p, p', p'' = 0 at t = 0 and the given values at t = duration."""
    t = duration
    lhs = np.array([[t**3, t**4, t**5], [3 * t**2, 4 * t**3, 5 * t**4],
                    [6 * t, 12 * t**2, 20 * t**3]])
    c3, c4, c5 = np.linalg.solve(lhs, [end_value, end_rate, end_accel])
    return np.array([0.0, 0.0, 0.0, c3, c4, c5])


@dataclass(frozen=True)
class GeometricRamp:
    """Amplitude a(t) from 0 to 1 whose relative rate ρ = ȧ/a is ``rate_per_s`` when a
    reaches ``start_level`` and from there grows no faster than (a/start_level)^q,
    q = ``rate_exponent``.

    Three pieces, a ∈ C² (ρ continuous with its slope):
    - a quintic from rest to ``start_level`` a₁, ending with the growth's rate and
      acceleration;
    - growth with dρ/dt = q·ρ², i.e. ρ = R·(a/a₁)^q: for q = 0 the exponential a ∝ e^{R·t},
      for q > 0 a = a₁·(1 − q·R·t)^(−1/q);
    - a stop from ``stop_level`` a₂ in which ρ falls smoothly from its growth value ρ₂
      to 0 (so ȧ = ä = 0 at a = 1): ρ = ρ₂·(1 − S(u)) + m·u·(1 − u)³ over u ∈ [0, 1],
      S the quintic smooth step and m = q·ρ₂²·τ the growth's slope of ρ carried on.

    Why: in a quasi-static run the kinetic energy scales with ȧ² and, for a material whose
    stored energy grows at least quadratically with the motion, the internal energy with
    a²; a motion with bounded ȧ/a keeps their ratio bounded with the least duration. The
    plain smooth step needs about 2.4 times as long for the same ratio. Where the stored
    energy grows faster, as a^p with p > 2 (a forming run's does with p ≈ 3 to 5), the
    ratio falls as a^(2q + 2 − p) and q > 0 holds it level: the same largest ratio in a
    shorter motion.
    """

    rate_per_s: float
    start_level: float = 0.05
    stop_level: float = 0.8
    rate_exponent: float = 0.0

    @property
    def start_duration_s(self) -> float:
        return 1.0 / self.rate_per_s

    @property
    def growth_duration_s(self) -> float:
        q, ratio = self.rate_exponent, self.stop_level / self.start_level
        if q == 0.0:
            return math.log(ratio) / self.rate_per_s
        return (1.0 - ratio ** (-q)) / (q * self.rate_per_s)

    @property
    def stop_rate_per_s(self) -> float:
        """ρ₂: the relative rate at which the stop begins."""
        return self.rate_per_s * (self.stop_level / self.start_level) ** self.rate_exponent

    @property
    def stop_duration_s(self) -> float:
        # ln(1/a₂) = τ·∫ρ du = τ·(ρ₂/2 + m/20), m = q·ρ₂²·τ
        q, rho, log_rise = self.rate_exponent, self.stop_rate_per_s, math.log(1.0 / self.stop_level)
        if q == 0.0:
            return 2.0 * log_rise / rho
        a = q * rho * rho / 20.0
        return (-0.5 * rho + math.sqrt(0.25 * rho * rho + 4.0 * a * log_rise)) / (2.0 * a)

    @property
    def duration_s(self) -> float:
        return self.start_duration_s + self.growth_duration_s + self.stop_duration_s

    @functools.cached_property
    def _start_poly(self) -> np.ndarray:
        """Coefficients of the start quintic (computed once: the ramp is evaluated every
        step of a run)."""
        r, a1 = self.rate_per_s, self.start_level
        # ä = a·(ρ̇ + ρ²) and ρ̇ = q·ρ² at the growth's start
        return _quintic_coefficients(self.start_duration_s, a1, r * a1,
                                     (1.0 + self.rate_exponent) * r * r * a1)

    @functools.cached_property
    def _stop(self) -> tuple[float, float, float, float]:
        """(t₂, τ, m, ρ₂): the stop's start time, duration, slope coefficient and rate
        (computed once: the ramp is evaluated every step of a run)."""
        tau = self.stop_duration_s
        rho = self.stop_rate_per_s
        return (self.start_duration_s + self.growth_duration_s, tau,
                self.rate_exponent * rho * rho * tau, rho)

    def value_and_rate(self, time_s: float) -> tuple[float, float]:
        """a and da/dt [1/s] at ``time_s``."""
        r = self.rate_per_s
        t1 = self.start_duration_s
        if time_s <= 0.0:
            return 0.0, 0.0
        if time_s < t1:
            c = self._start_poly
            t = time_s
            value = ((((c[5] * t + c[4]) * t + c[3]) * t) * t) * t
            rate = (((5.0 * c[5] * t + 4.0 * c[4]) * t + 3.0 * c[3]) * t) * t
            return float(value), float(rate)
        t2, tau, m, rho = self._stop
        q = self.rate_exponent
        if time_s < t2:
            if q == 0.0:
                value = self.start_level * math.exp(r * (time_s - t1))
                return value, r * value
            d = 1.0 - q * r * (time_s - t1)
            value = self.start_level * d ** (-1.0 / q)
            return value, r / d * value
        u = min((time_s - t2) / tau, 1.0)
        # ln a = ln a₂ + τ·∫_0^u ρ: ∫_0^u S = u⁴(2.5 − 3u + u²),
        # ∫_0^u w(1 − w)³ dw = u²/2 − u³ + 3u⁴/4 − u⁵/5
        integral = u - u**4 * (2.5 - 3.0 * u + u * u)
        if q == 0.0:
            # (the ramp of the runs before q existed, operation for operation)
            value = self.stop_level * math.exp(r * tau * integral)
            return value, value * r * (1.0 - smooth_step(u))
        bump = u * u * (0.5 + u * (-1.0 + u * (0.75 - 0.2 * u)))
        value = self.stop_level * math.exp(tau * (rho * integral + m * bump))
        return value, value * (rho * (1.0 - smooth_step(u)) + m * u * (1.0 - u) ** 3)

    def __call__(self, time_s: float) -> float:
        return self.value_and_rate(time_s)[0]

    def derivative_per_s(self, time_s: float) -> float:
        """da/dt [1/s] at ``time_s``."""
        return self.value_and_rate(time_s)[1]
