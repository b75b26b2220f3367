"""Grid strain analysis (spec §8) on constructed grids with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from drapesim.mesh import square_ply_mesh
from drapesim.post.grid import GRID_CSV_HEADER, grid_csv, gsa_shear_deg, track_grid


def _tracked(element_size_m):
    mesh = square_ply_mesh(0.3, element_size_m)
    g1, g2 = mesh.elem_G[0]
    return mesh, track_grid(mesh.node_X, mesh.elem_nodes, g1, g2)


def test_grid_of_a_300_mm_ply_has_961_points_counted_from_the_corner():
    mesh, grid = _tracked(0.0075)  # grid points fall inside elements, not on nodes
    assert len(grid.row) == 961
    x = grid.positions_m(mesh.node_X)
    corner = (grid.row == 0) & (grid.col == 0)
    np.testing.assert_allclose(x[corner][0], [-0.15, -0.15, 0.0], atol=1e-12)
    # row counts along G1 (x here), col along G2 (y)
    np.testing.assert_allclose(x[:, 0], -0.15 + 0.01 * grid.row, atol=1e-12)
    np.testing.assert_allclose(x[:, 1], -0.15 + 0.01 * grid.col, atol=1e-12)


@pytest.mark.parametrize("gamma_deg", [-35.0, 12.5, 40.0])
def test_planar_grid_under_simple_shear_and_shift(gamma_deg):
    # x' = x + tan γ · y + shift: G2 turns towards G1 by γ; bilinear interpolation of an
    # affine map is exact, so the tracked points and their GSA angle are known exactly
    mesh, grid = _tracked(0.0075)
    shear = np.eye(3)
    shear[0, 1] = np.tan(np.radians(gamma_deg))
    shift = np.array([0.012, -0.004, 0.031])
    moved = mesh.node_X @ shear.T + shift
    reference = grid.positions_m(mesh.node_X)
    x = grid.positions_m(moved)
    np.testing.assert_allclose(x * 1e3, (reference @ shear.T + shift) * 1e3, atol=0.01)
    g = gsa_shear_deg(grid.row, grid.col, x)
    np.testing.assert_allclose(g, gamma_deg, atol=0.05)


def test_grid_wrapped_on_a_cylinder_stays_orthogonal():
    # the grid lines along the cylinder's axis and around it stay perpendicular: GSA
    # shear 0 everywhere, though the points move out of the plane
    radius = 0.08
    mesh, grid = _tracked(0.01)  # grid points on nodes: tracked exactly
    X = mesh.node_X
    wrapped = np.column_stack([radius * np.sin(X[:, 0] / radius), X[:, 1],
                               radius * (1.0 - np.cos(X[:, 0] / radius))])
    x = grid.positions_m(wrapped)
    assert np.ptp(x[:, 2]) > 0.05
    np.testing.assert_allclose(gsa_shear_deg(grid.row, grid.col, x), 0.0, atol=0.05)


def test_missing_points_use_one_sided_lines_or_none():
    rows, cols = np.meshgrid(np.arange(3), np.arange(3), indexing="ij")
    row, col = rows.ravel(), cols.ravel()
    xyz = np.column_stack([row * 10.0 + np.tan(0.2) * col * 10.0, col * 10.0, 0 * row])
    keep = ~((row == 1) & (col == 0))  # one point missing
    g = gsa_shear_deg(row[keep], col[keep], xyz[keep])
    # (0, 0) and (2, 0) lost their only neighbour along G1; the others use one-sided
    # or central lines and see the shear exactly
    alone = (col[keep] == 0)
    assert np.isnan(g[alone]).all()
    np.testing.assert_allclose(g[~alone], np.degrees(0.2), atol=1e-9)
    # a point without neighbours along one direction has no angle
    lone = gsa_shear_deg(np.array([0, 0]), np.array([0, 1]), np.zeros((2, 3)))
    assert np.isnan(lone).all()
    with pytest.raises(ValueError):
        gsa_shear_deg(np.array([0, 0]), np.array([0, 0]), np.zeros((2, 3)))


def test_grid_csv_format():
    text = grid_csv(np.array([0, 1]), np.array([0, 0]), np.array([[0.001, 0.002, 0.0],
                                                                    [0.011, 0.002, 0.0]]),
                    np.array([1.5, np.nan]))
    lines = text.splitlines()
    assert lines[0] == GRID_CSV_HEADER == "row,col,x_mm,y_mm,z_mm,shear_deg"
    assert lines[1] == "0,0,1.0000,2.0000,0.0000,1.5000"
    assert lines[2] == "1,0,11.0000,2.0000,0.0000,"


@pytest.mark.parametrize("orientation_deg, stitch_deg", [(0.0, 30.0), (20.0, 45.0)])
def test_grid_points_sit_where_the_lattice_puts_them_when_the_yarns_cross_the_mesh(
        orientation_deg, stitch_deg):
    # yarns not along the mesh lines: an element is a parallelogram in the yarns'
    # coordinates, and the box test alone would hand a point to a neighbour (its
    # weights then clamped to that neighbour's edge)
    mesh = square_ply_mesh(0.3, 0.0075, orientation_deg=orientation_deg,
                           stitch_angle_deg=stitch_deg)
    g1, g2 = mesh.elem_G[0]
    grid = track_grid(mesh.node_X, mesh.elem_nodes, g1, g2)
    x = grid.positions_m(mesh.node_X)
    assert len(grid.row) > 500
    # each point's yarn coordinates are its lattice indices times the spacing
    a0, b0 = (mesh.node_X @ g1).min(), (mesh.node_X @ g2).min()
    np.testing.assert_allclose(x @ g1, a0 + 0.01 * grid.row, atol=1e-12)
    np.testing.assert_allclose(x @ g2, b0 + 0.01 * grid.col, atol=1e-12)
