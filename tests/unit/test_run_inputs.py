"""The run's config.toml reruns the same case under later defaults; older ones resume
with the values of their time (drapesim.forming.inputs.resolved_config, LEGACY_DEFAULTS)."""

from __future__ import annotations

import math
import tomllib

import pytest

from drapesim.config import FormConfig
from drapesim.forming import inputs as hs
from drapesim.forming.motion import default_punch_time_s
from drapesim.forming.setup import yarn_modulus_factor
from drapesim.materials import load_material


def _config(**process):
    return FormConfig.model_validate(
        {"process": {"punch_stroke_mm": 32.0, "frames_mm": [30.0], **process}})


def test_the_rendered_config_names_the_computed_punch_time():
    text, _ = hs.render_run_inputs(_config(), load_material("fcim359"))
    written = tomllib.loads(text)["process"]["punch_time_ms"]
    assert written == pytest.approx(default_punch_time_s(_config()) * 1e3, rel=1e-12)
    # an explicit one is kept
    text, _ = hs.render_run_inputs(_config(punch_time_ms=77.0), load_material("fcim359"))
    assert tomllib.loads(text)["process"]["punch_time_ms"] == 77.0


def test_a_config_written_before_the_keys_existed_resumes_with_the_old_values(tmp_path):
    cfg = FormConfig.model_validate({"process": {"punch_stroke_mm": 32.0, "frames_mm": [30.0]},
                                     "numerics": {"flange_damping_per_s": 500.0}})
    text, _ = hs.render_run_inputs(cfg, load_material("fcim359"))
    old = "\n".join(line for line in text.splitlines()
                    if not line.startswith(("punch_time_ms", "flange_damping_per_s",
                                            "fabric_compaction", "contact_geometry_every",
                                            "yarn_modulus_factor",
                                            "implicit_contact_sweeps",
                                            "plyply_contact_implicit")))
    path = tmp_path / "config.toml"
    path.write_text(old, encoding="utf-8")
    legacy = hs.with_legacy_defaults(FormConfig.model_validate(tomllib.loads(old)), path)
    assert legacy.process.punch_time_ms == pytest.approx(140.0 * math.sqrt(32.0 / 50.0))
    assert legacy.numerics.flange_damping_per_s == 0.0
    assert legacy.tools.fabric_compaction is False
    assert legacy.numerics.contact_geometry_every == 1
    assert legacy.numerics.yarn_modulus_factor == 1.0  # the plain scheme of its time
    assert yarn_modulus_factor(legacy, load_material("fcim359")) == 1.0
    assert legacy.numerics.plyply_contact_implicit is True  # the default before 2026-12-25
    # a file that names them keeps its values
    path.write_text(text, encoding="utf-8")
    current = hs.with_legacy_defaults(FormConfig.model_validate(tomllib.loads(text)), path)
    assert current.numerics.flange_damping_per_s == 500.0
    assert current.tools.fabric_compaction is True
    assert current.numerics.contact_geometry_every == 10
    assert current.numerics.yarn_modulus_factor == 0.1
    assert current.numerics.plyply_contact_implicit is False
    assert tomllib.loads(text)["numerics"]["implicit_contact_sweeps"] == 1
    assert current.process.punch_time_ms == pytest.approx(
        default_punch_time_s(cfg) * 1e3)
