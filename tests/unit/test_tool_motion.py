"""A tool moving in any direction: the energy account closes for a tilted stroke as for
the press axis, and the tool travels where its direction says."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drapesim.config import FormConfig
from drapesim.materials import load_material
from drapesim.scenarios import hemisphere as hs

TILT_DEG = 15.0


def _config(stroke_direction):
    # one ply, the stiff penalty and the plain explicit scheme (whose account on it is
    # exact to the step's rounding, as in tests/unit/test_flange_damping.py), an 80 mm
    # hemisphere that keeps clear of the 104 mm hole while it moves sideways
    return FormConfig.model_validate({
        "mesh": {"element_size_mm": 10.0}, "blank": {"plies": 1},
        "tools": {"fabric_compaction": False},
        "process": {"punch_stroke_mm": 10.0, "frames_mm": [10.0], "punch_time_ms": 10.0},
        "numerics": {"yarn_modulus_factor": 1.0},
        "tool": [{"role": "punch", "shape": "hemisphere", "diameter_mm": 80.0,
                  "stroke_direction": stroke_direction}]})


def _run(stroke_direction):
    su = hs.build(_config(stroke_direction), load_material("fcim359"))
    solver = su.solver(output_every=200)
    solver.run(progress=False)
    late = [e for e in solver.stats.energies if e.time_s > su.motion.clamp_s]
    return su, solver, late


@pytest.mark.parametrize("tilt_deg", [0.0, TILT_DEG])
def test_a_tilted_punch_keeps_the_energy_account(tilt_deg):
    t = math.radians(tilt_deg)
    su, solver, late = _run([math.sin(t), 0.0, -math.cos(t)])
    punch = su.stage.punch
    # the punch went down the tilted stroke: its apex 10 mm along the direction
    start = punch.tool.anchor_m(0.0)
    end = punch.tool.anchor_m(-su.motion.offset_m(su.motion.duration_s))
    np.testing.assert_allclose(end - start, 0.01 * np.array([math.sin(t), 0.0, -math.cos(t)]),
                               atol=1e-12)
    # it did work on the fabric, and every joule of it is booked: the tool's work is
    # F·v along its direction, friction works against the fabric's velocity relative
    # to the moving surface. Measured: 0.11 % (vertical, in the first steps of the
    # stroke) and 0.027 % (tilted); kernels told only the stroke's z part (a z-only
    # tool moved sideways) leave 1.9 % unbooked
    assert float(np.sum(solver.state.parts["punch"].tool_work)) > 1e-3
    assert max(e.balance_error_percent for e in late) < 0.2


def test_a_checkpoint_of_the_layout_before_the_state_held_the_contacts_restores():
    # checkpoints written before the State held the stage's parts kept them as
    # "stage.<contact>.<array>" with the platen's numbers in meta "stage", and before
    # tools moved in any direction called the force along the tool force_z
    config = FormConfig.model_validate({"mesh": {"element_size_mm": 20.0}})
    su = hs.build(config, load_material("fcim359"))
    solver = su.solver()
    rng = np.random.default_rng(0)
    arrays, scalars = solver.checkpoint_data()
    old = {}
    for k, v in arrays.items():
        value = rng.normal(size=v.shape) if v.dtype == float else v.copy()
        if k.count(".") == 2:  # a part's array: state.<part>.<name>
            k = "stage." + k[len("state."):].replace(".force_along", ".force_z")
        old[k] = value
    stage_scalars = {"platen_z_m": -1.5e-4, "platen_v_m_per_s": 2e-3, "bhf_work_J": 0.25,
                     "_reaction_N": 1100.0, "plyply0.steps_since": 17,
                     "plyply1.steps_since": 17}
    meta = {"solver": {k: v for k, v in scalars.items() if k != "parts"},
            "stage": stage_scalars}
    fresh = hs.build(config, load_material("fcim359"))
    restored = fresh.solver()
    hs.restore_state(restored, old, meta)
    parts = restored.state.parts
    np.testing.assert_array_equal(parts["punch"].force_along, old["stage.punch.force_z"])
    np.testing.assert_array_equal(parts["upper"].normal, old["stage.upper.normal"])
    np.testing.assert_array_equal(parts["plyply1"].contact_weights,
                                  old["stage.plyply1.contact_weights"])
    assert (parts["upper"].offset_m, parts["upper"].velocity_m_per_s) == (-1.5e-4, 2e-3)
    assert (parts["press"].bhf_work_J, parts["press"].reaction_N) == (0.25, 1100.0)
    assert parts["press"].flange_damping_loss_J == 0.0  # (absent then: none)
    # (absent then: the geometry is updated at the next step)
    assert parts["plyply0"].steps_since == 17
    assert parts["plyply0"].since_geometry == su.stage.ply_pairs[0].geometry_every


@pytest.mark.parametrize("tilt_deg", [0.0, TILT_DEG])
def test_a_blank_holder_pressing_along_a_tilted_direction_keeps_the_energy_account(tilt_deg):
    t = math.radians(tilt_deg)
    press = [0.0, math.sin(t), -math.cos(t)]
    data = _config([0.0, 0.0, -1.0]).model_dump()
    data["tool"].append({"role": "blank_holder", "shape": "holed_platen",
                         "hole_diameter_mm": 104.0, "edge_radius_mm": 5.0,
                         "press_direction": press})
    su = hs.build(FormConfig.model_validate(data), load_material("fcim359"))
    solver = su.solver(output_every=200)
    solver.run(progress=False)
    upper = solver.state.parts["upper"]
    # the holder sank onto the stack along its press direction, pressed by the force
    tool = su.stage.upper.tool
    moved = tool.anchor_m(upper.offset_m) - tool.anchor_m(0.0)
    assert upper.offset_m < -1e-8  # (0.35 µm into the stiff penalty)
    np.testing.assert_allclose(moved / np.linalg.norm(moved), press, atol=1e-12)
    assert su.control.blank_holder.press_direction == pytest.approx(tuple(press), abs=1e-15)
    # its work is the force times its travel along the press direction, and every joule
    # of it is booked
    assert solver.state.parts["press"].bhf_work_J > 0.0
    late = [e for e in solver.stats.energies if e.time_s > su.motion.clamp_s]
    assert max(e.balance_error_percent for e in late) < 0.2
