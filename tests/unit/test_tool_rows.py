"""Each tool looks at the outer ply on its side of the stack only (ToolContact.nodes)."""

from __future__ import annotations

import numpy as np

from drapesim.config import FormConfig
from drapesim.materials import load_material
from drapesim.scenarios import hemisphere as hs

SHORT = {"process": {"punch_stroke_mm": 5.0, "frames_mm": [5.0], "punch_time_ms": 10.0}}


def _run(all_nodes: bool):
    config = FormConfig.model_validate({"mesh": {"element_size_mm": 20.0}, **SHORT})
    su = hs.build(config, load_material("fcim359"))
    if all_nodes:
        for _, contact in su.stage.tool_contacts():
            contact._rows = slice(0, su.model.node_count)
    solver = su.solver(output_every=10**9)
    for _ in range(solver.step_count):
        solver.step()
    return su, solver.state


def test_the_tools_take_the_outer_plies_and_give_the_step_of_all_nodes():
    su, state = _run(False)
    (n0, n1), (m0, m1) = su.ply_node_ranges
    stage = su.stage
    assert stage.punch._rows == slice(n0, n1) == stage.upper._rows
    assert stage.lower._rows == slice(m0, m1)
    # ply 2 never touches the punch or the blank holder, ply 1 never the die: their
    # rows stay zero, and the run is the one whose tools look at every node, bitwise
    parts = state.parts
    assert parts["punch"].normal_force[n0:n1].max() > 0.0  # the punch pressed ply 1
    assert parts["lower"].normal_force[m0:m1].max() > 0.0
    assert not parts["punch"].normal_force[m0:m1].any()
    assert not parts["lower"].normal_force[n0:n1].any()
    _, everywhere = _run(True)
    assert np.array_equal(state.node_x, everywhere.node_x)
    assert np.array_equal(state.node_v, everywhere.node_v)
    for name in ("punch", "lower", "upper"):
        assert np.array_equal(parts[name].force_along, everywhere.parts[name].force_along)
        assert parts[name].offset_m == everywhere.parts[name].offset_m
