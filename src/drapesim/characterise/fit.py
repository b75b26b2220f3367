"""Decomposition of the stitched curve into yarn rotation + stitch, and the fits (spec §2).

1. Yarn rotation: stitched points that agree with the unstitched average of the same
   direction (|S − U| ≤ 10 % of |U|, with |U| floored at 5 % of U's peak so that the
   tolerance does not vanish at γ = 0) carry no stitch force. A fifth-order polynomial
   in |γ| without constant term, taken with the sign of γ (the yarn rotation is odd in
   γ, kernels.laws.poly_value), is fitted through those points of both directions by
   linear least squares.
2. Stitch: the positive stitched average minus the yarn polynomial is fitted with the
   bilinear law (slack end, damage onset, failure, peak) by bounded nonlinear least
   squares, started from the residual's peak and the zero crossings of lines through its
   rising and falling flanks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from drapesim.characterise.reduce import GroupAverage
from drapesim.errors import InputError
from drapesim.materials import ShearLaw, StitchLaw, ncf_law

AGREEMENT_TOLERANCE = 0.10
AGREEMENT_FLOOR = 0.05
YARN_DEGREE = 5
MIN_YARN_POINTS = 2 * YARN_DEGREE


@dataclass(frozen=True)
class Decomposition:
    law: ShearLaw
    """The fitted NCF law (yarn polynomial + stitch)."""
    yarn_points_gamma_rad: np.ndarray
    """Stitched points used for the yarn-rotation fit, shape [p], rad."""
    yarn_points_fnorm_N_per_m: np.ndarray
    stitch_gamma_rad: np.ndarray
    """Positive stitched grid, shape [k], rad."""
    stitch_residual_N_per_m: np.ndarray
    """Positive stitched average minus the yarn fit, shape [k], N/m."""
    fit_rmse_percent: float
    """RMSE of the fitted total against the stitched averages, % of their peak."""
    yarn_rmse_percent_vs_unstitched: float
    """RMSE of the yarn fit against the unstitched averages, % of their peak."""


def agreement_mask(stitched: GroupAverage, unstitched: GroupAverage) -> np.ndarray:
    """Boolean mask over the stitched grid: points that agree with the unstitched average."""
    g_s = np.abs(stitched.shear_rad)
    g_u = np.abs(unstitched.shear_rad)
    inside = g_s <= g_u[-1]
    u = np.interp(g_s, g_u, np.abs(unstitched.fnorm_N_per_m))
    s = np.abs(stitched.fnorm_N_per_m)
    scale = np.maximum(u, AGREEMENT_FLOOR * float(np.max(np.abs(unstitched.fnorm_N_per_m))))
    return inside & (np.abs(s - u) <= AGREEMENT_TOLERANCE * scale)


def odd_powers(gamma_rad: np.ndarray, degree: int = YARN_DEGREE) -> np.ndarray:
    """sign(γ)·|γ|^k for k = 1..degree, shape [len(γ), degree]: the basis of the yarn
    polynomial as the kernels evaluate it (kernels.laws.poly_value)."""
    magnitude = np.abs(gamma_rad)
    return np.stack([np.sign(gamma_rad) * magnitude**k for k in range(1, degree + 1)],
                    axis=1)


def fit_yarn_polynomial(gamma_rad: np.ndarray, fnorm_N_per_m: np.ndarray,
                        degree: int = YARN_DEGREE) -> np.ndarray:
    """Least-squares c_1..c_degree of sign(γ)·Σ c_k |γ|^k (no constant term), N/m:
    points of both shear directions fit one odd curve."""
    coeffs, *_ = np.linalg.lstsq(odd_powers(gamma_rad, degree), fnorm_N_per_m, rcond=None)
    return coeffs


def _bilinear(gamma, slack, onset, failure, peak):
    rise = peak * (gamma - slack) / (onset - slack)
    fall = peak * (failure - gamma) / (failure - onset)
    out = np.where(gamma < onset, rise, fall)
    return np.where((gamma <= slack) | (gamma >= failure), 0.0, out)


def _zero_crossing(gamma, values, fallback):
    if gamma.size < 2:
        return fallback
    slope, intercept = np.polyfit(gamma, values, 1)
    if slope == 0.0:
        return fallback
    return -intercept / slope


def fit_stitch(gamma_rad: np.ndarray, residual_N_per_m: np.ndarray) -> StitchLaw:
    """Bilinear stitch law through the residual on a positive grid (rad, N/m)."""
    i_peak = int(np.argmax(residual_N_per_m))
    peak0 = float(residual_N_per_m[i_peak])
    if peak0 <= 0.0 or i_peak == 0:
        raise InputError("the positive stitched tests show no stitch contribution above "
                         "the yarn-rotation curve; cannot fit the stitch law")
    onset0 = float(gamma_rad[i_peak])
    band = (residual_N_per_m >= 0.2 * peak0) & (residual_N_per_m <= 0.8 * peak0)
    idx = np.arange(gamma_rad.size)
    rise = band & (idx <= i_peak)
    fall = band & (idx >= i_peak)
    slack0 = float(np.clip(_zero_crossing(gamma_rad[rise], residual_N_per_m[rise], 0.0),
                           0.0, 0.9 * onset0))
    failure0 = float(_zero_crossing(gamma_rad[fall], residual_N_per_m[fall],
                                    onset0 + 0.25))
    failure0 = max(failure0, onset0 + 0.01)

    def unpack(p):
        slack, rise_len, fall_len, peak = p
        return slack, slack + rise_len, slack + rise_len + fall_len, peak

    def resid(p):
        return _bilinear(gamma_rad, *unpack(p)) - residual_N_per_m

    x0 = np.array([slack0, onset0 - slack0, failure0 - onset0, peak0])
    lo = np.array([0.0, 1e-3, 1e-3, 1e-6])
    hi = np.array([np.pi / 2, np.pi / 2, np.pi / 2, np.inf])
    sol = least_squares(resid, np.clip(x0, lo + 1e-9, hi), bounds=(lo, hi), x_scale="jac")
    slack, onset, failure, peak = unpack(sol.x)
    return StitchLaw(float(slack), float(onset), float(failure), float(peak))


def _rmse_percent(model_values, data_values) -> float:
    peak = float(np.max(np.abs(data_values)))
    return 100.0 * float(np.sqrt(np.mean((model_values - data_values) ** 2))) / peak


def decompose(averages: dict[tuple[str, bool], GroupAverage]) -> Decomposition:
    """Fit yarn rotation and stitch from the group averages (keys: (direction, stitched))."""
    pos = averages.get(("positive", True))
    if pos is None:
        raise InputError("the manifest has no positive stitched tests; the stitch law "
                         "is fitted from them (spec §2)")
    gam, fn = [], []
    for direction in ("positive", "negative"):
        s = averages.get((direction, True))
        u = averages.get((direction, False))
        if s is None or u is None:
            continue
        mask = agreement_mask(s, u)
        gam.append(s.shear_rad[mask])
        fn.append(s.fnorm_N_per_m[mask])
    gamma_pts = np.concatenate(gam) if gam else np.zeros(0)
    fnorm_pts = np.concatenate(fn) if fn else np.zeros(0)
    if gamma_pts.size < MIN_YARN_POINTS or not (gamma_pts.min() < 0.0 < gamma_pts.max()):
        raise InputError(
            "too few stitched points agree with the unstitched curves to fit the yarn "
            "rotation in both shear directions; the manifest needs stitched and unstitched "
            "tests in both directions (spec §2)")
    coeffs = fit_yarn_polynomial(gamma_pts, fnorm_pts)
    residual = pos.fnorm_N_per_m - odd_powers(pos.shear_rad, coeffs.size) @ coeffs
    stitch = fit_stitch(pos.shear_rad, residual)
    law = ncf_law(coeffs, stitch)
    try:
        law.locking  # noqa: B018 - the kernels need it; a law that has none is unusable
    except ValueError as err:
        raise InputError(f"the fitted yarn rotation (coefficients {np.round(coeffs, 2).tolist()} "
                         f"N/m) is unusable: {err}; check the unstitched tests' signs and "
                         "zero offsets") from None

    model, data = [], []
    for direction in ("positive", "negative"):
        s = averages.get((direction, True))
        if s is not None:
            model.append(law.fnorm(s.shear_rad))
            data.append(s.fnorm_N_per_m)
    fit_rmse = _rmse_percent(np.concatenate(model), np.concatenate(data))
    unstitched = [a for (_, stitched), a in averages.items() if not stitched]
    yarn_rmse = _rmse_percent(np.concatenate([law.yarn_fnorm(a.shear_rad) for a in unstitched]),
                              np.concatenate([a.fnorm_N_per_m for a in unstitched]))
    return Decomposition(law=law, yarn_points_gamma_rad=gamma_pts,
                         yarn_points_fnorm_N_per_m=fnorm_pts, stitch_gamma_rad=pos.shear_rad,
                         stitch_residual_N_per_m=residual, fit_rmse_percent=fit_rmse,
                         yarn_rmse_percent_vs_unstitched=yarn_rmse)
