"""Forming configuration: defaults are the reference case; bad input is refused."""

from __future__ import annotations

import pytest

from drapesim.config import FormConfig, load_form_config, with_overrides
from drapesim.errors import InputError


def test_defaults_are_the_reference_case():
    cfg = FormConfig()
    assert cfg.tools.punch_diameter_mm == 100.0 and cfg.tools.hole_diameter_mm == 104.0
    assert cfg.process.punch_stroke_mm == 50.0
    assert cfg.process.frames_mm == [10.0, 30.0, 50.0]
    assert cfg.process.friction_tool_fabric == 0.23
    assert cfg.process.friction_fabric_fabric == 0.36
    assert cfg.process.blank_holder_force == [[0.0, 1200.0], [50.0, 600.0]]
    assert cfg.blank.size_mm == 300.0 and cfg.blank.plies == 2
    assert cfg.blank.stitch_angle_deg == 45.0


def test_example_file_matches_defaults():
    from pathlib import Path

    path = Path(__file__).parents[2] / "examples" / "hemisphere.toml"
    cfg, _ = load_form_config(path)
    skip = {"mesh", "material"}
    assert cfg.model_dump(exclude=skip) == FormConfig().model_dump(exclude=skip)
    assert cfg.material.name == "fcim359"  # the default material


@pytest.mark.parametrize("text, field", [
    ("[tools]\npunch_diameter_mm = 110.0\n", "the punch (110 mm)"),
    ("[process]\nframes_mm = [10.0, 60.0]\n", "process"),
    ("[process]\nfrictoin_tool_fabric = 0.2\n", "process.frictoin_tool_fabric"),
    ("[mesh]\nelement_size_mm = -1.0\n", "mesh.element_size_mm"),
    ("[process]\nblank_holder_force = [[10.0, 100.0], [5.0, 50.0]]\n",
     "process.blank_holder_force"),
    ("[blank]\nplies = 0\n", "blank.plies"),
    ("[process]\npunch_ramp_start_level = 0.6\n", "punch_ramp_stop_level must exceed"),
    ("[process]\npunch_ramp_rate_exponent = -0.5\n", "process.punch_ramp_rate_exponent"),
])
def test_bad_configs_name_the_field(tmp_path, text, field):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        load_form_config(path)
    assert field in str(err.value) and str(path) in str(err.value)


def test_unknown_key_suggests(tmp_path):
    path = tmp_path / "typo.toml"
    path.write_text("[process]\nfrictoin_tool_fabric = 0.2\n")
    with pytest.raises(InputError, match="did you mean 'friction_tool_fabric'"):
        load_form_config(path)


def test_overrides_are_validated():
    cfg = with_overrides(FormConfig(), **{"mesh.element_size_mm": 2.0})
    assert cfg.mesh.element_size_mm == 2.0
    with pytest.raises(InputError, match="mesh.element_size_mm"):
        with_overrides(FormConfig(), **{"mesh.element_size_mm": -2.0})
    with pytest.raises(InputError, match="did you mean 'element_size_mm'"):
        with_overrides(FormConfig(), **{"mesh.element_size": 2.0})
    with pytest.raises(InputError, match="did you mean 'process'"):
        with_overrides(FormConfig(), **{"proces.friction_tool_fabric": 0.2})
