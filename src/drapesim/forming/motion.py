"""The punch's prescribed motion of a forming run and its default duration."""

from __future__ import annotations

import math
from dataclasses import dataclass

from drapesim.amplitudes import GeometricRamp
from drapesim.config import FormConfig

CLAMP_FRACTION = 0.05
"""Share of the run spent clamping (blank-holder force ramping up) before the punch moves."""

PUNCH_START_LEVEL = 0.05
"""Share of the stroke reached from rest before the punch speed grows with its travel."""
PUNCH_STOP_LEVEL = 0.5
"""Share of the stroke after which the punch slows down smoothly to rest at the end."""


@dataclass(frozen=True)
class PunchMotion:
    """Punch displacement u(t): 0 during clamping, then stroke·a(t − t_c) with a the
    geometric ramp (amplitudes.GeometricRamp): a quintic start from rest to 5 % of the
    stroke, then a speed proportional to the travel (u̇/u = R) to half the stroke, then
    a smooth stop (u̇ = ü = 0 at the end).

    Why: the kinetic energy of the fabric moving with the punch grows with u̇², its
    internal energy at least with u³ (the dome barely strains at first); a bounded u̇/u
    keeps kinetic/internal low from the start of the stroke at the least duration. The
    quintic smooth step, at the same duration, goes fastest at mid-stroke's start and
    had kinetic/internal of 40–70 % just after 10 % of the stroke (docs/validation.md).
    """

    stroke_m: float
    clamp_s: float
    ramp: GeometricRamp

    @classmethod
    def of_duration(cls, stroke_m: float, clamp_s: float, punch_s: float) -> PunchMotion:
        """The motion whose punch phase (after clamping) lasts ``punch_s``."""
        unit = GeometricRamp(1.0, PUNCH_START_LEVEL, PUNCH_STOP_LEVEL)
        return cls(stroke_m, clamp_s,
                   GeometricRamp(unit.duration_s / punch_s, PUNCH_START_LEVEL,
                                 PUNCH_STOP_LEVEL))

    @property
    def duration_s(self) -> float:
        return self.clamp_s + self.ramp.duration_s

    def offset_m(self, t: float) -> float:
        return self.stroke_m * self.ramp(t - self.clamp_s)

    def velocity_m_per_s(self, t: float) -> float:
        return self.stroke_m * self.ramp.derivative_per_s(t - self.clamp_s)

    def describe(self) -> dict:
        """The motion as plain numbers (drapesim.control)."""
        return {"kind": "geometric_ramp", "stroke_m": self.stroke_m, "clamp_s": self.clamp_s,
                "rate_per_s": self.ramp.rate_per_s, "start_level": self.ramp.start_level,
                "stop_level": self.ramp.stop_level}

    def time_at(self, offset_m: float) -> float:
        """Inverse of offset_m (bisection; the ramp is monotone)."""
        lo, hi = self.clamp_s, self.duration_s
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            if self.offset_m(mid) < offset_m:
                lo = mid
            else:
                hi = mid
        return hi


DEFAULT_PUNCH_TIME_S = 0.25
"""Punch phase of the reference case (FCIM359, 50 mm): u̇/u = 18.8 /s, peak speed
about 0.55 m/s; with the default flange damping the shortest tried whose
kinetic/internal stays below 5 % and whose extremes change by less than 1° when it is
doubled (docs/validation.md)."""

LEGACY_PUNCH_TIME_S = 0.14
"""The default punch phase (50 mm) of the runs whose config.toml did not write it."""


def default_punch_time_s(config: FormConfig) -> float:
    """The reference duration, scaled with √stroke (same peak acceleration)."""
    return DEFAULT_PUNCH_TIME_S * math.sqrt(config.process.punch_stroke_mm / 50.0)
