"""[[plies]]: each ply's orientation, stitch angle and material."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from drapesim.cli import app
from drapesim.config import FormConfig, load_form_config
from drapesim.errors import InputError
from drapesim.materials import fabric_to_toml, load_material, woven_law
from drapesim.scenarios import hemisphere as hs

COARSE = {"mesh": {"element_size_mm": 20.0},
          "process": {"punch_stroke_mm": 5.0, "frames_mm": [5.0], "punch_time_ms": 10.0}}


@pytest.fixture(scope="module")
def woven_file(tmp_path_factory):
    """A woven fabric as thick and as heavy as FCIM359 (so that its compaction law,
    which the plies must share, is the same): another shear law."""
    base = load_material("fcim359")
    woven = dataclasses.replace(base, name="woven-test", shear=woven_law([2.0, 0.0, 30.0]),
                                source_file=None)
    path = tmp_path_factory.mktemp("materials") / "woven.toml"
    path.write_text(fabric_to_toml(woven))
    return path


def _build(extra: dict, fabric=None):
    config = FormConfig.model_validate({**COARSE, **extra})
    return hs.build(config, fabric or load_material("fcim359"))


def test_plies_equal_to_the_blank_keys_give_the_same_model():
    by_blank = _build({"blank": {"plies": 2, "orientation_deg": [0.0, 30.0],
                                 "stitch_angle_deg": 40.0}})
    by_plies = _build({"blank": {"stitch_angle_deg": 40.0},
                       "plies": [{"orientation_deg": 0.0}, {"orientation_deg": 30.0}]})
    a, b = by_blank.model, by_plies.model
    assert b.ply_count == 2 and b.ply_fabrics == ()
    assert np.array_equal(a.elem_G, b.elem_G) and np.array_equal(a.node_X, b.node_X)
    assert a.time_step_s == b.time_step_s


def test_each_ply_takes_its_own_stitch_angle():
    su = _build({"plies": [{"stitch_angle_deg": 45.0}, {"stitch_angle_deg": 30.0}]})
    m = su.model
    (a0, a1), (b0, b1) = su.ply_element_ranges
    for (e0, _), angle in (((a0, a1), 45.0), ((b0, b1), 30.0)):
        g1, g2 = m.elem_G[e0]
        # the stitch bisects G1 and G2: they are 2·angle apart
        assert np.degrees(np.arccos(g1 @ g2)) == pytest.approx(2.0 * angle, abs=1e-9)


def test_each_ply_takes_its_own_material(woven_file):
    mixed = _build({"plies": [{}, {"material": str(woven_file)}]})
    all_ncf = _build({})
    all_woven = _build({}, load_material(woven_file))
    (a0, a1), (b0, b1) = mixed.ply_element_ranges
    assert mixed.ply_fabrics[0] is not mixed.ply_fabrics[1]
    assert mixed.ply_fabrics[1].name == "woven-test"
    assert len(mixed.model.law_slices()) == 2 and len(all_ncf.model.law_slices()) == 1
    # the membrane forces at the same sheared positions: each ply's those of its law
    rng = np.random.default_rng(3)
    shift = rng.uniform(-2e-3, 2e-3, mixed.model.node_X.shape)
    forces = []
    for su in (mixed, all_ncf, all_woven):
        solver = su.solver(time_step_s=1e-6)
        solver.state.node_x[:] = su.model.node_X + shift
        solver.internal_forces()
        forces.append(solver.state.corner_force.copy())
    f_mixed, f_ncf, f_woven = forces
    assert np.abs(f_mixed).max() > 0.0
    np.testing.assert_array_equal(f_mixed[a0:a1], f_ncf[a0:a1])
    np.testing.assert_array_equal(f_mixed[b0:b1], f_woven[b0:b1])
    assert not np.array_equal(f_ncf[b0:b1], f_woven[b0:b1]), "the laws differ"


def test_each_ply_weighs_as_its_material(tmp_path):
    # (with the stiff penalty the compaction law is not used: a lighter ply is allowed)
    base = load_material("fcim359")
    light = dataclasses.replace(base, name="light",
                                areal_density_kg_per_m2=0.8 * base.areal_density_kg_per_m2,
                                source_file=None)
    path = tmp_path / "light.toml"
    path.write_text(fabric_to_toml(light))
    plain = {"tools": {"fabric_compaction": False}, "numerics": {"yarn_modulus_factor": 1.0}}
    mixed = _build({**plain, "plies": [{}, {"material": str(path)}]})
    (n0, n1), (p0, p1) = mixed.ply_node_ranges
    heavy_mass = _build(plain).model.node_mass
    light_mass = _build(plain, load_material(path)).model.node_mass
    np.testing.assert_array_equal(mixed.model.node_mass[n0:n1], heavy_mass[n0:n1])
    np.testing.assert_array_equal(mixed.model.node_mass[p0:p1], light_mass[p0:p1])
    assert light_mass.sum() == pytest.approx(0.8 * heavy_mass.sum(), rel=1e-12)
    # the step is the lighter ply's (a faster tension wave)
    assert mixed.model.time_step_s == _build(plain, load_material(path)).model.time_step_s
    with pytest.raises(InputError, match="compaction law"):
        _build({"plies": [{}, {"material": str(path)}]})  # pressed through the law


def test_a_ply_material_of_another_thickness_is_refused(tmp_path):
    base = load_material("fcim359")
    thick = dataclasses.replace(base, name="thick", thickness_m=2.0 * base.thickness_m,
                                source_file=None)
    path = tmp_path / "thick.toml"
    path.write_text(fabric_to_toml(thick))
    with pytest.raises(InputError, match="share the thickness") as info:
        _build({"plies": [{}, {"material": str(path)}]})
    assert info.value.field == "plies[1].material"


def test_plies_conflicting_with_the_blank_are_refused():
    with pytest.raises(ValueError, match="blank.plies = 3"):
        FormConfig.model_validate({"blank": {"plies": 3}, "plies": [{}, {}]})
    with pytest.raises(ValueError, match="not both"):
        FormConfig.model_validate({"blank": {"orientation_deg": [0.0, 90.0]},
                                   "plies": [{}, {}]})


def test_a_run_keeps_each_ply_material_and_resumes_on_it(tmp_path, woven_file):
    from drapesim.forming.inputs import expected_inputs_digest, inputs_digest

    config_file = tmp_path / "case" / "layup.toml"
    config_file.parent.mkdir()
    (config_file.parent / "woven.toml").write_text(woven_file.read_text())
    config_file.write_text(
        "[mesh]\nelement_size_mm = 20.0\n"
        "[process]\npunch_stroke_mm = 5.0\nframes_mm = [5.0]\npunch_time_ms = 10.0\n"
        "[[plies]]\norientation_deg = 0.0\n"
        "[[plies]]\norientation_deg = 90.0\nmaterial = \"woven.toml\"\n")
    out = tmp_path / "run"
    r = CliRunner().invoke(app, ["form", str(config_file), "--out", str(out),
                                 "--no-progress"])
    assert r.exit_code == 0, r.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["plies"] == 2 and summary["ply_materials"][1] == "woven-test"
    assert (out / "material_ply2.toml").is_file()
    # the run folder reruns the case on its own copy (what a resume rebuilds from)
    config, _ = load_form_config(out / "config.toml")
    assert config.layup()[1].material == str((out / "material_ply2.toml").resolve())
    assert inputs_digest(out) == expected_inputs_digest(config, load_material("fcim359"))
    # an edited ply material is a changed input
    before = inputs_digest(out)
    path = out / "material_ply2.toml"
    path.write_text(path.read_text().replace("woven-test", "woven-edited"))
    assert inputs_digest(out) != before


def test_a_sweep_or_override_sets_a_ply_by_its_index():
    from drapesim.config import with_overrides

    config = FormConfig.model_validate({"plies": [{}, {"orientation_deg": 90.0}]})
    turned = with_overrides(config, **{"plies.1.orientation_deg": 45.0})
    assert [p.orientation_deg for p in turned.layup()] == [0.0, 45.0]
    for key in ("plies.orientation_deg", "plies.2.orientation_deg", "tool.0.shape"):
        with pytest.raises(InputError) as info:
            with_overrides(config, **{key: 1.0})
        assert info.value.field == key
