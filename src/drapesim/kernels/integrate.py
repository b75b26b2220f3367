"""Central-difference update kernels (explicit, lumped mass)."""

from __future__ import annotations

from numba import njit, prange


@njit(cache=True, inline="always")
def gather_node(flat_corner_force, node_corner_ptr, node_corner_index, n):
    """The sum of node n's corner forces [N] (flat_corner_force [4m, 3]), in the fixed
    order of its corner list."""
    fx = 0.0
    fy = 0.0
    fz = 0.0
    for k in range(node_corner_ptr[n], node_corner_ptr[n + 1]):
        c = node_corner_index[k]
        fx += flat_corner_force[c, 0]
        fy += flat_corner_force[c, 1]
        fz += flat_corner_force[c, 2]
    return fx, fy, fz


@njit(cache=True, inline="always")
def advance_node(node_ext_force, node_x, node_v, node_ext_work, n, dvx, dvy, dvz, dt):
    """Free node n's update by the velocity change Δv [m/s] of the step: v ← v + Δv,
    x ← x + dt·v, and the work of its external force over the step,
    f_ext·v̄·dt with v̄ the mean of the old and new half-step velocities, added to
    node_ext_work [n] (J)."""
    ex = node_ext_force[n, 0]
    ey = node_ext_force[n, 1]
    ez = node_ext_force[n, 2]
    ox = node_v[n, 0]
    oy = node_v[n, 1]
    oz = node_v[n, 2]
    vx = ox + dvx
    vy = oy + dvy
    vz = oz + dvz
    if ex != 0.0 or ey != 0.0 or ez != 0.0:
        node_ext_work[n] += 0.5 * dt * (ex * (ox + vx) + ey * (oy + vy) + ez * (oz + vz))
    node_v[n, 0] = vx
    node_v[n, 1] = vy
    node_v[n, 2] = vz
    node_x[n, 0] += dt * vx
    node_x[n, 1] += dt * vy
    node_x[n, 2] += dt * vz


@njit(parallel=True, cache=True)
def gather_and_advance(corner_force, node_corner_ptr, node_corner_index, node_ext_force,
                       node_mass, node_free, node_force, node_x, node_v, node_ext_work, dt):
    """Sum corner forces per node (fixed order, race-free) into ``node_force`` [n, 3] (N),
    then advance the free nodes: v ← v + dt·(f_ext − f_int)/m, x ← x + dt·v.

    ``node_ext_work`` [n] (J) accumulates the work of the external forces on each free
    node, f_ext·v̄·dt with v̄ the mean of the old and new half-step velocities.
    Prescribed nodes (node_free == 0) are left to :func:`advance_affine`.
    """
    flat = corner_force.reshape(-1, 3)
    for n in prange(node_force.shape[0]):
        fx, fy, fz = gather_node(flat, node_corner_ptr, node_corner_index, n)
        node_force[n, 0] = fx
        node_force[n, 1] = fy
        node_force[n, 2] = fz
        if node_free[n]:
            inv = dt / node_mass[n]
            advance_node(node_ext_force, node_x, node_v, node_ext_work, n,
                         inv * (node_ext_force[n, 0] - fx),
                         inv * (node_ext_force[n, 1] - fy),
                         inv * (node_ext_force[n, 2] - fz), dt)


@njit(cache=True, inline="always")
def kick_node(node_x, node_v, i, dvx, dvy, dvz, dt):
    """A velocity change Δv [m/s] of node i within the step: v ← v + Δv, x ← x + Δt·Δv
    (the position follows the new half-step velocity)."""
    node_v[i, 0] += dvx
    node_v[i, 1] += dvy
    node_v[i, 2] += dvz
    node_x[i, 0] += dt * dvx
    node_x[i, 1] += dt * dvy
    node_x[i, 2] += dt * dvz


@njit(cache=True)
def advance_affine(nodes, reference, centre, affine, node_force, node_x, node_v, dt):
    """Move prescribed nodes to x = c + A·(X − c) at the end of the step.

    nodes [p] int64, reference [p, 3] (m), centre [3] (m), affine [3, 3]. Sets their
    half-step velocity and returns the work [J] the internal forces at the start of the
    step did on them over the step, Σ f·v̄·dt with v̄ the mean of the old and new
    half-step velocities — the external work the prescribed motion put in.
    Serial on purpose: the sum is then independent of the thread count.
    """
    work = 0.0
    for k in range(nodes.shape[0]):
        n = nodes[k]
        for i in range(3):
            xi = centre[i]
            for j in range(3):
                xi += affine[i, j] * (reference[k, j] - centre[j])
            v_new = (xi - node_x[n, i]) / dt
            work += node_force[n, i] * 0.5 * (node_v[n, i] + v_new) * dt
            node_v[n, i] = v_new
            node_x[n, i] = xi
    return work


@njit(cache=True)
def kinetic_energy(node_mass, node_free, v_old, v_new):
    """Σ_free ½·m·|v̄|² [J] with v̄ the mean of two half-step velocities (serial sum)."""
    e = 0.0
    for n in range(node_mass.shape[0]):
        if node_free[n]:
            s = 0.0
            for i in range(3):
                vi = 0.5 * (v_old[n, i] + v_new[n, i])
                s += vi * vi
            e += 0.5 * node_mass[n] * s
    return e


@njit(parallel=True, cache=True)
def flange_damping_forces(node_mass, node_free, node_x, node_v, rate_per_s, radius_m,
                          node_damping_force, node_ext_force):
    """In-plane mass-proportional damping f = −c·m·(v_x, v_y, 0) [N], c = ``rate_per_s``,
    on the free nodes farther than ``radius_m`` (m) from the press axis (x = y = 0): the
    flange under the blank holder, whose faces are normal to z, so (x, y) is the sliding
    direction.

    node_x [n, 3] (m) positions at the step start; node_v [n, 3] (m/s) the half-step
    velocity v_{n−½}, so the force is explicit. Writes it into ``node_damping_force``
    [n, 3] (zero where no damping acts) and adds it to ``node_ext_force`` [n, 3].
    """
    r2 = radius_m * radius_m
    for n in prange(node_mass.shape[0]):
        c = 0.0
        if node_free[n] and node_x[n, 0] ** 2 + node_x[n, 1] ** 2 > r2:
            c = -rate_per_s * node_mass[n]
        fx = c * node_v[n, 0]
        fy = c * node_v[n, 1]
        node_damping_force[n, 0] = fx
        node_damping_force[n, 1] = fy
        node_damping_force[n, 2] = 0.0
        node_ext_force[n, 0] += fx
        node_ext_force[n, 1] += fy


@njit(cache=True)
def flange_damping_loss(node_mass, node_free, node_damping_force, node_v, rate_per_s, dt):
    """Energy [J] the damping forces of :func:`flange_damping_forces` took out over the
    step just advanced: −Σ f·v̄·dt, v̄ the mean of the old half-step velocity (−f/(c·m)) and
    the new one in ``node_v``. Serial: the sum does not depend on the thread count."""
    loss = 0.0
    for n in range(node_mass.shape[0]):
        if node_free[n]:
            inv = 1.0 / (rate_per_s * node_mass[n])
            for i in range(3):
                f = node_damping_force[n, i]
                loss -= f * 0.5 * (node_v[n, i] - f * inv) * dt
    return loss
