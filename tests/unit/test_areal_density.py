"""The compaction law following the fabric's areal density (tools.compaction_areal_density):
a ply whose area shrank to J of its reference holds 1/J times the fibres per area, so at
a given thickness it presses like the reference ply at J times that thickness; the
in-plane forces of that dependence are the exact gradient of the compaction energy."""

from __future__ import annotations

import numpy as np
import pytest

from drapesim import api
from drapesim.contact.shapes import HoledPlaten, Pose, Tool
from drapesim.kernels.contact import element_area_ratios, rigid_contact
from drapesim.materials import load_material

Z_AXIS = np.array([0.0, 0.0, 1.0])
"""The direction of the reference tools' motion."""

COMPACTION = load_material("fcim359").compaction


def _press(distance_m, ratio, area=1e-4):
    """Normal force [N], energy [J] and ∂E/∂J [J] of one node at ``distance_m`` from a
    platen, with area ratio J = ``ratio``."""
    platen = Tool(HoledPlaten(hole_radius_m=0.05, fillet_radius_m=0.005, facing=1), Pose())
    x = np.array([[0.1, 0.0, distance_m]])
    d, nrm = np.zeros(1), np.zeros((1, 3))
    platen.distance(x, 0.0, d, nrm)
    out = [np.zeros((1, 3)), np.zeros(1), np.zeros((1, 3))] + [np.zeros(1) for _ in range(8)]
    ff, fn, ext, fz, work, loss, damp, pen, stiff, push, slope = out
    rigid_contact(d, nrm, np.zeros((1, 3)), np.full(1, 1e-6), np.full(1, area),
                  np.zeros(1), np.full(1, ratio), np.ones(1, np.uint8), 0.0,
                  COMPACTION.kernel_args(), 1e-12, 1e-12, 0.0, 0.0, Z_AXIS, 0.0, 1e-7, 1e-7,
                  np.inf,
                  ff, fn, ext, fz, work, loss, damp, pen, stiff, push, slope)
    return fn[0], pen[0], slope[0]


def test_a_denser_ply_presses_like_the_reference_one_at_j_times_its_thickness():
    h = 0.55e-3
    for ratio in (1.0, 0.9, 0.7):
        force, _, _ = _press(0.5 * h, ratio)
        # J·A·p(J·h): the current area J·A at the pressure of fibre fraction h_f/(J·h)
        assert force == pytest.approx(ratio * 1e-4 * float(COMPACTION.pressure_Pa(ratio * h)),
                                      rel=1e-9)
    # the sheared ply is thicker unloaded: it touches the platen earlier
    h_free = COMPACTION.free_thickness_m
    assert _press(0.5 * h_free * 0.99, 1.0)[0] > 0.0
    assert _press(0.5 * h_free * 1.05, 1.0)[0] == 0.0
    assert _press(0.5 * h_free * 1.05, 0.9)[0] > 0.0


def test_energy_slope_is_its_derivative_in_j():
    d = 0.27e-3
    for ratio in (1.0, 0.85):
        _, _, slope = _press(d, ratio)
        step = 1e-7
        e_hi = _press(d, ratio + step)[1]
        e_lo = _press(d, ratio - step)[1]
        assert slope == pytest.approx((e_hi - e_lo) / (2 * step), rel=1e-6)
        assert slope < 0.0  # spreading the ply in-plane relieves its compaction


def test_element_area_ratio_is_yarn_stretches_times_cos_shear():
    """J = λ₁·λ₂·cos γ for a sheared, stretched square element."""
    side = 0.01
    dNdG = np.array([[[-0.5, 0.5, 0.5, -0.5], [-0.5, -0.5, 0.5, 0.5]]]) / side
    gamma, l1, l2 = np.radians(25.0), 1.01, 0.97
    a1 = l1 * np.array([np.cos(0.5 * gamma), np.sin(0.5 * gamma), 0.0])
    a2 = l2 * np.array([np.sin(0.5 * gamma), np.cos(0.5 * gamma), 0.0])
    corners = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]) * side
    x = np.array([c[0] * a1 + c[1] * a2 for c in corners])
    ratio, gradient = np.zeros(1), np.zeros((1, 2, 3))
    element_area_ratios(x, np.array([[0, 1, 2, 3]]), dNdG, ratio, gradient)
    assert ratio[0] == pytest.approx(l1 * l2 * np.cos(gamma), rel=1e-12)


def test_tool_forces_are_the_gradient_of_the_compaction_energy():
    """The forming stage's tool forces, the in-plane ones of the areal density included,
    against central differences of the tools' stored energy (friction off), at
    positions scattered in the plane so that J varies from node to node."""
    config = api.load_config(element_size_mm=25, compaction_areal_density=True,
                             friction_tool_fabric=0.0)
    setup = api.build(config)
    model, stage = setup.model, setup.stage
    solver = setup.solver()
    state = solver.state
    rng = np.random.default_rng(1)
    state.node_x[:, :2] += rng.uniform(-3e-3, 3e-3, (model.node_count, 2))
    state.node_x[:, 2] += rng.uniform(-0.05e-3, 0.05e-3, model.node_count)
    state.parts["upper"].offset_m = -0.25e-3

    def energy_and_force():
        state.node_ext_force[:] = 0.0
        stage.apply_tools(model, state, solver.control, solver.dt)
        energy = sum(float(np.sum(state.parts[c].penalty_energy))
                     for c in ("punch", "lower", "upper"))
        return energy, state.node_ext_force.copy()

    _, force = energy_and_force()
    ratio = stage.punch.node_area_ratio
    assert ratio.min() < 0.9 and ratio.max() > 1.1, "J varies"
    pressed = np.nonzero(state.parts["upper"].normal_force
                         + state.parts["lower"].normal_force)[0]
    assert pressed.size > 100
    step = 1e-8
    for i in pressed[::20]:
        for c in range(3):
            state.node_x[i, c] += step
            e_hi, _ = energy_and_force()
            state.node_x[i, c] -= 2 * step
            e_lo, _ = energy_and_force()
            state.node_x[i, c] += step
            assert force[i, c] == pytest.approx(-(e_hi - e_lo) / (2 * step),
                                                abs=1e-6 * np.abs(force[i]).max())
    # the in-plane part is there, on the flat flange too (whose normal is z)
    flange = pressed[np.hypot(state.node_x[pressed, 0], state.node_x[pressed, 1]) > 0.065]
    assert flange.size > 50 and np.abs(force[flange, :2]).max() > 0.1
