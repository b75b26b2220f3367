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
        i0 = elem_nodes[e, 0]
        i2 = elem_nodes[e, 2]
        i1 = elem_nodes[e, 1]
        i3 = elem_nodes[e, 3]
        d1x = node_x[i2, 0] - node_x[i0, 0]
        d1y = node_x[i2, 1] - node_x[i0, 1]
        d1z = node_x[i2, 2] - node_x[i0, 2]
        d2x = node_x[i3, 0] - node_x[i1, 0]
        d2y = node_x[i3, 1] - node_x[i1, 1]
        d2z = node_x[i3, 2] - node_x[i1, 2]
        nx = d1y * d2z - d1z * d2y
        ny = d1z * d2x - d1x * d2z
        nz = d1x * d2y - d1y * d2x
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
            ax = node_x[q, 0] - node_x[p, 0]
            ay = node_x[q, 1] - node_x[p, 1]
            az = node_x[q, 2] - node_x[p, 2]
            bx = node_x[r, 0] - node_x[p, 0]
            by = node_x[r, 1] - node_x[p, 1]
            bz = node_x[r, 2] - node_x[p, 2]
            jac = ((ay * bz - az * by) * nx + (az * bx - ax * bz) * ny
                   + (ax * by - ay * bx) * nz)
            if jac < worst:
                worst = jac
        out[e] = worst / elem_area0[e]
