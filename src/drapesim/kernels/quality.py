"""Health checks of a running model, evaluated at output steps (the solver's diagnostics).

They return the worst offender rather than a flag so that an unstable run can say where
it failed, not only that it did.
"""

from __future__ import annotations

import math

from numba import njit, prange


@njit(cache=True)
def first_non_finite_node(node_x, node_v):
    """Index of the first node whose position [n, 3] or velocity [n, 3] is NaN or
    infinite, −1 when all are finite."""
    for n in range(node_x.shape[0]):
        for k in range(3):
            if not (math.isfinite(node_x[n, k]) and math.isfinite(node_v[n, k])):
                return n
    return -1


@njit(cache=True)
def fastest_node(node_v, node_free):
    """(index, speed [m/s]) of the free node moving fastest; node_v [n, 3] (m/s)."""
    best = -1
    best_sq = -1.0
    for n in range(node_v.shape[0]):
        if not node_free[n]:
            continue
        sq = node_v[n, 0] ** 2 + node_v[n, 1] ** 2 + node_v[n, 2] ** 2
        if sq > best_sq:
            best_sq = sq
            best = n
    return best, math.sqrt(max(best_sq, 0.0))


@njit(cache=True, inline="always")
def edge_cross(node_x, a, b, c, d):
    """(x_b − x_a) × (x_d − x_c) [m²] of nodes a, b, c, d."""
    ux = node_x[b, 0] - node_x[a, 0]
    uy = node_x[b, 1] - node_x[a, 1]
    uz = node_x[b, 2] - node_x[a, 2]
    vx = node_x[d, 0] - node_x[c, 0]
    vy = node_x[d, 1] - node_x[c, 1]
    vz = node_x[d, 2] - node_x[c, 2]
    return (uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx)


@njit(cache=True, inline="always")
def diagonal_cross(node_x, elem_nodes, e):
    """(x2 − x0) × (x3 − x1) of element e: its centre normal times twice its area [m²]."""
    return edge_cross(node_x, elem_nodes[e, 0], elem_nodes[e, 2], elem_nodes[e, 1],
                      elem_nodes[e, 3])


@njit(parallel=True, cache=True)
def element_corner_quality(node_x, elem_nodes, elem_area0, out):
    """Smallest corner Jacobian of each quad relative to its reference area, out [m].

    Corner a's Jacobian is (x_{a+1} − x_a) × (x_{a−1} − x_a) projected on the element's
    centre normal (the cross product of its diagonals); divided by the reference area it
    is 1 at every corner of an undeformed square. A value ≤ 0 means the element has
    folded through itself (a bow tie, or a corner pushed across the opposite diagonal);
    a one-point membrane cannot recover from that.
    """
    for e in prange(elem_nodes.shape[0]):
        nx, ny, nz = diagonal_cross(node_x, elem_nodes, e)
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        if norm == 0.0:
            out[e] = 0.0
            continue
        nx /= norm
        ny /= norm
        nz /= norm
        worst = math.inf
        for a in range(4):
            p = elem_nodes[e, a]
            q = elem_nodes[e, (a + 1) % 4]
            r = elem_nodes[e, (a + 3) % 4]
            cx, cy, cz = edge_cross(node_x, p, q, p, r)
            jac = cx * nx + cy * ny + cz * nz
            if jac < worst:
                worst = jac
        out[e] = worst / elem_area0[e]
