"""Shear and tension laws of spec §3 as numba functions of scalars and arrays.

Every shear law drapesim knows (NCF pillar stitch, woven, tabulated) is packed into one
composite form so that a membrane kernel calls a single function without branching on
Python objects::

    F_norm(γ, γ_max) = sign(γ)·Σ_k poly[k-1] |γ|^k    (yarn rotation polynomial)
                     + H(γ; table_x, table_y, table_d)  (monotone cubic Hermite table)
                     + F_stitch(γ, γ_max; stitch)       (bilinear stitch with damage)

Arguments shared by the functions below (all float64):

- ``poly``: shape [n], coefficient of |γ|^(k) at index k-1, N/m; no constant term. The
  polynomial holds for γ ≥ 0 and is continued oddly, F(−γ) = −F(γ): without its stitch
  the fabric is two layers of straight yarns, which a mirror across one yarn direction
  maps onto themselves while it turns γ into −γ, so the yarn rotation cannot tell the
  two shear directions apart (the stitch, the only part that can, is separate). A fit
  through positive-shear points alone, such as the source's, would otherwise carry its
  even terms into negative shear as an asymmetry nobody measured.
- ``stitch``: shape [5] = (slack_rad, damage_onset_rad, failure_rad, peak_N_per_m,
  loading slope k = peak/(onset − slack) in N/m per rad, stored so that kernels need no
  division); ``peak_N_per_m == 0`` means no stitch.
- ``table_x``, ``table_y``, ``table_d``: shape [m] knots γ (rad, increasing), F_norm at the
  knots (N/m) and the Hermite slopes dF/dγ there (N/m/rad); m == 0 means no table.
  Outside the knots the table continues linearly with its end slopes.
- ``lock``: shape [6] = (γ−, C−, S−, γ+, C+, S+), the locking continuation of the yarn
  part (poly + table). Beyond the angle γ± where its energy-consistent moment
  C = F_norm·cos γ stops growing in magnitude, the moment rises again linearly,
  C = C± + S±·(γ − γ±) with S± > 0, instead of falling towards zero at 90°. A falling
  moment makes the stored energy concave in γ, so one row of elements would shear on by
  itself until it folds (docs/validation.md, the 2 mm mesh study). ``NO_LOCK`` puts both
  angles out of reach.
- ``gamma_max``: the largest shear angle reached so far (rad, ≥ 0), the stitch history.
  The functions use ``max(gamma_max, gamma)`` so that a caller on a loading path may
  pass the history from before the step.

Units: γ in rad, F_norm in N/m, the moment C in N/m (= J/m² per rad), energies in J/m²
of reference area.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# 10-point Gauss-Legendre rule: exact for polynomials of degree 19, so a quintic times
# cos γ on |γ| < 1.5 integrates to round-off (the Taylor remainder is ~1e-15).
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(10)

STITCH_SLACK = 0
STITCH_ONSET = 1
STITCH_FAILURE = 2
STITCH_PEAK = 3
STITCH_SLOPE = 4

LOCK_NEG_ANGLE = 0
LOCK_NEG_MOMENT = 1
LOCK_NEG_SLOPE = 2
LOCK_POS_ANGLE = 3
LOCK_POS_MOMENT = 4
LOCK_POS_SLOPE = 5
NO_LOCK = np.array([-10.0, 0.0, 0.0, 10.0, 0.0, 0.0])


@njit(cache=True, inline="always")
def poly_value(poly, gamma):
    """sign(γ)·Σ_k poly[k-1]·|γ|^k (Horner), N/m: the polynomial as given for γ ≥ 0,
    continued oddly to γ < 0 (the yarn rotation resists both shear directions alike)."""
    g = abs(gamma)
    s = 0.0
    for k in range(poly.shape[0] - 1, -1, -1):
        s = (s + poly[k]) * g
    return s if gamma >= 0.0 else -s


@njit(cache=True, inline="always")
def table_value(table_x, table_y, table_d, gamma):
    """Cubic Hermite interpolation of the table at γ, N/m (0 for an empty table)."""
    m = table_x.shape[0]
    if m == 0:
        return 0.0
    if gamma <= table_x[0]:
        return table_y[0] + table_d[0] * (gamma - table_x[0])
    if gamma >= table_x[m - 1]:
        return table_y[m - 1] + table_d[m - 1] * (gamma - table_x[m - 1])
    i = np.searchsorted(table_x, gamma) - 1
    h = table_x[i + 1] - table_x[i]
    t = (gamma - table_x[i]) / h
    t2 = t * t
    t3 = t2 * t
    return ((2.0 * t3 - 3.0 * t2 + 1.0) * table_y[i]
            + (t3 - 2.0 * t2 + t) * h * table_d[i]
            + (-2.0 * t3 + 3.0 * t2) * table_y[i + 1]
            + (t3 - t2) * h * table_d[i + 1])


@njit(cache=True, inline="always")
def stitch_intact_fraction(gamma_max, stitch):
    """Surviving stitch fraction 1 − D for the history γ_max (spec §3), in [0, 1]."""
    slack = stitch[STITCH_SLACK]
    onset = stitch[STITCH_ONSET]
    failure = stitch[STITCH_FAILURE]
    peak = stitch[STITCH_PEAK]
    if peak == 0.0 or gamma_max < onset:
        return 1.0
    if gamma_max >= failure:
        return 0.0
    loading = stitch[STITCH_SLOPE] * (gamma_max - slack)
    envelope = peak * (failure - gamma_max) / (failure - onset)
    return envelope / loading


@njit(cache=True, inline="always")
def stitch_fnorm(gamma, gamma_max, stitch):
    """Stitch contribution to F_norm, N/m: (1 − D)·max(k·γ + b, 0), zero for γ ≤ slack."""
    peak = stitch[STITCH_PEAK]
    slack = stitch[STITCH_SLACK]
    if peak == 0.0 or gamma <= slack:
        return 0.0
    if gamma < stitch[STITCH_ONSET] and gamma_max < stitch[STITCH_ONSET]:
        return stitch[STITCH_SLOPE] * (gamma - slack)
    intact = stitch_intact_fraction(max(gamma_max, gamma), stitch)
    return intact * stitch[STITCH_SLOPE] * (gamma - slack)


@njit(cache=True, inline="always")
def yarn_fnorm(gamma, poly, table_x, table_y, table_d, lock):
    """Yarn-rotation part of F_norm (poly + table, locked beyond γ±), N/m."""
    if gamma < lock[LOCK_NEG_ANGLE]:
        return ((lock[LOCK_NEG_MOMENT] + lock[LOCK_NEG_SLOPE] * (gamma - lock[LOCK_NEG_ANGLE]))
                / math.cos(gamma))
    if gamma > lock[LOCK_POS_ANGLE]:
        return ((lock[LOCK_POS_MOMENT] + lock[LOCK_POS_SLOPE] * (gamma - lock[LOCK_POS_ANGLE]))
                / math.cos(gamma))
    return poly_value(poly, gamma) + table_value(table_x, table_y, table_d, gamma)


@njit(cache=True, inline="always")
def shear_fnorm(gamma, gamma_max, poly, stitch, table_x, table_y, table_d, lock):
    """Normalised shear force F_norm(γ, γ_max), N/m."""
    return (yarn_fnorm(gamma, poly, table_x, table_y, table_d, lock)
            + stitch_fnorm(gamma, gamma_max, stitch))


@njit(cache=True)
def shear_moment(gamma, gamma_max, poly, stitch, table_x, table_y, table_d, lock):
    """Energy-consistent shear moment C = ∂Ψ_s/∂γ = F_norm(γ)·cos γ, N/m."""
    return shear_fnorm(gamma, gamma_max, poly, stitch, table_x, table_y,
                       table_d, lock) * math.cos(gamma)


@njit(cache=True)
def _yarn_moment_integral_segment(a, b, poly, table_x, table_y, table_d):
    """∫_a^b (poly + table)(g)·cos g dg on a segment where the integrand is smooth."""
    half = 0.5 * (b - a)
    mid = 0.5 * (b + a)
    s = 0.0
    for q in range(_GAUSS_X.shape[0]):
        g = mid + half * _GAUSS_X[q]
        f = poly_value(poly, g) + table_value(table_x, table_y, table_d, g)
        s += _GAUSS_W[q] * f * math.cos(g)
    return s * half


@njit(cache=True)
def _yarn_moment_integral(a, b, poly, table_x, table_y, table_d):
    """∫_a^b (poly + table)(g)·cos g dg for a ≤ b, split at the table knots."""
    total = 0.0
    lo = a
    for j in range(table_x.shape[0]):
        x = table_x[j]
        if lo < x < b:
            total += _yarn_moment_integral_segment(lo, x, poly, table_x, table_y, table_d)
            lo = x
    total += _yarn_moment_integral_segment(lo, b, poly, table_x, table_y, table_d)
    return total


@njit(cache=True)
def shear_energy(gamma, gamma_max, poly, stitch, table_x, table_y, table_d, lock):
    """Stored shear energy Ψ_s(γ) = ∫_0^γ C dγ', J/m², damage frozen at max(γ_max, γ).

    With the history held fixed, ∂Ψ_s/∂γ equals :func:`shear_moment`. Energy dissipated
    by stitch damage is not part of the stored energy (the solver accounts it as the
    difference between work done and energy stored).
    """
    # the calibrated part up to the locking angle by quadrature, the linear moment of
    # the locking continuation beyond it in closed form
    inner = min(max(gamma, lock[LOCK_NEG_ANGLE]), lock[LOCK_POS_ANGLE])
    if inner >= 0.0:
        yarn = _yarn_moment_integral(0.0, inner, poly, table_x, table_y, table_d)
    else:
        yarn = -_yarn_moment_integral(inner, 0.0, poly, table_x, table_y, table_d)
    beyond = gamma - inner
    if gamma < lock[LOCK_NEG_ANGLE]:
        yarn += beyond * (lock[LOCK_NEG_MOMENT] + 0.5 * lock[LOCK_NEG_SLOPE] * beyond)
    elif gamma > lock[LOCK_POS_ANGLE]:
        yarn += beyond * (lock[LOCK_POS_MOMENT] + 0.5 * lock[LOCK_POS_SLOPE] * beyond)
    peak = stitch[STITCH_PEAK]
    slack = stitch[STITCH_SLACK]
    if peak == 0.0 or gamma <= slack:
        return yarn
    intact = stitch_intact_fraction(max(gamma_max, gamma), stitch)
    slope = stitch[STITCH_SLOPE]
    # ∫_s^γ (g − s) cos g dg = (γ − s) sin γ + cos γ − cos s
    lin = (gamma - slack) * math.sin(gamma) + math.cos(gamma) - math.cos(slack)
    return yarn + intact * slope * lin


@njit(cache=True, inline="always")
def yarn_tension(strain, tension_stiffness, compression_ratio):
    """Yarn tension per unit width T = E·t·ε (ε ≥ 0) or κ·E·t·ε (ε < 0), N/m."""
    if strain >= 0.0:
        return tension_stiffness * strain
    return compression_ratio * tension_stiffness * strain


@njit(cache=True)
def yarn_energy(strain, tension_stiffness, compression_ratio):
    """Stored yarn energy per unit reference area Ψ_f = ½·E·t·ε² (× κ in compression), J/m²."""
    e = 0.5 * tension_stiffness * strain * strain
    if strain >= 0.0:
        return e
    return compression_ratio * e


@njit(cache=True)
def evaluate_on_array(gammas, gamma_maxes, quantity, poly, stitch, table_x, table_y,
                      table_d, lock, out):
    """Fill ``out`` [n] with a law quantity at ``gammas`` [n] and histories [n].

    quantity: 0 = F_norm, 1 = moment C, 2 = stored energy, 3 = stitch part of F_norm,
    4 = intact stitch fraction 1 − D at the history max(γ_max, γ).
    """
    for i in range(gammas.shape[0]):
        g = gammas[i]
        gm = gamma_maxes[i]
        if quantity == 0:
            out[i] = shear_fnorm(g, gm, poly, stitch, table_x, table_y, table_d, lock)
        elif quantity == 1:
            out[i] = shear_moment(g, gm, poly, stitch, table_x, table_y, table_d, lock)
        elif quantity == 2:
            out[i] = shear_energy(g, gm, poly, stitch, table_x, table_y, table_d, lock)
        elif quantity == 3:
            out[i] = stitch_fnorm(g, gm, stitch)
        else:
            out[i] = stitch_intact_fraction(max(gm, g), stitch)
