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
    """Amplitude a(t) from 0 to 1 whose relative rate ȧ/a never exceeds ``rate_per_s``
    once a has reached ``start_level``.

    Three C² pieces: a quintic from rest to ``start_level`` (ending with the exponential's
    rate and acceleration), exponential growth a ∝ e^{R·t}, and a stop in which
    d(ln a)/dt falls smoothly from R to 0 (so ȧ = ä = 0 at a = 1).

    Why: in a quasi-static run the kinetic energy scales with ȧ² and, for a material whose
    stored energy grows at least quadratically with the motion, the internal energy with
    a²; a motion with bounded ȧ/a keeps their ratio bounded with the least duration. The
    plain smooth step needs about 2.4 times as long for the same ratio.
    """

    rate_per_s: float
    start_level: float = 0.05
    stop_level: float = 0.8

    @property
    def start_duration_s(self) -> float:
        return 1.0 / self.rate_per_s

    @property
    def growth_duration_s(self) -> float:
        return math.log(self.stop_level / self.start_level) / self.rate_per_s

    @property
    def stop_duration_s(self) -> float:
        return 2.0 * math.log(1.0 / self.stop_level) / self.rate_per_s

    @property
    def duration_s(self) -> float:
        return self.start_duration_s + self.growth_duration_s + self.stop_duration_s

    @functools.cached_property
    def _start_poly(self) -> np.ndarray:
        """Coefficients of the start quintic (computed once: the ramp is evaluated every
        step of a run)."""
        r, a1 = self.rate_per_s, self.start_level
        return _quintic_coefficients(self.start_duration_s, a1, r * a1, r * r * a1)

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
        t2 = t1 + self.growth_duration_s
        if time_s < t2:
            value = self.start_level * math.exp(r * (time_s - t1))
            return value, r * value
        tau = self.stop_duration_s
        u = min((time_s - t2) / tau, 1.0)
        # d(ln a)/dt = R·(1 − S(u)): ln a = ln a2 + R·τ·∫_0^u (1 − S(w)) dw, with
        # ∫_0^u S = u⁴(2.5 − 3u + u²)
        integral = u - u**4 * (2.5 - 3.0 * u + u * u)
        value = self.stop_level * math.exp(r * tau * integral)
        return value, value * r * (1.0 - smooth_step(u))

    def __call__(self, time_s: float) -> float:
        return self.value_and_rate(time_s)[0]

    def derivative_per_s(self, time_s: float) -> float:
        """da/dt [1/s] at ``time_s``."""
        return self.value_and_rate(time_s)[1]
