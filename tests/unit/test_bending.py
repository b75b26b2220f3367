"""Out-of-plane bending of the yarn lines (kernels.bending): stencils, analytic energies,
forces = ∂W/∂x, no energy in the plane, rigid-motion invariance, thread independence."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

from drapesim.materials import fabric_from_dict, fabric_to_dict, load_material
from drapesim.model import build_model
from drapesim.solver import ExplicitSolver, HeldNodes
from tests.unit.finite_differences import central_gradient
from tests.unit.test_shear_gradient import grid_mesh

B_N_M = 5e-4  # 0.5 N·mm


def model_of(mesh, rigidity_N_m=B_N_M, **kwargs):
    fabric = dataclasses.replace(load_material("fcim359"), bending_rigidity_N_m=rigidity_N_m)
    return build_model([mesh], fabric, **kwargs)


def bending_at(model, x):
    """(bending energy [J], node forces of the bending alone [N], the solver) at positions
    x: the terms' forces as the kernel sums them per node."""
    solver = ExplicitSolver(model, HeldNodes.of(model, [], 1.0))
    solver.state.node_x[:] = x
    solver.internal_forces()
    return solver.bending_energy_J, solver._bending_force.copy(), solver


def node_forces(solver):
    """The node forces the update gathers from the corners [N]."""
    m = solver.model
    force = np.zeros((m.node_count, 3))
    np.add.at(force, m.elem_nodes.ravel(), solver.state.corner_force.reshape(-1, 3))
    return force


def test_stencils_of_a_grid():
    nx, ny, h = 4, 3, 2e-3
    model = model_of(grid_mesh(nx, ny, h))
    b = model.bending
    # one term per node but the four corners, which have no line through them
    assert b.stencil.shape[0] == (nx + 1) * (ny + 1) - 4
    X = model.node_X
    chord = [X[b.stencil[:, 2]] - X[b.stencil[:, 0]], X[b.stencil[:, 4]] - X[b.stencil[:, 3]]]
    line = b.stiffness > 0
    # along x: every node but the first and last of each row; along y likewise
    assert line[:, 0].sum() + line[:, 1].sum() == (nx - 1) * (ny + 1) + (ny - 1) * (nx + 1)
    assert np.all(line[:, 0] | line[:, 1])
    for f in (0, 1):
        np.testing.assert_allclose(np.abs(chord[f][line[:, f]]).max(axis=1), 2 * h)
        # second differences of equal spacings, 1/h², −2/h², 1/h²; none without a line
        np.testing.assert_allclose(b.coefficient[line[:, f], 3 * f:3 * f + 3],
                                   np.tile([1, -2, 1], (line[:, f].sum(), 1)) / h**2)
        assert np.all(b.coefficient[~line[:, f], 3 * f:3 * f + 3] == 0.0)
        # K = B·(tributary area): h² inside, h²/2 on the boundary rows, whose chord across
        # the line is one-sided
        across = np.abs(chord[1 - f][line[:, f]]).max(axis=1)
        np.testing.assert_allclose(b.stiffness[line[:, f], f],
                                   np.where(across > 1.5 * h, 1.0, 0.5) * B_N_M * h * h)
    assert np.all(np.abs(np.einsum("qk,qk->q", chord[0], chord[1])) < 1e-15)
    # the terms come in colours, none of which moves a node twice, so their forces add
    # into the nodes' sums in parallel without races
    ptr = b.colour_ptr
    assert ptr[0] == 0 and ptr[-1] == len(b.stencil) and np.all(np.diff(ptr) > 0)
    for c in range(len(ptr) - 1):
        touched = [set(row) for row in b.stencil[ptr[c]:ptr[c + 1]]]
        assert sum(len(t) for t in touched) == len(set().union(*touched)), c
    assert len(ptr) - 1 <= 8, "a grid needs few colours"
    np.testing.assert_array_equal(b.nodes, np.arange(model.node_count))


def test_no_rigidity_keeps_the_plain_model():
    assert not model_of(grid_mesh(2, 2, 1e-3), rigidity_N_m=0.0).has_bending


def test_the_planar_picture_frame_leaves_the_bending_out():
    # its nodes keep z = 0 (tests/verification/test_picture_frame.py), where the term is
    # zero; the material it writes beside its results keeps B
    from drapesim.scenarios import picture_frame

    fabric = dataclasses.replace(load_material("fcim359"), bending_rigidity_N_m=B_N_M)
    setup = picture_frame.setup(fabric, "positive", element_size_mm=4.0)
    assert not setup.model.has_bending
    assert setup.model.fabric.shear == fabric.shear


def test_a_flat_ply_stores_nothing_however_sheared_or_stretched():
    mesh = grid_mesh(4, 4, 1e-3)
    x = mesh.node_X.copy()
    rng = np.random.default_rng(3)
    x[:, :2] += rng.normal(scale=1e-4, size=(len(x), 2))  # any in-plane motion
    x[:, 0] += np.tan(0.6) * x[:, 1]
    energy, force, _ = bending_at(model_of(mesh), x)
    assert energy == 0.0
    assert np.abs(force).max() == 0.0


def test_cylinder_energy_is_half_b_kappa_squared():
    # the ply wrapped, without stretch, round a cylinder of radius R whose axis runs
    # along y: the x lines bend with κ = 1/R, the y lines stay straight
    nx, ny, h, radius = 10, 4, 1e-3, 10e-3
    mesh = grid_mesh(nx, ny, h)
    X = mesh.node_X
    theta = X[:, 0] / radius
    x = np.column_stack([radius * np.sin(theta), X[:, 1], radius * (1 - np.cos(theta))])
    model = model_of(mesh)
    energy, _, _ = bending_at(model, x)
    b = model.bending
    along_x = [np.abs(X[b.stencil[:, 2], 0] - X[b.stencil[:, 0], 0]) > 0,
               np.abs(X[b.stencil[:, 4], 0] - X[b.stencil[:, 3], 0]) > 0]
    # the chords' second difference: |d| = 2·R·(1 − cos(h/R))/h²
    kappa = 2 * radius * (1 - np.cos(h / radius)) / h**2
    assert kappa == pytest.approx(1 / radius, rel=1e-3)
    expected = 0.5 * kappa**2 * sum(b.stiffness[along_x[f], f].sum() for f in (0, 1))
    assert energy == pytest.approx(expected, rel=1e-12)
    # which is ½·B/R² over the area the terms cover, (nx − 1)·h by ny·h
    assert energy == pytest.approx(0.5 * B_N_M / radius**2 * (nx - 1) * h * ny * h,
                                   rel=3e-3)


def test_rigid_motion_changes_nothing():
    mesh = grid_mesh(3, 3, 1e-3)
    rng = np.random.default_rng(5)
    x = mesh.node_X + rng.normal(scale=1e-4, size=mesh.node_X.shape)
    model = model_of(mesh)
    e0, f0, _ = bending_at(model, x)
    angle = 0.7
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rot = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
    e1, f1, _ = bending_at(model, x @ rot.T + np.array([0.01, -0.02, 0.03]))
    assert e0 > 0
    assert e1 == pytest.approx(e0, rel=1e-9)
    np.testing.assert_allclose(f1, f0 @ rot.T, atol=1e-9 * np.abs(f0).max())
    # no net force or moment: the forces balance
    np.testing.assert_allclose(f0.sum(axis=0), 0.0, atol=1e-12 * np.abs(f0).max())
    moment = np.cross(x, f0).sum(axis=0)
    assert np.abs(moment).max() < 1e-9 * np.abs(f0).max() * np.abs(x).max()


@pytest.mark.parametrize("seed", [0, 1])
def test_forces_are_the_energy_gradient(seed):
    mesh = grid_mesh(4, 3, 1e-3)
    rng = np.random.default_rng(seed)
    x = mesh.node_X.copy()
    x[:, 0] += np.tan(0.4) * x[:, 1]  # sheared
    x += rng.normal(scale=1e-4, size=x.shape)  # and warped
    model = model_of(mesh)
    _, force, solver = bending_at(model, x)
    # what the update gathers: the membrane's corner forces plus these
    plain = dataclasses.replace(model, bending=None)
    membrane = ExplicitSolver(plain, HeldNodes.of(plain, [], 1.0))
    membrane.state.node_x[:] = x
    membrane.internal_forces()
    np.testing.assert_allclose(node_forces(solver), node_forces(membrane) + force,
                               rtol=0, atol=1e-13 * np.abs(node_forces(membrane)).max())
    grad = central_gradient(lambda y: bending_at(model, y)[0], x, 1e-9)
    assert np.abs(grad).max() > 0
    np.testing.assert_allclose(force, grad, rtol=1e-5, atol=1e-6 * np.abs(grad).max())


@pytest.mark.parametrize(("attribute", "section", "key"), [
    ("bending_rigidity_N_m", "bending", "rigidity_N_mm"),
    ("shear_gradient_N_m", "shear_gradient", "stiffness_N_mm"),
])
def test_material_file_round_trip(attribute, section, key):
    # the two N·m parameters of the ply's lengths, written in N·mm
    fabric = dataclasses.replace(load_material("fcim359"), **{attribute: 1.5e-3})
    table = fabric_to_dict(fabric)
    assert table[section] == {key: pytest.approx(1.5)}
    assert getattr(fabric_from_dict(table), attribute) == pytest.approx(1.5e-3)
    del table[section]
    assert getattr(fabric_from_dict(table), attribute) == 0.0


_THREADS_SCRIPT = """
import numpy as np
from tests.unit.test_bending import bending_at, model_of
from tests.unit.test_shear_gradient import grid_mesh
mesh = grid_mesh(30, 30, 1e-3)
x = mesh.node_X + np.random.default_rng(7).normal(scale=1e-4, size=mesh.node_X.shape)
e, f, _ = bending_at(model_of(mesh), x)
import hashlib
print(repr(e), hashlib.sha256(f.tobytes()).hexdigest())
"""


def test_the_same_bits_for_any_thread_count():
    outs = []
    for threads in ("1", "2"):
        run = subprocess.run([sys.executable, "-c", _THREADS_SCRIPT], capture_output=True,
                             text=True, check=True,
                             env={**os.environ, "NUMBA_NUM_THREADS": threads})
        outs.append(run.stdout)
    assert outs[0] == outs[1]


def test_the_step_bound_holds_the_highest_bending_mode():
    # the stiffness of a flat ply along z, by central differences of the forces, and its
    # highest frequency on the lumped masses: below the bound that the step may use
    mesh = grid_mesh(6, 5, 1e-3)
    model = model_of(mesh)
    x = mesh.node_X.copy()
    n = len(x)
    stiffness = np.zeros((n, n))
    step = 1e-7
    for a in range(n):
        xp, xm = x.copy(), x.copy()
        xp[a, 2] += step
        xm[a, 2] -= step
        stiffness[:, a] = (bending_at(model, xp)[1][:, 2]
                           - bending_at(model, xm)[1][:, 2]) / (2 * step)
    mass = model.node_mass
    omega_sq = np.linalg.eigvalsh(stiffness / np.sqrt(np.outer(mass, mass))).max()
    limit = 2 / np.sqrt(omega_sq)
    assert model.bending.critical_step_s <= limit
    assert model.bending.critical_step_s > 0.3 * limit  # and not needlessly small
