"""Rigid tools as shapes at poses: exact signed distances, unit normals equal to the
distance gradient, rotated and moved poses, and the motion's surface velocity."""

from __future__ import annotations

import numpy as np
import pytest

from drapesim.contact.shapes import (
    Box,
    Cylinder,
    HemisphericalPunch,
    HoledPlaten,
    Plane,
    Pose,
    Tool,
    rotation_about,
)
from drapesim.errors import InputError

TOOLS = {
    "punch": Tool(HemisphericalPunch(radius_m=0.05)),
    "downward punch": Tool(HemisphericalPunch(radius_m=0.05, axis=-1)),
    "lower platen": Tool(HoledPlaten(hole_radius_m=0.052, fillet_radius_m=0.005, facing=1)),
    "upper platen": Tool(HoledPlaten(hole_radius_m=0.052, fillet_radius_m=0.005, facing=-1),
                         Pose((0.0, 0.0, 0.001))),
    "plane": Tool(Plane(), Pose((0.0, 0.0, -0.01))),
    "cylinder": Tool(Cylinder(radius_m=0.03, length_m=0.05)),
    "box": Tool(Box(size_m=(0.08, 0.05, 0.03))),
    "tilted box": Tool(Box(size_m=(0.08, 0.05, 0.03)),
                       Pose((0.01, -0.02, 0.005), rotation_about((1, 2, 3), 35.0))),
    "tilted punch": Tool(HemisphericalPunch(radius_m=0.04, axis=-1),
                         Pose((0.0, 0.01, 0.02), rotation_about((1, 0, 0), 20.0)),
                         direction=(0.0, -np.sin(np.radians(20.0)), -np.cos(np.radians(20.0)))),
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
    assert smooth.mean() > 0.85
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


def test_known_distances_of_plane_cylinder_and_box():
    d, n = _evaluate(TOOLS["plane"], np.array([[0.3, -0.2, 0.0], [0.0, 0.0, -0.04]]))
    np.testing.assert_allclose(d, [0.01, -0.03], atol=1e-15)
    np.testing.assert_allclose(n, [[0, 0, 1], [0, 0, 1]])
    cyl = TOOLS["cylinder"]  # radius 30 mm, from z = −25 to +25 mm
    pts = np.array([[0.04, 0.0, 0.0], [0.0, 0.0, 0.03], [0.0, 0.04, 0.035], [0.01, 0, 0.0]])
    d, n = _evaluate(cyl, pts)
    np.testing.assert_allclose(d, [0.01, 0.005, np.hypot(0.01, 0.01), -0.02], atol=1e-15)
    np.testing.assert_allclose(n[2], [0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-12)
    box = TOOLS["box"]  # half-extents 40, 25, 15 mm
    pts = np.array([[0.05, 0.0, 0.0], [0.05, 0.035, 0.0], [0.0, 0.0, 0.0], [0.0, -0.02, 0.0]])
    d, n = _evaluate(box, pts)
    np.testing.assert_allclose(d, [0.01, np.hypot(0.01, 0.01), -0.015, -0.005], atol=1e-15)
    np.testing.assert_allclose(n[3], [0, -1, 0])


@pytest.mark.parametrize("name", ["tilted box", "tilted punch"])
def test_a_pose_moves_and_turns_the_shape_rigidly(name):
    # a point carried with the pose keeps its distance, its normal turns with the pose
    tool = TOOLS[name]
    aligned = Tool(tool.shape)
    rng = np.random.default_rng(2)
    local = rng.uniform(-0.06, 0.06, size=(200, 3))
    r, o = tool.pose.matrix, np.asarray(tool.pose.origin_m)
    d0, n0 = _evaluate(aligned, local)
    d, n = _evaluate(tool, local @ r.T + o)
    np.testing.assert_allclose(d, d0, atol=1e-15)
    np.testing.assert_allclose(n, n0 @ r.T, atol=1e-12)
    # moved by u along its direction, at the points moved with it
    u = 0.013
    d, _ = _evaluate(tool, local @ r.T + o + u * np.asarray(tool.direction), offset=u)
    np.testing.assert_allclose(d, d0, atol=1e-15)


def test_surface_velocity_and_support():
    punch = TOOLS["tilted punch"]
    np.testing.assert_allclose(punch.surface_velocity(2.0), 2.0 * np.asarray(punch.direction))
    # the tilted punch's apex is its farthest point along its own axis
    axis = punch.pose.matrix @ np.array([0.0, 0.0, -1.0])
    assert punch.support(axis) == pytest.approx(np.asarray(punch.pose.origin_m) @ axis)
    assert TOOLS["box"].support(np.array([0.0, 0.0, 1.0])) == pytest.approx(0.015)
    assert TOOLS["cylinder"].support(np.array([1.0, 0.0, 0.0])) == pytest.approx(0.03)


def test_bad_geometry_is_refused():
    with pytest.raises(InputError):
        HemisphericalPunch(radius_m=-1.0)
    with pytest.raises(InputError):
        HoledPlaten(hole_radius_m=0.05, fillet_radius_m=0.06, facing=1)
    with pytest.raises(InputError):
        Box(size_m=(0.1, 0.0, 0.1))
    with pytest.raises(InputError, match="rotation"):
        Pose((0.0, 0.0, 0.0), rotation=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(InputError, match="unit vector"):
        Tool(Plane(), direction=(0.0, 0.0, 2.0))
