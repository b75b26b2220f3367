"""Tools read from triangulated surfaces: the signed-distance grid against the analytic
shapes it triangulates, and the refusal of meshes that cannot bound a solid."""

from __future__ import annotations

from pathlib import Path

import meshio
import numpy as np
import pytest

from drapesim.contact.shapes import Box, HemisphericalPunch, Pose, Tool, rotation_about
from drapesim.contact.surface_mesh import TriangulatedSurface
from drapesim.errors import InputError

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
PUNCH_STL = EXAMPLES / "hemisphere_punch.stl"
RADIUS = 0.05
SEGMENTS, RINGS = 128, 40
"""The shipped punch's triangulation (examples/make_tool_surfaces.py)."""


def _evaluate(tool, points, offset=0.0):
    d = np.empty(len(points))
    n = np.empty((len(points), 3))
    tool.distance(np.ascontiguousarray(points), offset, d, n)
    return d, n


@pytest.fixture(scope="module")
def punch_surface():
    return TriangulatedSurface.from_file(PUNCH_STL, units="mm")


def _box_triangles(size):
    """The 12 outward triangles of a box of edge lengths ``size`` centred on 0."""
    hx, hy, hz = (0.5 * s for s in size)
    v = np.array([[x, y, z] for z in (-hz, hz) for y in (-hy, hy) for x in (-hx, hx)])
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2),
             (1, 3, 7, 5)]
    tris = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    return v, np.array(tris, dtype=np.int64)


def test_stl_punch_matches_the_analytic_hemisphere_within_the_triangulation_error(
        punch_surface):
    stl = Tool(punch_surface)
    analytic = Tool(HemisphericalPunch(RADIUS, axis=-1))
    rng = np.random.default_rng(1)
    u = rng.normal(size=(20000, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    u[:, 2] = -np.abs(u[:, 2])  # the dome, below the sphere's centre
    points = np.array([0.0, 0.0, RADIUS]) + u * (RADIUS + rng.uniform(-1e-3, 1e-3, (20000, 1)))
    d_stl, n_stl = _evaluate(stl, points)
    d, n = _evaluate(analytic, points)
    # the facets lie inside the sphere by at most the chord height of their longest
    # edge, ℓ²/(8R) with ℓ the diagonal of a 2πR/128 × (π/2)R/40 cell; the grid's
    # trilinear interpolation adds about h²/(8R) (h = 0.5 mm)
    edge = np.hypot(2 * np.pi * RADIUS / SEGMENTS, 0.5 * np.pi * RADIUS / RINGS)
    bound = edge**2 / (8 * RADIUS) + (0.5e-3) ** 2 / (8 * RADIUS)
    err = d_stl - d
    assert err.max() <= bound and err.min() >= -0.1 * bound
    # normals: within the facets' tilt against the sphere, half an angular cell
    angle = np.degrees(np.arccos(np.clip(np.sum(n_stl * n, axis=1), -1.0, 1.0)))
    assert angle.max() < 1.5 * 360.0 / SEGMENTS
    # signs far from the surface: deep inside negative, outside positive
    d_in, _ = _evaluate(stl, np.array([[0.0, 0.0, 0.03], [0.0, 0.0, 0.06]]))
    assert np.all(d_in < -1e-3)
    d_out, _ = _evaluate(stl, np.array([[0.0, 0.0, -0.01], [0.07, 0.0, 0.02],
                                        [0.3, 0.0, 0.0]]))
    np.testing.assert_allclose(d_out[[0, 2]].clip(max=2e-3), 2e-3)
    assert d_out[1] > 0.0


def test_a_triangulated_box_is_the_analytic_box_near_its_faces():
    size = (0.08, 0.05, 0.03)
    v, t = _box_triangles(size)
    surface = TriangulatedSurface.from_triangles(v, t, grid_spacing_m=1e-3)
    pose = Pose((0.01, 0.0, -0.02), rotation_about((0, 1, 1), 30.0))
    stl, analytic = Tool(surface, pose), Tool(Box(size), pose)
    rng = np.random.default_rng(4)
    # points near the top face, away from its edges: the distance is linear there,
    # which trilinear interpolation reproduces
    local = np.column_stack([rng.uniform(-0.03, 0.03, 500), rng.uniform(-0.015, 0.015, 500),
                             0.015 + rng.uniform(-1e-3, 1e-3, 500)])
    world = local @ pose.matrix.T + np.asarray(pose.origin_m)
    d_stl, n_stl = _evaluate(stl, world)
    d, n = _evaluate(analytic, world)
    np.testing.assert_allclose(d_stl, d, atol=1e-12)
    np.testing.assert_allclose(n_stl, n, atol=1e-9)


def _write(tmp_path, name, v, t, cell="triangle"):
    path = tmp_path / name
    meshio.write(path, meshio.Mesh(v, [(cell, t)]), binary=True) if name.endswith(".stl") \
        else meshio.write(path, meshio.Mesh(v, [(cell, t)]))
    return path


def test_bad_surfaces_are_refused_with_the_file_named(tmp_path):
    v, t = _box_triangles((80.0, 50.0, 30.0))  # millimetres
    ok = _write(tmp_path, "box.stl", v, t)
    surface = TriangulatedSurface.from_file(ok, units="mm", grid_spacing_m=2e-3)
    assert surface.vertices_m.max() == pytest.approx(0.04)
    cases = {
        "open.stl": (v, t[1:], "not closed"),
        "flipped.stl": (v, t[:, ::-1], "point into the solid"),
        "inconsistent.stl": (v, np.vstack([t[:1, ::-1], t[1:]]), "orientation"),
        "metres.stl": (v * 1e-3, t, "looks like metres"),
    }
    for name, (verts, tris, message) in cases.items():
        path = _write(tmp_path, name, verts, tris)
        with pytest.raises(InputError, match=message) as err:
            TriangulatedSurface.from_file(path, units="mm", grid_spacing_m=2e-3)
        assert name in str(err.value)
    with pytest.raises(InputError, match="looks like millimetres"):
        TriangulatedSurface.from_file(ok, units="m")
    quads = _write(tmp_path, "quads.obj", v, np.array([[0, 2, 3, 1]]), cell="quad")
    with pytest.raises(InputError, match="triangles only"):
        TriangulatedSurface.from_file(quads)
    with pytest.raises(InputError, match="no such file"):
        TriangulatedSurface.from_file(tmp_path / "missing.stl")
    garbage = tmp_path / "garbage.stl"
    garbage.write_text("solid nothing\n this is not a facet\n")
    with pytest.raises(InputError, match="garbage.stl"):
        TriangulatedSurface.from_file(garbage)


@pytest.mark.parametrize("name, facing", [("die_platen.stl", 1), ("holder_platen.stl", -1)])
def test_the_shipped_platens_are_the_analytic_holed_platens(name, facing):
    from drapesim.contact.shapes import HoledPlaten

    surface = TriangulatedSurface.from_file(EXAMPLES / name, grid_spacing_m=1e-3)
    stl, analytic = Tool(surface), Tool(HoledPlaten(0.052, 0.005, facing=facing))
    rng = np.random.default_rng(8)
    r, phi = rng.uniform(0.065, 0.2, 2000), rng.uniform(0.0, 2 * np.pi, 2000)
    # over the flat face, away from the rounded edge: the distance is linear there
    z = facing * rng.uniform(-1e-3, 1.5e-3, 2000)
    face = np.column_stack([r * np.cos(phi), r * np.sin(phi), z])
    d_stl, n_stl = _evaluate(stl, face)
    d, n = _evaluate(analytic, face)
    np.testing.assert_allclose(d_stl, d, atol=1e-12)
    np.testing.assert_allclose(n_stl, n, atol=1e-9)
    # on the rounded edge, within the facets' and the 1 mm grid's error (measured: 32 µm)
    t = rng.uniform(0.0, 0.5 * np.pi, 2000)
    rr = 0.057 - (0.005 + rng.uniform(-5e-4, 5e-4, 2000)) * np.cos(t)
    zz = facing * (-0.005 + 0.005 * np.sin(t))
    edge = np.column_stack([rr * np.cos(phi), rr * np.sin(phi), zz])
    err = np.abs(_evaluate(stl, edge)[0] - _evaluate(analytic, edge)[0])
    assert err.max() < 50e-6
