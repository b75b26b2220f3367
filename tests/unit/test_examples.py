"""Every shipped example configuration reads and builds (coarsened to 20 mm elements),
and the layup example brings its plies and outline through."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drapesim.config import load_form_config, with_overrides
from drapesim.materials import load_material
from drapesim.scenarios import hemisphere as hs

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.mark.parametrize("name", sorted(p.name for p in EXAMPLES.glob("*.toml")))
def test_an_example_builds(name):
    config, _ = load_form_config(EXAMPLES / name)
    coarse = with_overrides(config, **{"mesh.element_size_mm": 20.0})
    su = hs.build(coarse, load_material(config.material.name or "fcim359"))
    assert su.model.element_count > 0
    assert len(su.ply_element_ranges) == coarse.blank.plies


def test_the_layup_example_turns_its_second_ply_and_cuts_its_corners():
    config, _ = load_form_config(EXAMPLES / "layup_outline.toml")
    su = hs.build(with_overrides(config, **{"mesh.element_size_mm": 20.0}),
                  load_material("fcim359"))
    m = su.model
    (a0, _), (b0, _) = su.ply_element_ranges
    # ply 2's yarns are ply 1's turned by 90° (its stitch along the other diagonal)
    np.testing.assert_allclose(m.elem_G[b0, 0], m.elem_G[a0, 1], atol=1e-12)
    # no element near the cut corners (|x| + |y| > 250 mm lies outside the octagon)
    centres = m.node_X[m.elem_nodes].mean(axis=1)[:, :2] * 1e3
    assert (np.abs(centres).sum(axis=1) < 250.0 + 1e-9).all()
    assert su.config.layup()[1].material == "fcim359"
