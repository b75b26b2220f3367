"""Membrane kernel: forces = −∂W/∂x by finite differences, rigid motion, hourglass."""

from __future__ import annotations

import numpy as np
import pytest

from drapesim.materials import load_material
from drapesim.mesh import PlyMesh
from drapesim.model import build_model
from drapesim.solver import ExplicitSolver, HeldNodes
from drapesim.state import ElementFields, State


def single_element(X, G1=(1.0, 0.0, 0.0), G2=(0.0, 1.0, 0.0), hourglass=0.05,
                   yarns=(1.0, 1.0), material="fcim359", out_of_plane=0.0):
    mesh = PlyMesh(node_X=np.asarray(X, dtype=float), elem_nodes=np.array([[0, 1, 2, 3]]),
                   elem_G=np.array([[G1, G2]], dtype=float),
                   elem_yarn_present=np.array([yarns], dtype=float))
    fabric = load_material(material)
    return build_model([mesh], fabric, hourglass_coefficient=hourglass,
                       hourglass_out_of_plane=out_of_plane)


def energy_and_force(model, x, gamma_max=0.0):
    solver = ExplicitSolver(model, HeldNodes.of(model, [], 1.0))
    solver.state.node_x[:] = x
    solver.state.elem_gamma_max[:] = gamma_max
    solver.internal_forces()
    solver.evaluate_fields()
    f = solver.state.corner_force[0].copy()
    # (with the yarn lines' bending where the material has it, as the solver stores it)
    energy = float(solver.fields.stored_J.sum() + solver.fields.hourglass_J.sum()
                   + solver.bending_energy_J)
    return energy, f, solver


def fd_gradient(model, x, gamma_max, h=1e-8):
    grad = np.zeros_like(x)
    for a in range(4):
        for k in range(3):
            xp = x.copy()
            xm = x.copy()
            xp[a, k] += h
            xm[a, k] -= h
            grad[a, k] = (energy_and_force(model, xp, gamma_max)[0]
                          - energy_and_force(model, xm, gamma_max)[0]) / (2 * h)
    return grad


# Arbitrary reference quads (mm scale, in metres) and arbitrary current shapes
REFERENCE = {
    "square": [[0, 0, 0], [1e-3, 0, 0], [1e-3, 1e-3, 0], [0, 1e-3, 0]],
    "trapezoid": [[0, 0, 0], [1.3e-3, 0.1e-3, 0], [1.0e-3, 0.9e-3, 0], [0.2e-3, 1.1e-3, 0]],
    "warped": [[0, 0, 0], [1.1e-3, 0, 0.1e-3], [1.2e-3, 1.0e-3, -0.05e-3],
               [0.1e-3, 0.9e-3, 0.08e-3]],
}


def _deform(X, seed, shear=0.35, stretch=0.004, noise=0.08e-3):
    rng = np.random.default_rng(seed)
    X = np.asarray(X, dtype=float)
    F = np.array([[1.0 + stretch, np.sin(shear), 0.0], [0.0, np.cos(shear), 0.0],
                  [0.0, 0.1, 1.0]])
    rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    return (rot @ F @ X.T).T + rng.normal(scale=noise, size=X.shape) + 0.01


@pytest.mark.parametrize("shape", sorted(REFERENCE))
@pytest.mark.parametrize("seed, out_of_plane", [(1, 0.0), (2, 0.0), (3, 0.3)])
def test_forces_are_energy_gradient(shape, seed, out_of_plane):
    model = single_element(REFERENCE[shape], G1=(0.8, 0.6, 0.0), G2=(-0.6, 0.8, 0.0),
                           out_of_plane=out_of_plane)
    x = _deform(REFERENCE[shape], seed)
    # history ahead of the current shear: damage frozen, W a potential of x
    energy, force, _ = energy_and_force(model, x, gamma_max=0.62)
    grad = fd_gradient(model, x, 0.62)
    assert energy > 0
    np.testing.assert_allclose(force, grad, rtol=2e-5, atol=1e-6 * np.abs(grad).max())


def test_negative_shear_and_compression_gradient():
    X = REFERENCE["trapezoid"]
    model = single_element(X)
    x = _deform(X, 7, shear=-0.5, stretch=-0.02)
    _, force, solver = energy_and_force(model, x)
    assert solver.fields.shear_rad[0] < -0.3
    assert solver.fields.strain[0].min() < 0
    np.testing.assert_allclose(force, fd_gradient(model, x, 0.0), rtol=2e-5,
                               atol=1e-6 * np.abs(force).max())


@pytest.mark.parametrize("shear_deg", [-80.0, 68.0])
def test_gradient_beyond_the_locking_angle(shear_deg):
    # past the angle where the calibrated moment would start to fall (−70°, +62° for
    # FCIM359) the forces follow the locking continuation, still the energy's gradient
    X = REFERENCE["square"]
    model = single_element(X)
    x = _deform(X, 11, shear=np.radians(shear_deg), stretch=0.001, noise=0.02e-3)
    _, force, solver = energy_and_force(model, x, gamma_max=1.2)
    lock = model.fabric.shear.locking
    gamma = solver.fields.shear_rad[0]
    assert gamma < lock[0] or gamma > lock[3]
    np.testing.assert_allclose(force, fd_gradient(model, x, 1.2), rtol=2e-5,
                               atol=1e-6 * np.abs(force).max())


def test_rigid_body_motion_gives_zero_force():
    X = np.asarray(REFERENCE["trapezoid"])
    model = single_element(X)
    rng = np.random.default_rng(0)
    rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    if np.linalg.det(rot) < 0:
        rot[:, 0] *= -1
    x = (rot @ X.T).T + np.array([0.3, -0.2, 0.1])
    energy, force, _ = energy_and_force(model, x)
    assert abs(energy) < 1e-18
    assert np.abs(force).max() < 1e-9
    # and a uniform deformation gives forces that sum to zero (no net force, no moment)
    x = _deform(X, 4)
    _, force, _ = energy_and_force(model, x)
    assert np.abs(force.sum(axis=0)).max() < 1e-9 * np.abs(force).max()
    moment = np.cross(x, force).sum(axis=0)
    assert np.abs(moment).max() < 1e-9 * np.abs(force).max() * 1e-3


def test_hourglass_mode_is_resisted():
    X = np.asarray(REFERENCE["square"])
    h = np.array([1.0, -1.0, 1.0, -1.0])
    u = 1e-5
    x = X.copy()
    x[:, 0] += u * h  # in-plane hourglass: invisible to one-point quadrature
    free = single_element(X, hourglass=0.0)
    e0, f0, s0 = energy_and_force(free, x)
    ctrl = single_element(X, hourglass=0.05)
    e1, f1, _ = energy_and_force(ctrl, x)
    assert abs(e0) < 1e-12 * e1 and np.abs(f0).max() < 1e-9 * np.abs(f1).max(), \
        "without control the mode costs nothing"
    kt = ctrl.fabric.tension_stiffness_N_per_m
    # k = c·E·t·A0·Σ|∇N|² = 0.05·E·t·2 for a square; γ = h/4 so q = u and W = ½·k·u²
    assert e1 == pytest.approx(0.5 * 0.05 * kt * 2 * u**2, rel=1e-9)
    assert np.all(f1[:, 0] * h > 0), "the force resists the mode at every node"
    # the out-of-plane hourglass (warping) of a membrane is left free
    xw = X.copy()
    xw[:, 2] += u * h
    ew, fw, _ = energy_and_force(ctrl, xw)
    assert ew < 1e-6 * e1
    # unless a share β of the stiffness is kept for it
    part = single_element(X, hourglass=0.05, out_of_plane=0.2)
    ep, _, _ = energy_and_force(part, xw)
    assert ep == pytest.approx(0.2 * e1, rel=1e-6)


def test_single_family_element_has_no_shear():
    X = np.asarray(REFERENCE["square"])
    arm = single_element(X, yarns=(0.0, 1.0))
    phi = 0.4
    F = np.array([[1.3, np.sin(phi), 0], [0.1, np.cos(phi), 0], [0, 0, 1]])
    x = (F @ X.T).T  # yarn 2 rotated, not stretched; the absent yarn 1 stretched
    e, f, _ = energy_and_force(arm, x)
    assert e < 1e-12 and np.abs(f).max() < 1e-6
    full = single_element(X)
    e_full, _, _ = energy_and_force(full, x)
    assert e_full > 1.0  # the same motion costs yarn-1 tension and shear in a full element


def test_fields_report_signed_shear_and_strain():
    X = np.asarray(REFERENCE["square"])
    model = single_element(X)
    g = 0.3
    F = np.array([[np.cos(g / 2), np.sin(g / 2), 0], [np.sin(g / 2), np.cos(g / 2), 0],
                  [0, 0, 1]])
    _, _, solver = energy_and_force(model, (F @ X.T).T)
    assert solver.fields.shear_rad[0] == pytest.approx(g, rel=1e-12)
    np.testing.assert_allclose(solver.fields.strain[0], [0, 0], atol=1e-14)
    # energy per area equals the law's stored shear energy
    area = 1e-6
    assert solver.fields.stored_J[0] == pytest.approx(
        area * float(model.fabric.shear.energy(g)), rel=1e-10)


def test_state_initial_shapes():
    model = single_element(REFERENCE["square"])
    s = State.initial(model)
    assert s.corner_force.shape == (1, 4, 3) and s.node_v.shape == (4, 3)
    assert ElementFields.allocate(3).directions.shape == (3, 2, 3)
