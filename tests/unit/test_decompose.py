"""The yarn/stitch decomposition refuses a fitted law the kernels cannot use."""

import numpy as np
import pytest

from drapesim.characterise.fit import decompose
from drapesim.characterise.reduce import GroupAverage
from drapesim.errors import InputError
from drapesim.materials import StitchLaw, ncf_law


def _averages(yarn_coefficients):
    stitch = ncf_law([1.0], StitchLaw(0.06, 0.5, 0.75, 880.0))
    grid = np.linspace(0.0, 1.0, 101)
    out = {}
    for direction, sign in (("positive", 1.0), ("negative", -1.0)):
        gamma = sign * grid
        yarn = sign * np.polynomial.polynomial.polyval(grid, [0.0, *yarn_coefficients])
        stitched = yarn + stitch.stitch_fnorm(gamma)
        for flag, values in ((True, stitched), (False, yarn)):
            out[(direction, flag)] = GroupAverage(direction, flag, gamma, values,
                                                  np.zeros_like(gamma))
    return out


def test_a_growing_yarn_curve_is_recovered():
    coefficients = [112.19, 94.73, 137.06, -65.56, 29.56]
    law = decompose(_averages(coefficients)).law
    np.testing.assert_allclose(law.poly_N_per_m, coefficients, rtol=1e-6, atol=1e-6)


def test_a_yarn_curve_falling_from_zero_is_refused():
    # the unstitched tests' force has the wrong sign at small shear (e.g. a zero offset)
    with pytest.raises(InputError) as err:
        decompose(_averages([-40.0, 0.0, 300.0]))
    assert "fitted yarn rotation" in str(err.value) and "does not grow" in str(err.value)
