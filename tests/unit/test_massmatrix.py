"""The selective mass scaling's matrix (drapesim.massmatrix): exact solves, symmetry, the
lumped inertia of uniform and normal motion, in-plane isotropy whatever the shear, and
the stable step it allows (generalised eigenvalues of the yarn and hourglass stiffness)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from drapesim.massmatrix import SMS_STEP_EFFICIENCY, SelectiveMass, mesh_lines
from drapesim.materials import load_material
from drapesim.mesh import square_ply_mesh
from drapesim.model import build_model


def _model(size_m=0.06, h=0.01, step_factor=5.0, plies=2, prescribed=None):
    meshes = [square_ply_mesh(size_m, h) for _ in range(plies)]
    return build_model(meshes, load_material("fcim359"), prescribed_nodes=prescribed,
                       selective_mass_step_factor=step_factor)


def _curved(model, rng):
    """Positions of a ply draped over a sphere of radius 40 mm, sheared and jittered."""
    X = model.node_X
    x = X[:, 0] + 0.3 * X[:, 1]
    y = X[:, 1]
    z = X[:, 2] - (x**2 + y**2) / (2 * 0.04)
    return np.stack([x, y, z], axis=1) + 1e-4 * rng.standard_normal(X.shape)


def _workspace(model, x):
    mm = model.selective_mass.workspace(model)
    mm.prepare(0, x)
    return mm


def _dense(mm, n):
    """M assembled [3n, 3n] from its products with the unit vectors."""
    out = np.empty((3 * n, 3 * n))
    for k in range(3 * n):
        e = np.zeros((n, 3))
        e.flat[k] = 1.0
        out[:, k] = mm.multiply(e).ravel()
    return out


def test_solve_inverts_the_product_and_the_matrix_is_symmetric():
    rng = np.random.default_rng(1)
    model = _model(prescribed=np.array([0, 1, 2]))
    mm = _workspace(model, _curved(model, rng))
    r = rng.standard_normal((model.node_count, 3))
    r[:3] = 0.0  # prescribed nodes take no residual
    a = r.copy()
    mm.solve(a)
    assert np.abs(mm.multiply(a) - r).max() < 1e-10 * np.abs(r).max()
    u, v = rng.standard_normal((2, model.node_count, 3))
    assert np.sum(u * mm.multiply(v)) == pytest.approx(np.sum(v * mm.multiply(u)),
                                                      rel=1e-12)
    # positive definite, and never lighter than the lumped masses
    dense = _dense(mm, model.node_count)
    lumped = np.repeat(model.node_mass, 3)
    assert np.linalg.eigvalsh(dense - np.diag(lumped)).min() > -1e-12 * lumped.max()


def test_uniform_and_normal_motion_keep_the_lumped_masses():
    rng = np.random.default_rng(2)
    model = _model()
    # a uniform velocity (any direction) on a curved, sheared ply
    mm = _workspace(model, _curved(model, rng))
    u = np.tile(rng.standard_normal(3), (model.node_count, 1))
    assert np.abs(mm.multiply(u) - model.node_mass[:, None] * u).max() < 1e-12 * (
        model.node_mass.max())
    # on a flat ply any normal motion, however rough, sees the lumped masses
    flat = _workspace(model, model.node_X.copy())
    w = np.zeros((model.node_count, 3))
    w[:, 2] = rng.standard_normal(model.node_count)
    assert np.abs(flat.multiply(w) - model.node_mass[:, None] * w).max() < 1e-18
    # while the in-plane alternating motion along a line is heavier: 1 + 4β = g² along
    # the second family's lines, (1 + 2β)² along the first's (the ends a little less)
    m = model.node_mass
    beta = model.selective_mass.added_mass_ratio
    for axis, expected in ((1, 1 + 4 * beta), (0, (1 + 2 * beta) ** 2)):
        alt = np.zeros((model.node_count, 3))
        k = np.round(model.node_X[:, axis] / 0.01).astype(int)
        alt[:, axis] = (-1.0) ** k
        ratio = np.sum(alt * flat.multiply(alt)) / np.sum(m * alt[:, axis] ** 2)
        assert 0.75 * expected < ratio <= expected


def test_in_plane_mass_does_not_depend_on_the_shear():
    # the segments' projector spans the flat ply's plane whatever the yarn angle: a
    # sheared flat ply has the unsheared one's matrix (a projector on the chords alone
    # loses the mass across both families as they close up)
    model = _model()
    X = model.node_X
    sheared = X.copy()
    sheared[:, 0] += 0.9 * X[:, 1]
    a = _dense(_workspace(model, X.copy()), model.node_count)
    b = _dense(_workspace(model, sheared), model.node_count)
    assert np.abs(a - b).max() < 1e-12 * np.abs(a).max()


def _stiffness(model):
    """The yarns' tensile and the in-plane hourglass stiffness at the reference [3n, 3n]."""
    n = model.node_count
    K = np.zeros((3 * n, 3 * n))
    tension = model.fabric.tension_stiffness_N_per_m
    for e in range(model.element_count):
        nodes = model.elem_nodes[e]
        Ke = np.zeros((12, 12))
        for i in range(2):
            b = model.elem_dNdG[e, i]
            G = model.elem_G[e, i]
            Ke += (tension * model.elem_area0[e] * model.elem_yarn_weight[e, i]
                   * np.kron(np.outer(b, b), np.outer(G, G)))
        g = model.elem_hg_vector[e]
        Ke += model.elem_hg_stiffness[e] * np.kron(np.outer(g, g), np.diag([1.0, 1.0, 0.0]))
        idx = (3 * nodes[:, None] + np.arange(3)).ravel()
        K[np.ix_(idx, idx)] += Ke
    return K


@pytest.mark.parametrize("step_factor", [3.0, 10.0])
def test_the_step_is_within_the_stability_limit(step_factor):
    # the run's step against 2/√λ_max of K·x = λ·M·x; the lumped step is the element
    # bound, 6 % inside the true limit, and with the added mass the limit grows by
    # 0.93–0.96·g, so SMS_STEP_EFFICIENCY keeps the step inside it
    model = _model(size_m=0.1, h=0.02, step_factor=step_factor)
    K = _stiffness(model)
    mm = _workspace(model, model.node_X.copy())
    lam = scipy.linalg.eigh(K, _dense(mm, model.node_count), eigvals_only=True)[-1]
    limit = 2.0 / np.sqrt(lam)
    assert model.time_step_s < limit
    lumped = scipy.linalg.eigh(K, np.diag(np.repeat(model.node_mass, 3)),
                               eigvals_only=True)[-1]
    gain = np.sqrt(lumped / lam)
    assert 0.85 * step_factor < gain < step_factor
    assert SMS_STEP_EFFICIENCY * step_factor < gain * 1.06


def test_mesh_lines_cover_every_node_once_and_refuse_unstructured_meshes():
    mesh = square_ply_mesh(0.05, 0.01)
    for family in (0, 1):
        ptr, order, linked = mesh_lines(mesh.elem_nodes, mesh.node_count, family)
        assert np.array_equal(np.sort(order), np.arange(mesh.node_count))
        assert len(ptr) - 1 == 6 and np.all(np.diff(ptr) == 6)
        assert linked.sum() == 6 * 5
    # two elements whose 0→1 edges leave the same node
    bad = np.array([[0, 1, 2, 3], [0, 4, 5, 6]])
    with pytest.raises(ValueError, match="simple lines"):
        mesh_lines(bad, 7, 0)


def test_step_factor_below_one_is_refused():
    mesh = square_ply_mesh(0.05, 0.01)
    with pytest.raises(ValueError, match="≥ 1"):
        SelectiveMass.build(mesh.elem_nodes, np.ones(mesh.node_count),
                            np.ones(mesh.node_count, dtype=np.uint8), 0.5)


def test_a_forming_run_resumes_bitwise_between_two_rebuilds():
    # the matrix is rebuilt every REFRESH_EVERY steps from the positions then; a
    # checkpoint keeps them, so a run restored between two rebuilds goes on with the
    # same matrix and ends bitwise where the uninterrupted one does
    from drapesim.config import FormConfig
    from drapesim.forming import setup as hs
    from drapesim.massmatrix import REFRESH_EVERY

    cfg = FormConfig.model_validate({
        "mesh": {"element_size_mm": 20.0}, "blank": {"plies": 2},
        "process": {"punch_stroke_mm": 2.0, "frames_mm": [2.0], "punch_time_ms": 2.0},
        "numerics": {"selective_mass_step_factor": 4.0}})
    su = hs.build(cfg, load_material("fcim359"))
    stop, end = 3 * REFRESH_EVERY + 7, 6 * REFRESH_EVERY + 3
    whole = su.solver(output_every=10**9)
    for _ in range(end):
        whole.step()
    first = su.solver(output_every=10**9)
    for _ in range(stop):
        first.step()
    arrays, scalars = first.checkpoint_data()
    assert "state.mass.factored_x" in arrays
    second = su.solver(output_every=10**9)
    second.restore({k: v.copy() for k, v in arrays.items()}, scalars)
    for _ in range(end - stop):
        second.step()
    assert np.abs(whole.state.node_v).max() > 0.0
    assert np.array_equal(whole.state.node_x, second.state.node_x)
    assert np.array_equal(whole.state.node_v, second.state.node_v)


def test_a_blow_up_report_judges_the_step_by_the_coupled_masses_limit():
    # with g = 5 the run's step is ~4.6 times the lumped masses' limit, which is within
    # the coupled masses' own: the report must not blame the step (and tell the user to
    # lower a safety factor that is not the cause) but name the long step's remedies
    from types import SimpleNamespace

    from drapesim.solver import Diagnostics, ExplicitSolver

    model = _model(step_factor=5.0)
    lumped = float(model.elem_critical_step_s.min())
    assert model.time_step_s > 4.0 * lumped
    cause, remedy = ExplicitSolver._step_remedy(SimpleNamespace(
        model=model, dt=model.time_step_s, diagnostics=Diagnostics()))
    assert "within the stability estimate" in cause
    assert "implicit_contact_sweeps" in remedy
    cause, _ = ExplicitSolver._step_remedy(SimpleNamespace(
        model=model, dt=1.2 * model.time_step_s / model.safety, diagnostics=Diagnostics()))
    assert "exceeds the stability limit" in cause
