"""Ply–ply contact: nodes of one ply against the element surface of the ply below.

Pairing (every few hundred steps, the plies slide slowly relative to a step): master
element centroids are binned in a hashed uniform grid; each slave node takes the
closest centroid among the 27 neighbouring cells. Per step, each paired slave node is
projected on its element's bilinear surface (centre tangents, clamped to the element),
and the penalty/friction law of kernels.contact acts between the node and that surface
point; the reaction is spread over the element's nodes with the bilinear weights.

A node that slides off its element walks to the neighbouring element across that edge
within the step. Race-free: the contact kernel writes per slave; the reactions are
scattered serially in slave order.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from drapesim.kernels.contact import coulomb_return_mapping

_HASH_A = 73856093
_HASH_B = 19349663
_HASH_C = 83492791


@njit(cache=True, inline="always")
def _cell_key(ix, iy, iz, table_size):
    return ((ix * _HASH_A) ^ (iy * _HASH_B) ^ (iz * _HASH_C)) % table_size


@njit(cache=True)
def element_centroids(node_x, elem_nodes, out):
    for e in range(elem_nodes.shape[0]):
        for k in range(3):
            out[e, k] = 0.25 * (node_x[elem_nodes[e, 0], k] + node_x[elem_nodes[e, 1], k]
                                + node_x[elem_nodes[e, 2], k] + node_x[elem_nodes[e, 3], k])


PROJECTION_TOLERANCE = 0.05
"""A node belongs to an element when its projection lies within [−1 − tol, 1 + tol]²."""
EDGE_REACH = 1.5
"""Beyond the element (up to this |ξ|, |η|) the node is in contact with its edge point."""


@njit(cache=True, inline="always")
def _project(node_x, master_elem_nodes, e, x, y, z):
    """Project (x, y, z) on element e's bilinear surface with the centre tangents.

    Returns (ξ, η) unclamped, the unit normal (counter-clockwise orientation) and the
    normal distance from the clamped surface point; normal = 0 for a degenerate element.
    """
    i0 = master_elem_nodes[e, 0]
    i1 = master_elem_nodes[e, 1]
    i2 = master_elem_nodes[e, 2]
    i3 = master_elem_nodes[e, 3]
    cx = 0.25 * (node_x[i0, 0] + node_x[i1, 0] + node_x[i2, 0] + node_x[i3, 0])
    cy = 0.25 * (node_x[i0, 1] + node_x[i1, 1] + node_x[i2, 1] + node_x[i3, 1])
    cz = 0.25 * (node_x[i0, 2] + node_x[i1, 2] + node_x[i2, 2] + node_x[i3, 2])
    ux = 0.25 * (-node_x[i0, 0] + node_x[i1, 0] + node_x[i2, 0] - node_x[i3, 0])
    uy = 0.25 * (-node_x[i0, 1] + node_x[i1, 1] + node_x[i2, 1] - node_x[i3, 1])
    uz = 0.25 * (-node_x[i0, 2] + node_x[i1, 2] + node_x[i2, 2] - node_x[i3, 2])
    wx = 0.25 * (-node_x[i0, 0] - node_x[i1, 0] + node_x[i2, 0] + node_x[i3, 0])
    wy = 0.25 * (-node_x[i0, 1] - node_x[i1, 1] + node_x[i2, 1] + node_x[i3, 1])
    wz = 0.25 * (-node_x[i0, 2] - node_x[i1, 2] + node_x[i2, 2] + node_x[i3, 2])
    nx = uy * wz - uz * wy
    ny = uz * wx - ux * wz
    nz = ux * wy - uy * wx
    nl = math.sqrt(nx * nx + ny * ny + nz * nz)
    if nl == 0.0:
        return 9.0, 9.0, 0.0, 0.0, 0.0, 0.0
    nx /= nl
    ny /= nl
    nz /= nl
    dx = x - cx
    dy = y - cy
    dz = z - cz
    uu = ux * ux + uy * uy + uz * uz
    uw = ux * wx + uy * wy + uz * wz
    ww = wx * wx + wy * wy + wz * wz
    du = dx * ux + dy * uy + dz * uz
    dw = dx * wx + dy * wy + dz * wz
    det = uu * ww - uw * uw
    xi = (du * ww - dw * uw) / det
    eta = (dw * uu - du * uw) / det
    xc = min(max(xi, -1.0), 1.0)
    ec = min(max(eta, -1.0), 1.0)
    w0 = 0.25 * (1.0 - xc) * (1.0 - ec)
    w1 = 0.25 * (1.0 + xc) * (1.0 - ec)
    w2 = 0.25 * (1.0 + xc) * (1.0 + ec)
    w3 = 0.25 * (1.0 - xc) * (1.0 + ec)
    px = w0 * node_x[i0, 0] + w1 * node_x[i1, 0] + w2 * node_x[i2, 0] + w3 * node_x[i3, 0]
    py = w0 * node_x[i0, 1] + w1 * node_x[i1, 1] + w2 * node_x[i2, 1] + w3 * node_x[i3, 1]
    pz = w0 * node_x[i0, 2] + w1 * node_x[i1, 2] + w2 * node_x[i2, 2] + w3 * node_x[i3, 2]
    g = (x - px) * nx + (y - py) * ny + (z - pz) * nz
    return xi, eta, nx, ny, nz, g


@njit(cache=True, inline="always")
def _tangents(node_x, i0, i1, i2, i3, xi, eta):
    """Tangents x_ξ, x_η of the bilinear patch through nodes i0..i3 at (ξ, η)."""
    tux = 0.25 * ((1.0 - eta) * (node_x[i1, 0] - node_x[i0, 0])
                  + (1.0 + eta) * (node_x[i2, 0] - node_x[i3, 0]))
    tuy = 0.25 * ((1.0 - eta) * (node_x[i1, 1] - node_x[i0, 1])
                  + (1.0 + eta) * (node_x[i2, 1] - node_x[i3, 1]))
    tuz = 0.25 * ((1.0 - eta) * (node_x[i1, 2] - node_x[i0, 2])
                  + (1.0 + eta) * (node_x[i2, 2] - node_x[i3, 2]))
    twx = 0.25 * ((1.0 - xi) * (node_x[i3, 0] - node_x[i0, 0])
                  + (1.0 + xi) * (node_x[i2, 0] - node_x[i1, 0]))
    twy = 0.25 * ((1.0 - xi) * (node_x[i3, 1] - node_x[i0, 1])
                  + (1.0 + xi) * (node_x[i2, 1] - node_x[i1, 1]))
    twz = 0.25 * ((1.0 - xi) * (node_x[i3, 2] - node_x[i0, 2])
                  + (1.0 + xi) * (node_x[i2, 2] - node_x[i1, 2]))
    return tux, tuy, tuz, twx, twy, twz


@njit(cache=True, inline="always")
def _closest_on_element(node_x, master_elem_nodes, e, sx, sy, sz, xi, eta, side):
    """Closest point of (sx, sy, sz) on element e's bilinear patch (Newton from ξ, η).

    Returns (ξ, η) unclamped after the iterations, the bilinear weights at the clamped
    point, the unit normal towards the slave's side and the signed distance: along the
    patch normal inside the element; beyond its edge on the slave's side, the distance
    to the edge point along the direction to it.
    """
    i0 = master_elem_nodes[e, 0]
    i1 = master_elem_nodes[e, 1]
    i2 = master_elem_nodes[e, 2]
    i3 = master_elem_nodes[e, 3]
    hx = 0.25 * (node_x[i0, 0] - node_x[i1, 0] + node_x[i2, 0] - node_x[i3, 0])
    hy = 0.25 * (node_x[i0, 1] - node_x[i1, 1] + node_x[i2, 1] - node_x[i3, 1])
    hz = 0.25 * (node_x[i0, 2] - node_x[i1, 2] + node_x[i2, 2] - node_x[i3, 2])
    for _ in range(3):
        w0 = 0.25 * (1.0 - xi) * (1.0 - eta)
        w1 = 0.25 * (1.0 + xi) * (1.0 - eta)
        w2 = 0.25 * (1.0 + xi) * (1.0 + eta)
        w3 = 0.25 * (1.0 - xi) * (1.0 + eta)
        rx = sx - (w0 * node_x[i0, 0] + w1 * node_x[i1, 0] + w2 * node_x[i2, 0]
                   + w3 * node_x[i3, 0])
        ry = sy - (w0 * node_x[i0, 1] + w1 * node_x[i1, 1] + w2 * node_x[i2, 1]
                   + w3 * node_x[i3, 1])
        rz = sz - (w0 * node_x[i0, 2] + w1 * node_x[i1, 2] + w2 * node_x[i2, 2]
                   + w3 * node_x[i3, 2])
        tux, tuy, tuz, twx, twy, twz = _tangents(node_x, i0, i1, i2, i3, xi, eta)
        r1 = rx * tux + ry * tuy + rz * tuz
        r2 = rx * twx + ry * twy + rz * twz
        a11 = tux * tux + tuy * tuy + tuz * tuz
        a22 = twx * twx + twy * twy + twz * twz
        a12 = tux * twx + tuy * twy + tuz * twz - (rx * hx + ry * hy + rz * hz)
        det = a11 * a22 - a12 * a12
        if det <= 0.0:
            break
        xi += (r1 * a22 - r2 * a12) / det
        eta += (r2 * a11 - r1 * a12) / det
    outside = abs(xi) > 1.0 or abs(eta) > 1.0
    xc = min(max(xi, -1.0), 1.0)
    ec = min(max(eta, -1.0), 1.0)
    w0 = 0.25 * (1.0 - xc) * (1.0 - ec)
    w1 = 0.25 * (1.0 + xc) * (1.0 - ec)
    w2 = 0.25 * (1.0 + xc) * (1.0 + ec)
    w3 = 0.25 * (1.0 - xc) * (1.0 + ec)
    tux, tuy, tuz, twx, twy, twz = _tangents(node_x, i0, i1, i2, i3, xc, ec)
    nx = tuy * twz - tuz * twy
    ny = tuz * twx - tux * twz
    nz = tux * twy - tuy * twx
    nl = side / math.sqrt(nx * nx + ny * ny + nz * nz)
    nx *= nl
    ny *= nl
    nz *= nl
    px = w0 * node_x[i0, 0] + w1 * node_x[i1, 0] + w2 * node_x[i2, 0] + w3 * node_x[i3, 0]
    py = w0 * node_x[i0, 1] + w1 * node_x[i1, 1] + w2 * node_x[i2, 1] + w3 * node_x[i3, 1]
    pz = w0 * node_x[i0, 2] + w1 * node_x[i1, 2] + w2 * node_x[i2, 2] + w3 * node_x[i3, 2]
    rx = sx - px
    ry = sy - py
    rz = sz - pz
    d = rx * nx + ry * ny + rz * nz
    if outside and d > 0.0:
        dist = math.sqrt(rx * rx + ry * ry + rz * rz)
        nx = rx / dist
        ny = ry / dist
        nz = rz / dist
        d = dist
    return xi, eta, w0, w1, w2, w3, nx, ny, nz, d


@njit(cache=True)
def build_hash(centroids, cell_size, cell_start, cell_items, scratch):
    """Counting sort of elements by hashed cell: items of key k are
    cell_items[cell_start[k]:cell_start[k+1]]. cell_start [T+1], cell_items [E],
    scratch [T] int64."""
    table = cell_start.shape[0] - 1
    scratch[:] = 0
    for e in range(centroids.shape[0]):
        k = _cell_key(int(math.floor(centroids[e, 0] / cell_size)),
                      int(math.floor(centroids[e, 1] / cell_size)),
                      int(math.floor(centroids[e, 2] / cell_size)), table)
        scratch[k] += 1
    cell_start[0] = 0
    for k in range(table):
        cell_start[k + 1] = cell_start[k] + scratch[k]
        scratch[k] = cell_start[k]
    for e in range(centroids.shape[0]):
        k = _cell_key(int(math.floor(centroids[e, 0] / cell_size)),
                      int(math.floor(centroids[e, 1] / cell_size)),
                      int(math.floor(centroids[e, 2] / cell_size)), table)
        cell_items[scratch[k]] = e
        scratch[k] += 1


@njit(parallel=True, cache=True)
def pair_slaves(slave_nodes, node_x, master_elem_nodes, centroids, cell_size, search_radius,
                cell_start, cell_items, out_pair):
    """Master element of each slave node: among the elements with a centroid within
    ``search_radius`` (27 neighbouring cells), the one the node projects into with the
    smallest normal distance; −1 where there is none. Ties go to the lower index."""
    table = cell_start.shape[0] - 1
    r2max = search_radius * search_radius
    lim = 1.0 + PROJECTION_TOLERANCE
    for s in prange(slave_nodes.shape[0]):
        n = slave_nodes[s]
        x = node_x[n, 0]
        y = node_x[n, 1]
        z = node_x[n, 2]
        ix = int(math.floor(x / cell_size))
        iy = int(math.floor(y / cell_size))
        iz = int(math.floor(z / cell_size))
        best = -1
        best_g = 1e300
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                for dz in range(-1, 2):
                    k = _cell_key(ix + dx, iy + dy, iz + dz, table)
                    for j in range(cell_start[k], cell_start[k + 1]):
                        e = cell_items[j]
                        d2 = ((centroids[e, 0] - x) ** 2 + (centroids[e, 1] - y) ** 2
                              + (centroids[e, 2] - z) ** 2)
                        if d2 > r2max:
                            continue
                        xi, eta, nx, ny, nz, g = _project(node_x, master_elem_nodes, e,
                                                          x, y, z)
                        if abs(xi) > lim or abs(eta) > lim or (nx == 0.0 and ny == 0.0
                                                                 and nz == 0.0):
                            continue
                        ag = abs(g)
                        if ag < best_g or (ag == best_g and e < best):
                            best_g = ag
                            best = e
        out_pair[s] = best


def element_neighbours(elem_nodes: np.ndarray) -> np.ndarray:
    """[E, 4] elements across the edges ξ = +1 (nodes 1–2), ξ = −1 (3–0), η = +1 (2–3),
    η = −1 (0–1); −1 where the edge is on the boundary."""
    edges = ((1, 2), (3, 0), (2, 3), (0, 1))
    owner: dict[tuple[int, int], list[int]] = {}
    for e, nodes in enumerate(elem_nodes.tolist()):
        for a, b in edges:
            owner.setdefault((min(nodes[a], nodes[b]), max(nodes[a], nodes[b])), []).append(e)
    out = np.full((elem_nodes.shape[0], 4), -1, dtype=np.int64)
    for e, nodes in enumerate(elem_nodes.tolist()):
        for k, (a, b) in enumerate(edges):
            for other in owner[(min(nodes[a], nodes[b]), max(nodes[a], nodes[b]))]:
                if other != e:
                    out[e, k] = other
    return out


@njit(parallel=True, cache=True)
def plyply_contact(slave_nodes, pair, master_elem_nodes, master_neighbours, node_x, node_v,
                   node_mass, side, offset, penalty_alpha, damping_ratio,
                   friction_coefficient, dt,
                   friction_force, normal_force, slave_force, master_force,
                   friction_loss, damping_loss, penalty_energy):
    """Per-slave contact forces: slave_force [s, 3] on the slave node, master_force
    [s, 4, 3] on the master element's nodes (N). ``side`` = +1 when the slaves lie on the
    side the master's normal (counter-clockwise nodes) points to, −1 otherwise.
    ``master_neighbours`` [E, 4]: the elements across the edges ξ = +1, ξ = −1, η = +1,
    η = −1 (−1: none); a node that slides off its element walks to the neighbour and
    ``pair`` [s] is updated. State: friction_force [s, 3]. Accumulated: friction_loss,
    damping_loss [s] (J); penalty_energy [s] (J, current)."""
    for s in prange(slave_nodes.shape[0]):
        e = pair[s]
        for a in range(4):
            for k in range(3):
                master_force[s, a, k] = 0.0
        for k in range(3):
            slave_force[s, k] = 0.0
        normal_force[s] = 0.0
        penalty_energy[s] = 0.0
        if e < 0:
            friction_force[s, 0] = 0.0
            friction_force[s, 1] = 0.0
            friction_force[s, 2] = 0.0
            continue
        n = slave_nodes[s]
        i0 = master_elem_nodes[e, 0]
        i1 = master_elem_nodes[e, 1]
        i2 = master_elem_nodes[e, 2]
        i3 = master_elem_nodes[e, 3]
        lim = 1.0 + PROJECTION_TOLERANCE
        sx = node_x[n, 0]
        sy = node_x[n, 1]
        sz = node_x[n, 2]
        xi, eta, nx, ny, nz, g = _project(node_x, master_elem_nodes, e, sx, sy, sz)
        # walk to the neighbour across the edge the node has slid over
        for _ in range(3):
            if abs(xi) <= lim and abs(eta) <= lim:
                break
            if abs(xi) - 1.0 >= abs(eta) - 1.0:
                nb = master_neighbours[e, 0] if xi > 0.0 else master_neighbours[e, 1]
            else:
                nb = master_neighbours[e, 2] if eta > 0.0 else master_neighbours[e, 3]
            if nb < 0:
                break
            e = nb
            xi, eta, nx, ny, nz, g = _project(node_x, master_elem_nodes, e, sx, sy, sz)
        if abs(xi) > EDGE_REACH or abs(eta) > EDGE_REACH or (nx == 0.0 and ny == 0.0
                                                              and nz == 0.0):
            pair[s] = e
            friction_force[s, 0] = 0.0
            friction_force[s, 1] = 0.0
            friction_force[s, 2] = 0.0
            continue
        # the contact surface is the element and its edge neighbours: take the one the
        # node penetrates most (at a valley between two elements the node may lie
        # inside one's range while it has already crossed the other)
        xi, eta, w0, w1, w2, w3, nx, ny, nz, d = _closest_on_element(
            node_x, master_elem_nodes, e, sx, sy, sz, xi, eta, side)
        best = e
        if abs(xi) > 0.5 or abs(eta) > 0.5:
            for k in range(4):
                c = master_neighbours[e, k]
                if c < 0:
                    continue
                cxi, ceta, cw0, cw1, cw2, cw3, cnx, cny, cnz, cd = _closest_on_element(
                    node_x, master_elem_nodes, c, sx, sy, sz, 0.0, 0.0, side)
                if abs(cxi) <= lim and abs(ceta) <= lim and cd < d:
                    best = c
                    xi, eta, w0, w1, w2, w3, nx, ny, nz, d = (cxi, ceta, cw0, cw1, cw2,
                                                              cw3, cnx, cny, cnz, cd)
        e = best
        pair[s] = e
        i0 = master_elem_nodes[e, 0]
        i1 = master_elem_nodes[e, 1]
        i2 = master_elem_nodes[e, 2]
        i3 = master_elem_nodes[e, 3]
        g = d - offset
        if g >= 0.0:
            friction_force[s, 0] = 0.0
            friction_force[s, 1] = 0.0
            friction_force[s, 2] = 0.0
            continue
        # a constant stiffness per slave (half its mass: the pair's effective mass when
        # it faces a node of equal mass): a stiffness that changed as the node slid
        # would not be conservative
        m = 0.5 * node_mass[n]
        k = penalty_alpha * m / (dt * dt)
        vx = node_v[n, 0] - (w0 * node_v[i0, 0] + w1 * node_v[i1, 0] + w2 * node_v[i2, 0]
                             + w3 * node_v[i3, 0])
        vy = node_v[n, 1] - (w0 * node_v[i0, 1] + w1 * node_v[i1, 1] + w2 * node_v[i2, 1]
                             + w3 * node_v[i3, 1])
        vz = node_v[n, 2] - (w0 * node_v[i0, 2] + w1 * node_v[i1, 2] + w2 * node_v[i2, 2]
                             + w3 * node_v[i3, 2])
        vn = vx * nx + vy * ny + vz * nz
        fn = -k * g
        fd = -2.0 * damping_ratio * math.sqrt(k * m) * vn
        if fn + fd < 0.0:
            fd = -fn
        fx, fy, fz, ft, loss = coulomb_return_mapping(
            friction_force[s, 0], friction_force[s, 1], friction_force[s, 2], nx, ny, nz,
            vx, vy, vz, k, dt, friction_coefficient, fn)
        friction_loss[s] += loss
        friction_force[s, 0] = fx
        friction_force[s, 1] = fy
        friction_force[s, 2] = fz
        normal_force[s] = fn
        penalty_energy[s] = 0.5 * (fn * fn + ft * ft) / k
        damping_loss[s] += -fd * vn * dt
        tx = (fn + fd) * nx + fx
        ty = (fn + fd) * ny + fy
        tz = (fn + fd) * nz + fz
        slave_force[s, 0] = tx
        slave_force[s, 1] = ty
        slave_force[s, 2] = tz
        master_force[s, 0, 0] = -w0 * tx
        master_force[s, 0, 1] = -w0 * ty
        master_force[s, 0, 2] = -w0 * tz
        master_force[s, 1, 0] = -w1 * tx
        master_force[s, 1, 1] = -w1 * ty
        master_force[s, 1, 2] = -w1 * tz
        master_force[s, 2, 0] = -w2 * tx
        master_force[s, 2, 1] = -w2 * ty
        master_force[s, 2, 2] = -w2 * tz
        master_force[s, 3, 0] = -w3 * tx
        master_force[s, 3, 1] = -w3 * ty
        master_force[s, 3, 2] = -w3 * tz


@njit(cache=True)
def scatter_plyply(slave_nodes, pair, master_elem_nodes, slave_force, master_force,
                   node_ext_force):
    """Add the slave forces and the master reactions to ``node_ext_force``.

    Serial on purpose: many slaves load the same master node, and a serial sum in slave
    order is race-free and independent of the thread count (it costs about a tenth of
    the contact kernel)."""
    for s in range(slave_nodes.shape[0]):
        e = pair[s]
        if e < 0:
            continue
        n = slave_nodes[s]
        node_ext_force[n, 0] += slave_force[s, 0]
        node_ext_force[n, 1] += slave_force[s, 1]
        node_ext_force[n, 2] += slave_force[s, 2]
        for a in range(4):
            m = master_elem_nodes[e, a]
            node_ext_force[m, 0] += master_force[s, a, 0]
            node_ext_force[m, 1] += master_force[s, a, 1]
            node_ext_force[m, 2] += master_force[s, a, 2]
