"""Structured quad meshes of plies and specimens, with yarn reference directions.

A :class:`PlyMesh` is the geometry only: node positions, 4-node elements (counter-
clockwise seen from +z) and, per element, the reference yarn directions G1, G2 and which
yarn families the element carries.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drapesim.errors import InputError


@dataclass(frozen=True)
class PlyMesh:
    node_X: np.ndarray
    """Reference node positions [m], shape [node_count, 3], float64."""
    elem_nodes: np.ndarray
    """Element connectivity, shape [element_count, 4], int64, counter-clockwise."""
    elem_G: np.ndarray
    """Reference yarn directions G1, G2 (unit), shape [element_count, 2, 3], float64."""
    elem_yarn_present: np.ndarray
    """Which yarn families an element carries, shape [element_count, 2], float64 (1/0)."""

    @property
    def node_count(self) -> int:
        return int(self.node_X.shape[0])

    @property
    def element_count(self) -> int:
        return int(self.elem_nodes.shape[0])


def yarn_directions(orientation_deg: float, stitch_angle_deg: float = 45.0):
    """G1, G2 (unit 3-vectors in the xy-plane) for a ply whose G1 lies at
    ``orientation_deg`` from x and whose stitch bisects G1 and G2 at
    ``orientation_deg + stitch_angle_deg`` (spec §1: S ∥ G1 + G2, so G2 is G1 turned by
    twice the stitch angle, 90° for a pillar stitch at 45°)."""
    a1 = np.radians(orientation_deg)
    a2 = a1 + 2.0 * np.radians(stitch_angle_deg)
    g1 = np.array([np.cos(a1), np.sin(a1), 0.0])
    g2 = np.array([np.cos(a2), np.sin(a2), 0.0])
    g2[np.abs(g2) < 1e-15] = 0.0
    g1[np.abs(g1) < 1e-15] = 0.0
    return g1, g2


def grid_mesh(x_edges_m: np.ndarray, y_edges_m: np.ndarray, g1, g2,
              keep: np.ndarray | None = None,
              yarn_present: np.ndarray | None = None) -> PlyMesh:
    """A structured mesh on the grid of cell edges; ``keep`` [nx, ny] removes cells,
    ``yarn_present`` [nx, ny, 2] sets the yarn families per cell. Unused nodes are
    dropped."""
    nx, ny = len(x_edges_m) - 1, len(y_edges_m) - 1
    if nx < 1 or ny < 1:
        raise InputError("a mesh needs at least one element in each direction")
    keep = np.ones((nx, ny), dtype=bool) if keep is None else keep.astype(bool)
    if yarn_present is None:
        yarn_present = np.ones((nx, ny, 2))
    ii, jj = np.nonzero(keep)
    node_id = lambda i, j: i * (ny + 1) + j  # noqa: E731
    elems = np.stack([node_id(ii, jj), node_id(ii + 1, jj), node_id(ii + 1, jj + 1),
                      node_id(ii, jj + 1)], axis=1).astype(np.int64)
    gx, gy = np.meshgrid(x_edges_m, y_edges_m, indexing="ij")
    X = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)
    used = np.unique(elems)
    renumber = np.full(X.shape[0], -1, dtype=np.int64)
    renumber[used] = np.arange(used.size)
    elem_G = np.empty((elems.shape[0], 2, 3))
    elem_G[:, 0] = g1
    elem_G[:, 1] = g2
    return PlyMesh(node_X=np.ascontiguousarray(X[used]),
                   elem_nodes=np.ascontiguousarray(renumber[elems]),
                   elem_G=elem_G,
                   elem_yarn_present=np.ascontiguousarray(yarn_present[ii, jj], dtype=float))


def square_ply_mesh(size_m: float, element_size_m: float, orientation_deg: float = 0.0,
                    stitch_angle_deg: float = 45.0, z_m: float = 0.0) -> PlyMesh:
    """A square ply centred on the origin at height z, elements of about
    ``element_size_m`` (the count is rounded so that they tile the ply exactly)."""
    if not element_size_m > 0 or not size_m > 0:
        raise InputError("ply size and element size must be positive")
    n = max(1, int(round(size_m / element_size_m)))
    edges = np.linspace(-0.5 * size_m, 0.5 * size_m, n + 1)
    g1, g2 = yarn_directions(orientation_deg, stitch_angle_deg)
    return _at_height(grid_mesh(edges, edges, g1, g2), z_m)


def _at_height(mesh: PlyMesh, z_m: float) -> PlyMesh:
    """The flat mesh ``mesh`` (at z = 0) moved to height ``z_m``."""
    if not z_m:
        return mesh
    X = mesh.node_X.copy()
    X[:, 2] = z_m
    return PlyMesh(X, mesh.elem_nodes, mesh.elem_G, mesh.elem_yarn_present)


def outline_cells(outline_m, element_size_m: float):
    """The grid of a polygonal blank: cell edges over its bounding box, elements of
    about ``element_size_m`` (the counts rounded so that they tile the box exactly),
    and which cells [nx, ny] have their centre inside the polygon (``outline_m`` [k, 2],
    m, in order)."""
    from matplotlib.path import Path

    if not element_size_m > 0:
        raise InputError("element size must be positive")
    pts = np.asarray(outline_m, dtype=float)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    n = np.maximum(1, np.round((hi - lo) / element_size_m).astype(int))
    x_edges = np.linspace(lo[0], hi[0], n[0] + 1)
    y_edges = np.linspace(lo[1], hi[1], n[1] + 1)
    cx, cy = np.meshgrid(0.5 * (x_edges[:-1] + x_edges[1:]), 0.5 * (y_edges[:-1] + y_edges[1:]),
                         indexing="ij")
    keep = Path(pts).contains_points(np.column_stack([cx.ravel(), cy.ravel()]))
    return x_edges, y_edges, keep.reshape(cx.shape)


def outline_ply_mesh(outline_m, element_size_m: float, orientation_deg: float = 0.0,
                     stitch_angle_deg: float = 45.0, z_m: float = 0.0) -> PlyMesh:
    """A ply of any polygonal outline at height z: the structured grid over its bounding
    box (outline_cells) without the cells whose centre lies outside (a staircase edge,
    one element fine)."""
    x_edges, y_edges, keep = outline_cells(outline_m, element_size_m)
    if not keep.any():
        raise InputError("the blank's outline holds no element centre at this element size")
    g1, g2 = yarn_directions(orientation_deg, stitch_angle_deg)
    return _at_height(grid_mesh(x_edges, y_edges, g1, g2, keep=keep), z_m)
