"""Model / State / Control: the stages keep their changing arrays in the State's parts,
a checkpoint is the State plus the Control, and a resume under another Control is
refused."""

from __future__ import annotations

import json

import numpy as np
import pytest

from drapesim.checkpoint import read_checkpoint
from drapesim.config import FormConfig
from drapesim.control import check_same_control
from drapesim.errors import InputError
from drapesim.materials import load_material
from drapesim.run import Harness
from drapesim.scenarios import hemisphere as hs


def _setup():
    config = FormConfig.model_validate({
        "mesh": {"element_size_mm": 20.0},
        "process": {"punch_stroke_mm": 10.0, "frames_mm": [10.0], "punch_time_ms": 20.0}})
    return hs.build(config, load_material("fcim359"))


def _round_trip(d: dict) -> dict:
    return json.loads(json.dumps(d))


def test_the_stage_keeps_no_state_of_its_own():
    # two solvers of one case, stepped in turn, go exactly as one solver alone: all
    # that changes lives in each solver's State, nothing in the shared stage
    su = _setup()
    alone, a, b = su.solver(), su.solver(), su.solver()
    for _ in range(400):
        alone.step()
    for _ in range(400):
        a.step()
        b.step()
    parts = alone.state.parts
    assert np.count_nonzero(parts["upper"].normal_force) > 0, "clamped"
    assert np.count_nonzero(parts["plyply0"].normal_force) > 0, "the plies press"
    assert parts["punch"].offset_m < 0.0, "the punch moved"
    for other in (a, b):
        assert np.array_equal(other.state.node_x, alone.state.node_x)
        for name, part in alone.state.parts.items():
            arrays, scalars = part.checkpoint_data()
            o_arrays, o_scalars = other.state.parts[name].checkpoint_data()
            assert o_scalars == scalars, name
            assert all(np.array_equal(o_arrays[k], v) for k, v in arrays.items()), name


def test_a_checkpoint_is_the_state_and_the_control(tmp_path):
    su = _setup()
    solver = su.solver()
    for _ in range(300):
        solver.step()
    Harness(tmp_path, "hemisphere", "digest", lambda s: ({}, {})).write(solver, "test")
    arrays, meta = read_checkpoint(tmp_path / "checkpoint.npz")
    assert meta["control"] == _round_trip(su.control.describe())
    parts = meta["solver"]["parts"]
    assert parts["upper"]["offset_m"] == solver.state.parts["upper"].offset_m
    assert parts["press"]["bhf_work_J"] == solver.state.parts["press"].bhf_work_J
    np.testing.assert_array_equal(arrays["state.plyply0.contact_elems"],
                                  solver.state.parts["plyply0"].contact_elems)
    # restored into a fresh solver, it goes on bitwise
    fresh = su.solver()
    hs.restore_state(fresh, arrays, meta)
    for _ in range(200):
        solver.step()
        fresh.step()
    assert np.array_equal(fresh.state.node_x, solver.state.node_x)
    assert (fresh.state.parts["upper"].offset_m == solver.state.parts["upper"].offset_m)


def test_a_resume_under_another_control_is_refused(tmp_path):
    su = _setup()
    recorded = _round_trip(su.control.describe())
    check_same_control(su.control, recorded, tmp_path)  # the same: accepted
    check_same_control(su.control, None, tmp_path)  # a checkpoint without one: accepted
    heavier = _round_trip(recorded)
    heavier["motions"][1]["mass_kg"] *= 2.0
    with pytest.raises(InputError, match="motions"):
        check_same_control(su.control, heavier, tmp_path)
    slower = _round_trip(recorded)
    slower["duration_s"] *= 2.0
    with pytest.raises(InputError, match="duration_s"):
        check_same_control(su.control, slower, tmp_path)
