"""Contact kernels: penalty, Coulomb friction with return mapping, ply–ply gradient."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from drapesim.contact.shapes import HoledPlaten, Pose, Tool
from drapesim.kernels.contact import (
    compaction_cap_thicknesses,
    compaction_normal,
    rigid_contact,
)
from drapesim.kernels.plyply import (
    EDGE_REACH,
    MAX_ACTIVE,
    PATCH_WIDTH,
    _closest_on_element,
    _project,
    apply_impulses,
    apply_plyply_impulses,
    build_reaction_lists,
    element_neighbours,
    master_patches,
    plyply_contact,
    plyply_contact_frozen,
    scatter_plyply,
    scatter_plyply_lists,
)
from drapesim.materials import load_material

Z_AXIS = np.array([0.0, 0.0, 1.0])
"""The direction of the reference tools' motion."""

DT = 1e-7
MASS = 1e-6


def _contact(x, v, mu, friction_force=None, alpha=0.1, damping=0.0, offset=0.2e-3,
             compaction=None, area=1e-4):
    platen = Tool(HoledPlaten(hole_radius_m=0.05, fillet_radius_m=0.005, facing=1), Pose())
    n = len(x)
    d = np.zeros(n)
    nrm = np.zeros((n, 3))
    platen.distance(np.asarray(x, float), 0.0, d, nrm)
    arrays = dict(ff=np.zeros((n, 3)) if friction_force is None else friction_force,
                  fn=np.zeros(n), ext=np.zeros((n, 3)), fz=np.zeros(n), work=np.zeros(n),
                  loss=np.zeros(n), damp=np.zeros(n), pen=np.zeros(n))
    law = np.zeros(5) if compaction is None else compaction
    cap = np.zeros(n)
    if compaction is not None:
        compaction_cap_thicknesses(np.full(n, area), np.full(n, MASS), alpha, DT, law, cap)
    rigid_contact(d, nrm, np.asarray(v, float), np.full(n, MASS), np.full(n, area), cap,
                  np.ones(n), np.ones(n, np.uint8), offset, law, alpha, alpha, damping, mu,
                  Z_AXIS, 0.0, DT, DT, np.inf, arrays["ff"], arrays["fn"],
                  arrays["ext"], arrays["fz"], arrays["work"], arrays["loss"],
                  arrays["damp"], arrays["pen"], np.zeros(n), np.zeros(n), np.zeros(n))
    return arrays


def test_penalty_normal_force_and_energy():
    k = 0.1 * MASS / DT**2
    pen = 1e-7
    a = _contact([[0.1, 0.0, 0.2e-3 - pen], [0.1, 0.0, 0.3e-3]], np.zeros((2, 3)), 0.3)
    assert a["fn"][0] == pytest.approx(k * pen, rel=1e-9)
    np.testing.assert_allclose(a["ext"][0], [0, 0, k * pen], rtol=1e-9)
    assert a["pen"][0] == pytest.approx(0.5 * k * pen**2, rel=1e-9)
    # a node clear of the tool feels nothing
    assert a["fn"][1] == 0 and np.all(a["ext"][1] == 0)


def test_friction_sticks_then_slips_on_the_coulomb_cone():
    k = 0.1 * MASS / DT**2
    pen = 1e-7
    mu = 0.3
    x = [[0.1, 0.0, 0.2e-3 - pen]]
    # slow tangential motion: elastic stick, force −k·Δu, no dissipation
    slow = 0.1 * mu * pen / DT
    a = _contact(x, [[slow, 0, 0]], mu)
    assert a["ext"][0, 0] == pytest.approx(-k * slow * DT, rel=1e-9)
    assert a["loss"][0] == 0.0
    # fast: the trial force leaves the cone, is returned to μ·f_n and dissipates
    fast = 10 * mu * pen / DT
    a = _contact(x, [[fast, 0, 0]], mu)
    fn = k * pen
    assert a["ext"][0, 0] == pytest.approx(-mu * fn, rel=1e-9)
    slip = fast * DT - mu * fn / k
    assert a["loss"][0] == pytest.approx(mu * fn * slip, rel=1e-9)


def test_contact_damping_never_pulls():
    a = _contact([[0.1, 0.0, 0.2e-3 - 1e-9]], [[0, 0, 50.0]], 0.0, damping=1.0)
    assert a["ext"][0, 2] >= 0.0


def _patches(x, elem):
    patch = np.zeros((len(elem), PATCH_WIDTH))
    master_patches(np.asarray(x, float), elem, patch)
    return patch


def _slot_state():
    """The per-slave arrays of the ply–ply kernels for one slave."""
    return dict(pair=np.array([0]), ff=np.zeros((1, 3)), fn=np.zeros(1), sf=np.zeros((1, 3)),
                ce=np.zeros((1, MAX_ACTIVE), dtype=np.int64),
                cf=np.zeros((1, MAX_ACTIVE, 3)), cw=np.zeros((1, MAX_ACTIVE, 4)),
                cn=np.zeros((1, MAX_ACTIVE, 3)),
                loss=np.zeros(1), damp=np.zeros(1), pen=np.zeros(1))


def _nodal_forces(elem, out, n):
    """The slave's force on node 4 and the reactions on the master's nodes [n, 3]."""
    f = np.zeros((n, 3))
    f[4] = out["sf"][0]
    scatter_plyply(np.array([4]), elem, 0, 4, out["sf"] * 0.0, out["ce"], out["cf"],
                   out["cw"], f)
    return f


def _pair(x, side=1.0, mu=0.0, v=None, margin=0.0):
    elem = np.array([[0, 1, 2, 3]])
    nb = element_neighbours(elem)
    n = len(x)
    out = _slot_state()
    plyply_contact(np.array([4]), out["pair"], elem, nb, _patches(x, elem),
                   np.asarray(x, float), np.zeros((n, 3)) if v is None else v,
                   np.full(n, MASS), side, 0.4e-3, margin, 0.1, 0.1, 0.0, mu, DT, DT, out["ff"],
                   out["fn"], out["sf"], out["ce"], out["cf"], out["cw"], out["cn"],
                   out["loss"], out["damp"], out["pen"])
    return out["pen"][0], _nodal_forces(elem, out, n), out


def _central_gradient(energy, x, h=1e-10):
    """∂energy/∂x [n, 3] by central differences of step h (m)."""
    grad = np.zeros_like(x)
    for a in range(x.shape[0]):
        for k in range(3):
            xp = x.copy()
            xm = x.copy()
            xp[a, k] += h
            xm[a, k] -= h
            grad[a, k] = (energy(xp) - energy(xm)) / (2 * h)
    return grad


def _frozen_setup(x, margin):
    """Slots of the one-element master at positions x (the geometry update)."""
    return np.array([[0, 1, 2, 3]]), _pair(x, margin=margin)[2]


def _frozen(elem, state, x):
    """Energy and nodal forces [n, 3] of the slots in ``state`` at positions x."""
    n = len(x)
    out = {k: v.copy() for k, v in state.items()}
    plyply_contact_frozen(np.array([4]), elem, np.asarray(x, float), np.zeros((n, 3)),
                          np.full(n, MASS), 0.4e-3, 0.1, 0.1, 0.0, 0.0, DT, DT, out["ff"],
                          out["fn"], out["sf"], out["ce"], out["cf"], out["cw"], out["cn"],
                          out["loss"], out["damp"], out["pen"])
    return out["pen"][0], _nodal_forces(elem, out, n)


_WARPED = np.array([[0, 0, 0], [1, 0, 0.05], [1.1, 1, 0.1], [0, 0.9, -0.05],
                    [0.7, 0.3, 0.25]], float) * 1e-3


def test_frozen_contact_points_give_the_update_steps_forces():
    # on the step of the update itself the frozen slots reproduce the closest-point
    # forces (to rounding: the distance is taken from the weights instead of the patch)
    x = _WARPED.copy()
    elem, state = _frozen_setup(x, margin=0.04e-3)
    energy, force = _frozen(elem, state, x)
    assert energy == pytest.approx(_pair(x)[0], rel=1e-12)
    np.testing.assert_allclose(force, _pair(x)[1], rtol=1e-12, atol=1e-15)


def test_frozen_contact_force_is_gradient_of_its_energy():
    # after the nodes have moved (the slave slid 20 µm, the master tilted), the frozen
    # contact point's penalty is still a potential: the force is its exact gradient
    x = _WARPED.copy()
    elem, state = _frozen_setup(x, margin=0.04e-3)
    x[4] += [20e-6, -10e-6, -5e-6]
    x[2, 2] += 10e-6
    energy, force = _frozen(elem, state, x)
    assert energy > 0
    grad = _central_gradient(lambda y: _frozen(elem, state, y)[0], x)
    np.testing.assert_allclose(force, -grad, rtol=1e-6, atol=1e-6 * np.abs(grad).max())
    np.testing.assert_allclose(force.sum(axis=0), 0.0, atol=1e-9 * np.abs(force).max())
    # against the closest-point contact at the new positions: the penetration, so the
    # size of the push, differs at second order in the slide (the distance is
    # stationary at the closest point); its direction and its share among the master
    # nodes at first order (the frozen normal and weights of this strongly warped
    # element)
    closest = _pair(x)[1]
    assert np.linalg.norm(force[4]) == pytest.approx(np.linalg.norm(closest[4]), rel=1e-3)
    x_small = _WARPED.copy()
    x_small[4] += [2e-6, -1e-6, -0.5e-6]
    x_small[2, 2] += 1e-6
    small, closest_small = _frozen(elem, state, x_small)[1], _pair(x_small)[1]
    ratio = (np.abs(small - closest_small).max() / np.abs(force - closest).max())
    assert 0.05 < ratio < 0.15  # ten times less slide, ten times less difference


def test_a_contact_beginning_between_updates_acts_at_once():
    # at the update the slave lies 10 µm beyond the contact distance (0.4 mm) over a flat
    # element: no force. Within the margin it keeps its slot, so it is pushed as soon as
    # it closes in; without the margin it is not
    flat = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.4, 0.41]],
                    float) * 1e-3
    elem, kept = _frozen_setup(flat, margin=0.04e-3)
    _, dropped = _frozen_setup(flat, margin=0.0)
    assert _pair(flat)[0] == 0.0
    assert _frozen(elem, kept, flat)[0] == 0.0
    closer = flat.copy()
    closer[4, 2] = 0.36e-3
    energy, force = _frozen(elem, kept, closer)
    assert energy == pytest.approx(0.5 * 0.1 * 0.5 * MASS / DT**2 * 0.04e-3**2, rel=1e-9)
    np.testing.assert_allclose(force, _pair(closer)[1], rtol=1e-9)
    assert _frozen(elem, dropped, closer)[0] == 0.0


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_plyply_force_is_gradient_of_penalty_energy(side):
    # a warped, non-square master element and a slave penetrating its offset surface
    x = np.array([[0, 0, 0], [1, 0, 0.05], [1.1, 1, 0.1], [0, 0.9, -0.05],
                  [0.7, 0.3, 0.0]], float) * 1e-3
    x[4, 2] = side * 0.25e-3
    energy, force, _ = _pair(x, side)
    assert energy > 0
    grad = _central_gradient(lambda y: _pair(y, side)[0], x)
    np.testing.assert_allclose(force, -grad, rtol=1e-6, atol=1e-6 * np.abs(grad).max())
    # action = reaction
    np.testing.assert_allclose(force.sum(axis=0), 0.0, atol=1e-9 * np.abs(force).max())


def test_plyply_scatter_is_the_serial_sum_for_any_thread_count():
    # many slaves push the same master nodes; each master node must add its reactions in
    # slave order, through its own list, on one thread and on two
    rng = np.random.default_rng(7)
    elem = _grid_elements(6) + 100  # master nodes 100..148, slaves 0..59
    slaves = np.arange(60)
    ce = rng.integers(-1, len(elem), size=(60, MAX_ACTIVE))
    cf = rng.normal(size=(60, MAX_ACTIVE, 3))
    cw = rng.random(size=(60, MAX_ACTIVE, 4))
    sf = rng.normal(size=(60, 3))
    serial = np.zeros((149, 3))
    serial[:60] += sf
    for s in range(60):
        for j in range(MAX_ACTIVE):
            if ce[s, j] >= 0:
                for a in range(4):
                    serial[elem[ce[s, j], a]] -= cw[s, j, a] * cf[s, j]
    start = np.zeros(50, dtype=np.int64)
    slot = np.zeros(60 * MAX_ACTIVE * 4, dtype=np.int64)
    weight = np.zeros(slot.shape[0])
    assert build_reaction_lists(elem, 100, 149, ce, cw, start, slot, weight) == 4 * (
        ce >= 0).sum()
    for threads in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
        numba.set_num_threads(threads)
        try:
            f = np.zeros((149, 3))
            scatter_plyply_lists(slaves, 100, start, slot, weight, sf, cf, f)
        finally:
            numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        assert np.array_equal(f, serial), threads


def test_plyply_impulses_applied_in_one_kernel_as_scattered_then_applied():
    # apply_plyply_impulses fuses scatter_plyply_lists (into a zeroed array) and
    # apply_impulses: the same velocities and positions, bitwise, with fixed nodes and
    # slaves without an impulse left alone, on one thread and on two
    rng = np.random.default_rng(11)
    elem = _grid_elements(6) + 100
    slaves = np.arange(60)
    ce = rng.integers(-1, len(elem), size=(60, MAX_ACTIVE))
    cw = rng.random(size=(60, MAX_ACTIVE, 4))
    slot_j = rng.normal(size=(60, MAX_ACTIVE, 3))
    slave_j = rng.normal(size=(60, 3))
    slave_j[::7] = 0.0
    mass = rng.random(149) + 0.5
    free = np.ones(149, dtype=np.int64)
    free[[3, 104, 120]] = 0
    x0, v0 = rng.normal(size=(149, 3)), rng.normal(size=(149, 3))
    dt = 1e-3
    start = np.zeros(50, dtype=np.int64)
    slot = np.zeros(60 * MAX_ACTIVE * 4, dtype=np.int64)
    weight = np.zeros(slot.shape[0])
    build_reaction_lists(elem, 100, 149, ce, cw, start, slot, weight)
    node_j = np.zeros((149, 3))
    scatter_plyply_lists(slaves, 100, start, slot, weight, slave_j, slot_j, node_j)
    x_ref, v_ref = x0.copy(), v0.copy()
    apply_impulses(node_j, mass, free, dt, x_ref, v_ref)
    assert not np.array_equal(v_ref, v0)
    for threads in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
        numba.set_num_threads(threads)
        try:
            x, v = x0.copy(), v0.copy()
            apply_plyply_impulses(slaves, 100, start, slot, weight, slave_j, slot_j, mass,
                                  free, dt, x, v)
        finally:
            numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        assert np.array_equal(v, v_ref) and np.array_equal(x, x_ref), threads
    assert np.array_equal(v[[3, 104, 120]], v0[[3, 104, 120]])


def test_element_neighbours_of_a_grid():
    # 2×2 grid of elements, nodes numbered row by row (x fastest)
    nid = lambda i, j: j * 3 + i  # noqa: E731
    elems = np.array([[nid(i, j), nid(i + 1, j), nid(i + 1, j + 1), nid(i, j + 1)]
                      for j in range(2) for i in range(2)])
    nb = element_neighbours(elems)
    # element 0 (lower left): ξ+ → 1, ξ− none, η+ → 2, η− none; diagonally across its
    # corner node 2 (upper right) → 3
    np.testing.assert_array_equal(nb[0], [1, -1, 2, -1, -1, -1, 3, -1])
    np.testing.assert_array_equal(nb[3], [-1, 2, -1, 1, 0, -1, -1, -1])


def _grid_elements(cells):
    """Quads of a cells × cells master grid, nodes numbered row by row (x fastest)."""
    nid = lambda i, j: j * (cells + 1) + i  # noqa: E731
    return np.array([[nid(i, j), nid(i + 1, j), nid(i + 1, j + 1), nid(i, j + 1)]
                     for j in range(cells) for i in range(cells)])


def _grid_pair(x, slave_index, side=1.0, cells=2, start=0):
    """Penalty energy and nodal forces of one slave against a cells × cells master grid
    (nodes row by row), starting from element ``start``; also the element it ends
    paired with."""
    elem = _grid_elements(cells)
    nb = element_neighbours(elem)
    n = len(x)
    out = _slot_state()
    out["pair"][0] = start
    plyply_contact(np.array([slave_index]), out["pair"], elem, nb, _patches(x, elem),
                   np.asarray(x, float), np.zeros((n, 3)), np.full(n, MASS), side, 0.4e-3,
                   0.0, 0.1, 0.1, 0.0, 0.0, DT, DT, out["ff"], out["fn"], out["sf"], out["ce"],
                   out["cf"], out["cw"], out["cn"], out["loss"], out["damp"], out["pen"])
    f = np.zeros((n, 3))
    scatter_plyply(np.array([slave_index]), elem, 0, int(elem.max()) + 1, out["sf"],
                   out["ce"], out["cf"], out["cw"], f)
    return out["pen"][0], f, int(out["pair"][0])


def _valley(slave_xy, height_mm=0.36):
    """A 2×2 master grid of 5 mm elements folded into a valley along x = 5 mm (outer
    nodes 0.5 mm above the fold line) and a slave ``height_mm`` above the master surface
    below it (contact distance 0.4 mm: it penetrates by a few hundredths of a mm, as in
    a forming run)."""
    x = np.array([[5.0 * i, 5.0 * j, 0.5 * abs(i - 1)] for j in range(3) for i in range(3)])
    sx, sy = slave_xy
    x = np.vstack([x, [sx, sy, 0.1 * abs(sx - 5.0) + height_mm]]) * 1e-3
    return x


@pytest.mark.parametrize("slave_xy", [(4.9, 2.0), (5.1, 4.9), (4.2, 5.8)])
def test_plyply_force_is_gradient_in_a_valley(slave_xy):
    # near the fold the slave penetrates both faces: both push, and the forces on all
    # nodes are still the exact gradient of the summed penalty energy
    x = _valley(slave_xy)
    energy, force, _ = _grid_pair(x, 9)
    assert energy > 0
    grad = _central_gradient(lambda y: _grid_pair(y, 9)[0], x)
    np.testing.assert_allclose(force, -grad, rtol=1e-5, atol=1e-5 * np.abs(grad).max())
    np.testing.assert_allclose(force.sum(axis=0), 0.0, atol=1e-9 * np.abs(force).max())


def test_plyply_energy_is_continuous_across_the_fold():
    # sliding the slave diagonally over the fold and the centre node, where the nearest
    # element and the set of elements acting change, the penalty energy has no jump:
    # its largest change between neighbouring samples shrinks with the sample spacing
    # (a jump would not)
    def largest_step(samples):
        path = np.linspace(3.0, 7.0, samples)
        energies = np.array([_grid_pair(_valley((t, t)), 9)[0] for t in path])
        assert energies.min() > 0
        return np.abs(np.diff(energies)).max() / energies.max()

    coarse, fine = largest_step(401), largest_step(3201)
    assert fine < 0.2 * coarse
    assert fine < 0.01


# A 5×5-element patch of ply 1 (3 mm elements, nodes row by row, 6 × 6) where it folds
# over the die fillet, and a node of ply 2 touching it (last row), in mm, relative to the
# patch centre: the state of the 3 mm reference run at 48 mm punch travel, rounded to
# 0.1 µm. The node penetrates the centre element (12) while lying over two others
# (13, 18) that a global pairing may choose; with a candidate set that depended on the
# paired element, it felt the contact from 12 and none from 13 or 18, and the run gained
# energy each time a re-pairing changed its partner.
FOLD_PATCH_MM = np.array([
    [-3.2196, -3.7690, -2.7246],
    [-3.9439, -1.0180, -3.6831],
    [-2.7151, 1.0383, -5.4881],
    [-3.3831, 3.9312, -5.9274],
    [-1.8650, 5.4027, -8.0567],
    [-3.2601, 7.9471, -7.2963],
    [-2.1934, -4.2152, 0.0769],
    [-3.4568, -1.6149, -0.7734],
    [-2.0240, 0.2108, -2.6895],
    [-2.9591, 3.0380, -3.0931],
    [-1.4748, 4.5693, -5.2029],
    [-2.6663, 7.2160, -4.4419],
    [-0.3651, -5.1490, 2.3087],
    [-2.3386, -2.9430, 1.7066],
    [-1.2819, -0.6048, 0.1151],
    [-2.7486, 1.9995, -0.2772],
    [-1.4571, 3.7998, -2.3022],
    [-2.2091, 6.5951, -1.5319],
    [2.3799, -6.1118, 3.1389],
    [-0.1022, -4.4142, 3.1463],
    [0.5101, -1.5727, 2.3646],
    [-1.8318, 0.3065, 2.0623],
    [-0.9029, 2.6563, 0.4134],
    [-1.5449, 5.4767, 1.1749],
    [5.2099, -7.0824, 3.1379],
    [2.7453, -5.3843, 3.1379],
    [3.2809, -2.4391, 3.1442],
    [0.6969, -0.9027, 3.1821],
    [1.3343, 1.8885, 2.2523],
    [0.5598, 4.6321, 3.1503],
    [8.1004, -7.8665, 3.1345],
    [5.6482, -6.1578, 3.1379],
    [6.1656, -3.2224, 3.1379],
    [3.6055, -1.6802, 3.1393],
    [4.1447, 1.2617, 3.1416],
    [3.5619, 4.1784, 3.2846],
    [-1.3263, 0.6134, 1.3435]
])


def test_plyply_force_does_not_depend_on_the_pairing():
    x = FOLD_PATCH_MM * 1e-3
    slave = len(x) - 1
    offset = 0.4e-3
    elem = _grid_elements(5)
    patch = _patches(x, elem)
    starts = []
    for e in range(len(elem)):
        # the elements a global pairing could choose: the node projects into or near
        # them and lies within twice the contact distance, on the slaves' side
        xi, eta, usable = _project(patch, e, *x[slave])
        if not usable or abs(xi) > EDGE_REACH or abs(eta) > EDGE_REACH:
            continue
        *_, d = _closest_on_element(patch, x, elem, e, *x[slave], xi, eta, 1.0)
        if 0.0 < d < 2 * offset:
            starts.append(e)
    assert starts == [12, 13, 18]
    results = [_grid_pair(x, slave, cells=5, start=e) for e in starts]
    energy, force, paired = results[0]
    assert energy > 0
    for e, (energy_e, force_e, paired_e) in zip(starts, results, strict=True):
        assert energy_e == pytest.approx(energy, rel=1e-12), e
        np.testing.assert_allclose(force_e, force, rtol=1e-12,
                                   atol=1e-12 * np.abs(force).max())
        assert paired_e == 12


FCIM359_COMPACTION = load_material("fcim359").compaction


@pytest.mark.parametrize("k_limit", [1e12, 2e5])
def test_compaction_force_is_the_derivative_of_its_energy(k_limit):
    """Central differences of the stored energy against the force, on the law and (with
    a low k_limit) on its linear continuation, and the force's continuity at the switch."""
    law = FCIM359_COMPACTION.kernel_args()
    h0 = FCIM359_COMPACTION.free_thickness_m
    area = 1e-4
    step = 1e-9
    for d in np.linspace(0.2 * h0, 0.499 * h0, 25):
        f, k, _ = compaction_normal(d, area, k_limit, law)
        e_lo = compaction_normal(d - step, area, k_limit, law)[2]
        e_hi = compaction_normal(d + step, area, k_limit, law)[2]
        assert f == pytest.approx(-(e_hi - e_lo) / (2 * step), rel=1e-5, abs=1e-9)
        f_lo = compaction_normal(d - step, area, k_limit, law)[0]
        f_hi = compaction_normal(d + step, area, k_limit, law)[0]
        assert k == pytest.approx((f_lo - f_hi) / (2 * step), rel=1e-4)
        assert k <= k_limit * (1 + 1e-12)
    # nothing beyond the free half thickness, and the force rises from zero there
    assert compaction_normal(0.5 * h0 + 1e-9, area, k_limit, law) == (0.0, 0.0, 0.0)
    assert compaction_normal(0.5 * h0 - 1e-12, area, k_limit, law)[0] < 1e-6


def test_compaction_pressure_is_the_materials_law():
    """Far from the cap the force per area is p(2d), and p inverts thickness_m."""
    c = FCIM359_COMPACTION
    law = c.kernel_args()
    for p_Pa in (1e3, 15e3, 1e5):
        h = float(c.thickness_m(p_Pa))
        f, _, _ = compaction_normal(0.5 * h, 1e-4, 1e12, law)
        assert f / 1e-4 == pytest.approx(p_Pa, rel=1e-9)
        assert float(c.pressure_Pa(h)) == pytest.approx(p_Pa, rel=1e-9)
    # the reference point of the law: V_ref at p_ref
    h_ref = c.fibre_thickness_m / c.reference_fibre_volume_fraction
    assert float(c.pressure_Pa(h_ref)) == pytest.approx(c.reference_pressure_Pa, rel=1e-12)


def test_rigid_contact_with_compaction_presses_with_the_law():
    """The node's normal force is its area times p at twice its distance, and the energy
    held is the law's integral (the kernel passes through compaction_normal)."""
    c = FCIM359_COMPACTION
    h = float(c.thickness_m(15e3))
    a = _contact([[0.1, 0.0, 0.5 * h]], np.zeros((1, 3)), 0.3,
                 compaction=c.kernel_args(), area=1e-4)
    assert a["fn"][0] == pytest.approx(15e3 * 1e-4, rel=1e-9)
    np.testing.assert_allclose(a["ext"][0], [0, 0, 15e3 * 1e-4], rtol=1e-9)
    _, _, energy = compaction_normal(0.5 * h, 1e-4, 0.1 * MASS / DT**2, c.kernel_args())
    assert a["pen"][0] == pytest.approx(energy, rel=1e-12)
