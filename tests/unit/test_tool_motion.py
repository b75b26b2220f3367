"""A tool moving in any direction: the energy account closes for a tilted stroke as for
the press axis, and the tool travels where its direction says."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drapesim.config import FormConfig
from drapesim.materials import load_material
from drapesim.scenarios import hemisphere as hs
from drapesim.solver import ExplicitSolver, HeldNodes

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
    solver = ExplicitSolver(su.model, HeldNodes.of(su.model, [], su.motion.duration_s),
                            output_every=200, stages=[su.stage])
    solver.run(progress=False)
    late = [e for e in solver.stats.energies if e.time_s > su.motion.clamp_s]
    return su, late


@pytest.mark.parametrize("tilt_deg", [0.0, TILT_DEG])
def test_a_tilted_punch_keeps_the_energy_account(tilt_deg):
    t = math.radians(tilt_deg)
    su, late = _run([math.sin(t), 0.0, -math.cos(t)])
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
    assert float(np.sum(punch.tool_work)) > 1e-3
    assert max(e.balance_error_percent for e in late) < 0.2


def test_a_checkpoint_naming_the_old_z_force_restores_into_the_force_along_the_tool():
    # checkpoints written before tools moved in any direction call it force_z
    config = FormConfig.model_validate({"mesh": {"element_size_mm": 20.0}})
    su = hs.build(config, load_material("fcim359"))
    rng = np.random.default_rng(0)
    arrays, scalars = su.stage.checkpoint_data()
    old = {k.replace(".force_along", ".force_z"):
           rng.normal(size=v.shape) if v.dtype == float else v.copy()
           for k, v in arrays.items()}
    fresh = hs.build(config, load_material("fcim359"))
    fresh.stage.restore(old, scalars)
    np.testing.assert_array_equal(fresh.stage.punch.force_along, old["punch.force_z"])
    np.testing.assert_array_equal(fresh.stage.upper.normal, old["upper.normal"])
