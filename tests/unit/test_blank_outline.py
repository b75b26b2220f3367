"""A blank of any polygonal outline ([blank] outline_mm)."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.path import Path

from drapesim.config import FormConfig, distance_to_outline_mm, polygon_area_mm2
from drapesim.forming.recorder import convex_corners_mm
from drapesim.forming.setup import element_count
from drapesim.materials import load_material
from drapesim.scenarios import hemisphere as hs

SHORT = {"process": {"punch_stroke_mm": 5.0, "frames_mm": [5.0], "punch_time_ms": 10.0}}
HOUSE = [[-150.0, -100.0], [150.0, -100.0], [150.0, 100.0], [0.0, 150.0], [-150.0, 100.0]]
"""A pentagon (a rectangle with a gable), counter-clockwise."""


def _build(blank: dict, element_size_mm: float = 10.0, plies: int = 1):
    config = FormConfig.model_validate({"mesh": {"element_size_mm": element_size_mm},
                                        "blank": {"plies": plies, **blank}, **SHORT})
    return config, hs.build(config, load_material("fcim359"))


def test_the_square_as_an_outline_is_the_square_blank():
    _, square = _build({})
    _, outlined = _build({"outline_mm": [[-150.0, -150.0], [150.0, -150.0],
                                         [150.0, 150.0], [-150.0, 150.0]]})
    a, b = square.model, outlined.model
    assert np.array_equal(a.node_X, b.node_X) and np.array_equal(a.elem_nodes, b.elem_nodes)
    assert np.array_equal(a.elem_G, b.elem_G)


@pytest.mark.parametrize("corners", [HOUSE, HOUSE[::-1]])
def test_a_polygon_keeps_the_elements_inside_it(corners):
    config, su = _build({"outline_mm": corners}, element_size_mm=5.0, plies=2)
    m = su.model
    centres = m.node_X[m.elem_nodes].mean(axis=1)[:, :2] * 1e3
    inside = Path(np.array(corners)).contains_points(centres)
    on_edge = [distance_to_outline_mm(corners, x, y) < 1e-6 for x, y in centres[~inside]]
    assert all(on_edge), "every element's centre inside (or on the edge, by rounding)"
    assert element_count(config) == m.element_count
    # the staircase edge: the meshed area within half an element of the perimeter
    area = abs(polygon_area_mm2(corners))
    perimeter = sum(np.hypot(*np.subtract(corners[i], corners[i - 1]))
                    for i in range(len(corners)))
    meshed = float(np.sum(m.elem_area0[:m.element_count // 2])) * 1e6
    assert abs(meshed - area) < 0.5 * 5.0 * perimeter
    assert abs(meshed - area) / area < 0.003  # (0.074 % measured)


def test_the_flange_corners_are_the_outlines_convex_ones():
    ell = [(-150.0, -150.0), (150.0, -150.0), (150.0, 0.0), (0.0, 150.0), (-150.0, 150.0)]
    assert convex_corners_mm(ell) == ell  # all convex
    notch = [(-150.0, -150.0), (150.0, -150.0), (150.0, 150.0), (100.0, 150.0),
             (100.0, 100.0), (-150.0, 100.0)]
    assert (100.0, 100.0) not in convex_corners_mm(notch)  # the reflex corner
    assert len(convex_corners_mm(notch)) == 5


def test_a_forming_run_on_a_polygon_reports_its_corners(tmp_path):
    config, su = _build({"outline_mm": HOUSE}, element_size_mm=20.0)
    summary = hs.run(config, load_material("fcim359"), tmp_path / "run", progress=False)
    ply = summary["frames"][0]["plies"][0]
    corners = ply["shear_deg_at_corners"]
    assert all(np.isfinite(corners[k]) for k in ("mean", "min", "max"))
    assert corners["min"] <= corners["mean"] <= corners["max"]
    assert summary["energy"]["balance_error_percent"] < 1.0
    assert (tmp_path / "run" / "shear_ply1_5mm.png").is_file()


@pytest.mark.parametrize("outline, message", [
    ([[0.0, 0.0], [100.0, 0.0]], "three or more corners"),
    ([[-150.0, -150.0], [150.0, 150.0], [150.0, -150.0], [-150.0, 150.0]], "crosses itself"),
    ([[100.0, 100.0], [200.0, 100.0], [200.0, 200.0]], "cover the blank-holder hole"),
    ([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]], "cover the blank-holder"),
])
def test_a_bad_outline_is_refused(outline, message):
    with pytest.raises(ValueError, match=message):
        FormConfig.model_validate({"blank": {"outline_mm": outline}})
