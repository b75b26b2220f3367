"""Out-of-plane bending of the yarn lines (a rotation-free plate term on the membrane).

The membrane has no bending stiffness, so its out-of-plane buckles have no length of
their own: a compressed membrane may fold over a single row of elements, as sharply as
the mesh lets it. A dry fabric resists out-of-plane bending with a small rigidity B
(N·m = N·m²/m, per unit width; the cantilever test's), which gives its wrinkles a
wavelength. On the yarn-aligned mesh each yarn is a chain of nodes, so at every node
with a neighbour on either side along family f the line's curvature normal to the ply is

    κ = n·d,   d = c₋·x₋ + c₀·x₀ + c₊·x₊

(d the second difference along the line in reference lengths: c₊ = 2/(L₊(L₊ + L₋)),
c₋ = 2/(L₋(L₊ + L₋)), c₀ = −c₊ − c₋; n the unit normal of the ply at the node,
N = t_A × t_B, t_f = x_f₊ − x_f₋ the chord across the node along family f, the node
itself standing in for a missing neighbour at a boundary). The node stores

    W = ½·K_A·κ_A² + ½·K_B·κ_B²,   K_f = B·A_f  (A_f the node's reference area along
                                                 the line × across it)

i.e. ½·B·κ² per area for each family: an orthotropic plate with bending along the
yarns and no twisting rigidity. A family contributes at a node only where the node has
neighbours on both sides along it (K_f = 0 otherwise). The in-plane part of d (the line
turning within the ply) is left out by the projection: the in-plane bending of the yarns
is the shear-gradient energy's. W is invariant to rigid motions and zero on any flat ply
however sheared.

Forces are the exact gradient ∂W/∂x (tests check them by central differences), with
dn = (I − nnᵀ)·dN/|N|, s_f = K_f·κ_f and p = Σ_f s_f·d_f⊥ (d⊥ = d − (n·d)·n):

    ∂W/∂x_j = Σ_f s_f·c_f,j·n (the lines' nodes),  ∂W/∂t_A = (t_B × p)/|N|,
    ∂W/∂t_B = (p × t_A)/|N|

One term per node carries both families: they share its five-point stencil and its
normal, so the normal, the nodes' loads and the force writes are done once. The terms
come in colours (:func:`term_colours`): no two terms of one colour move the same node,
so the terms of a colour add their forces straight into the nodes' sums in parallel,
without races, colour after colour. Every node's sum therefore has the same order for
any thread count (bitwise the same results), and no array of the terms' stencil forces
is written and read back. The sums are then added to one corner of each node, so that
the update gathers them with the membrane's corner forces.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

A_PREV, NODE, A_NEXT, B_PREV, B_NEXT = 0, 1, 2, 3, 4
"""Columns of a node's stencil: its neighbours before and after it along family 0 (A)
and along family 1 (B), the node itself between them. Where a neighbour is missing the
node stands in for it (the normal is then one-sided)."""


@njit(cache=True, inline="always")
def _difference(node_x, a, b):
    """x_b − x_a [m] of nodes a, b."""
    return (node_x[b, 0] - node_x[a, 0], node_x[b, 1] - node_x[a, 1],
            node_x[b, 2] - node_x[a, 2])


@njit(cache=True)
def term_colours(stencil, node_count):
    """A colour [q] int64 for each term such that no two terms of one colour share a
    stencil node: greedy, in the terms' order, each term the lowest colour that none of
    its nodes' earlier terms has (a bit mask per node). On a yarn-aligned grid a few
    colours suffice; at most 21 (each of a term's five nodes lies in at most five
    terms' stencils, so a term meets at most 20 others), below the mask's 63.
    """
    used = np.zeros(node_count, dtype=np.int64)
    colour = np.empty(stencil.shape[0], dtype=np.int64)
    for q in range(stencil.shape[0]):
        forbidden = 0
        for s in range(5):
            forbidden |= used[stencil[q, s]]
        c = 0
        while (forbidden >> c) & 1:
            c += 1
        colour[q] = c
        for s in range(5):
            used[stencil[q, s]] |= np.int64(1) << c
    return colour


@njit(cache=True, inline="always")
def _add(node_force, i, fx, fy, fz):
    node_force[i, 0] += fx
    node_force[i, 1] += fy
    node_force[i, 2] += fz


@njit(parallel=True, cache=True)
def bending_node_forces(node_x, stencil, coefficient, stiffness, colour_ptr, nodes,
                        node_force, term_energy):
    """The bending terms' forces summed per node, and each term's energy.

    One term per node holds both families' lines through it, which share the node's
    normal. node_x [n, 3] (m); stencil [q, 5] int64 (columns A_PREV … B_NEXT), the terms
    sorted by colour, colour c being rows colour_ptr[c]:colour_ptr[c + 1] (no two of
    them share a node); coefficient [q, 6] (1/m²): c₋, c₀, c₊ of family 0, then of
    family 1 (zeros for a family without a line through the node); stiffness [q, 2]
    (J·m²): K = B·A per family (0 likewise); nodes [k] int64: every node that some term
    moves. Writes node_force [n, 3] (N) at those nodes: Σ ∂W/∂x of the terms (the
    internal force, as the membrane's corner forces; other rows untouched), and
    term_energy [q] (J).
    """
    for k in prange(nodes.shape[0]):
        i = nodes[k]
        node_force[i, 0] = 0.0
        node_force[i, 1] = 0.0
        node_force[i, 2] = 0.0
    for c in range(colour_ptr.shape[0] - 1):
        for q in prange(colour_ptr[c], colour_ptr[c + 1]):
            i_ap = stencil[q, A_PREV]
            i_0 = stencil[q, NODE]
            i_an = stencil[q, A_NEXT]
            i_bp = stencil[q, B_PREV]
            i_bn = stencil[q, B_NEXT]
            a_p = coefficient[q, 0]
            a_0 = coefficient[q, 1]
            a_n = coefficient[q, 2]
            b_p = coefficient[q, 3]
            b_0 = coefficient[q, 4]
            b_n = coefficient[q, 5]
            x0x = node_x[i_0, 0]
            x0y = node_x[i_0, 1]
            x0z = node_x[i_0, 2]
            # the lines' second differences d_A, d_B and the chords t_A, t_B
            dax = a_p * node_x[i_ap, 0] + a_0 * x0x + a_n * node_x[i_an, 0]
            day = a_p * node_x[i_ap, 1] + a_0 * x0y + a_n * node_x[i_an, 1]
            daz = a_p * node_x[i_ap, 2] + a_0 * x0z + a_n * node_x[i_an, 2]
            dbx = b_p * node_x[i_bp, 0] + b_0 * x0x + b_n * node_x[i_bn, 0]
            dby = b_p * node_x[i_bp, 1] + b_0 * x0y + b_n * node_x[i_bn, 1]
            dbz = b_p * node_x[i_bp, 2] + b_0 * x0z + b_n * node_x[i_bn, 2]
            ax, ay, az = _difference(node_x, i_ap, i_an)
            bx, by, bz = _difference(node_x, i_bp, i_bn)
            nx = ay * bz - az * by
            ny = az * bx - ax * bz
            nz = ax * by - ay * bx
            norm = math.sqrt(nx * nx + ny * ny + nz * nz)
            if norm == 0.0:  # the two directions parallel: no plane, no normal
                term_energy[q] = 0.0
                continue
            inv = 1.0 / norm
            nx *= inv
            ny *= inv
            nz *= inv
            kappa_a = nx * dax + ny * day + nz * daz
            kappa_b = nx * dbx + ny * dby + nz * dbz
            s_a = stiffness[q, 0] * kappa_a  # ∂W/∂κ_A
            s_b = stiffness[q, 1] * kappa_b
            term_energy[q] = 0.5 * (s_a * kappa_a + s_b * kappa_b)
            # p = Σ_f s_f·d_f⊥, d⊥ = d − κ·n: what the normal's turning sees
            px = s_a * (dax - kappa_a * nx) + s_b * (dbx - kappa_b * nx)
            py = s_a * (day - kappa_a * ny) + s_b * (dby - kappa_b * ny)
            pz = s_a * (daz - kappa_a * nz) + s_b * (dbz - kappa_b * nz)
            # ∂W/∂t_A = (t_B × p)/|N|, ∂W/∂t_B = (p × t_A)/|N|
            gax = (by * pz - bz * py) * inv
            gay = (bz * px - bx * pz) * inv
            gaz = (bx * py - by * px) * inv
            gbx = (py * az - pz * ay) * inv
            gby = (pz * ax - px * az) * inv
            gbz = (px * ay - py * ax) * inv
            # a missing neighbour is the node itself: the term's adds to it follow one
            # another in one thread
            _add(node_force, i_ap, s_a * a_p * nx - gax, s_a * a_p * ny - gay,
                 s_a * a_p * nz - gaz)
            _add(node_force, i_an, s_a * a_n * nx + gax, s_a * a_n * ny + gay,
                 s_a * a_n * nz + gaz)
            _add(node_force, i_bp, s_b * b_p * nx - gbx, s_b * b_p * ny - gby,
                 s_b * b_p * nz - gbz)
            _add(node_force, i_bn, s_b * b_n * nx + gbx, s_b * b_n * ny + gby,
                 s_b * b_n * nz + gbz)
            centre = s_a * a_0 + s_b * b_0
            _add(node_force, i_0, centre * nx, centre * ny, centre * nz)


@njit(parallel=True, cache=True)
def add_node_forces_to_corners(node_force, nodes, node_corner_ptr, node_corner_index,
                               corner_force):
    """Add node_force [n, 3] (N) of the listed nodes [k] int64 to each one's first
    corner of corner_force [m, 4, 3] (N), which already holds the membrane's forces
    (node_corner_ptr/index: the node → corner lists of the corner gather). One node per
    thread, each writing only its own corner: race-free."""
    flat_corners = corner_force.reshape(-1, 3)
    for k in prange(nodes.shape[0]):
        n = nodes[k]
        corner = node_corner_index[node_corner_ptr[n]]
        flat_corners[corner, 0] += node_force[n, 0]
        flat_corners[corner, 1] += node_force[n, 1]
        flat_corners[corner, 2] += node_force[n, 2]
