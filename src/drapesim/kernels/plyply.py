"""Ply–ply contact: nodes of one ply (slaves) against the element surface of another.

Pairing (every few hundred steps; the plies slide slowly relative to a step): master
element centres are binned in a hashed uniform grid; each slave node takes the element
nearby whose distance to it is closest to the contact distance. Per step, the slave
walks across edges to the element it lies over, and every element of the 3×3 ring
around that one within the contact distance pushes it with its own penalty on its true
distance to the element's bilinear patch (the sum is smooth and does not depend on the
pairing; see plyply_contact); friction acts through the element penetrated most.
Reactions go to the elements' nodes with the bilinear weights. The bilinear patches of
neighbouring elements share their edges, so the surface has no holes a node could slip
through (element-wise plane patches would leave some at nodes).

Race-free and independent of the thread count: the contact kernel writes per slave; the
reactions are summed per master node in slave order, through per-node lists built once
per geometry update (build_reaction_lists, scatter_plyply_lists).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from drapesim.kernels.contact import coulomb_return_mapping
from drapesim.kernels.integrate import kick_node

_HASH_A = 73856093
_HASH_B = 19349663
_HASH_C = 83492791


@njit(cache=True, inline="always")
def _cell_key(ix, iy, iz, table_size):
    return ((ix * _HASH_A) ^ (iy * _HASH_B) ^ (iz * _HASH_C)) % table_size


PATCH_WIDTH = 24
"""Columns of a master patch row (see master_patches)."""


@njit(parallel=True, cache=True)
def master_patches(node_x, master_elem_nodes, patch):
    """Geometry of each master element's bilinear patch, once per step for all the
    slaves that test it (each element is tested by the slaves of about nine nodes).

    x(ξ, η) = c + ξ·u + η·w + ξη·h. Row e of ``patch`` [E, PATCH_WIDTH]: c (0–2), u (3–5),
    w (6–8), h (9–11) in m; the inverse of the centre metric [u·u, u·w; u·w, w·w] as
    (w·w, −u·w, u·u)/det (12–14, 1/m²); the bounding box of the corners, lower (15–17) and
    upper (18–20) in m; 1 where the element is not degenerate (21), else 0; 22–23 unused
    (a row fills three 64-byte cache lines)."""
    for e in prange(master_elem_nodes.shape[0]):
        i0 = master_elem_nodes[e, 0]
        i1 = master_elem_nodes[e, 1]
        i2 = master_elem_nodes[e, 2]
        i3 = master_elem_nodes[e, 3]
        for k in range(3):
            a = node_x[i0, k]
            b = node_x[i1, k]
            c = node_x[i2, k]
            d = node_x[i3, k]
            patch[e, k] = 0.25 * (a + b + c + d)
            patch[e, 3 + k] = 0.25 * (-a + b + c - d)
            patch[e, 6 + k] = 0.25 * (-a - b + c + d)
            patch[e, 9 + k] = 0.25 * (a - b + c - d)
            patch[e, 15 + k] = min(min(a, b), min(c, d))
            patch[e, 18 + k] = max(max(a, b), max(c, d))
        ux = patch[e, 3]
        uy = patch[e, 4]
        uz = patch[e, 5]
        wx = patch[e, 6]
        wy = patch[e, 7]
        wz = patch[e, 8]
        uu = ux * ux + uy * uy + uz * uz
        uw = ux * wx + uy * wy + uz * wz
        ww = wx * wx + wy * wy + wz * wz
        det = uu * ww - uw * uw
        nx = uy * wz - uz * wy
        ny = uz * wx - ux * wz
        nz = ux * wy - uy * wx
        if nx * nx + ny * ny + nz * nz == 0.0 or det <= 0.0:
            patch[e, 12] = 0.0
            patch[e, 13] = 0.0
            patch[e, 14] = 0.0
            patch[e, 21] = 0.0
        else:
            patch[e, 12] = ww / det
            patch[e, 13] = -uw / det
            patch[e, 14] = uu / det
            patch[e, 21] = 1.0


PROJECTION_TOLERANCE = 0.05
"""A node belongs to an element when its projection lies within [−1 − tol, 1 + tol]²."""
EDGE_REACH = 1.5
"""Beyond the element (up to this |ξ|, |η|) the node is in contact with its edge point."""


@njit(cache=True, inline="always")
def _project(patch, e, x, y, z):
    """Parameters (ξ, η) of (x, y, z) projected on element e's centre tangent plane,
    unclamped, and whether the element is usable; (9, 9, False) for a degenerate one."""
    if patch[e, 21] == 0.0:
        return 9.0, 9.0, False
    dx = x - patch[e, 0]
    dy = y - patch[e, 1]
    dz = z - patch[e, 2]
    du = dx * patch[e, 3] + dy * patch[e, 4] + dz * patch[e, 5]
    dw = dx * patch[e, 6] + dy * patch[e, 7] + dz * patch[e, 8]
    xi = du * patch[e, 12] + dw * patch[e, 13]
    eta = du * patch[e, 13] + dw * patch[e, 14]
    return xi, eta, True


@njit(cache=True, inline="always")
def _tangents(patch, e, xi, eta):
    """Tangents x_ξ = u + η·h, x_η = w + ξ·h of element e's patch at (ξ, η)."""
    return (patch[e, 3] + eta * patch[e, 9], patch[e, 4] + eta * patch[e, 10],
            patch[e, 5] + eta * patch[e, 11], patch[e, 6] + xi * patch[e, 9],
            patch[e, 7] + xi * patch[e, 10], patch[e, 8] + xi * patch[e, 11])


@njit(cache=True, inline="always")
def _closest_on_segment(node_x, ia, ib, sx, sy, sz):
    """Closest point of (sx, sy, sz) on the straight edge from node ia to node ib:
    returns the parameter t ∈ [0, 1] (point = (1 − t)·x_a + t·x_b) and the squared
    distance."""
    ex = node_x[ib, 0] - node_x[ia, 0]
    ey = node_x[ib, 1] - node_x[ia, 1]
    ez = node_x[ib, 2] - node_x[ia, 2]
    ee = ex * ex + ey * ey + ez * ez
    t = 0.0
    if ee > 0.0:
        t = ((sx - node_x[ia, 0]) * ex + (sy - node_x[ia, 1]) * ey
             + (sz - node_x[ia, 2]) * ez) / ee
        t = min(max(t, 0.0), 1.0)
    rx = sx - node_x[ia, 0] - t * ex
    ry = sy - node_x[ia, 1] - t * ey
    rz = sz - node_x[ia, 2] - t * ez
    return t, rx * rx + ry * ry + rz * rz


NEWTON_ITERATIONS = 12
NEWTON_TOLERANCE = 1e-8
"""In ξ, η: the distance is stationary at the closest point, so its error is of the
order of the square of the last step (1e-16 of the element size)."""


@njit(cache=True, inline="always")
def _closest_on_element(patch, node_x, master_elem_nodes, e, sx, sy, sz, xi, eta, side):
    """Closest point of (sx, sy, sz) on element e's bilinear patch (Newton from ξ, η,
    iterated to convergence, so that the distance is a true distance function and the
    contact force its exact gradient). ``patch`` from master_patches.

    Returns (ξ, η) unconstrained after the iterations, the bilinear weights at the
    closest point of the patch, the unit normal towards the slave's side and the signed
    distance: along the patch normal when the node lies over the element; beyond its
    boundary on the slave's side, the distance to the closest point of the boundary
    edges (straight segments: exact) along the direction to it.
    """
    cx = patch[e, 0]
    cy = patch[e, 1]
    cz = patch[e, 2]
    ux = patch[e, 3]
    uy = patch[e, 4]
    uz = patch[e, 5]
    wx = patch[e, 6]
    wy = patch[e, 7]
    wz = patch[e, 8]
    hx = patch[e, 9]
    hy = patch[e, 10]
    hz = patch[e, 11]
    for _ in range(NEWTON_ITERATIONS):
        xe = xi * eta
        rx = sx - (cx + xi * ux + eta * wx + xe * hx)
        ry = sy - (cy + xi * uy + eta * wy + xe * hy)
        rz = sz - (cz + xi * uz + eta * wz + xe * hz)
        tux = ux + eta * hx
        tuy = uy + eta * hy
        tuz = uz + eta * hz
        twx = wx + xi * hx
        twy = wy + xi * hy
        twz = wz + xi * hz
        r1 = rx * tux + ry * tuy + rz * tuz
        r2 = rx * twx + ry * twy + rz * twz
        a11 = tux * tux + tuy * tuy + tuz * tuz
        a22 = twx * twx + twy * twy + twz * twz
        a12 = tux * twx + tuy * twy + tuz * twz - (rx * hx + ry * hy + rz * hz)
        det = a11 * a22 - a12 * a12
        if det <= 0.0:
            break
        inv_det = 1.0 / det
        dxi = (r1 * a22 - r2 * a12) * inv_det
        deta = (r2 * a11 - r1 * a12) * inv_det
        xi += dxi
        eta += deta
        if abs(dxi) + abs(deta) < NEWTON_TOLERANCE:
            break
    outside = abs(xi) > 1.0 or abs(eta) > 1.0
    xc = min(max(xi, -1.0), 1.0)
    ec = min(max(eta, -1.0), 1.0)
    if outside:
        # closest point on the nearer of the (one or two) edges the node lies beyond
        i0 = master_elem_nodes[e, 0]
        i1 = master_elem_nodes[e, 1]
        i2 = master_elem_nodes[e, 2]
        i3 = master_elem_nodes[e, 3]
        best2 = math.inf
        if abs(xi) > 1.0:
            ia, ib = (i1, i2) if xi > 0.0 else (i0, i3)
            t, r2 = _closest_on_segment(node_x, ia, ib, sx, sy, sz)
            best2 = r2
            xc = 1.0 if xi > 0.0 else -1.0
            ec = 2.0 * t - 1.0
        if abs(eta) > 1.0:
            ia, ib = (i3, i2) if eta > 0.0 else (i0, i1)
            t, r2 = _closest_on_segment(node_x, ia, ib, sx, sy, sz)
            if r2 < best2:
                xc = 2.0 * t - 1.0
                ec = 1.0 if eta > 0.0 else -1.0
    w0 = 0.25 * (1.0 - xc) * (1.0 - ec)
    w1 = 0.25 * (1.0 + xc) * (1.0 - ec)
    w2 = 0.25 * (1.0 + xc) * (1.0 + ec)
    w3 = 0.25 * (1.0 - xc) * (1.0 + ec)
    tux, tuy, tuz, twx, twy, twz = _tangents(patch, e, xc, ec)
    nx = tuy * twz - tuz * twy
    ny = tuz * twx - tux * twz
    nz = tux * twy - tuy * twx
    nl = side / math.sqrt(nx * nx + ny * ny + nz * nz)
    nx *= nl
    ny *= nl
    nz *= nl
    xe = xc * ec
    rx = sx - (cx + xc * ux + ec * wx + xe * hx)
    ry = sy - (cy + xc * uy + ec * wy + xe * hy)
    rz = sz - (cz + xc * uz + ec * wz + xe * hz)
    d = rx * nx + ry * ny + rz * nz
    if outside and d > 0.0:
        dist = math.sqrt(rx * rx + ry * ry + rz * rz)
        inv_dist = 1.0 / dist
        nx = rx * inv_dist
        ny = ry * inv_dist
        nz = rz * inv_dist
        d = dist
    return xi, eta, w0, w1, w2, w3, nx, ny, nz, d


@njit(cache=True)
def build_hash(patch, cell_size, cell_start, cell_items, scratch):
    """Counting sort of elements by the hashed cell of their centre (``patch`` from
    master_patches): items of key k are cell_items[cell_start[k]:cell_start[k+1]].
    cell_start [T+1], cell_items [E], scratch [T] int64."""
    table = cell_start.shape[0] - 1
    scratch[:] = 0
    for e in range(patch.shape[0]):
        k = _cell_key(int(math.floor(patch[e, 0] / cell_size)),
                      int(math.floor(patch[e, 1] / cell_size)),
                      int(math.floor(patch[e, 2] / cell_size)), table)
        scratch[k] += 1
    cell_start[0] = 0
    for k in range(table):
        cell_start[k + 1] = cell_start[k] + scratch[k]
        scratch[k] = cell_start[k]
    for e in range(patch.shape[0]):
        k = _cell_key(int(math.floor(patch[e, 0] / cell_size)),
                      int(math.floor(patch[e, 1] / cell_size)),
                      int(math.floor(patch[e, 2] / cell_size)), table)
        cell_items[scratch[k]] = e
        scratch[k] += 1


@njit(parallel=True, cache=True)
def pair_slaves(slave_nodes, node_x, master_elem_nodes, patch, cell_size, search_radius,
                cell_start, cell_items, side, contact_distance, out_pair):
    """Master element of each slave node: among the elements with a centroid within
    ``search_radius`` (27 neighbouring cells) that the node projects into or near (within
    EDGE_REACH, so that a node beyond the master's boundary is paired well before it can
    touch: pairing must never start a contact with a penetration), the one whose
    distance to the node (as in the contact kernel, on the slaves' ``side``) is closest
    to ``contact_distance`` (m, the distance of mid-surfaces in contact); −1 where there
    is none. Ties go to the lower index. ``patch`` from master_patches, the hash from
    build_hash of the same patch."""
    table = cell_start.shape[0] - 1
    r2max = search_radius * search_radius
    reach = EDGE_REACH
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
                        d2 = ((patch[e, 0] - x) ** 2 + (patch[e, 1] - y) ** 2
                              + (patch[e, 2] - z) ** 2)
                        if d2 > r2max:
                            continue
                        xi, eta, usable = _project(patch, e, x, y, z)
                        if not usable or abs(xi) > reach or abs(eta) > reach:
                            continue
                        xi, eta, w0, w1, w2, w3, nx, ny, nz, d = _closest_on_element(
                            patch, node_x, master_elem_nodes, e, x, y, z, xi, eta, side)
                        if d < 0.0 and (abs(xi) > 1.0 or abs(eta) > 1.0):
                            continue  # behind the plane beyond the edge: not this one
                        if d < -contact_distance:
                            continue  # a layer of a fold on the far side
                        ag = abs(d - contact_distance)
                        if ag < best_g or (ag == best_g and e < best):
                            best_g = ag
                            best = e
        out_pair[s] = best


def element_neighbours(elem_nodes: np.ndarray) -> np.ndarray:
    """[E, 8] neighbouring elements: columns 0–3 across the edges ξ = +1 (nodes 1–2),
    ξ = −1 (3–0), η = +1 (2–3), η = −1 (0–1); columns 4–7 the element diagonally across
    corner node 0, 1, 2, 3 (sharing only that node); −1 where there is none (boundary;
    at an irregular node of more than four elements, the first diagonal one found)."""
    edges = ((1, 2), (3, 0), (2, 3), (0, 1))
    owner: dict[tuple[int, int], list[int]] = {}
    by_node: dict[int, list[int]] = {}
    for e, nodes in enumerate(elem_nodes.tolist()):
        for a, b in edges:
            owner.setdefault((min(nodes[a], nodes[b]), max(nodes[a], nodes[b])), []).append(e)
        for node in nodes:
            by_node.setdefault(node, []).append(e)
    out = np.full((elem_nodes.shape[0], 8), -1, dtype=np.int64)
    for e, nodes in enumerate(elem_nodes.tolist()):
        for k, (a, b) in enumerate(edges):
            for other in owner[(min(nodes[a], nodes[b]), max(nodes[a], nodes[b]))]:
                if other != e:
                    out[e, k] = other
        for k, node in enumerate(nodes):
            for other in by_node[node]:
                if other != e and other not in out[e, :4]:
                    out[e, 4 + k] = other
                    break
    return out


RING = 9
"""Candidates per slave: the element it lies over and its eight neighbours."""
MAX_ACTIVE = 4
"""Elements that may push one slave at once: the four around a mesh node are the most a
smooth surface brings within the contact distance of a node."""


@njit(cache=True, inline="always")
def _ring_element(master_neighbours, e, k):
    """Element k of the 3×3 ring around e: 0 is e, 1–8 its edge and corner neighbours
    (−1 where there is none)."""
    if k == 0:
        return e
    return master_neighbours[e, k - 1]


@njit(cache=True, inline="always")
def _beyond_reach(patch, c, sx, sy, sz, reach):
    """True when (sx, sy, sz) is farther than ``reach`` (m) from the bounding box of
    element c's corners. The bilinear patch lies inside that box, so the node then
    cannot touch the element: a cheap test that spares the closest-point iteration."""
    # branch-free: whether a node lies below, inside or above the box is close to random
    # from one slave to the next, and mispredicted branches cost more than the arithmetic
    gx = max(max(patch[c, 15] - sx, sx - patch[c, 18]), 0.0)
    gy = max(max(patch[c, 16] - sy, sy - patch[c, 19]), 0.0)
    gz = max(max(patch[c, 17] - sz, sz - patch[c, 20]), 0.0)
    return gx * gx + gy * gy + gz * gz >= reach * reach


@njit(cache=True, inline="always")
def _slot_forces(s, n, master_elem_nodes, node_x, node_v, node_mass, offset, penalty_alpha,
                 stick_alpha, damping_ratio, friction_coefficient, dt, penalty_dt, friction_force,
                 normal_force, slave_force, contact_elems, contact_force, contact_weights,
                 contact_normal, friction_loss, damping_loss, penalty_energy):
    """Forces of slave s (node n) from its slots: each element in a slot pushes with the
    penalty of p = offset − n̂·(x_s − Σ_a w_a·x_a), n̂ and w_a the slot's contact normal
    and weights, plus normal damping; friction through the slot penetrated most. Writes
    slave_force, contact_force, normal_force, penalty_energy, friction_force; adds the
    losses."""
    for k in range(3):
        slave_force[s, k] = 0.0
    # constant stiffness per slave (half its mass: the pair's effective mass when it
    # faces a node of equal mass): a stiffness that changed as the node slid would
    # not be conservative
    m = 0.5 * node_mass[n]
    kp = penalty_alpha * m / (penalty_dt * penalty_dt)
    k_stick = stick_alpha * m / (dt * dt)
    cdamp = 2.0 * damping_ratio * math.sqrt(kp * m)
    sx = node_x[n, 0]
    sy = node_x[n, 1]
    sz = node_x[n, 2]
    fn_sum = 0.0
    energy = 0.0
    dom = -1
    dom_p = 0.0
    for j in range(MAX_ACTIVE):
        c = contact_elems[s, j]
        if c < 0:
            continue
        i0 = master_elem_nodes[c, 0]
        i1 = master_elem_nodes[c, 1]
        i2 = master_elem_nodes[c, 2]
        i3 = master_elem_nodes[c, 3]
        w0 = contact_weights[s, j, 0]
        w1 = contact_weights[s, j, 1]
        w2 = contact_weights[s, j, 2]
        w3 = contact_weights[s, j, 3]
        cnx = contact_normal[s, j, 0]
        cny = contact_normal[s, j, 1]
        cnz = contact_normal[s, j, 2]
        d = ((sx - (w0 * node_x[i0, 0] + w1 * node_x[i1, 0] + w2 * node_x[i2, 0]
                    + w3 * node_x[i3, 0])) * cnx
             + (sy - (w0 * node_x[i0, 1] + w1 * node_x[i1, 1] + w2 * node_x[i2, 1]
                      + w3 * node_x[i3, 1])) * cny
             + (sz - (w0 * node_x[i0, 2] + w1 * node_x[i1, 2] + w2 * node_x[i2, 2]
                      + w3 * node_x[i3, 2])) * cnz)
        p = offset - d
        if p <= 0.0:
            contact_force[s, j, 0] = 0.0
            contact_force[s, j, 1] = 0.0
            contact_force[s, j, 2] = 0.0
            continue
        vn = ((node_v[n, 0] - (w0 * node_v[i0, 0] + w1 * node_v[i1, 0]
                               + w2 * node_v[i2, 0] + w3 * node_v[i3, 0])) * cnx
              + (node_v[n, 1] - (w0 * node_v[i0, 1] + w1 * node_v[i1, 1]
                                 + w2 * node_v[i2, 1] + w3 * node_v[i3, 1])) * cny
              + (node_v[n, 2] - (w0 * node_v[i0, 2] + w1 * node_v[i1, 2]
                                 + w2 * node_v[i2, 2] + w3 * node_v[i3, 2])) * cnz)
        fn = kp * p
        fd = -cdamp * vn
        if fn + fd < 0.0:  # damping may not pull the surfaces together
            fd = -fn
        damping_loss[s] += -fd * vn * dt
        fn_sum += fn
        energy += 0.5 * fn * p
        f = fn + fd
        contact_force[s, j, 0] = f * cnx
        contact_force[s, j, 1] = f * cny
        contact_force[s, j, 2] = f * cnz
        slave_force[s, 0] += f * cnx
        slave_force[s, 1] += f * cny
        slave_force[s, 2] += f * cnz
        if p > dom_p:
            dom_p = p
            dom = j
    normal_force[s] = fn_sum
    penalty_energy[s] = energy
    if dom < 0:
        friction_force[s, 0] = 0.0
        friction_force[s, 1] = 0.0
        friction_force[s, 2] = 0.0
        return
    c = contact_elems[s, dom]
    dw0 = contact_weights[s, dom, 0]
    dw1 = contact_weights[s, dom, 1]
    dw2 = contact_weights[s, dom, 2]
    dw3 = contact_weights[s, dom, 3]
    i0 = master_elem_nodes[c, 0]
    i1 = master_elem_nodes[c, 1]
    i2 = master_elem_nodes[c, 2]
    i3 = master_elem_nodes[c, 3]
    vx = node_v[n, 0] - (dw0 * node_v[i0, 0] + dw1 * node_v[i1, 0]
                         + dw2 * node_v[i2, 0] + dw3 * node_v[i3, 0])
    vy = node_v[n, 1] - (dw0 * node_v[i0, 1] + dw1 * node_v[i1, 1]
                         + dw2 * node_v[i2, 1] + dw3 * node_v[i3, 1])
    vz = node_v[n, 2] - (dw0 * node_v[i0, 2] + dw1 * node_v[i1, 2]
                         + dw2 * node_v[i2, 2] + dw3 * node_v[i3, 2])
    fx, fy, fz, ft, loss = coulomb_return_mapping(
        friction_force[s, 0], friction_force[s, 1], friction_force[s, 2],
        contact_normal[s, dom, 0], contact_normal[s, dom, 1], contact_normal[s, dom, 2],
        vx, vy, vz, k_stick, dt, friction_coefficient, fn_sum)
    friction_loss[s] += loss
    friction_force[s, 0] = fx
    friction_force[s, 1] = fy
    friction_force[s, 2] = fz
    penalty_energy[s] = energy + 0.5 * ft * ft / k_stick
    slave_force[s, 0] += fx
    slave_force[s, 1] += fy
    slave_force[s, 2] += fz
    contact_force[s, dom, 0] += fx
    contact_force[s, dom, 1] += fy
    contact_force[s, dom, 2] += fz


@njit(cache=True, inline="always")
def _find_slots(s, n, e, pair, master_elem_nodes, master_neighbours, patch, node_x, side,
                offset, margin, contact_elems, contact_weights, contact_normal):
    """The slots of slave s (node n, paired with element e ≥ 0): the walk to the element
    it lies over, then every element of the ring within offset + margin, with the
    weights and unit normal of its closest point; pair[s] follows the ring element whose
    distance is closest to the contact distance."""
    lim = 1.0 + PROJECTION_TOLERANCE
    sx = node_x[n, 0]
    sy = node_x[n, 1]
    sz = node_x[n, 2]
    xi, eta, usable = _project(patch, e, sx, sy, sz)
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
        xi, eta, usable = _project(patch, e, sx, sy, sz)
    pair[s] = e
    if not usable or abs(xi) > EDGE_REACH or abs(eta) > EDGE_REACH:
        return
    nearest = math.inf
    slot = 0
    for k in range(RING):
        c = _ring_element(master_neighbours, e, k)
        if c < 0 or _beyond_reach(patch, c, sx, sy, sz, offset + margin):
            continue
        if k == 0:
            sxi = xi
            seta = eta
        else:
            sxi, seta, usable = _project(patch, c, sx, sy, sz)
            if not usable:
                continue
        cxi, ceta, w0, w1, w2, w3, cnx, cny, cnz, d = _closest_on_element(
            patch, node_x, master_elem_nodes, c, sx, sy, sz, sxi, seta, side)
        if d < 0.0 and (abs(cxi) > 1.0 or abs(ceta) > 1.0):
            # beyond this element's edge and behind its plane: at a ridge that
            # plane rises above the neighbour; it would see a penetration out of
            # nothing
            continue
        if d < -offset:
            # more than the contact distance behind the surface: the layer of a
            # fold on the far side, not a surface the node has pushed into
            continue
        # pair with the element whose distance is closest to the contact
        # distance, the rule of the global pairing, so that a pairing is not
        # undone here
        ag = abs(d - offset)
        if ag < nearest:
            nearest = ag
            pair[s] = c
        if offset - d <= -margin or slot == MAX_ACTIVE:
            continue
        contact_elems[s, slot] = c
        contact_weights[s, slot, 0] = w0
        contact_weights[s, slot, 1] = w1
        contact_weights[s, slot, 2] = w2
        contact_weights[s, slot, 3] = w3
        contact_normal[s, slot, 0] = cnx
        contact_normal[s, slot, 1] = cny
        contact_normal[s, slot, 2] = cnz
        slot += 1


@njit(parallel=True, cache=True)
def plyply_contact(slave_nodes, pair, master_elem_nodes, master_neighbours, patch, node_x,
                   node_v, node_mass, side, offset, margin, penalty_alpha, stick_alpha,
                   damping_ratio,
                   friction_coefficient, dt, penalty_dt,
                   friction_force, normal_force, slave_force, contact_elems, contact_force,
                   contact_weights, contact_normal,
                   friction_loss, damping_loss, penalty_energy):
    """Per-slave contact forces against the master surface (N).

    Every element of the 3×3 ring around the element e the slave lies over (e and its
    eight neighbours) that comes within the contact distance ``offset`` (m) acts on the
    slave with its own penalty ½·k·p², p the penetration of ``offset`` by the node's true
    distance to that element's bilinear patch (to its closest boundary point beyond its
    edges). The sum is continuous with a continuous gradient: in a valley between
    elements the force turns smoothly instead of flipping from one face normal to the
    other (which makes the node chatter and the time integration gain energy). The set
    is wide enough that the force is a function of the positions alone, whichever
    element of the ring the slave is paired with: the elements that enter or leave the
    ring when e changes lie a whole element away, out of reach. (A set chosen by where
    the node lies within e changed with the pairing; on a 5 mm fillet meshed with 3 mm
    elements, a slave whose pairing flipped between two elements gained or lost a
    penetrating neighbour each time, and the run gained energy.) A bounding-box test
    spares the closest-point iteration for elements out of reach. Friction (one stick
    force per slave, on the Coulomb cone of the summed normal force) and its reaction act
    through the element penetrated most.

    Outputs: slave_force [s, 3]; contact_elems [s, MAX_ACTIVE] (the elements pushing
    the slave, −1 unused), contact_force [s, MAX_ACTIVE, 3] the force of each on the
    slave (N; friction included in the slot of the element it acts through) and
    contact_weights [s, MAX_ACTIVE, 4] the bilinear weights of its contact point, with
    which scatter_plyply spreads the reaction over the element's nodes; normal_force [s]
    (N). ``side`` = +1 when the slaves lie on the side the
    master's normal (counter-clockwise nodes) points to, −1 otherwise.
    ``master_neighbours`` [E, 8] from element_neighbours, ``patch`` [E, PATCH_WIDTH]
    from master_patches of the current positions; a node that slides off its
    element walks to the neighbour and ``pair`` [s] follows the element of the ring whose
    distance is closest to the contact distance. More than MAX_ACTIVE elements within
    reach (a crumpled master) keep the first found.
    The elements within ``offset + margin`` of the slave keep a slot (those beyond the
    contact distance by less than ``margin`` with no force yet), and the contact point's
    unit normal goes into contact_normal [s, MAX_ACTIVE, 3]: plyply_contact_frozen
    reuses these slots, weights and normals on the following steps (the distance to a
    frozen contact point changes with the node positions, so the penetration and the
    forces stay exact gradients of their energy; a margin of 0 and a new geometry every
    step is the plain closest-point contact).
    State: friction_force [s, 3]. Accumulated: friction_loss, damping_loss [s] (J);
    penalty_energy [s] (J, current)."""
    for s in prange(slave_nodes.shape[0]):
        for j in range(MAX_ACTIVE):
            contact_elems[s, j] = -1
        n = slave_nodes[s]
        if pair[s] >= 0:
            _find_slots(s, n, pair[s], pair, master_elem_nodes, master_neighbours, patch,
                        node_x, side, offset, margin, contact_elems, contact_weights,
                        contact_normal)
        _slot_forces(s, n, master_elem_nodes, node_x, node_v, node_mass, offset,
                     penalty_alpha, stick_alpha, damping_ratio, friction_coefficient, dt,
                     penalty_dt, friction_force,
                     normal_force, slave_force, contact_elems, contact_force,
                     contact_weights, contact_normal, friction_loss, damping_loss,
                     penalty_energy)


@njit(parallel=True, cache=True)
def plyply_contact_frozen(slave_nodes, master_elem_nodes, node_x, node_v, node_mass,
                          offset, penalty_alpha, stick_alpha, damping_ratio,
                          friction_coefficient, dt, penalty_dt,
                          friction_force, normal_force, slave_force, contact_elems,
                          contact_force, contact_weights, contact_normal, friction_loss,
                          damping_loss, penalty_energy):
    """The forces of plyply_contact from the slots, weights and normals it found last
    (same arguments and outputs; no search, no closest-point iteration): on the steps
    between two geometry updates."""
    for s in prange(slave_nodes.shape[0]):
        _slot_forces(s, slave_nodes[s], master_elem_nodes, node_x, node_v, node_mass,
                     offset, penalty_alpha, stick_alpha, damping_ratio, friction_coefficient,
                     dt, penalty_dt, friction_force, normal_force, slave_force, contact_elems,
                     contact_force, contact_weights, contact_normal, friction_loss,
                     damping_loss, penalty_energy)


@njit(cache=True)
def build_reaction_lists(master_elem_nodes, master_node_lo, master_node_hi, contact_elems,
                         contact_weights, node_start, entry_slot, entry_weight):
    """For each master node, the slots that load it, in slave order: slot j of slave s
    puts −w_a of its force on node a of its element. Node master_node_lo + i owns the
    entries node_start[i] to node_start[i + 1] − 1: entry_slot (s·MAX_ACTIVE + j,
    int64) and entry_weight (w_a). node_start [master_node_hi − master_node_lo + 1];
    entry_slot, entry_weight [S·MAX_ACTIVE·4]. A counting sort, serial: run once per
    geometry update, while the slots and their weights stay the same. Returns the
    number of entries."""
    count = master_node_hi - master_node_lo
    node_start[:] = 0
    fill = np.zeros(count, dtype=np.int64)
    for phase in range(2):  # count the entries per node, then place them
        for s in range(contact_elems.shape[0]):
            for j in range(MAX_ACTIVE):
                e = contact_elems[s, j]
                if e < 0:
                    continue
                for a in range(4):
                    i = master_elem_nodes[e, a] - master_node_lo
                    if phase == 0:
                        node_start[i + 1] += 1
                    else:
                        entry_slot[fill[i]] = s * MAX_ACTIVE + j
                        entry_weight[fill[i]] = contact_weights[s, j, a]
                        fill[i] += 1
        if phase == 0:
            for i in range(count):
                node_start[i + 1] += node_start[i]
            fill[:] = node_start[:count]
    return node_start[count]


@njit(parallel=True, cache=True)
def scatter_plyply_lists(slave_nodes, master_node_lo, node_start, entry_slot, entry_weight,
                         slave_force, contact_force, node_ext_force):
    """Add the slave forces [s, 3] and the master reactions (−w_a·f on node a of each
    element pushing a slave, f from ``contact_force`` [s, MAX_ACTIVE, 3], C order) to
    ``node_ext_force`` [N, 3].

    Many slaves load the same master node, so the reactions are not added per slave in
    parallel (a race) but per master node, through the lists of build_reaction_lists:
    each node sums its own entries in slave order, so every node's sum is that of a
    serial loop over the slaves, bitwise, for any thread count. Slave nodes are
    distinct, so their own forces are added in a plain parallel loop. (Before the
    lists, each thread scanned every slave for the reactions in its range of nodes.)"""
    for s in prange(slave_nodes.shape[0]):
        n = slave_nodes[s]
        node_ext_force[n, 0] += slave_force[s, 0]
        node_ext_force[n, 1] += slave_force[s, 1]
        node_ext_force[n, 2] += slave_force[s, 2]
    slot_force = contact_force.reshape((-1, 3))
    for i in prange(node_start.shape[0] - 1):
        m = master_node_lo + i
        for k in range(node_start[i], node_start[i + 1]):
            slot = entry_slot[k]
            w = entry_weight[k]
            node_ext_force[m, 0] -= w * slot_force[slot, 0]
            node_ext_force[m, 1] -= w * slot_force[slot, 1]
            node_ext_force[m, 2] -= w * slot_force[slot, 2]


def scatter_plyply(slave_nodes, master_elem_nodes, master_node_lo, master_node_hi,
                   slave_force, contact_elems, contact_force, contact_weights,
                   node_ext_force) -> None:
    """build_reaction_lists, then scatter_plyply_lists: for a one-off scatter (a
    contact keeps its lists from one geometry update to the next)."""
    node_start = np.zeros(master_node_hi - master_node_lo + 1, dtype=np.int64)
    entry_slot = np.zeros(contact_elems.shape[0] * MAX_ACTIVE * 4, dtype=np.int64)
    entry_weight = np.zeros(entry_slot.shape[0])
    build_reaction_lists(master_elem_nodes, master_node_lo, master_node_hi, contact_elems,
                         contact_weights, node_start, entry_slot, entry_weight)
    scatter_plyply_lists(slave_nodes, master_node_lo, node_start, entry_slot, entry_weight,
                         slave_force, contact_force, node_ext_force)


@njit(parallel=True, cache=True)
def plyply_implicit_impulses(slave_nodes, master_elem_nodes, node_x, node_v, node_mass,
                             offset, penalty_alpha, dt, penalty_dt, contact_elems,
                             contact_force, contact_weights, contact_normal, slot_lambda,
                             slot_inverse_mass, slave_impulse, slot_impulse):
    """The ply–ply penalty made linearly implicit in the normal direction, after the
    explicit update (velocities at n+½ from plyply_contact's forces at n): per slot j
    of slave s, the impulse [N·s] that takes the normal relative velocity
    u_j = n̂_j·(v_s − Σ_a w_a·v_a) to u_j·(1 − a_j/(1 + A)), a_j = k·Δt²/m_j with m_j
    the slot's reduced mass (1/m_j = 1/m_s + Σ_a w_a²/m_a) and A = Σ_j a_j over the
    slave's slots in contact. For one slot that is the force at the end of the step,
    f(x + Δt·v) ≈ f(x) − kΔt·u, solved exactly (stable at any kΔt²/m); the slots around
    a mesh node, which share the contact point, share the stiffness A. The impulse may
    not pull the plies together (the slot's normal force with it stays ≥ 0). A slot
    open at the step's start that penetrates at the updated positions ``node_x``
    (p* = ``offset`` − distance > 0) takes the end-of-step force k·p_{n+1} as well:
    impulse k·Δt·p*/(1 + A), so the node stops where the explicit update let it in.

    Sweeps (projected Gauss–Seidel over the contacts of a step): ``slot_lambda``
    [s, MAX_ACTIVE] (N·s) holds each slot's impulse of the step so far (zero it before
    the first sweep) and a sweep corrects the residual of λ_j = −k·Δt²·u_j (of
    λ_j = k·Δt·p_j for a closing slot), u_j and p_j with the impulses so far; on the
    first sweep that is the correction above, on one slave alone the first sweep is
    already exact.

    The impulse turns the spring force of the step's start into that of its end, so
    it books no loss: the penalty energy ½·k·p² accounts for its work to first order,
    and what linearised backward Euler dissipates besides (second order in Δt·u) is
    the scheme's error, which the energy balance shows.

    ``slot_inverse_mass`` [s, MAX_ACTIVE] (1/kg): 1/m_j of every slot in use, from
    slot_inverse_masses of the current slots (fixed between two geometry updates).

    Outputs: slot_impulse [s, MAX_ACTIVE, 3] (this sweep's, on the slave from slot j;
    the master nodes take −w_a of it) and slave_impulse [s, 3] (their sum), for
    apply_plyply_impulses. Slot arrays as plyply_contact left them
    at this step."""
    for s in prange(slave_nodes.shape[0]):
        n = slave_nodes[s]
        slave_impulse[s, 0] = 0.0
        slave_impulse[s, 1] = 0.0
        slave_impulse[s, 2] = 0.0
        m_s = node_mass[n]
        kp = penalty_alpha * 0.5 * m_s / (penalty_dt * penalty_dt)
        total = 0.0
        for j in range(MAX_ACTIVE):
            slot_impulse[s, j, 0] = 0.0
            slot_impulse[s, j, 1] = 0.0
            slot_impulse[s, j, 2] = 0.0
            c = contact_elems[s, j]
            if c < 0 or not _slot_engaged(master_elem_nodes, contact_force, contact_weights,
                                          contact_normal, node_x, offset, n, s, j, c):
                continue
            total += kp * dt * dt * slot_inverse_mass[s, j]
        if total == 0.0:
            continue
        for j in range(MAX_ACTIVE):
            c = contact_elems[s, j]
            if c < 0:
                continue
            push = _slot_push(contact_force, contact_normal, s, j)
            lam = slot_lambda[s, j]
            if push > 0.0:
                u = _slot_velocity(master_elem_nodes, contact_weights, contact_normal, node_v,
                                   n, s, j, c)
                # Δu_j = −a_j/(1 + A)·u on the slot's reduced mass m_j = k·Δt²/a_j; on a
                # later sweep the residual of λ_j = −k·Δt²·u_j (λ_j the slot's impulse
                # so far in this step, u_j with it)
                impulse = (-kp * dt * dt * u - lam) / (1.0 + total)
                if push * dt + lam + impulse < 0.0:  # no pull between the plies
                    impulse = -push * dt - lam
            else:
                # the slot closes within this step: without a force at its start the
                # explicit update lets the node in by p* (the penetration at the updated
                # positions); the end-of-step force k·p_{n+1} with p_{n+1} = p* − Δt·Δu
                # stops it there (else the next step's force k·p* would throw it back
                # out at the speed it came in: an elastic bounce at any kΔt²/m)
                p_end = _slot_penetration(master_elem_nodes, contact_weights, contact_normal,
                                          node_x, offset, n, s, j, c)
                impulse = (kp * dt * max(p_end, 0.0) - lam) / (1.0 + total)
                if lam + impulse < 0.0:
                    impulse = -lam
                if impulse == 0.0:
                    continue
            slot_lambda[s, j] = lam + impulse
            slot_impulse[s, j, 0] = impulse * contact_normal[s, j, 0]
            slot_impulse[s, j, 1] = impulse * contact_normal[s, j, 1]
            slot_impulse[s, j, 2] = impulse * contact_normal[s, j, 2]
            slave_impulse[s, 0] += slot_impulse[s, j, 0]
            slave_impulse[s, 1] += slot_impulse[s, j, 1]
            slave_impulse[s, 2] += slot_impulse[s, j, 2]


@njit(cache=True, inline="always")
def _slot_push(contact_force, contact_normal, s, j):
    """Normal force of slot j on slave s [N] (friction is tangential)."""
    return (contact_force[s, j, 0] * contact_normal[s, j, 0]
            + contact_force[s, j, 1] * contact_normal[s, j, 1]
            + contact_force[s, j, 2] * contact_normal[s, j, 2])


@njit(cache=True, inline="always")
def _slot_normal_part(master_elem_nodes, contact_weights, contact_normal, node_q, n, s, j, c):
    """n̂_j·(q_s − Σ_a w_a·q_a) of slot j of slave s (node n) for a nodal vector field
    ``node_q`` [N, 3] (positions: the distance; velocities: the normal relative
    velocity), with the slot's frozen weights and normal."""
    qx = node_q[n, 0]
    qy = node_q[n, 1]
    qz = node_q[n, 2]
    for a in range(4):
        w = contact_weights[s, j, a]
        i = master_elem_nodes[c, a]
        qx -= w * node_q[i, 0]
        qy -= w * node_q[i, 1]
        qz -= w * node_q[i, 2]
    return (qx * contact_normal[s, j, 0] + qy * contact_normal[s, j, 1]
            + qz * contact_normal[s, j, 2])


@njit(cache=True, inline="always")
def _slot_penetration(master_elem_nodes, contact_weights, contact_normal, node_x, offset, n,
                      s, j, c):
    """Penetration offset − n̂_j·(x_s − Σ_a w_a·x_a) of slot j at the positions
    ``node_x`` [m]."""
    return offset - _slot_normal_part(master_elem_nodes, contact_weights, contact_normal,
                                      node_x, n, s, j, c)


@njit(cache=True, inline="always")
def _slot_engaged(master_elem_nodes, contact_force, contact_weights, contact_normal, node_x,
                  offset, n, s, j, c):
    """Whether slot j takes part in the implicit correction: it pushed at the step's
    start, or it penetrates at the updated positions."""
    if _slot_push(contact_force, contact_normal, s, j) > 0.0:
        return True
    return _slot_penetration(master_elem_nodes, contact_weights, contact_normal, node_x,
                             offset, n, s, j, c) > 0.0


@njit(parallel=True, cache=True)
def slot_inverse_masses(slave_nodes, master_elem_nodes, node_mass, contact_elems,
                        contact_weights, out):
    """1/m_j = 1/m_s + Σ_a w_a²/m_a of every slot in use [s, MAX_ACTIVE] (1/kg; unused
    slots untouched): the reduced masses of plyply_implicit_impulses, which depend on the
    slots' weights only and so are computed once per geometry update."""
    for s in prange(slave_nodes.shape[0]):
        m_s = node_mass[slave_nodes[s]]
        for j in range(MAX_ACTIVE):
            c = contact_elems[s, j]
            if c >= 0:
                out[s, j] = _slot_inverse_mass(master_elem_nodes, contact_weights, node_mass,
                                               m_s, s, j, c)


@njit(cache=True, inline="always")
def _slot_inverse_mass(master_elem_nodes, contact_weights, node_mass, m_s, s, j, c):
    """1/m_j = 1/m_s + Σ_a w_a²/m_a of slot j [1/kg]."""
    inv = 1.0 / m_s
    for a in range(4):
        w = contact_weights[s, j, a]
        inv += w * w / node_mass[master_elem_nodes[c, a]]
    return inv


@njit(cache=True, inline="always")
def _slot_velocity(master_elem_nodes, contact_weights, contact_normal, node_v, n, s, j, c):
    """Normal relative velocity n̂_j·(v_s − Σ_a w_a·v_a) of slot j [m/s]."""
    return _slot_normal_part(master_elem_nodes, contact_weights, contact_normal, node_v, n,
                             s, j, c)


@njit(parallel=True, cache=True)
def apply_plyply_impulses(slave_nodes, master_node_lo, node_start, entry_slot, entry_weight,
                          slave_impulse, slot_impulse, node_mass, node_free, dt, node_x,
                          node_v):
    """scatter_plyply_lists of the impulses into a zeroed node array followed by
    apply_impulses, in one kernel and without the node array: each slave node takes its
    own impulse [s, 3] (N·s), each master node the sum of −w_a·J of its entries in
    slave order, and the free ones among them are kicked, v ← v + J/m, x ← x + Δt·J/m.
    The slaves and the master nodes of one pass are different plies' nodes, so every
    node is kicked once, with the same sums as the two kernels give, bitwise."""
    for s in prange(slave_nodes.shape[0]):
        n = slave_nodes[s]
        jx = slave_impulse[s, 0]
        jy = slave_impulse[s, 1]
        jz = slave_impulse[s, 2]
        if (jx == 0.0 and jy == 0.0 and jz == 0.0) or node_free[n] == 0:
            continue
        inv = 1.0 / node_mass[n]
        kick_node(node_x, node_v, n, jx * inv, jy * inv, jz * inv, dt)
    impulse = slot_impulse.reshape((-1, 3))
    for i in prange(node_start.shape[0] - 1):
        m = master_node_lo + i
        jx = 0.0
        jy = 0.0
        jz = 0.0
        for k in range(node_start[i], node_start[i + 1]):
            slot = entry_slot[k]
            w = entry_weight[k]
            jx -= w * impulse[slot, 0]
            jy -= w * impulse[slot, 1]
            jz -= w * impulse[slot, 2]
        if (jx == 0.0 and jy == 0.0 and jz == 0.0) or node_free[m] == 0:
            continue
        inv = 1.0 / node_mass[m]
        kick_node(node_x, node_v, m, jx * inv, jy * inv, jz * inv, dt)


@njit(parallel=True, cache=True)
def apply_impulses(node_impulse, node_mass, node_free, dt, node_x, node_v):
    """v ← v + J/m and x ← x + Δt·J/m for every free node with an impulse J
    [n, 3] (N·s); J is zeroed for the next use."""
    for i in prange(node_impulse.shape[0]):
        jx = node_impulse[i, 0]
        jy = node_impulse[i, 1]
        jz = node_impulse[i, 2]
        if jx == 0.0 and jy == 0.0 and jz == 0.0:
            continue
        node_impulse[i, 0] = 0.0
        node_impulse[i, 1] = 0.0
        node_impulse[i, 2] = 0.0
        if node_free[i] == 0:
            continue
        inv = 1.0 / node_mass[i]
        kick_node(node_x, node_v, i, jx * inv, jy * inv, jz * inv, dt)
