"""Grid strain analysis (spec §8): the 10 mm grid on a ply's face, tracked as material
points, and its shear angles computed the way they are from a measured grid.

Grid: the lattice corner + i·s·G1 + j·s·G2 (s the spacing, i = ``row`` counted along G1,
j = ``col`` along G2, from 0 at the blank corner) inside the blank; 31 × 31 = 961 points
on a 300 mm [0°/90°] ply. Each point is located once in the reference mesh (element and
bilinear weights); its current position is the same combination of the element's
current node positions.

GSA shear angle at an intersection: 90° minus the angle between the two grid lines
through it, the lines' directions taken from the neighbouring points (central
differences; one-sided where a neighbour is missing or off the grid). With t1 along G1
and t2 along G2 this is γ = 90° − ∠(t1, t2), signed as in spec §1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GRID_SPACING_MM = 10.0


@dataclass(frozen=True)
class TrackedGrid:
    """Grid points of one ply located in its reference mesh."""

    row: np.ndarray
    """[p] int, index along G1."""
    col: np.ndarray
    """[p] int, index along G2."""
    element_nodes: np.ndarray
    """[p, 4] int, the nodes of the element holding each point (global node numbers)."""
    weights: np.ndarray
    """[p, 4] bilinear weights of the point in that element."""

    def positions_m(self, node_x: np.ndarray) -> np.ndarray:
        """Current positions [p, 3] (m) from the current node positions [n, 3]."""
        return np.einsum("pa,pak->pk", self.weights, node_x[self.element_nodes])


def track_grid(node_X: np.ndarray, elem_nodes: np.ndarray, g1: np.ndarray, g2: np.ndarray,
               spacing_m: float = GRID_SPACING_MM * 1e-3) -> TrackedGrid:
    """Locate the yarn-aligned grid of a flat ply in its reference mesh.

    node_X [n, 3] reference positions (m) of the ply's nodes (global numbering is kept);
    elem_nodes [m, 4] the ply's elements, counter-clockwise; g1, g2 the ply's reference
    yarn directions (unit, in the ply plane). Points are those within the blank (to a
    tolerance of 1e-6 of the spacing).
    """
    used = np.unique(elem_nodes)
    X = node_X[used]
    a = X @ g1
    b = X @ g2
    tol = 1e-6 * spacing_m
    a0, b0 = a.min(), b.min()
    rows = np.arange(int(np.floor((a.max() - a0 + tol) / spacing_m)) + 1)
    cols = np.arange(int(np.floor((b.max() - b0 + tol) / spacing_m)) + 1)
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    rr, cc = rr.ravel(), cc.ravel()
    pa = a0 + rr * spacing_m
    pb = b0 + cc * spacing_m
    # element-local coordinates: the reference plies are structured quads, rectangles
    # in the plane, so parallelograms in (a, b): the centre-tangent inverse is exact
    corners_a = node_X[elem_nodes] @ g1
    corners_b = node_X[elem_nodes] @ g2
    lo_a, hi_a = corners_a.min(axis=1), corners_a.max(axis=1)
    lo_b, hi_b = corners_b.min(axis=1), corners_b.max(axis=1)
    keep_row, keep_col, nodes, weights = [], [], [], []
    for r, c, x_a, x_b in zip(rr, cc, pa, pb, strict=True):
        inside = np.flatnonzero((lo_a - tol <= x_a) & (x_a <= hi_a + tol)
                                & (lo_b - tol <= x_b) & (x_b <= hi_b + tol))
        # the box test admits neighbours of the holding element where the elements are
        # parallelograms in (a, b) (yarns not along the mesh lines): keep the first
        # whose local coordinates lie within it
        e = next((int(k) for k in inside
                  if _inside_element(corners_a[k], corners_b[k], x_a, x_b, 1e-6)), None)
        if e is None:
            continue
        w = _bilinear_weights(corners_a[e], corners_b[e], x_a, x_b)
        keep_row.append(r)
        keep_col.append(c)
        nodes.append(elem_nodes[e])
        weights.append(w)
    return TrackedGrid(np.array(keep_row), np.array(keep_col), np.array(nodes),
                       np.array(weights))


def _local_coordinates(ca: np.ndarray, cb: np.ndarray, pa: float, pb: float):
    """(ξ, η) of (pa, pb) in the quad with corner coordinates (ca, cb) [4] (a
    parallelogram: the centre-tangent inverse is exact); within [−1, 1]² inside it."""
    centre = np.array([ca.mean(), cb.mean()])
    u = 0.25 * np.array([-ca[0] + ca[1] + ca[2] - ca[3], -cb[0] + cb[1] + cb[2] - cb[3]])
    w = 0.25 * np.array([-ca[0] - ca[1] + ca[2] + ca[3], -cb[0] - cb[1] + cb[2] + cb[3]])
    return np.linalg.solve(np.column_stack([u, w]), np.array([pa, pb]) - centre)


def _inside_element(ca: np.ndarray, cb: np.ndarray, pa: float, pb: float,
                    tol: float) -> bool:
    xi, eta = _local_coordinates(ca, cb, pa, pb)
    return abs(xi) <= 1.0 + tol and abs(eta) <= 1.0 + tol


def _bilinear_weights(ca: np.ndarray, cb: np.ndarray, pa: float, pb: float) -> np.ndarray:
    """Weights of (pa, pb) in the quad with corner coordinates (ca, cb) [4] (a
    parallelogram), clamped to the element."""
    xi, eta = _local_coordinates(ca, cb, pa, pb)
    xi, eta = np.clip(xi, -1.0, 1.0), np.clip(eta, -1.0, 1.0)
    return 0.25 * np.array([(1 - xi) * (1 - eta), (1 + xi) * (1 - eta), (1 + xi) * (1 + eta),
                            (1 - xi) * (1 + eta)])


def gsa_shear_deg(row: np.ndarray, col: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    """GSA shear angle (deg) at each grid point; NaN where a line direction cannot be
    formed (no neighbour on either side along G1 or G2).

    row, col [p] int grid indices; xyz [p, 3] positions (any length unit). Points may be
    missing from the grid; duplicates are not allowed.
    """
    index = {(int(r), int(c)): k for k, (r, c) in enumerate(zip(row, col, strict=True))}
    if len(index) != len(row):
        raise ValueError("duplicate (row, col) points")
    out = np.full(len(row), np.nan)
    for k, (r, c) in enumerate(zip(row, col, strict=True)):
        t1 = _line_direction(index, xyz, int(r), int(c), 1, 0)
        t2 = _line_direction(index, xyz, int(r), int(c), 0, 1)
        if t1 is None or t2 is None:
            continue
        cosine = float(np.dot(t1, t2) / (np.linalg.norm(t1) * np.linalg.norm(t2)))
        out[k] = 90.0 - np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
    return out


def _line_direction(index: dict, xyz: np.ndarray, r: int, c: int, dr: int, dc: int):
    ahead = index.get((r + dr, c + dc))
    behind = index.get((r - dr, c - dc))
    here = index[(r, c)]
    if ahead is not None and behind is not None:
        return xyz[ahead] - xyz[behind]
    if ahead is not None:
        return xyz[ahead] - xyz[here]
    if behind is not None:
        return xyz[here] - xyz[behind]
    return None


GRID_CSV_HEADER = "row,col,x_mm,y_mm,z_mm,shear_deg"


def grid_csv(row: np.ndarray, col: np.ndarray, xyz_m: np.ndarray, shear_deg: np.ndarray) -> str:
    """The grid file's text: one line per point, positions in mm, shear in degrees
    (empty where it cannot be formed)."""
    lines = [GRID_CSV_HEADER]
    for r, c, (x, y, z), g in zip(row, col, xyz_m * 1e3, shear_deg, strict=True):
        shear = "" if not np.isfinite(g) else f"{g:.4f}"
        lines.append(f"{int(r)},{int(c)},{x:.4f},{y:.4f},{z:.4f},{shear}")
    return "\n".join(lines) + "\n"

