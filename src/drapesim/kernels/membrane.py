"""Non-orthogonal yarn-tracking membrane quad (one-point quadrature, hourglass control).

Element energy (spec §3–4)::

    W_e = A0·[Ψ_f(λ1) + Ψ_f(λ2) + Ψ_s(γ, γ_max)] + ½·k_hg·|q_t|²

with a_i = F·G_i = Σ_a dNdG[i, a]·x_a, λ_i = |a_i|, sin γ = â1·â2, and the hourglass
vector q = Σ_a γ_a·x_a whose in-plane part q_t = q − (q·n)·n is resisted (a membrane has
no out-of-plane stiffness, so its out-of-plane hourglass is left free). The corner
forces are the exact gradient ∂W_e/∂x_a (tests check it by finite differences):

    f_a = A0·Σ_i dNdG[i, a]·v_i + k_hg·[γ_a·q_t − (s/J)·(dNdG[0,a]·(a2 × q_t)
                                                     + dNdG[1,a]·(q_t × a1))]
    v_i = T_i·â_i + F_norm(γ)·(â_j − sin γ·â_i)/λ_i,   s = q·n,   J = |a1 × a2|

Where the material has a shear-gradient stiffness D, the ply also stores
W_grad = ½·Σ_edges w·(γ_e − γ_f)² over the element edges it shares (w = D·L/d, the
finite-volume form of ½·D·∫|∇γ|²dA). Its derivative ∂W_grad/∂γ_e couples neighbours, so
:func:`shear_gradient_moments` computes it from every element's γ first and the force
kernel adds it, divided by A0, to the shear law's moment C.

Kernels write per-element corner forces; kernels.integrate.gather_and_advance sums them
per node through a fixed node→corner list, so the assembly is race-free and gives
bitwise the same result for any thread count.
"""

from __future__ import annotations

import math

from numba import njit, prange

from drapesim.kernels.arcsine import arcsine
from drapesim.kernels.laws import (
    STITCH_FAILURE,
    STITCH_ONSET,
    STITCH_PEAK,
    STITCH_SLACK,
    STITCH_SLOPE,
    shear_energy,
    shear_fnorm,
    stitch_intact_fraction,
    yarn_energy,
    yarn_tension,
)

# |â1·â2| is kept below this so that γ stays finite for a collapsed element; the
# element is flagged instead.
_MAX_SIN = 1.0 - 1e-9

FLAG_COLLAPSED = 1


@njit(cache=True, inline="always")
def _stitch_virgin_energy(gamma, stitch):
    """Stored stitch energy of intact stitches, k·∫_s^γ (g − s) cos g dg, J/m²."""
    slack = stitch[STITCH_SLACK]
    if stitch[STITCH_PEAK] == 0.0 or gamma <= slack:
        return 0.0
    k = stitch[STITCH_SLOPE]
    return k * ((gamma - slack) * math.sin(gamma) + math.cos(gamma) - math.cos(slack))


@njit(parallel=True, cache=True, fastmath={"contract"})
def membrane_corner_forces(node_x, node_v, elem_nodes, elem_area0, elem_dNdG, elem_hg_vector,
                           elem_hg_stiffness, elem_viscosity, elem_yarn_weight,
                           elem_shear_weight, elem_gradient_moment, elem_gamma_max,
                           elem_dissipation,
                           elem_viscous_work, elem_flag, dt, hg_out_of_plane,
                           tension_stiffness, compression_ratio, poly, stitch, table_x,
                           table_y, table_d, lock, corner_force):
    """Internal corner forces [N] into ``corner_force`` [m, 4, 3].

    Also updates the stitch history ``elem_gamma_max`` [m] (rad), the damage dissipation
    ``elem_dissipation`` [m] (J), the work of the yarn bulk viscosity
    ``elem_viscous_work`` [m] (J) and ``elem_flag`` [m] (FLAG_COLLAPSED where an element
    has folded flat). ``node_v`` [n, 3] are the half-step velocities (m/s) the linear
    bulk viscosity T_v = elem_viscosity·ε̇ (N/m) acts on; ``dt`` the step (s);
    ``hg_out_of_plane`` β: the share of the hourglass stiffness kept for the
    out-of-plane hourglass (0: free, as a membrane; a small β regularises element-scale
    zigzag wrinkles where contact acts on both faces). ``elem_gradient_moment`` [m]
    (J/m²): ∂W_grad/∂γ_e / A0 of the shear-gradient energy (:func:`shear_gradient_moments`),
    added to the shear law's moment C; zeros where the material has none."""
    m = elem_nodes.shape[0]
    onset = stitch[STITCH_ONSET]
    failure = stitch[STITCH_FAILURE]
    for e in prange(m):
        n0 = elem_nodes[e, 0]
        n1 = elem_nodes[e, 1]
        n2 = elem_nodes[e, 2]
        n3 = elem_nodes[e, 3]
        d10 = elem_dNdG[e, 0, 0]
        d11 = elem_dNdG[e, 0, 1]
        d12 = elem_dNdG[e, 0, 2]
        d13 = elem_dNdG[e, 0, 3]
        d20 = elem_dNdG[e, 1, 0]
        d21 = elem_dNdG[e, 1, 1]
        d22 = elem_dNdG[e, 1, 2]
        d23 = elem_dNdG[e, 1, 3]
        x0 = node_x[n0, 0]
        y0 = node_x[n0, 1]
        z0 = node_x[n0, 2]
        x1 = node_x[n1, 0]
        y1 = node_x[n1, 1]
        z1 = node_x[n1, 2]
        x2 = node_x[n2, 0]
        y2 = node_x[n2, 1]
        z2 = node_x[n2, 2]
        x3 = node_x[n3, 0]
        y3 = node_x[n3, 1]
        z3 = node_x[n3, 2]
        # yarn vectors a_i = F·G_i
        a1x = d10 * x0 + d11 * x1 + d12 * x2 + d13 * x3
        a1y = d10 * y0 + d11 * y1 + d12 * y2 + d13 * y3
        a1z = d10 * z0 + d11 * z1 + d12 * z2 + d13 * z3
        a2x = d20 * x0 + d21 * x1 + d22 * x2 + d23 * x3
        a2y = d20 * y0 + d21 * y1 + d22 * y2 + d23 * y3
        a2z = d20 * z0 + d21 * z1 + d22 * z2 + d23 * z3
        l1 = math.sqrt(a1x * a1x + a1y * a1y + a1z * a1z)
        l2 = math.sqrt(a2x * a2x + a2y * a2y + a2z * a2z)
        # reciprocals once: divisions dominate the cost of this kernel otherwise
        r1 = 1.0 / l1
        r2 = 1.0 / l2
        u1x = a1x * r1
        u1y = a1y * r1
        u1z = a1z * r1
        u2x = a2x * r2
        u2y = a2y * r2
        u2z = a2z * r2
        t1 = elem_yarn_weight[e, 0] * yarn_tension(l1 - 1.0, tension_stiffness,
                                                    compression_ratio)
        t2 = elem_yarn_weight[e, 1] * yarn_tension(l2 - 1.0, tension_stiffness,
                                                    compression_ratio)
        eta = elem_viscosity[e]
        if eta > 0.0:
            # linear bulk viscosity on the yarn strain rates ε̇_i = â_i·ȧ_i: damps the
            # highest modes, which the kinked tension/compression law would otherwise
            # pump energy into (explicit integration of a bilinear spring)
            # ȧ_i = Σ_a dNdG[i, a]·v_a, unrolled over the corners already loaded
            vx0 = node_v[n0, 0]
            vy0 = node_v[n0, 1]
            vz0 = node_v[n0, 2]
            vx1 = node_v[n1, 0]
            vy1 = node_v[n1, 1]
            vz1 = node_v[n1, 2]
            vx2 = node_v[n2, 0]
            vy2 = node_v[n2, 1]
            vz2 = node_v[n2, 2]
            vx3 = node_v[n3, 0]
            vy3 = node_v[n3, 1]
            vz3 = node_v[n3, 2]
            rate1 = (u1x * (d10 * vx0 + d11 * vx1 + d12 * vx2 + d13 * vx3)
                     + u1y * (d10 * vy0 + d11 * vy1 + d12 * vy2 + d13 * vy3)
                     + u1z * (d10 * vz0 + d11 * vz1 + d12 * vz2 + d13 * vz3))
            rate2 = (u2x * (d20 * vx0 + d21 * vx1 + d22 * vx2 + d23 * vx3)
                     + u2y * (d20 * vy0 + d21 * vy1 + d22 * vy2 + d23 * vy3)
                     + u2z * (d20 * vz0 + d21 * vz1 + d22 * vz2 + d23 * vz3))
            tv1 = elem_yarn_weight[e, 0] * eta * rate1
            tv2 = elem_yarn_weight[e, 1] * eta * rate2
            elem_viscous_work[e] += elem_area0[e] * (tv1 * rate1 + tv2 * rate2) * dt
            t1 += tv1
            t2 += tv2
        v1x = t1 * u1x
        v1y = t1 * u1y
        v1z = t1 * u1z
        v2x = t2 * u2x
        v2y = t2 * u2y
        v2z = t2 * u2z
        if elem_shear_weight[e] > 0.0:
            s = u1x * u2x + u1y * u2y + u1z * u2z
            if s > _MAX_SIN:
                s = _MAX_SIN
                elem_flag[e] |= FLAG_COLLAPSED
            elif s < -_MAX_SIN:
                s = -_MAX_SIN
                elem_flag[e] |= FLAG_COLLAPSED
            gamma = arcsine(s)
            gm = elem_gamma_max[e]
            if gamma > gm:
                if gamma > onset and gm < failure and stitch[STITCH_PEAK] > 0.0:
                    # damage grows: dissipation = Ψ_stitch,intact(γ)·ΔD
                    dd = (stitch_intact_fraction(gm, stitch)
                          - stitch_intact_fraction(gamma, stitch))
                    elem_dissipation[e] += (elem_area0[e] * dd
                                            * _stitch_virgin_energy(gamma, stitch))
                elem_gamma_max[e] = gamma
                gm = gamma
            fn = elem_shear_weight[e] * shear_fnorm(gamma, gm, poly, stitch, table_x,
                                                    table_y, table_d, lock)
            grad = elem_gradient_moment[e]
            if grad != 0.0:
                # a moment adds to F_norm as moment / cos γ (C = F_norm·cos γ)
                fn += grad / math.sqrt(1.0 - s * s)
            c1 = fn * r1
            c2 = fn * r2
            v1x += c1 * (u2x - s * u1x)
            v1y += c1 * (u2y - s * u1y)
            v1z += c1 * (u2z - s * u1z)
            v2x += c2 * (u1x - s * u2x)
            v2y += c2 * (u1y - s * u2y)
            v2z += c2 * (u1z - s * u2z)
        area = elem_area0[e]
        v1x *= area
        v1y *= area
        v1z *= area
        v2x *= area
        v2y *= area
        v2z *= area

        # hourglass: k·[γ_a·q_t − r·(dNdG[0,a]·(a2 × q_t) + dNdG[1,a]·(q_t × a1))]
        k = elem_hg_stiffness[e]
        h0 = h1 = h2 = h3 = 0.0
        qx = qy = qz = 0.0
        r = 0.0
        bx = by = bz = cx = cy = cz = 0.0
        if k > 0.0:
            h0 = elem_hg_vector[e, 0]
            h1 = elem_hg_vector[e, 1]
            h2 = elem_hg_vector[e, 2]
            h3 = elem_hg_vector[e, 3]
            qx = h0 * x0 + h1 * x1 + h2 * x2 + h3 * x3
            qy = h0 * y0 + h1 * y1 + h2 * y2 + h3 * y3
            qz = h0 * z0 + h1 * z1 + h2 * z2 + h3 * z3
            nx = a1y * a2z - a1z * a2y
            ny = a1z * a2x - a1x * a2z
            nz = a1x * a2y - a1y * a2x
            jac = math.sqrt(nx * nx + ny * ny + nz * nz)
            if jac > 0.0:
                rj = 1.0 / jac
                nx *= rj
                ny *= rj
                nz *= rj
                sn = qx * nx + qy * ny + qz * nz
                # q_t: the in-plane part; the out-of-plane part keeps the fraction β of
                # the stiffness: W = ½k(|q_t|² + β·s²)
                tqx = qx - sn * nx
                tqy = qy - sn * ny
                tqz = qz - sn * nz
                drop = (1.0 - hg_out_of_plane) * sn
                qx -= drop * nx
                qy -= drop * ny
                qz -= drop * nz
                r = drop * rj * k
                bx = a2y * tqz - a2z * tqy
                by = a2z * tqx - a2x * tqz
                bz = a2x * tqy - a2y * tqx
                cx = tqy * a1z - tqz * a1y
                cy = tqz * a1x - tqx * a1z
                cz = tqx * a1y - tqy * a1x
            qx *= k
            qy *= k
            qz *= k
        # membrane part minus the hourglass cross terms, per yarn: w_i = v_i − r·(b|c)
        w1x = v1x - r * bx
        w1y = v1y - r * by
        w1z = v1z - r * bz
        w2x = v2x - r * cx
        w2y = v2y - r * cy
        w2z = v2z - r * cz
        corner_force[e, 0, 0] = d10 * w1x + d20 * w2x + h0 * qx
        corner_force[e, 0, 1] = d10 * w1y + d20 * w2y + h0 * qy
        corner_force[e, 0, 2] = d10 * w1z + d20 * w2z + h0 * qz
        corner_force[e, 1, 0] = d11 * w1x + d21 * w2x + h1 * qx
        corner_force[e, 1, 1] = d11 * w1y + d21 * w2y + h1 * qy
        corner_force[e, 1, 2] = d11 * w1z + d21 * w2z + h1 * qz
        corner_force[e, 2, 0] = d12 * w1x + d22 * w2x + h2 * qx
        corner_force[e, 2, 1] = d12 * w1y + d22 * w2y + h2 * qy
        corner_force[e, 2, 2] = d12 * w1z + d22 * w2z + h2 * qz
        corner_force[e, 3, 0] = d13 * w1x + d23 * w2x + h3 * qx
        corner_force[e, 3, 1] = d13 * w1y + d23 * w2y + h3 * qy
        corner_force[e, 3, 2] = d13 * w1z + d23 * w2z + h3 * qz


@njit(cache=True, inline="always")
def yarn_vectors(node_x, elem_nodes, elem_dNdG, e):
    """The current yarn vectors a_i = F·G_i = Σ_a ∂N_a/∂G_i·x_a of element e at its
    centre (one-point rule): (a1x, a1y, a1z, a2x, a2y, a2z)."""
    a1x = a1y = a1z = a2x = a2y = a2z = 0.0
    for a in range(4):
        n = elem_nodes[e, a]
        x = node_x[n, 0]
        y = node_x[n, 1]
        z = node_x[n, 2]
        a1x += elem_dNdG[e, 0, a] * x
        a1y += elem_dNdG[e, 0, a] * y
        a1z += elem_dNdG[e, 0, a] * z
        a2x += elem_dNdG[e, 1, a] * x
        a2y += elem_dNdG[e, 1, a] * y
        a2z += elem_dNdG[e, 1, a] * z
    return a1x, a1y, a1z, a2x, a2y, a2z


@njit(parallel=True, cache=True)
def element_fields(node_x, elem_nodes, elem_area0, elem_dNdG, elem_hg_vector,
                   elem_hg_stiffness, elem_yarn_weight, elem_shear_weight, elem_gamma_max,
                   hg_out_of_plane, tension_stiffness, compression_ratio, poly, stitch,
                   table_x, table_y,
                   table_d, lock, out_shear, out_strain, out_damage, out_dirs, out_stored,
                   out_hourglass, out_tension):
    """Per-element output fields at the current positions (not called every step).

    out_shear [m] rad (signed γ), out_strain [m, 2] (ε1, ε2), out_damage [m] (D),
    out_dirs [m, 2, 3] (â1, â2), out_stored [m] J (yarn + shear energy stored),
    out_hourglass [m] J (½·k·(|q_t|² + β·s²)), out_tension [m] J (the part of
    out_stored held by stretched yarns).
    """
    for e in prange(elem_nodes.shape[0]):
        a1x, a1y, a1z, a2x, a2y, a2z = yarn_vectors(node_x, elem_nodes, elem_dNdG, e)
        qx = qy = qz = 0.0
        for a in range(4):
            n = elem_nodes[e, a]
            qx += elem_hg_vector[e, a] * node_x[n, 0]
            qy += elem_hg_vector[e, a] * node_x[n, 1]
            qz += elem_hg_vector[e, a] * node_x[n, 2]
        l1 = math.sqrt(a1x * a1x + a1y * a1y + a1z * a1z)
        l2 = math.sqrt(a2x * a2x + a2y * a2y + a2z * a2z)
        out_dirs[e, 0, 0] = a1x / l1
        out_dirs[e, 0, 1] = a1y / l1
        out_dirs[e, 0, 2] = a1z / l1
        out_dirs[e, 1, 0] = a2x / l2
        out_dirs[e, 1, 1] = a2y / l2
        out_dirs[e, 1, 2] = a2z / l2
        out_strain[e, 0] = l1 - 1.0
        out_strain[e, 1] = l2 - 1.0
        s = (a1x * a2x + a1y * a2y + a1z * a2z) / (l1 * l2)
        s = min(max(s, -_MAX_SIN), _MAX_SIN)
        gamma = arcsine(s)
        out_shear[e] = gamma
        gm = max(elem_gamma_max[e], gamma)
        out_damage[e] = 1.0 - stitch_intact_fraction(gm, stitch)
        y1 = elem_yarn_weight[e, 0] * yarn_energy(l1 - 1.0, tension_stiffness,
                                                  compression_ratio)
        y2 = elem_yarn_weight[e, 1] * yarn_energy(l2 - 1.0, tension_stiffness,
                                                  compression_ratio)
        energy = y1 + y2
        out_tension[e] = elem_area0[e] * ((y1 if l1 > 1.0 else 0.0)
                                          + (y2 if l2 > 1.0 else 0.0))
        if elem_shear_weight[e] > 0.0:
            energy += elem_shear_weight[e] * shear_energy(gamma, gm, poly, stitch, table_x,
                                                          table_y, table_d, lock)
        out_stored[e] = elem_area0[e] * energy
        nx = a1y * a2z - a1z * a2y
        ny = a1z * a2x - a1x * a2z
        nz = a1x * a2y - a1y * a2x
        jac = math.sqrt(nx * nx + ny * ny + nz * nz)
        sn = (qx * nx + qy * ny + qz * nz) / jac if jac > 0.0 else 0.0
        q2 = qx * qx + qy * qy + qz * qz
        out_hourglass[e] = 0.5 * elem_hg_stiffness[e] * (q2 - (1.0 - hg_out_of_plane) * sn * sn)


@njit(parallel=True, cache=True)
def shear_angles(node_x, elem_nodes, elem_dNdG, out_gamma):
    """Signed shear angle γ [rad] of every element at its centre into ``out_gamma`` [m],
    with the clamp and the arcsine of :func:`membrane_corner_forces`."""
    for e in prange(elem_nodes.shape[0]):
        a1x, a1y, a1z, a2x, a2y, a2z = yarn_vectors(node_x, elem_nodes, elem_dNdG, e)
        s = ((a1x * a2x + a1y * a2y + a1z * a2z)
             / math.sqrt((a1x * a1x + a1y * a1y + a1z * a1z)
                         * (a2x * a2x + a2y * a2y + a2z * a2z)))
        s = min(max(s, -_MAX_SIN), _MAX_SIN)
        out_gamma[e] = arcsine(s)


@njit(parallel=True, cache=True)
def shear_gradient_moments(elem_gamma, elem_area0, elem_neighbour, elem_neighbour_weight,
                           out_moment, out_energy):
    """The shear-gradient energy W_grad = ½·Σ_edges w·(γ_e − γ_f)² and its moments.

    ``elem_neighbour`` [m, 4]: the element across each edge (−1: none),
    ``elem_neighbour_weight`` [m, 4] (J): w = D·L_edge/d_centres of that edge (the
    finite-volume form of ½·D·∫|∇γ|²dA, D in N·m), the same from both sides. Writes
    ``out_moment`` [m] = ∂W_grad/∂γ_e / A0_e (J/m²) and ``out_energy`` [m] (J), each
    element holding half of each of its edges' energy.
    """
    for e in prange(elem_gamma.shape[0]):
        g = elem_gamma[e]
        moment = 0.0
        energy = 0.0
        for k in range(4):
            f = elem_neighbour[e, k]
            if f >= 0:
                w = elem_neighbour_weight[e, k]
                d = g - elem_gamma[f]
                moment += w * d
                energy += w * d * d
        out_moment[e] = moment / elem_area0[e]
        out_energy[e] = 0.25 * energy
