"""The punch's prescribed motion of a forming run (the geometric ramp, or the user's
travel table) and its duration."""

from __future__ import annotations

import bisect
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
    def of_duration(cls, stroke_m: float, clamp_s: float, punch_s: float,
                    start_level: float = PUNCH_START_LEVEL,
                    stop_level: float = PUNCH_STOP_LEVEL,
                    rate_exponent: float = 0.0) -> PunchMotion:
        """The motion whose punch phase (after clamping) lasts ``punch_s``."""
        # the duration is 1/R times a number of the levels and q alone
        unit = GeometricRamp(1.0, start_level, stop_level, rate_exponent)
        return cls(stroke_m, clamp_s,
                   GeometricRamp(unit.duration_s / punch_s, start_level, stop_level,
                                 rate_exponent))

    @property
    def duration_s(self) -> float:
        return self.clamp_s + self.ramp.duration_s

    def offset_m(self, t: float) -> float:
        return self.stroke_m * self.ramp(t - self.clamp_s)

    def velocity_m_per_s(self, t: float) -> float:
        return self.stroke_m * self.ramp.derivative_per_s(t - self.clamp_s)

    def describe(self) -> dict:
        """The motion as plain numbers (drapesim.control)."""
        out = {"kind": "geometric_ramp", "stroke_m": self.stroke_m, "clamp_s": self.clamp_s,
               "rate_per_s": self.ramp.rate_per_s, "start_level": self.ramp.start_level,
               "stop_level": self.ramp.stop_level}
        # (named only where it is not 0, so that the checkpoints of earlier runs, whose
        # ramps had no exponent, still match the Control rebuilt from their config)
        if self.ramp.rate_exponent:
            out["rate_exponent"] = self.ramp.rate_exponent
        return out

    def time_at(self, offset_m: float) -> float:
        """Inverse of offset_m (the ramp is monotone)."""
        return time_at_travel(self, offset_m)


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


def punch_table(config: FormConfig):
    """The punch's travel_table of [[tool]] ([time_ms, travel_mm] rows), else None."""
    entry = next((e for e in config.tool if e.role == "punch"), None)
    return None if entry is None else entry.travel_table


def punch_time_s(config: FormConfig) -> float:
    """The punch phase's duration [s]: process.punch_time_ms, else the end of the
    punch's travel_table, else default_punch_time_s."""
    if config.process.punch_time_ms:
        return config.process.punch_time_ms * 1e-3
    table = punch_table(config)
    if table is not None:
        return table[-1][0] * 1e-3
    return default_punch_time_s(config)


@dataclass(frozen=True)
class TableMotion:
    """Punch displacement u(t): 0 during clamping, then the user's table of (time,
    travel) from the end of the clamping, interpolated by monotone piecewise cubic
    Hermite polynomials (PCHIP: C¹, never overshooting a monotone table, so the punch
    never backs off between two rows; its speed at each row from scipy's
    PchipInterpolator). The speed at the first row is the table's own: a table that
    starts fast starts the punch with a jump in speed."""

    stroke_m: float
    clamp_s: float
    times_s: tuple[float, ...]
    """Knot times from the end of the clamping [s], increasing, the first 0."""
    travels_m: tuple[float, ...]
    slopes_m_per_s: tuple[float, ...]

    @classmethod
    def of_table(cls, table_ms_mm, clamp_s: float) -> TableMotion:
        import numpy as np
        from scipy.interpolate import PchipInterpolator

        t = np.array([r[0] for r in table_ms_mm], dtype=float) * 1e-3
        u = np.array([r[1] for r in table_ms_mm], dtype=float) * 1e-3
        slopes = PchipInterpolator(t, u).derivative()(t)
        return cls(float(u[-1]), clamp_s, tuple(t.tolist()), tuple(u.tolist()),
                   tuple(float(v) for v in slopes))

    @property
    def duration_s(self) -> float:
        return self.clamp_s + self.times_s[-1]

    def _piece(self, t: float):
        """(knot index i, local s ∈ [0, 1], piece length h) of time t after clamping."""
        i = min(max(bisect.bisect_right(self.times_s, t) - 1, 0), len(self.times_s) - 2)
        h = self.times_s[i + 1] - self.times_s[i]
        return i, (t - self.times_s[i]) / h, h

    def offset_m(self, t: float) -> float:
        t = t - self.clamp_s
        if t <= 0.0:
            return 0.0
        if t >= self.times_s[-1]:
            return self.stroke_m
        i, s, h = self._piece(t)
        u0, u1 = self.travels_m[i], self.travels_m[i + 1]
        m0, m1 = self.slopes_m_per_s[i] * h, self.slopes_m_per_s[i + 1] * h
        s2, s3 = s * s, s * s * s
        return ((2 * s3 - 3 * s2 + 1) * u0 + (s3 - 2 * s2 + s) * m0
                + (-2 * s3 + 3 * s2) * u1 + (s3 - s2) * m1)

    def velocity_m_per_s(self, t: float) -> float:
        t = t - self.clamp_s
        if t <= 0.0 or t >= self.times_s[-1]:
            return 0.0
        i, s, h = self._piece(t)
        u0, u1 = self.travels_m[i], self.travels_m[i + 1]
        m0, m1 = self.slopes_m_per_s[i] * h, self.slopes_m_per_s[i + 1] * h
        s2 = s * s
        return ((6 * s2 - 6 * s) * u0 + (3 * s2 - 4 * s + 1) * m0
                + (-6 * s2 + 6 * s) * u1 + (3 * s2 - 2 * s) * m1) / h

    def describe(self) -> dict:
        """The motion as plain numbers (drapesim.control)."""
        return {"kind": "table", "stroke_m": self.stroke_m, "clamp_s": self.clamp_s,
                "times_s": list(self.times_s), "travels_m": list(self.travels_m)}

    def time_at(self, offset_m: float) -> float:
        """Inverse of offset_m (the motion is monotone)."""
        return time_at_travel(self, offset_m)


def time_at_travel(motion, offset_m: float) -> float:
    """The first time at which a monotone punch motion reaches ``offset_m`` (bisection
    between the end of the clamping and the end of the motion) [s]."""
    lo, hi = motion.clamp_s, motion.duration_s
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if motion.offset_m(mid) < offset_m:
            lo = mid
        else:
            hi = mid
    return hi
