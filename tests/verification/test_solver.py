"""Explicit solver: stability limit, energy conservation, thread-independent results."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from drapesim.materials import load_material
from drapesim.mesh import square_ply_mesh
from drapesim.model import build_model
from drapesim.scenarios import picture_frame as pf
from drapesim.solver import ExplicitSolver, HeldNodes, SimulationUnstable


def _vibrating_ply(seed=0):
    """A free 20 mm ply at 2 mm elements with random initial velocities: every mode,
    the highest included, is excited."""
    fabric = load_material("fcim359")
    model = build_model([square_ply_mesh(0.02, 0.002)], fabric)
    solver_args = (model, HeldNodes.of(model, [], 1.0))
    rng = np.random.default_rng(seed)
    v0 = rng.normal(scale=0.05, size=(model.node_count, 3))
    v0[:, 2] = 0.0
    return model, solver_args, v0


def _run_steps(model, control, v0, dt, steps):
    control.duration_s = steps * dt
    solver = ExplicitSolver(model, control, output_every=50, time_step_s=dt)
    solver.state.node_v[:] = v0
    solver.run(progress=False)
    return solver


def test_run_at_1_1_times_the_stable_step_stays_stable():
    model, (m, control), v0 = _vibrating_ply()
    dt = 1.1 * model.time_step_s
    solver = _run_steps(m, control, v0, dt, 20000)
    e = solver.stats.energies
    assert len(e) > 300
    # the energy put in at t = 0 is kept or dissipated, never created (white-noise
    # velocities near the limit make the half-step kinetic-energy estimate too rough for
    # a balance check; the smooth picture-frame runs check the balance)
    assert max(x.kinetic_J + x.stored_J for x in e[10:]) < e[0].kinetic_J
    assert np.abs(solver.state.node_v).max() < np.abs(v0).max()


def test_run_well_above_the_stable_step_is_detected():
    model, (m, control), v0 = _vibrating_ply()
    with pytest.raises(SimulationUnstable, match="energy is being created|non-finite"):
        _run_steps(m, control, v0, 2.5 * model.time_step_s, 20000)


def test_bulk_viscosity_prevents_energy_pumping_of_the_kinked_yarn_law():
    """Without damping, explicit integration of the bilinear tension/compression law
    pumps energy into the highest modes near the stability limit (a known property of
    piecewise-linear springs); the linear bulk viscosity stops it."""
    fabric = load_material("fcim359")
    model = build_model([square_ply_mesh(0.02, 0.002)], fabric, bulk_viscosity=0.0)
    control = HeldNodes.of(model, [], 1.0)
    rng = np.random.default_rng(0)
    v0 = rng.normal(scale=0.05, size=(model.node_count, 3))
    v0[:, 2] = 0.0
    solver = ExplicitSolver(model, control, time_step_s=1.1 * model.time_step_s)
    solver.state.node_v[:] = v0
    for _ in range(20000):
        solver.step()
    assert np.abs(solver.state.node_v).max() > 2 * np.abs(v0).max()


def test_stable_step_matches_bar_limit():
    fabric = load_material("fcim359")
    model = build_model([square_ply_mesh(0.01, 0.001)], fabric, hourglass_coefficient=0.0,
                        bulk_viscosity=0.0)
    c = fabric.wave_speed_m_per_s
    # square element aligned with the yarns: the 1-D bar limit L/c, times the safety
    assert model.time_step_s == pytest.approx(model.safety * 1e-3 / c, rel=1e-12)
    damped = build_model([square_ply_mesh(0.01, 0.001)], fabric, hourglass_coefficient=0.0)
    b1 = damped.bulk_viscosity
    assert damped.time_step_s == pytest.approx(model.time_step_s * (np.sqrt(1 + b1**2) - b1))
    # spec §4: about 0.09 µs at 1 mm and the real density
    assert 1e-3 / c == pytest.approx(0.09e-6, rel=0.01)


def test_mass_scaling_reaches_target_and_reports_added_mass():
    fabric = load_material("fcim359")
    target = 4 * 0.9e-3 / fabric.wave_speed_m_per_s
    model = build_model([square_ply_mesh(0.01, 0.001)], fabric, hourglass_coefficient=0.0,
                        bulk_viscosity=0.0, target_time_step_s=target)
    assert model.time_step_s == pytest.approx(target)
    # ω ∝ ρ^(-1/2): four times the step needs sixteen times the mass
    assert model.added_mass_percent == pytest.approx(1500.0, rel=1e-9)


def test_results_identical_with_one_and_two_threads():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two threads")
    fabric = load_material("fcim359")
    results = []
    for threads in (1, 2):
        numba.set_num_threads(threads)
        su = pf.setup(fabric, "positive", element_size_mm=4.0, ramp_rate_per_s=400.0)
        solver = ExplicitSolver(su.model, su.control, output_every=100)
        for _ in range(3000):
            solver.step()
        solver.output_step()
        results.append((solver.state.node_x.copy(), solver.state.node_force.copy(),
                        solver.state.elem_gamma_max.copy(), solver.stats.energies[-1]))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    (x1, f1, g1, e1), (x2, f2, g2, e2) = results
    assert np.abs(x1 - su.model.node_X).max() > 1e-4, "the frame moved"
    assert np.array_equal(x1, x2) and np.array_equal(f1, f2) and np.array_equal(g1, g2)
    assert e1 == e2


def test_time_loop_allocates_no_arrays():
    import tracemalloc

    fabric = load_material("fcim359")
    su = pf.setup(fabric, "positive", element_size_mm=2.0, ramp_rate_per_s=400.0)
    solver = ExplicitSolver(su.model, su.control)
    for _ in range(5):
        solver.step()
    # fill_affine must agree with the closed form it writes element by element
    a = np.empty((3, 3))
    su.control.fill_affine(1e-3, a)
    h = su.control.half_angle(su.control.displacement_m(1e-3))
    u = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    v = np.array([-1.0, 1.0, 0.0]) / np.sqrt(2)
    ref = (np.sqrt(2) * np.cos(h) * np.outer(u, u) + np.sqrt(2) * np.sin(h) * np.outer(v, v)
           + np.diag([0, 0, 1.0]))
    np.testing.assert_allclose(a, ref, atol=1e-15)
    tracemalloc.start()
    base, _ = tracemalloc.get_traced_memory()
    tracemalloc.reset_peak()
    for _ in range(300):
        solver.step()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    # one node array of this model is 5 k nodes × 3 × 8 B = 120 kB: none may appear
    assert peak - base < 16 * 1024


def test_yarn_stiffness_scaling_keeps_compression_and_hourglass_and_lengthens_the_step():
    """numerics.yarn_modulus_factor f: E·t taken f times, κ·E·t and the hourglass
    stiffness the material's, the bar-limit step 1/√f times longer."""
    from drapesim.errors import InputError
    from drapesim.kernels.laws import yarn_tension

    fabric = load_material("fcim359")
    mesh = square_ply_mesh(0.01, 0.001)
    plain = build_model([mesh], fabric, hourglass_coefficient=0.0, bulk_viscosity=0.0)
    scaled = build_model([mesh], fabric, hourglass_coefficient=0.0, bulk_viscosity=0.0,
                         yarn_modulus_factor=0.01)
    assert scaled.time_step_s == pytest.approx(10.0 * plain.time_step_s, rel=1e-12)
    kt, kappa = plain.law_args()[:2]
    kt_s, kappa_s = scaled.law_args()[:2]
    assert kt_s == pytest.approx(0.01 * kt, rel=1e-15)
    assert yarn_tension(-0.02, kt_s, kappa_s) == pytest.approx(yarn_tension(-0.02, kt, kappa),
                                                             rel=1e-12)
    assert yarn_tension(1e-4, kt_s, kappa_s) == pytest.approx(0.01 * yarn_tension(1e-4, kt,
                                                                                kappa))
    with_hg = [build_model([mesh], fabric, yarn_modulus_factor=f) for f in (1.0, 0.01)]
    np.testing.assert_array_equal(with_hg[0].elem_hg_stiffness, with_hg[1].elem_hg_stiffness)
    with pytest.raises(InputError, match="yarn modulus factor"):
        build_model([mesh], fabric, yarn_modulus_factor=0.5 * fabric.compression_ratio)
