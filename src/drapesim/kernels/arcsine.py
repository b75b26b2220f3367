"""An inlined arcsine for the membrane kernel, within 2 ulp of libm's.

Why not ``math.asin``: numba compiles it to a call into libm, and under the x86-64 calling
convention every vector register is caller-saved, so the twenty-odd live doubles of the
membrane kernel (yarn vectors, tensions, node coordinates) are spilled to the stack and
reloaded around each call. A polynomial evaluated inline costs a dozen fused
multiply-adds and no spills (docs/benchmarks.md has the measured difference).

Method::

    |s| ≤ ½:  asin s = s + s·t·P(t),             t = s²
    |s| > ½:  asin s = π/2 − 2·asin z,           z = √((1 − |s|)/2) ≤ ½

with P(t) = (asin √t − √t)/t^{3/2} = Σ_{n≥1} (2n)!/(4ⁿ (n!)² (2n+1)) · t^{n−1} on
[0, ¼], approximated by a degree-11 polynomial: a least-squares fit at Chebyshev nodes
of the series summed in exact rational arithmetic. ``python -m drapesim.kernels.arcsine``
refits and prints the coefficients and the error against ``math.asin``.
"""

from __future__ import annotations

import math

from numba import njit

_HALF_PI = 0.5 * math.pi

# P(t) = Σ_k _P[k]·t^k on t ∈ [0, 1/4]
_P0 = 0.16666666666666644
_P1 = 0.07500000000022793
_P2 = 0.04464285710006052
_P3 = 0.030381947584777177
_P4 = 0.022372040418279882
_P5 = 0.0173553990477507
_P6 = 0.013927984451437973
_P7 = 0.01188832637700334
_P8 = 0.007739631764215993
_P9 = 0.016229321096128953
_P10 = -0.011084002873351609
_P11 = 0.028419017034945294

COEFFICIENTS = (_P0, _P1, _P2, _P3, _P4, _P5, _P6, _P7, _P8, _P9, _P10, _P11)


@njit(cache=True, inline="always")
def _asin_small(a, t):
    """asin a for 0 ≤ a ≤ ½, t = a² (Estrin's scheme: shorter dependency chains)."""
    t2 = t * t
    t4 = t2 * t2
    t8 = t4 * t4
    q01 = _P0 + _P1 * t
    q23 = _P2 + _P3 * t
    q45 = _P4 + _P5 * t
    q67 = _P6 + _P7 * t
    q89 = _P8 + _P9 * t
    q1011 = _P10 + _P11 * t
    p = (q01 + q23 * t2) + (q45 + q67 * t2) * t4 + (q89 + q1011 * t2) * t8
    return a + a * t * p


@njit(cache=True, inline="always")
def arcsine(s):
    """asin s in rad for −1 ≤ s ≤ 1, within 2 ulp of ``math.asin``."""
    a = abs(s)
    if a <= 0.5:
        r = _asin_small(a, a * a)
    else:
        z2 = 0.5 * (1.0 - a)
        r = _HALF_PI - 2.0 * _asin_small(math.sqrt(z2), z2)
    return math.copysign(r, s)


def fit_coefficients(degree: int = 11) -> list[float]:
    """Refit P(t) on [0, ¼]: least squares at 4·degree + 40 Chebyshev nodes."""
    from fractions import Fraction

    import numpy as np

    series = [Fraction(math.factorial(2 * n), 4 ** n * math.factorial(n) ** 2 * (2 * n + 1))
              for n in range(1, 120)]

    def p_exact(t: float) -> float:
        tf = Fraction(t)
        total, power = Fraction(0), Fraction(1)
        for a_n in series:  # t ≤ ¼: 119 terms leave a remainder far below 1e-60
            total += a_n * power
            power *= tf
        return float(total)

    count = 4 * degree + 40
    nodes = np.array([0.125 * (1.0 + math.cos(math.pi * (k + 0.5) / count))
                      for k in range(count)])
    values = np.array([p_exact(t) for t in nodes])
    # fit in u = 4t ∈ [0, 1] for a well-conditioned Vandermonde matrix
    vandermonde = np.vander(4.0 * nodes, degree + 1, increasing=True)
    coef_u, *_ = np.linalg.lstsq(vandermonde, values, rcond=None)
    return (coef_u * 4.0 ** np.arange(degree + 1)).tolist()


if __name__ == "__main__":
    import numpy as np

    print("refitted:", fit_coefficients())
    rng = np.random.default_rng(0)
    samples = np.concatenate([rng.uniform(-1.0, 1.0, 200_000), np.linspace(-1.0, 1.0, 20_001)])
    ulps = [abs(arcsine(x) - math.asin(x)) / math.ulp(math.asin(x)) for x in samples if x != 0.0]
    print(f"error against math.asin: max {max(ulps):.0f} ulp, mean {np.mean(ulps):.2f} ulp")
