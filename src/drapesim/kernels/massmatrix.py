"""Kernels of the selectively scaled mass matrix (drapesim.massmatrix): the ply normals,
the block-tridiagonal factors along the mesh lines, their solves and products, and the
central-difference update with that matrix.

A factor is A = D + w·Σ_segments m_s·(e_i − e_j)(e_i − e_j)ᵀ ⊗ P_s over the segments of
one family of mesh lines, P_s = t̂t̂ᵀ + b̂b̂ᵀ (t̂ the segment's unit chord, b̂ the ply's
direction across it: _segment_projector): a set of symmetric block-tridiagonal systems
(3 × 3 blocks), one per line, eliminated by the block Thomas algorithm. Per position k
of a line the factor keeps its diagonal block ``diag`` [n, 3, 3] and the off-diagonal
block to the next position ``upper`` [n, 3, 3] (E_k = −w·m_s·P_s, zero at a line's end),
for products; the solve reads the inverse eliminated diagonal P_k = D'_k⁻¹ (symmetric,
six numbers) and the gain G_k = P_k·E_k (nine), 15 numbers a node against the 27 of
full blocks for a multiplier, the block and the pivot. Every kernel works line by line
in a fixed order: the results do not depend on the thread count.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from drapesim.kernels.integrate import advance_node, gather_node
from drapesim.kernels.quality import diagonal_cross


@njit(parallel=True, cache=True)
def node_normals(node_x, elem_nodes, node_corner_ptr, node_corner_index, normals):
    """Unit normal of the ply at each node [n, 3]: the sum of its elements' unit normals
    (x2 − x0) × (x3 − x1), normalised."""
    for n in prange(normals.shape[0]):
        sx = 0.0
        sy = 0.0
        sz = 0.0
        for k in range(node_corner_ptr[n], node_corner_ptr[n + 1]):
            cx, cy, cz = diagonal_cross(node_x, elem_nodes, node_corner_index[k] // 4)
            inv = 1.0 / math.sqrt(cx * cx + cy * cy + cz * cz)
            sx += cx * inv
            sy += cy * inv
            sz += cz * inv
        inv = 1.0 / math.sqrt(sx * sx + sy * sy + sz * sz)
        normals[n, 0] = sx * inv
        normals[n, 1] = sy * inv
        normals[n, 2] = sz * inv


@njit(cache=True, inline="always")
def _segment_projector(node_x, normals, i, j, scale, out):
    """out = scale·(t̂t̂ᵀ + b̂b̂ᵀ): t̂ the unit chord from node i to node j, b̂ the unit
    vector across it in the ply (n̂ × t̂, n̂ the mean of the two nodes' normals). The
    projector onto the plane of the chord and the ply's direction across it: in-plane
    isotropic where the ply is flat (whatever the angle between the yarns), and along
    the chord where the line curves out of the ply's plane."""
    tx = node_x[j, 0] - node_x[i, 0]
    ty = node_x[j, 1] - node_x[i, 1]
    tz = node_x[j, 2] - node_x[i, 2]
    inv = 1.0 / math.sqrt(tx * tx + ty * ty + tz * tz)
    tx *= inv
    ty *= inv
    tz *= inv
    nx = normals[i, 0] + normals[j, 0]
    ny = normals[i, 1] + normals[j, 1]
    nz = normals[i, 2] + normals[j, 2]
    bx = ny * tz - nz * ty
    by = nz * tx - nx * tz
    bz = nx * ty - ny * tx
    inv = 1.0 / math.sqrt(bx * bx + by * by + bz * bz)
    bx *= inv
    by *= inv
    bz *= inv
    out[0, 0] = scale * (tx * tx + bx * bx)
    out[0, 1] = scale * (tx * ty + bx * by)
    out[0, 2] = scale * (tx * tz + bx * bz)
    out[1, 0] = out[0, 1]
    out[1, 1] = scale * (ty * ty + by * by)
    out[1, 2] = scale * (ty * tz + by * bz)
    out[2, 0] = out[0, 2]
    out[2, 1] = out[1, 2]
    out[2, 2] = scale * (tz * tz + bz * bz)


@njit(cache=True, inline="always")
def _inverse3_symmetric(a, out):
    """out [6] = a⁻¹ packed as (00, 01, 02, 11, 12, 22) for a symmetric positive definite
    3 × 3 matrix (cofactors; the mean of the two triangles' rounding)."""
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    inv = 1.0 / (a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02)
    out[0] = c00 * inv
    out[1] = 0.5 * (c01 * inv + (a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]) * inv)
    out[2] = 0.5 * (c02 * inv + (a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]) * inv)
    out[3] = (a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]) * inv
    out[4] = 0.5 * ((a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]) * inv
                    + (a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]) * inv)
    out[5] = (a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]) * inv


@njit(parallel=True, cache=True)
def factor_lines(line_ptr, line_nodes, segment_mass, node_mass, node_free, node_x, normals,
                 weight, diag, upper, gain, pivot_inv):
    """Build and eliminate one factor (module doc) at the positions ``node_x`` [n, 3] and
    the ply normals ``normals`` [n, 3].

    segment_mass [n]: m_s of the segment from each line position to the next (0 where
    the line ends or the segment is left out), kg; weight: w (β, or the outer factors' w).
    Writes ``diag`` and ``upper`` (the blocks, for multiply_lines), and what solve_lines
    reads: ``pivot_inv`` [n, 6], the inverse eliminated diagonal P_k = D'_k⁻¹, symmetric,
    packed as (00, 01, 02, 11, 12, 22), and ``gain`` [n, 3, 3], G_k = P_k·E_k (0 at a
    line's end)."""
    for line in prange(line_ptr.shape[0] - 1):
        start = line_ptr[line]
        end = line_ptr[line + 1]
        eliminated = np.empty((3, 3))
        for k in range(start, end):
            i = line_nodes[k]
            m = node_mass[i]
            for a in range(3):
                for b in range(3):
                    diag[k, a, b] = 0.0
                    upper[k, a, b] = 0.0
                diag[k, a, a] = m
        for k in range(start, end - 1):
            ms = segment_mass[k]
            if ms == 0.0:
                continue
            i = line_nodes[k]
            j = line_nodes[k + 1]
            _segment_projector(node_x, normals, i, j, weight * ms, upper[k])
            free_i = node_free[i] != 0
            free_j = node_free[j] != 0
            for a in range(3):
                for b in range(3):
                    p = upper[k, a, b]
                    # a segment to a prescribed node adds its mass to the free node
                    # alone (its motion relative to the prescribed one is the free
                    # node's own, the prescribed motion being slow): no coupling
                    if free_i:
                        diag[k, a, b] += p
                    if free_j:
                        diag[k + 1, a, b] += p
                    upper[k, a, b] = -p if free_i and free_j else 0.0
        # block Thomas: D'_start = A_start, D'_k = A_k − E_{k−1}·G_{k−1}
        # (E_{k−1}·D'_{k−1}⁻¹·E_{k−1}, E symmetric), G_k = D'_k⁻¹·E_k
        for k in range(start, end):
            for a in range(3):
                for b in range(3):
                    s = diag[k, a, b]
                    if k > start:
                        for c in range(3):
                            s -= upper[k - 1, a, c] * gain[k - 1, c, b]
                    eliminated[a, b] = s
            _inverse3_symmetric(eliminated, pivot_inv[k])
            p00 = pivot_inv[k, 0]
            p01 = pivot_inv[k, 1]
            p02 = pivot_inv[k, 2]
            p11 = pivot_inv[k, 3]
            p12 = pivot_inv[k, 4]
            p22 = pivot_inv[k, 5]
            for b in range(3):
                e0 = upper[k, 0, b]
                e1 = upper[k, 1, b]
                e2 = upper[k, 2, b]
                gain[k, 0, b] = p00 * e0 + p01 * e1 + p02 * e2
                gain[k, 1, b] = p01 * e0 + p11 * e1 + p12 * e2
                gain[k, 2, b] = p02 * e0 + p12 * e1 + p22 * e2


@njit(parallel=True, cache=True)
def solve_lines(line_ptr, line_nodes, gain, pivot_inv, node_scale, rhs):
    """Overwrite ``rhs`` [n, 3] with S·A⁻¹·rhs for one eliminated factor (factor_lines),
    S the diagonal of ``node_scale`` [n] (the lumped masses between the factors of M⁻¹;
    an empty array for none). Forward y_k = r_k − G_{k−1}ᵀ·y_{k−1}, back
    x_k = P_k·y_k − G_k·x_{k+1}: 15 numbers of the factor read per node."""
    scaled = node_scale.shape[0] > 0
    for line in prange(line_ptr.shape[0] - 1):
        start = line_ptr[line]
        end = line_ptr[line + 1]
        for k in range(start + 1, end):  # forward
            i = line_nodes[k]
            j = line_nodes[k - 1]
            y0 = rhs[j, 0]
            y1 = rhs[j, 1]
            y2 = rhs[j, 2]
            g = gain[k - 1]
            rhs[i, 0] -= g[0, 0] * y0 + g[1, 0] * y1 + g[2, 0] * y2
            rhs[i, 1] -= g[0, 1] * y0 + g[1, 1] * y1 + g[2, 1] * y2
            rhs[i, 2] -= g[0, 2] * y0 + g[1, 2] * y1 + g[2, 2] * y2
        x0 = 0.0  # x_{k+1}, unscaled
        x1 = 0.0
        x2 = 0.0
        for k in range(end - 1, start - 1, -1):  # back
            i = line_nodes[k]
            r0 = rhs[i, 0]
            r1 = rhs[i, 1]
            r2 = rhs[i, 2]
            p = pivot_inv[k]
            y0 = p[0] * r0 + p[1] * r1 + p[2] * r2
            y1 = p[1] * r0 + p[3] * r1 + p[4] * r2
            y2 = p[2] * r0 + p[4] * r1 + p[5] * r2
            if k < end - 1:
                g = gain[k]
                y0 -= g[0, 0] * x0 + g[0, 1] * x1 + g[0, 2] * x2
                y1 -= g[1, 0] * x0 + g[1, 1] * x1 + g[1, 2] * x2
                y2 -= g[2, 0] * x0 + g[2, 1] * x1 + g[2, 2] * x2
            x0 = y0
            x1 = y1
            x2 = y2
            if scaled:
                w = node_scale[i]
                y0 *= w
                y1 *= w
                y2 *= w
            rhs[i, 0] = y0
            rhs[i, 1] = y1
            rhs[i, 2] = y2


@njit(parallel=True, cache=True)
def multiply_lines(line_ptr, line_nodes, diag, upper, values, out):
    """out [n, 3] = A·values for one factor (its blocks ``diag`` and ``upper``)."""
    for line in prange(line_ptr.shape[0] - 1):
        start = line_ptr[line]
        end = line_ptr[line + 1]
        for k in range(start, end):
            i = line_nodes[k]
            for a in range(3):
                s = 0.0
                for b in range(3):
                    s += diag[k, a, b] * values[i, b]
                if k > start:
                    j = line_nodes[k - 1]
                    for b in range(3):
                        s += upper[k - 1, a, b] * values[j, b]
                if k < end - 1:
                    j = line_nodes[k + 1]
                    for b in range(3):
                        s += upper[k, a, b] * values[j, b]
                out[i, a] = s


@njit(parallel=True, cache=True)
def scale_rows(weight, values):
    """values[i, :] *= weight[i] for every node (values [n, 3], weight [n])."""
    for i in prange(values.shape[0]):
        w = weight[i]
        values[i, 0] *= w
        values[i, 1] *= w
        values[i, 2] *= w


@njit(parallel=True, cache=True)
def gather_residual(corner_force, node_corner_ptr, node_corner_index, node_ext_force,
                    node_free, node_force, residual):
    """Sum the corner forces per node (fixed order) into ``node_force`` [n, 3] (N) and
    write f_ext − f_int of the free nodes into ``residual`` [n, 3] (N; 0 at prescribed
    nodes, which the coupled masses do not reach)."""
    flat = corner_force.reshape(-1, 3)
    for n in prange(node_force.shape[0]):
        fx, fy, fz = gather_node(flat, node_corner_ptr, node_corner_index, n)
        node_force[n, 0] = fx
        node_force[n, 1] = fy
        node_force[n, 2] = fz
        if node_free[n]:
            residual[n, 0] = node_ext_force[n, 0] - fx
            residual[n, 1] = node_ext_force[n, 1] - fy
            residual[n, 2] = node_ext_force[n, 2] - fz
        else:
            residual[n, 0] = 0.0
            residual[n, 1] = 0.0
            residual[n, 2] = 0.0


@njit(parallel=True, cache=True)
def advance_with_accelerations(acceleration, node_ext_force, node_free, node_x, node_v,
                               node_ext_work, dt):
    """v ← v + dt·a, x ← x + dt·v for the free nodes (a [n, 3] in m/s², from the coupled
    masses); ``node_ext_work`` [n] (J) accumulates f_ext·v̄·dt with v̄ the mean of the old
    and new half-step velocities, as the lumped update does."""
    for n in prange(node_x.shape[0]):
        if node_free[n]:
            advance_node(node_ext_force, node_x, node_v, node_ext_work, n,
                         dt * acceleration[n, 0], dt * acceleration[n, 1],
                         dt * acceleration[n, 2], dt)


@njit(parallel=True, cache=True)
def kick_impulses(node_mass, node_free, v_before, node_v, impulse, node_energy):
    """The impulses [n, 3] (N·s) that a lumped-mass correction applied: m·(v − v_before)
    on the free nodes (0 elsewhere), into ``impulse``; ``node_energy`` [n] (J) gets each
    node's J·J/m, the kinetic energy (twice) the lumped kick booked."""
    for n in prange(node_v.shape[0]):
        m = node_mass[n] if node_free[n] else 0.0
        e = 0.0
        for i in range(3):
            j = m * (node_v[n, i] - v_before[n, i])
            impulse[n, i] = j
            if m > 0.0:
                e += j * j / m
        node_energy[n] = e


@njit(parallel=True, cache=True)
def respread_kicks(node_mass, node_free, v_before, velocity_change, node_v, node_x, dt,
                   node_energy):
    """Replace the lumped correction v − v_before of the free nodes by
    ``velocity_change`` [n, 3] (m/s, the same impulses J = m·(v − v_before) through the
    coupled masses), moving x by Δt times the difference (the position follows the
    half-step velocity); ``node_energy`` [n] (J) gets each node's J·Δv, the kinetic
    energy (twice) the coupled kick gives."""
    for n in prange(node_v.shape[0]):
        e = 0.0
        if node_free[n]:
            m = node_mass[n]
            for i in range(3):
                e += m * (node_v[n, i] - v_before[n, i]) * velocity_change[n, i]
                target = v_before[n, i] + velocity_change[n, i]
                node_x[n, i] += dt * (target - node_v[n, i])
                node_v[n, i] = target
        node_energy[n] = e
