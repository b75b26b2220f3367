"""Rigid tools: exact signed distances, unit normals equal to the distance gradient."""

from __future__ import annotations

import numpy as np
import pytest

from drapesim.errors import InputError
from drapesim.tools import HemisphericalPunch, HoledPlaten

TOOLS = {
    "punch": HemisphericalPunch(radius_m=0.05, apex_z_m=0.0),
    "downward punch": HemisphericalPunch(radius_m=0.05, apex_z_m=0.0, axis=-1),
    "lower platen": HoledPlaten(hole_radius_m=0.052, fillet_radius_m=0.005, face_z_m=0.0,
                                facing=1),
    "upper platen": HoledPlaten(hole_radius_m=0.052, fillet_radius_m=0.005,
                                face_z_m=0.001, facing=-1),
}


def _evaluate(tool, points, offset=0.0):
    d = np.empty(len(points))
    n = np.empty((len(points), 3))
    tool.distance(np.ascontiguousarray(points), offset, d, n)
    return d, n


@pytest.mark.parametrize("name", sorted(TOOLS))
def test_normal_is_unit_gradient_of_distance(name):
    tool = TOOLS[name]
    rng = np.random.default_rng(5)
    pts = rng.uniform([-0.09, -0.09, -0.06], [0.09, 0.09, 0.06], size=(400, 3))
    d, n = _evaluate(tool, pts)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=1e-12)
    h = 1e-7
    grad = np.empty_like(pts)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        grad[:, k] = (_evaluate(tool, pts + e)[0] - _evaluate(tool, pts - e)[0]) / (2 * h)
    # away from the medial axis (where the gradient jumps), gradient = normal
    smooth = np.linalg.norm(grad, axis=1) > 0.999
    assert smooth.mean() > 0.9
    np.testing.assert_allclose(grad[smooth], n[smooth], atol=1e-5)


def test_known_distances():
    punch = TOOLS["punch"]
    pts = np.array([[0, 0, 0.01], [0.06, 0, -0.05], [0.03, 0.04, -0.05], [0, 0, -0.02]])
    d, n = _evaluate(punch, pts, offset=0.0)
    # apex at z = 0: 10 mm above it; 10 mm beside the shank; on the sphere; inside
    np.testing.assert_allclose(d, [0.01, 0.01, 0.0, -0.02], atol=1e-15)
    np.testing.assert_allclose(n[0], [0, 0, 1])
    d, _ = _evaluate(punch, pts[:1], offset=0.004)
    assert d[0] == pytest.approx(0.006)
    lower = TOOLS["lower platen"]
    pts = np.array([[0.1, 0, 0.002], [0.0, 0, 0.002], [0.057, 0, 0.0], [0.052, 0, -0.02]])
    d, n = _evaluate(lower, pts)
    # flat face 2 mm below; hole centre: distance to the fillet; the fillet's end point
    # on the face; on the hole wall
    fillet_centre = np.array([0.057, -0.005])
    expected_1 = np.hypot(0.0 - fillet_centre[0], 0.002 - fillet_centre[1]) - 0.005
    np.testing.assert_allclose(d, [0.002, expected_1, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(n[0], [0, 0, 1])
    np.testing.assert_allclose(n[3], [-1, 0, 0], atol=1e-12)
    upper = TOOLS["upper platen"]
    d, n = _evaluate(upper, np.array([[0.1, 0.0, 0.0]]))
    assert d[0] == pytest.approx(0.001) and n[0, 2] == pytest.approx(-1.0)


def test_bad_geometry_is_refused():
    with pytest.raises(InputError):
        HemisphericalPunch(radius_m=-1.0, apex_z_m=0.0)
    with pytest.raises(InputError):
        HoledPlaten(hole_radius_m=0.05, fillet_radius_m=0.06, face_z_m=0, facing=1)
