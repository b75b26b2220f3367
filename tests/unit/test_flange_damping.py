"""Flange damping of the forming runs (kernels.integrate.flange_damping_*): in-plane
mass-proportional damping of the flange nodes, those under the flat of the blank holder."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from drapesim.config import FormConfig
from drapesim.errors import InputError
from drapesim.kernels.integrate import flange_damping_forces, flange_damping_loss
from drapesim.materials import load_material
from drapesim.scenarios import hemisphere as hs


def _free_flight(rate_per_s, dt, steps):
    """Nodes with only the damping force, advanced by the central-difference update."""
    rng = np.random.default_rng(4)
    mass = rng.uniform(1e-5, 3e-5, 7)
    free = np.array([1, 1, 1, 0, 1, 1, 1], dtype=np.uint8)
    # nodes 0–4 lie beyond the flange radius (0.057 m; node 3 is fixed), 5 and 6 inside
    radius = np.array([0.06, 0.09, 0.15, 0.1, 0.0575, 0.0565, 0.02])
    angle = rng.uniform(0.0, 2.0 * np.pi, 7)
    x = np.stack([radius * np.cos(angle), radius * np.sin(angle), rng.normal(0, 1e-3, 7)], 1)
    v = rng.normal(0.0, 2.0, (7, 3))
    v0 = v.copy()
    damping = np.zeros_like(v)
    loss = 0.0
    for _ in range(steps):
        ext = np.zeros_like(v)
        flange_damping_forces(mass, free, x, v, rate_per_s, 0.057, damping, ext)
        v = v + dt * ext / mass[:, None]
        loss += flange_damping_loss(mass, free, damping, v, rate_per_s, dt)
    return mass, free, v0, v, loss


PRESSED = [0, 1, 2, 4]
"""Free nodes under the flat of the blank holder (see _free_flight)."""


def test_in_plane_velocity_of_pressed_nodes_decays_geometrically():
    rate, dt, steps = 1000.0, 1e-6, 2000
    _, _, v0, v, _ = _free_flight(rate, dt, steps)
    # v_{k+1} = (1 − c·dt)·v_k exactly: the force uses the old half-step velocity
    expected = v0[PRESSED, :2] * (1.0 - rate * dt) ** steps
    assert np.allclose(v[PRESSED, :2], expected, rtol=1e-12, atol=0.0)
    # and that is e^(−c·t) to first order in c·dt
    assert np.allclose(v[PRESSED, :2], v0[PRESSED, :2] * np.exp(-rate * dt * steps),
                       rtol=2e-3)


def test_no_damping_normal_to_the_platens_inside_the_flange_or_on_fixed_nodes():
    _, _, v0, v, _ = _free_flight(1000.0, 1e-6, 500)
    assert np.array_equal(v[:, 2], v0[:, 2])
    assert np.array_equal(v[[3, 5, 6]], v0[[3, 5, 6]])


def test_booked_loss_is_the_kinetic_energy_lost():
    mass, _, v0, v, loss = _free_flight(1000.0, 1e-6, 2000)

    def kinetic(vel):
        return 0.5 * float(np.sum(mass[:, None] * vel ** 2))

    # −f·v̄·dt with v̄ the mean of the half-step velocities telescopes exactly
    assert loss == pytest.approx(kinetic(v0) - kinetic(v), rel=1e-10)
    in_plane_pressed = 0.5 * float(np.sum(mass[PRESSED, None] * v0[PRESSED, :2] ** 2))
    assert loss > 0.8 * in_plane_pressed


def _config(rate_per_s, **process):
    # the stiff penalty contact: this 10 ms stroke slams the compacting stack (the
    # platen rings on it and the balance integrates to 0.15 %), which would hide the
    # 0.05 % bound on the damping's booking that this test is about; the plain explicit
    # scheme, whose stiff penalty needs no implicit correction (whose own account on a
    # stiff penalty is approximate, docs/decisions.md)
    return FormConfig.model_validate({
        "mesh": {"element_size_mm": 10.0}, "blank": {"plies": 1},
        "tools": {"fabric_compaction": False},
        "process": {"punch_stroke_mm": 10.0, "frames_mm": [10.0], "punch_time_ms": 10.0,
                    **process},
        "numerics": {"flange_damping_per_s": rate_per_s, "yarn_modulus_factor": 1.0}})


def test_a_rate_too_strong_for_the_time_step_is_refused():
    with pytest.raises(InputError, match="flange damping"):
        hs.build(_config(1e6), load_material("fcim359"))


def test_forming_with_damping_keeps_the_energy_balance():
    # without the shear-gradient energy: this slammed 10 ms stroke's balance moves with
    # any change to the dynamics (0.04 % without it, 0.12 % with the shipped D and
    # 0.04 % with ten times it), which would hide what this test is about
    fabric = dataclasses.replace(load_material("fcim359"), shear_gradient_N_m=0.0)
    su = hs.build(_config(3000.0), fabric)
    solver = su.solver(output_every=200)
    solver.run(progress=False)
    energies = solver.stats.energies
    final = energies[-1]
    loss = solver.state.parts["press"].flange_damping_loss_J
    assert loss > 0.01 * final.input_J, "the damping did work"
    # judged after the clamping phase (before it the energies are ~1e-6 J); an
    # unbooked loss of the damping's size would show as a 1 % error
    late = [e for e in energies if e.time_s > su.motion.clamp_s]
    assert max(e.balance_error_percent for e in late) < 0.05
