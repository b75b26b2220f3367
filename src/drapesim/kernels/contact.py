"""Penalty contact of nodes against rigid surfaces, with regularised Coulomb friction.

Per node and tool, with the signed distance d and outward normal n from the tool kernel:

- gap g = d − offset (offset = half the ply thickness: the node is the mid-surface);
- normal force f_n = k·(−g) for g < 0, k = α·m/Δt² (node-mass-scaled penalty: the
  contact adds ω²Δt² = α to the node, α ≤ 0.25 keeps it far from the stability limit),
  plus a normal damping −c·ġ while in contact, c = 2ξ·√(k·m);
- friction: an elastic tangential spring (stiffness k) carries the stick force; the
  trial force f_t − k·Δu_t is returned to the Coulomb cone |f_t| ≤ μ·f_n (return
  mapping); the part of the slip beyond the cone dissipates μ·f_n·Δu_slip.

With a **compaction law** (``compaction`` from materials.CompactionLaw.kernel_args;
a zero free thickness selects the penalty above) the normal force is the fabric's own
through-thickness response instead: the node is the ply's mid-surface, so the half ply
between it and the tool has thickness d and the ply h = 2d (compacted evenly through its
thickness); f_n = A·p(2d) with A the node's share of the reference area, from the free
thickness h₀ down. Where the law's tangent stiffness 2A·|p′| would exceed the penalty k
(the fibre bed almost solid) it continues linearly with slope k, so the stable step is
the same as with the penalty. The normal force is the exact derivative of the stored
energy A·∫ p(2s) ds (held in ``node_penalty_energy``).

All energies are accumulated per node (no races, sums independent of thread count):
``node_tool_work`` is the work of the tool on the node through the contact force
(f·v_tool·Δt), ``node_friction_loss`` the frictional and ``node_damping_loss`` the
damping dissipation.
"""

from __future__ import annotations

import math

from numba import njit, prange

from drapesim.kernels.integrate import kick_node
from drapesim.kernels.membrane import yarn_vectors

COMPACTION_FREE_THICKNESS = 0
COMPACTION_FIBRE_THICKNESS = 1
COMPACTION_PRESSURE_SCALE = 2
COMPACTION_EXPONENT = 3
COMPACTION_FREE_TERM = 4
"""Slots of the compaction array (materials.CompactionLaw.kernel_args)."""


@njit(cache=True)
def compaction_cap_thickness(area, k_limit, compaction):
    """Thickness [m] below which the law's tangent stiffness 2A·|p′(h)| would exceed
    ``k_limit`` [N/m] (at most the free thickness): the law's linear continuation
    starts there. Constant per node for a run (A, k_limit fixed)."""
    h0 = compaction[COMPACTION_FREE_THICKNESS]
    hf = compaction[COMPACTION_FIBRE_THICKNESS]
    kc = compaction[COMPACTION_PRESSURE_SCALE]
    n = compaction[COMPACTION_EXPONENT]
    hc = (2.0 * area * kc * n * hf**n / k_limit) ** (1.0 / (n + 1.0))
    return min(hc, h0)


@njit(cache=True, inline="always")
def _power(x, n):
    """xⁿ for x > 0: by repeated squaring when n is a whole number up to 64 (the usual
    case, and several times cheaper than the general power), else by pow."""
    if n == math.floor(n) and 0.0 <= n <= 64.0:
        k = int(n)
        result = 1.0
        while k > 0:
            if k & 1:
                result *= x
            x *= x
            k >>= 1
        return result
    return x**n


@njit(cache=True, inline="always")
def _law_at(h, h0, hf, kc, n, v0n):
    """Pressure p(h) [Pa], its slope −p′(h) [Pa/m] and ∫_h^h0 p(u) du [Pa·m] of
    p(u) = kc·((hf/u)ⁿ − v0n), from one power: with r = (hf/h)ⁿ,
    −p′ = kc·n·r/h and hfⁿ·h^(1−n) = h·r (at h₀ that is h₀·v0n, since p(h₀) = 0)."""
    r = _power(hf / h, n)
    p = kc * (r - v0n)
    slope = kc * n * r / h
    integral = kc * ((h * r - h0 * v0n) / (n - 1.0) - v0n * (h0 - h))
    return p, slope, integral


@njit(cache=True)
def compaction_normal_capped(d, area, hc, k_limit, compaction):
    """compaction_normal with its cap thickness ``hc`` (compaction_cap_thickness) given."""
    h0 = compaction[COMPACTION_FREE_THICKNESS]
    h = 2.0 * d
    if h >= h0:
        return 0.0, 0.0, 0.0
    hf = compaction[COMPACTION_FIBRE_THICKNESS]
    kc = compaction[COMPACTION_PRESSURE_SCALE]
    n = compaction[COMPACTION_EXPONENT]
    v0n = compaction[COMPACTION_FREE_TERM]
    if h >= hc:
        p, slope, integral = _law_at(h, h0, hf, kc, n, v0n)
        return area * p, 2.0 * area * slope, 0.5 * area * integral
    pc, _, integral = _law_at(hc, h0, hf, kc, n, v0n)
    fc = area * pc
    ec = 0.5 * area * integral
    over = 0.5 * (hc - h)
    return fc + k_limit * over, k_limit, ec + fc * over + 0.5 * k_limit * over * over


@njit(cache=True)
def compaction_normal(d, area, k_limit, compaction):
    """Normal force [N], its tangent stiffness [N/m] and stored energy [J] of a node at
    distance d [m] (mid-surface to tool) pressed through a half ply of reference area
    ``area`` [m²]; stiffness capped at ``k_limit`` [N/m] (linear continuation)."""
    return compaction_normal_capped(d, area, compaction_cap_thickness(area, k_limit,
                                                                      compaction),
                                    k_limit, compaction)


@njit(parallel=True, cache=True)
def compaction_cap_thicknesses(node_area, node_mass, penalty_alpha, dt, compaction,
                               out_thickness):
    """compaction_cap_thickness of every node [n] (m) for the penalty α·m/Δt²."""
    for i in prange(node_area.shape[0]):
        out_thickness[i] = compaction_cap_thickness(
            node_area[i], penalty_alpha * node_mass[i] / (dt * dt), compaction)


@njit(cache=True, inline="always")
def coulomb_return_mapping(ox, oy, oz, nx, ny, nz, vx, vy, vz, k, dt, mu, fn):
    """Regularised Coulomb friction for one contact and one step.

    The previous tangential force (ox, oy, oz), projected on the current tangent plane
    (normal n), minus k·Δu_t (Δu_t the tangential part of the relative velocity v times
    dt) is the trial stick force; beyond the cone μ·f_n it is scaled back onto it.
    Returns (fx, fy, fz, |f_t|, dissipated energy μ·f_n·slip in J).
    """
    vn = vx * nx + vy * ny + vz * nz
    on = ox * nx + oy * ny + oz * nz
    fx = ox - on * nx - k * (vx - vn * nx) * dt
    fy = oy - on * ny - k * (vy - vn * ny) * dt
    fz = oz - on * nz - k * (vz - vn * nz) * dt
    ft = math.sqrt(fx * fx + fy * fy + fz * fz)
    limit = mu * fn
    loss = 0.0
    if ft > limit:
        loss = limit * (ft - limit) / k
        scale = limit / ft
        fx *= scale
        fy *= scale
        fz *= scale
        ft = limit
    return fx, fy, fz, ft, loss


@njit(parallel=True, cache=True)
def implicit_normal_correction(normal, node_normal_stiffness, node_push, node_mass, node_free,
                               tool_direction, tool_speed, dt, node_lambda, node_x, node_v,
                               node_tool_force, node_tool_work, node_ext_work,
                               node_damping_loss):
    """The normal contact of one rigid tool made linearly implicit, after the explicit
    update (x, v at n+1, n+½ from rigid_contact's forces at n).

    The normal force is taken at the end of the step, linearised:
    f(x + Δt·v) ≈ f(x) − k·Δt·(v − v_tool)·n̂, with k = node_normal_stiffness and
    v_tool = tool_speed·tool_direction (the tool's motion: a unit vector [3] and the
    speed along it, m/s). Solved
    for the node, (m + kΔt²)·u = m·u*, u the normal velocity relative to the tool and
    u* that of the explicit update: u = u*/(1 + kΔt²/m). The added force −kΔt·u·n̂ is a
    damper integrated implicitly, so the penalty stays stable at any kΔt²/m (the
    explicit contact needs kΔt²/m ≪ 4) and its static force, hence the penetration,
    is that of k. It may not pull the node onto the tool (the total normal force stays
    ≥ 0). Sweeps: ``node_lambda`` [n] (N·s, zeroed before the first) holds the node's
    correction impulse of the step so far, and each call corrects the residual of
    λ = −k·Δt²·u (u with the impulses so far, from every contact): the first call is
    the correction above.

    Energy: the explicit force of the step's start does the spring's work (the
    contact's stored energy holds it) and the added force is the implicit damper; what
    it takes from the motion relative to the tool, −J·ū (J the impulse along n̂, ū the
    mean relative normal velocity before and after it, as the update books the explicit
    forces), is booked as its dissipation in node_damping_loss (J): that closes the
    account where kΔt²/m is small, as on the compaction law away from its cap (a node
    pressed onto a platen, tests/unit/test_implicit_contact.py). Forming runs the
    implicit scheme only with the compaction law (a stiff penalty, kΔt²/m near 1, needs
    a rule for contacts that close within a step, as the plies have). Booked as well:
    the impulse's work on the tool in node_tool_work and on the node in node_ext_work
    (J); its component along the tool's direction is added to node_tool_force (N).
    normal [n, 3], node_push
    [n] (N) and node_normal_stiffness [n] (N/m) from rigid_contact; node_x, node_v
    [n, 3] updated.
    """
    for i in prange(normal.shape[0]):
        k = node_normal_stiffness[i]
        if k <= 0.0 or node_free[i] == 0:
            continue
        nx = normal[i, 0]
        ny = normal[i, 1]
        nz = normal[i, 2]
        m = node_mass[i]
        # (for a tool along z, tool_speed·0 = 0: the same floating-point result as the
        # scalar form of a z-only tool)
        u = ((node_v[i, 0] - tool_speed * tool_direction[0]) * nx
             + (node_v[i, 1] - tool_speed * tool_direction[1]) * ny
             + (node_v[i, 2] - tool_speed * tool_direction[2]) * nz)
        a = k * dt * dt / m
        # the residual of λ = −k·Δt²·u (λ the node's correction impulse so far in this
        # step, node_lambda [n] N·s, u with it): on the first sweep du = −a/(1 + a)·u
        lam = node_lambda[i]
        impulse = (-k * dt * dt * u - lam) / (1.0 + a)
        if node_push[i] * dt + lam + impulse < 0.0:  # no pull onto the tool
            impulse = -node_push[i] * dt - lam
        node_lambda[i] = lam + impulse
        du = impulse / m
        f = impulse / dt
        kick_node(node_x, node_v, i, du * nx, du * ny, du * nz, dt)
        mean_u = u + 0.5 * du
        n_along = nx * tool_direction[0] + ny * tool_direction[1] + nz * tool_direction[2]
        node_tool_work[i] += f * n_along * tool_speed * dt
        node_ext_work[i] += f * (mean_u + tool_speed * n_along) * dt
        node_damping_loss[i] -= impulse * mean_u
        node_tool_force[i] += f * n_along


@njit(parallel=True, cache=True)
def rigid_contact(distance, normal, node_v, node_mass, node_area, node_cap_thickness,
                  node_area_ratio, node_free, offset, compaction, penalty_alpha, stick_alpha,
                  damping_ratio, friction_coefficient, tool_direction, tool_speed, dt,
                  penalty_dt, max_damping_rate,
                  node_friction_force, node_normal_force, node_ext_force, node_tool_force,
                  node_tool_work, node_friction_loss, node_damping_loss, node_penalty_energy,
                  node_normal_stiffness, node_push, node_energy_slope):
    """Add the contact forces of one tool to ``node_ext_force`` [n, 3] (N).

    distance [n] (m), normal [n, 3]: from the tool's distance kernel. node_v [n, 3]:
    half-step velocities (m/s). node_area [n]: reference area per node (m²) and
    node_cap_thickness [n] (m, compaction_cap_thicknesses for this α and Δt), read with
    a compaction law; compaction [5]: the law (free thickness 0: penalty contact with
    ``offset``, m). node_area_ratio [n]: the node's current over reference area J
    (node_area_ratios; ones keep the reference areal density): the ply's fibres per
    area are 1/J times the reference, so at thickness h its fibre volume fraction is
    that of J·h in the law, and the compaction energy E(d, J) = E₀(J·d) with E₀ the
    reference one: force J·f₀(J·d), stiffness J²·k₀(J·d); its slope ∂E/∂J = −d·f₀ goes
    to ``node_energy_slope`` [n] (J) for areal_density_forces (0 out of contact and
    with the penalty). tool_direction [3] (unit) and tool_speed (m/s): the tool's
    motion, every point of its surface at tool_speed·tool_direction.
    State per node: node_friction_force [n, 3] (N, the tangential force of the previous
    step). Outputs per node: node_normal_force [n] (N, for pressure maps),
    node_tool_force [n] (N, the component along tool_direction of the force this tool
    puts on the node, for the tool's reaction), node_penalty_energy [n] (J, elastic
    energy of penalty and stick springs at this step), node_normal_stiffness [n] (N/m,
    the normal tangent stiffness in use, 0 out of contact) and node_push [n] (N, the
    normal force with its damping, ≥ 0), both
    for implicit_normal_correction; node_tool_work, node_friction_loss,
    node_damping_loss [n] (J) are accumulated. The penalty and the compaction cap are
    k = penalty_alpha·m/penalty_dt² (penalty_dt = dt: the plain explicit contact; a
    longer dt than penalty_dt needs implicit_normal_correction after the update to stay
    stable), the stick springs stick_alpha·m/dt².
    """
    compliant = compaction[COMPACTION_FREE_THICKNESS] > 0.0
    reach = 0.5 * compaction[COMPACTION_FREE_THICKNESS] if compliant else offset
    for i in prange(distance.shape[0]):
        ratio = node_area_ratio[i] if compliant else 1.0
        g = ratio * distance[i] - reach
        node_energy_slope[i] = 0.0
        if g >= 0.0 or node_free[i] == 0:
            node_friction_force[i, 0] = 0.0
            node_friction_force[i, 1] = 0.0
            node_friction_force[i, 2] = 0.0
            node_normal_force[i] = 0.0
            node_tool_force[i] = 0.0
            node_penalty_energy[i] = 0.0
            node_normal_stiffness[i] = 0.0
            node_push[i] = 0.0
            continue
        m = node_mass[i]
        k = penalty_alpha * m / (penalty_dt * penalty_dt)
        k_stick = stick_alpha * m / (dt * dt)
        nx = normal[i, 0]
        ny = normal[i, 1]
        nz = normal[i, 2]
        # velocity of the node relative to the tool
        rvx = node_v[i, 0] - tool_speed * tool_direction[0]
        rvy = node_v[i, 1] - tool_speed * tool_direction[1]
        rvz = node_v[i, 2] - tool_speed * tool_direction[2]
        rvn = rvx * nx + rvy * ny + rvz * nz
        if compliant:
            fn, k_normal, e_normal = compaction_normal_capped(
                ratio * distance[i], node_area[i], node_cap_thickness[i], k, compaction)
            node_energy_slope[i] = -distance[i] * fn
            fn *= ratio
            k_normal *= ratio * ratio
        else:
            fn = -k * g
            k_normal = k
            e_normal = 0.5 * fn * fn / k
        # with the penalty taken at a shorter step than the run's the damper is capped
        # at c·Δt/m = max_damping_rate (its own explicit limit is 2, shared with the
        # ply–ply contact's damper on the same node)
        fd = -min(2.0 * damping_ratio * math.sqrt(k_normal * m),
                  max_damping_rate * m / dt) * rvn
        if fn + fd < 0.0:  # damping may not pull the node onto the tool
            fd = -fn
        fx, fy, fz, ft, loss = coulomb_return_mapping(
            node_friction_force[i, 0], node_friction_force[i, 1], node_friction_force[i, 2],
            nx, ny, nz, rvx, rvy, rvz, k_stick, dt, friction_coefficient, fn)
        node_friction_loss[i] += loss
        node_friction_force[i, 0] = fx
        node_friction_force[i, 1] = fy
        node_friction_force[i, 2] = fz
        node_normal_force[i] = fn
        node_normal_stiffness[i] = k_normal
        node_push[i] = fn + fd
        node_penalty_energy[i] = e_normal + 0.5 * ft * ft / k_stick
        fnx = (fn + fd) * nx
        fny = (fn + fd) * ny
        fnz = (fn + fd) * nz
        node_ext_force[i, 0] += fnx + fx
        node_ext_force[i, 1] += fny + fy
        node_ext_force[i, 2] += fnz + fz
        along = ((fnx + fx) * tool_direction[0] + (fny + fy) * tool_direction[1]
                 + (fnz + fz) * tool_direction[2])
        node_tool_force[i] = along
        node_damping_loss[i] += -fd * rvn * dt
        node_tool_work[i] += along * tool_speed * dt


@njit(parallel=True, cache=True)
def element_area_ratios(node_x, elem_nodes, elem_dNdG, out_ratio, out_gradient):
    """Current over reference area J = |a₁ × a₂| of every element [m] (one-point F,
    a_i = Σ_a ∂N_a/∂G_i·x_a; J = λ₁·λ₂·cos γ) and its gradient with respect to a₁
    and a₂, ``out_gradient`` [m, 2, 3]: ∂J/∂a₁ = a₂ × ĉ, ∂J/∂a₂ = ĉ × a₁ with ĉ the
    unit normal a₁ × a₂/J. The fabric's areal density is ρ_A/J."""
    for e in prange(elem_nodes.shape[0]):
        a1x, a1y, a1z, a2x, a2y, a2z = yarn_vectors(node_x, elem_nodes, elem_dNdG, e)
        cx = a1y * a2z - a1z * a2y
        cy = a1z * a2x - a1x * a2z
        cz = a1x * a2y - a1y * a2x
        j = math.sqrt(cx * cx + cy * cy + cz * cz)
        out_ratio[e] = j
        if j > 0.0:
            cx /= j
            cy /= j
            cz /= j
        out_gradient[e, 0, 0] = a2y * cz - a2z * cy
        out_gradient[e, 0, 1] = a2z * cx - a2x * cz
        out_gradient[e, 0, 2] = a2x * cy - a2y * cx
        out_gradient[e, 1, 0] = cy * a1z - cz * a1y
        out_gradient[e, 1, 1] = cz * a1x - cx * a1z
        out_gradient[e, 1, 2] = cx * a1y - cy * a1x


@njit(parallel=True, cache=True)
def node_area_ratios(elem_ratio, elem_area0, node_corner_ptr, node_corner_index, out):
    """J of every node [n]: the mean of its elements' J weighted by their reference
    areas (node → corner lists of model.node_corner_lists, corner c of element c // 4)."""
    for i in prange(out.shape[0]):
        num = 0.0
        den = 0.0
        for k in range(node_corner_ptr[i], node_corner_ptr[i + 1]):
            e = node_corner_index[k] // 4
            num += elem_area0[e] * elem_ratio[e]
            den += elem_area0[e]
        out[i] = num / den if den > 0.0 else 1.0


@njit(parallel=True, cache=True)
def areal_density_forces(node_energy_slope, elem_nodes, elem_area0, elem_dNdG,
                         elem_gradient, node_area_weight, node_corner_ptr,
                         node_corner_index, corner_force, node_ext_force):
    """The in-plane forces of the compaction energy's dependence on the areal density
    [N], added to ``node_ext_force`` [n, 3]: with E_a(d_a, J_a) per node and J_a the
    area-weighted mean of its elements' J (node_area_ratios), f_b = −Σ_e σ_e·∂J_e/∂x_b,
    σ_e = Σ_{a∈e} (∂E_a/∂J_a)·A_e/W_a (W_a the node's Σ A_e, ``node_area_weight``).
    ``node_energy_slope`` [n] holds ∂E/∂J (J), ``elem_gradient`` [m, 2, 3] the
    ∂J/∂a_i of element_area_ratios, ``corner_force`` [m, 4, 3] is scratch. The
    forces are the exact gradient of Σ E_a through J, so the account stays closed;
    they spread the fabric where it is compacted (∂E/∂J < 0)."""
    for e in prange(elem_nodes.shape[0]):
        sigma = 0.0
        for a in range(4):
            n = elem_nodes[e, a]
            s = node_energy_slope[n]
            if s != 0.0:
                sigma += s * elem_area0[e] / node_area_weight[n]
        for a in range(4):
            g1 = elem_dNdG[e, 0, a]
            g2 = elem_dNdG[e, 1, a]
            for c in range(3):
                corner_force[e, a, c] = -sigma * (elem_gradient[e, 0, c] * g1
                                                  + elem_gradient[e, 1, c] * g2)
    for i in prange(node_ext_force.shape[0]):
        fx = fy = fz = 0.0
        for k in range(node_corner_ptr[i], node_corner_ptr[i + 1]):
            c = node_corner_index[k]
            e = c // 4
            a = c - 4 * e
            fx += corner_force[e, a, 0]
            fy += corner_force[e, a, 1]
            fz += corner_force[e, a, 2]
        node_ext_force[i, 0] += fx
        node_ext_force[i, 1] += fy
        node_ext_force[i, 2] += fz
