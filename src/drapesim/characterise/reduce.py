"""Normalisation, group averaging and automatic outlier rejection (spec §2).

Outlier rule (documented in docs/characterise.md): within a group (direction × stitched)
every test is interpolated onto a common grid of |γ|; the pointwise median of the group
is the reference. A test's deviation is the RMS of its difference to the median, in % of
the median's peak. With the median m and the scaled median absolute deviation
s = 1.4826·median|d_i − m| of the deviations, a test is rejected when
d_i > m + 3.5·s **and** d_i > 3 % (tests that close to the median are never outliers,
which keeps a very tight group from rejecting on noise). Groups of fewer than three tests
are not screened: there is no majority to tell the outlier from the rest.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from drapesim.characterise.reader import Campaign, RawTest
from drapesim.errors import InputError
from drapesim.frame_kinematics import frame_shear_rad, normalised_force_N_per_m

GRID_STEP_RAD = 0.005
OUTLIER_Z = 3.5
OUTLIER_FLOOR_PERCENT = 3.0
MIN_GROUP_FOR_SCREENING = 3
MIN_RANGE_RAD = 0.1


def group_label(direction: str, stitched: bool) -> str:
    return f"{direction}_{'stitched' if stitched else 'unstitched'}"


@dataclass(frozen=True)
class NormalisedTest:
    """A test in the material's terms: signed shear and signed F_norm (spec §2)."""

    file: str
    direction: str
    stitched: bool
    shear_rad: np.ndarray
    """Signed shear γ, shape [n], rad (negative in a negative test)."""
    fnorm_N_per_m: np.ndarray
    """Signed normalised force, shape [n], N/m."""

    @property
    def sign(self) -> float:
        return 1.0 if self.direction == "positive" else -1.0

    def magnitude_on(self, abs_grid_rad: np.ndarray) -> np.ndarray:
        """|F_norm| interpolated on a grid of |γ| (rad), shape like the grid."""
        g = np.abs(self.shear_rad)
        f = self.sign * self.fnorm_N_per_m
        # repeated displacement readings: average their forces so np.interp sees a
        # strictly increasing abscissa
        ug, inverse = np.unique(g, return_inverse=True)
        uf = np.bincount(inverse, weights=f) / np.bincount(inverse)
        return np.interp(abs_grid_rad, ug, uf)


def normalise(test: RawTest, campaign: Campaign) -> NormalisedTest:
    shear = frame_shear_rad(test.displacement_mm, campaign.frame_length_mm)
    fnorm = normalised_force_N_per_m(test.force_N, test.displacement_mm,
                                     campaign.frame_length_mm, campaign.fabric_length_mm)
    sign = 1.0 if test.direction == "positive" else -1.0
    return NormalisedTest(file=test.file, direction=test.direction, stitched=test.stitched,
                          shear_rad=sign * shear, fnorm_N_per_m=sign * fnorm)


@dataclass(frozen=True)
class OutlierDecision:
    file: str
    deviation_percent: float
    """RMS deviation from the group median, % of the median's peak."""
    limit_percent: float | None
    """The group's rejection limit, % (None: group too small to screen)."""
    rejected: bool

    @property
    def reason(self) -> str:
        if not self.rejected:
            return ""
        return (f"deviates {self.deviation_percent:.1f} % of peak from the group median "
                f"(limit {self.limit_percent:.1f} %)")


@dataclass(frozen=True)
class GroupAverage:
    direction: str
    stitched: bool
    shear_rad: np.ndarray
    """Signed common grid, shape [k], rad, starting at 0."""
    fnorm_N_per_m: np.ndarray
    """Mean of the retained tests, signed, shape [k], N/m."""
    std_N_per_m: np.ndarray
    """Sample standard deviation of the retained tests, shape [k], N/m."""
    decisions: list[OutlierDecision] = field(default_factory=list)

    @property
    def label(self) -> str:
        return group_label(self.direction, self.stitched)

    @property
    def files_used(self) -> list[str]:
        return [d.file for d in self.decisions if not d.rejected]

    @property
    def files_rejected(self) -> list[str]:
        return [d.file for d in self.decisions if d.rejected]


def _abs_grid(tests: list[NormalisedTest], label: str) -> np.ndarray:
    reach = min(float(np.max(np.abs(t.shear_rad))) for t in tests)
    if reach < MIN_RANGE_RAD:
        short = min(tests, key=lambda t: float(np.max(np.abs(t.shear_rad))))
        raise InputError(f"test reaches only {reach:.3f} rad of shear; group {label} needs "
                         f"at least {MIN_RANGE_RAD} rad", path=short.file)
    n = int(np.floor(reach / GRID_STEP_RAD + 1e-9)) + 1
    return np.linspace(0.0, (n - 1) * GRID_STEP_RAD, n)


def screen_outliers(files: list[str], curves: np.ndarray) -> list[OutlierDecision]:
    """Apply the module's outlier rule to curves of shape [tests, grid] (magnitudes)."""
    median = np.median(curves, axis=0)
    peak = float(np.max(np.abs(median)))
    if peak <= 0.0:
        peak = 1.0
    dev = 100.0 * np.sqrt(np.mean((curves - median) ** 2, axis=1)) / peak
    if len(files) < MIN_GROUP_FOR_SCREENING:
        return [OutlierDecision(f, float(d), None, False) for f, d in zip(files, dev,
                                                                           strict=True)]
    m = float(np.median(dev))
    s = 1.4826 * float(np.median(np.abs(dev - m)))
    limit = max(m + OUTLIER_Z * s, OUTLIER_FLOOR_PERCENT)
    return [OutlierDecision(f, float(d), limit, bool(d > limit))
            for f, d in zip(files, dev, strict=True)]


def average_group(tests: list[NormalisedTest]) -> GroupAverage:
    """Screen a group for outliers and average the rest on a common grid."""
    direction, stitched = tests[0].direction, tests[0].stitched
    label = group_label(direction, stitched)
    grid = _abs_grid(tests, label)
    curves = np.array([t.magnitude_on(grid) for t in tests])
    decisions = screen_outliers([t.file for t in tests], curves)
    kept = [t for t, d in zip(tests, decisions, strict=True) if not d.rejected]
    grid = _abs_grid(kept, label)
    kept_curves = np.array([t.magnitude_on(grid) for t in kept])
    mean = kept_curves.mean(axis=0)
    std = kept_curves.std(axis=0, ddof=1) if len(kept) > 1 else np.zeros_like(mean)
    sign = tests[0].sign
    return GroupAverage(direction=direction, stitched=stitched, shear_rad=sign * grid,
                        fnorm_N_per_m=sign * mean, std_N_per_m=std, decisions=decisions)


def group_tests(tests: list[NormalisedTest]) -> dict[tuple[str, bool], list[NormalisedTest]]:
    groups: dict[tuple[str, bool], list[NormalisedTest]] = {}
    for t in tests:
        groups.setdefault((t.direction, t.stitched), []).append(t)
    return groups
