"""Implicit normal contact (yarn stiffness scaling): stable far beyond the explicit limit,
with the static force of the penalty, and momentum conserved between the plies."""

from __future__ import annotations

import numpy as np
import pytest

from drapesim.contact.shapes import HoledPlaten, Pose, Tool
from drapesim.kernels.contact import implicit_normal_correction, rigid_contact
from drapesim.kernels.plyply import (
    MAX_ACTIVE,
    PATCH_WIDTH,
    apply_impulses,
    element_neighbours,
    master_patches,
    plyply_contact,
    plyply_implicit_impulses,
    scatter_plyply,
    slot_inverse_masses,
)

Z_AXIS = np.array([0.0, 0.0, 1.0])
"""The direction of the reference tools' motion."""

PENALTY_DT = 1e-7
"""The step the penalties are taken at (k = α·m/Δt²); the runs below take ten times it."""
MASS = 1e-6
ALPHA = 0.1


def _press_on_platen(steps, implicit, force_N=1.0):
    """One node pushed onto the lower platen by a constant force, at ten times the
    penalty's step: kΔt²/m = 10, beyond the explicit limit of 4."""
    platen = Tool(HoledPlaten(hole_radius_m=0.05, fillet_radius_m=0.005, facing=1), Pose())
    dt = 10 * PENALTY_DT
    offset = 0.2e-3
    x = np.array([[0.1, 0.0, offset]])
    v = np.zeros((1, 3))
    d, nrm = np.zeros(1), np.zeros((1, 3))
    arrays = [np.zeros((1, 3)), np.zeros(1), np.zeros((1, 3)), np.zeros(1), np.zeros(1),
              np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1)]
    ff, fn, ext, fz, work, loss, damp, pen, stiff, push = arrays
    speeds = []
    for _ in range(steps):
        ext[:] = 0.0
        platen.distance(x, 0.0, d, nrm)
        rigid_contact(d, nrm, v, np.full(1, MASS), np.zeros(1), np.zeros(1), np.ones(1),
                      np.ones(1, np.uint8), offset, np.zeros(5), ALPHA, ALPHA, 0.0, 0.0, Z_AXIS,
                      0.0, dt, PENALTY_DT, 0.5, ff, fn, ext, fz, work, loss, damp, pen, stiff, push,
                      np.zeros(1))
        v[0, 2] += dt * (ext[0, 2] - force_N) / MASS
        x[0, 2] += dt * v[0, 2]
        if implicit:
            implicit_normal_correction(nrm, stiff, push, np.full(1, MASS), np.ones(1, np.uint8),
                                       Z_AXIS, 0.0, dt, np.zeros(1), x, v, fz, work, np.zeros(1),
                                       damp)
        speeds.append(abs(v[0, 2]))
        if not np.isfinite(v).all():
            break
    k = ALPHA * MASS / PENALTY_DT**2
    return offset - x[0, 2], force_N / k, np.array(speeds)


def test_implicit_tool_contact_is_stable_beyond_the_explicit_limit_with_the_penalty_force():
    penetration, static, speeds = _press_on_platen(300, implicit=True)
    # the static penetration of k = α·m/Δt_penalty², not of the longer step's penalty
    assert penetration == pytest.approx(static, rel=1e-9)
    assert speeds[-1] < 1e-9 * speeds.max()
    _, _, explicit = _press_on_platen(300, implicit=False)
    assert not np.isfinite(explicit[-1]) or explicit[-1] > 1e6 * speeds[-1]


def _grid(cells=2, size=1e-3):
    nid = lambda i, j: j * (cells + 1) + i  # noqa: E731
    elem = np.array([[nid(i, j), nid(i + 1, j), nid(i + 1, j + 1), nid(i, j + 1)]
                     for j in range(cells) for i in range(cells)])
    xy = np.array([(i * size, j * size) for j in range(cells + 1) for i in range(cells + 1)])
    return elem, np.column_stack([xy, np.zeros(len(xy))])


def _press_on_ply(steps, implicit, master_mass, force_N=1.0, seed=None, approach=0.0,
                  sweeps=1):
    """A slave node over the centre node of a 2 × 2 master grid (four slots), pushed down
    by a constant force at ten times the penalty's step (or, with ``approach`` m/s,
    arriving from a gap of 1.5 steps at that speed). Returns the penetration, its
    static value, the slave's relative normal velocities (positive: separating), and
    the momentum the impulses changed."""
    elem, master = _grid()
    offset = 0.4e-3
    dt = 10 * PENALTY_DT
    gap = 1.5 * approach * dt
    margin = 10.0 * gap
    x = np.vstack([master, [[1e-3, 1e-3, offset + gap]]])
    n = len(x)
    slave = np.array([n - 1])
    mass = np.full(n, master_mass)
    mass[-1] = MASS
    free = np.ones(n, np.uint8)
    rng = np.random.default_rng(seed)
    v = np.zeros((n, 3)) if seed is None else rng.normal(scale=1e-3, size=(n, 3))
    v[-1, 2] -= approach
    nb = element_neighbours(elem)
    patch = np.zeros((len(elem), PATCH_WIDTH))
    pair = np.array([0])
    state = dict(ff=np.zeros((1, 3)), fn=np.zeros(1), sf=np.zeros((1, 3)),
                 ce=np.full((1, MAX_ACTIVE), -1, np.int64), cf=np.zeros((1, MAX_ACTIVE, 3)),
                 cw=np.zeros((1, MAX_ACTIVE, 4)), cn=np.zeros((1, MAX_ACTIVE, 3)),
                 loss=np.zeros(1), damp=np.zeros(1), pen=np.zeros(1))
    slot_impulse = np.zeros((1, MAX_ACTIVE, 3))
    slave_impulse = np.zeros((1, 3))
    node_impulse = np.zeros((n, 3))
    speeds, momentum = [], []
    for _ in range(steps):
        master_patches(x, elem, patch)
        ext = np.zeros((n, 3))
        plyply_contact(slave, pair, elem, nb, patch, x, v, mass, 1.0, offset, margin, ALPHA,
                       ALPHA, 0.0, 0.0, dt, PENALTY_DT, state["ff"], state["fn"], state["sf"],
                       state["ce"], state["cf"], state["cw"], state["cn"], state["loss"],
                       state["damp"], state["pen"])
        scatter_plyply(slave, elem, 0, n - 1, state["sf"], state["ce"], state["cf"],
                       state["cw"], ext)
        ext[-1, 2] -= force_N
        ext[4, 2] += force_N  # the master node under the slave held by an opposite load
        v += dt * ext / mass[:, None]
        x += dt * v
        if implicit:
            before = (mass[:, None] * v).sum(axis=0)
            slot_lambda = np.zeros((1, MAX_ACTIVE))
            inverse_mass = np.zeros((1, MAX_ACTIVE))
            slot_inverse_masses(slave, elem, mass, state["ce"], state["cw"], inverse_mass)
            for _ in range(sweeps):
                plyply_implicit_impulses(slave, elem, x, v, mass, offset, ALPHA, dt,
                                         PENALTY_DT, state["ce"], state["cf"], state["cw"],
                                         state["cn"], slot_lambda, inverse_mass,
                                         slave_impulse, slot_impulse)
                scatter_plyply(slave, elem, 0, n - 1, slave_impulse, state["ce"],
                               slot_impulse, state["cw"], node_impulse)
                apply_impulses(node_impulse, mass, free, dt, x, v)
            momentum.append((mass[:, None] * v).sum(axis=0) - before)
        speeds.append(v[-1, 2] - v[4, 2])
        if not np.isfinite(v).all():
            break
    kp = ALPHA * 0.5 * MASS / PENALTY_DT**2
    penetration = offset - (x[-1, 2] - x[4, 2])
    return penetration, force_N / (4 * kp), np.array(speeds), np.array(momentum)


def test_implicit_plyply_contact_is_stable_beyond_the_explicit_limit_with_the_penalty_force():
    # the master a thousand times heavier: close to a rigid one
    penetration, static, speeds, _ = _press_on_ply(400, True, 1e3 * MASS)
    speeds = np.abs(speeds)
    assert penetration == pytest.approx(static, rel=1e-6)
    assert speeds[-1] < 1e-6 * speeds.max()
    _, _, explicit, _ = _press_on_ply(400, False, 1e3 * MASS)
    explicit = np.abs(explicit)
    assert not np.isfinite(explicit[-1]) or explicit[-1] > 1e6 * speeds[-1]


def test_implicit_plyply_impulses_conserve_momentum():
    # masters as heavy as the slave, moving at random: every impulse on the slave has
    # its reaction on the master nodes (to rounding)
    _, _, _, momentum = _press_on_ply(50, True, MASS, seed=3)
    assert np.abs(momentum).max() < 1e-12 * MASS


def test_implicit_plyply_contact_that_closes_within_a_step_does_not_bounce():
    # a slave arriving at 0.1 m/s, the contact closing between two steps: the explicit
    # update lets it in by a whole step's travel; taken at the step's end the penalty
    # stops it there (without that, the next step's force k·p threw it back out at the
    # speed it came in, an elastic bounce, whatever kΔt²/m)
    approach = 0.1
    _, _, velocity, _ = _press_on_ply(60, True, 1e3 * MASS, force_N=0.0, approach=approach)
    assert velocity[0] < 0.0  # still approaching before the contact closes
    assert velocity.max() < 0.05 * approach


def test_a_further_implicit_sweep_changes_nothing_once_a_single_contact_is_solved():
    # one slave on one (heavy) master: the first sweep solves the slot's backward-Euler
    # step exactly, so the residual a second sweep corrects is zero (to rounding)
    one = _press_on_ply(40, True, 1e3 * MASS, seed=5)
    three = _press_on_ply(40, True, 1e3 * MASS, seed=5, sweeps=3)
    scale = np.abs(one[2]).max()
    assert np.abs(one[2] - three[2]).max() < 1e-9 * scale
    assert one[0] == pytest.approx(three[0], rel=1e-9)


def test_implicit_compaction_books_its_dissipation():
    """A node pushed onto a platen through the compaction law at √10 times the
    penalty's step (the step of yarn modulus factor 0.1): the implicit damper's
    dissipation, booked in the contact's damping loss, closes the energy account (the
    constant force's work = kinetic + stored + damping), which misses 8 % without it."""
    from drapesim.kernels.contact import compaction_cap_thicknesses
    from drapesim.materials import load_material

    law_of = load_material("fcim359").compaction
    law = law_of.kernel_args()
    platen = Tool(HoledPlaten(hole_radius_m=0.05, fillet_radius_m=0.005, facing=1), Pose())
    dt = np.sqrt(10.0) * PENALTY_DT
    offset = 0.5 * law_of.free_thickness_m
    x = np.array([[0.1, 0.0, offset]])
    v = np.zeros((1, 3))
    d, nrm = np.zeros(1), np.zeros((1, 3))
    area, cap = np.full(1, 1e-4), np.zeros(1)
    compaction_cap_thicknesses(area, np.full(1, MASS), ALPHA, PENALTY_DT, law, cap)
    ff, ext = np.zeros((1, 3)), np.zeros((1, 3))
    fn, fz, work, loss, damp, pen, stiff, push, slope = (np.zeros(1) for _ in range(9))
    force_N, work_in, corrected = 1.0, 0.0, np.zeros(1)
    for _ in range(4000):
        ext[:] = 0.0
        platen.distance(x, 0.0, d, nrm)
        rigid_contact(d, nrm, v, np.full(1, MASS), area, cap, np.ones(1),
                      np.ones(1, np.uint8), offset, law, ALPHA, ALPHA, 0.2, 0.0, Z_AXIS, 0.0, dt,
                      PENALTY_DT, 0.5, ff, fn, ext, fz, work, loss, damp, pen, stiff, push,
                      slope)
        v_old = v[0, 2]
        v[0, 2] += dt * (ext[0, 2] - force_N) / MASS
        x[0, 2] += dt * v[0, 2]
        before = damp[0]
        implicit_normal_correction(nrm, stiff, push, np.full(1, MASS), np.ones(1, np.uint8),
                                   Z_AXIS, 0.0, dt, np.zeros(1), x, v, fz, work, np.zeros(1), damp)
        corrected += damp[0] - before
        work_in += -force_N * 0.5 * (v_old + v[0, 2]) * dt
    kinetic = 0.5 * MASS * v[0, 2] ** 2
    assert kinetic < 1e-12 * work_in, "the node has settled"
    held = kinetic + pen[0] + damp[0]
    assert held == pytest.approx(work_in, rel=0.01)
    assert (held - corrected[0]) / work_in < 0.95, "the implicit damper's share is booked"
