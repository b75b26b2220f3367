"""The membrane kernel's inlined arcsine against libm's."""

import math

import numpy as np

from drapesim.kernels.arcsine import COEFFICIENTS, arcsine, fit_coefficients


def test_arcsine_within_two_ulp_of_libm_over_the_whole_domain():
    rng = np.random.default_rng(7)
    samples = np.concatenate([
        rng.uniform(-1.0, 1.0, 50_000),
        rng.uniform(-1e-4, 1e-4, 5_000),                # the series' leading term
        0.5 + rng.uniform(-1e-6, 1e-6, 5_000),          # both sides of the branch switch
        1.0 - 10.0 ** rng.uniform(-12, -1, 5_000),      # near a collapsed element
    ])
    worst = max(abs(arcsine(s) - math.asin(s)) / math.ulp(math.asin(s))
                for s in samples if s != 0.0)
    assert worst <= 2.0


def test_arcsine_is_odd_and_exact_at_the_ends():
    assert arcsine(1.0) == 0.5 * math.pi
    assert arcsine(-1.0) == -0.5 * math.pi
    assert arcsine(0.0) == 0.0
    for s in (1e-300, 0.1, 0.5, 0.7, 0.999):
        assert arcsine(-s) == -arcsine(s)


def test_coefficients_are_the_documented_fit():
    # the polynomial, not its coefficients: the degree-11 least squares is conditioned
    # such that LAPACK builds differ in the higher coefficients (3e-4 relative measured
    # with numpy 2.4.6 against the stored ones) while the polynomial's values agree to
    # the last bit or two (1.7e-16 relative)
    t = np.linspace(0.0, 0.25, 10_001)
    refit = np.polynomial.polynomial.polyval(t, fit_coefficients())
    stored = np.polynomial.polynomial.polyval(t, COEFFICIENTS)
    assert np.max(np.abs(refit - stored) / np.abs(stored)) < 5e-16
