"""`drapesim form` end to end on a tiny case: files, names and summary keys."""

from __future__ import annotations

import json

import meshio
import numpy as np
import pytest
from typer.testing import CliRunner

from drapesim.cli import app
from drapesim.forming.recorder import HISTORY_COLUMNS


def test_form_writes_the_promised_outputs(tmp_path, two_frame_forming_config):
    cfg = two_frame_forming_config
    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["form", str(cfg), "--out", str(out), "--no-progress"])
    assert result.exit_code == 0, result.output
    for name in ("ply1_5mm.vtu", "ply2_5mm.vtu", "ply1_10mm.vtu", "ply2_10mm.vtu",
                 "results.pvd", "forces.png", "energies.png", "shear_ply1_10mm.png",
                 "summary.json"):
        assert (out / name).is_file(), name
    s = json.loads((out / "summary.json").read_text())
    for key in ("element_size_mm", "elements", "steps", "wall_s", "ns_per_element_cycle",
                "added_mass_percent"):
        assert key in s
    assert set(s["energy"]) >= {"kinetic_to_internal_max_percent",
                                "hourglass_to_internal_max_percent", "balance_error_percent"}
    assert [f["punch_mm"] for f in s["frames"]] == [5.0, 10.0]
    # mid-stroke the punch pushes (at the end of this very fast stroke the fabric may
    # momentarily lift off the decelerating punch)
    assert s["frames"][0]["punch_force_N"] > 0
    frame = s["frames"][-1]
    assert len(frame["plies"]) == 2
    ply = frame["plies"][0]
    assert set(ply["shear_deg"]) == {"max_positive", "max_negative", "p5", "p25", "median",
                                     "p75", "p95"}
    assert ply["shear_deg"]["max_negative"] <= 0 <= ply["shear_deg"]["max_positive"]
    # the whole ply holds the part inside the hole: its extremes are at least as far out
    inside = ply["shear_deg_in_hole"]
    assert set(inside) == set(ply["shear_deg"])
    assert ply["shear_deg"]["max_positive"] >= inside["max_positive"]
    assert ply["shear_deg"]["max_negative"] <= inside["max_negative"]
    corners = ply["shear_deg_at_corners"]
    assert corners["min"] <= corners["mean"] <= corners["max"]
    assert ply["shear_deg"]["max_negative"] <= ply["shear_deg_at_pole"] <= ply[
        "shear_deg"]["max_positive"]
    assert set(ply["defects_by_quadrant"]) == {"along_stitch", "across_stitch"}
    assert "whole ply" in result.output and "inside the hole" in result.output
    assert len(ply["fibre_strain_min"]) == 2 and "stitch_damaged_area_mm2" in ply
    mesh = meshio.read(out / "ply1_10mm.vtu")
    assert "shear_deg" in mesh.cell_data and "contact_pressure_kPa" in mesh.point_data
    assert "ply1_10mm.vtu" in (out / "results.pvd").read_text()
    # the resolved configuration is kept with the results and reruns the same case
    from drapesim.config import load_form_config
    from drapesim.forming.inputs import resolved_config
    from drapesim.materials import load_material

    again, _ = load_form_config(out / "config.toml")
    original, _ = load_form_config(cfg)
    # the computed defaults written out: the yarn stiffness scaling with its sweeps
    assert again == resolved_config(original, load_material("fcim359"))
    assert again.numerics.yarn_modulus_factor == 0.1
    assert again.numerics.implicit_contact_sweeps == 1
    assert (out / "material.toml").is_file()
    # GSA grid per ply and frame (spec §8): 961 points of the 10 mm grid
    grid_lines = (out / "grid_ply2_10mm.csv").read_text().splitlines()
    assert grid_lines[0] == "row,col,x_mm,y_mm,z_mm,shear_deg" and len(grid_lines) == 962
    assert (out / "grid_ply1_5mm.csv").is_file()
    # defects (spec §7): face maps and areas that agree with the VTU's face fields
    assert (out / "defects_ply1_10mm.png").is_file()
    areas = ply["defects"]
    assert set(areas) == {"macro_area_mm2", "meso_area_mm2"}
    # the quadrants split the ply: their areas add up to the whole ply's
    halves = ply["defects_by_quadrant"].values()
    assert sum(h["macro_area_mm2"] for h in halves) == pytest.approx(areas["macro_area_mm2"])
    for face in ("convex", "concave"):
        assert sum(h["meso_area_mm2"][face] for h in halves) == pytest.approx(
            areas["meso_area_mm2"][face])
    assert set(areas["meso_area_mm2"]) == {"convex", "concave"}
    element_mm2 = 20.0 * 20.0  # reference area of one element
    for face in ("convex", "concave"):
        codes = mesh.cell_data[f"defect_{face}"][0]
        assert areas["meso_area_mm2"][face] == pytest.approx(element_mm2 * (codes == 1).sum())
        assert areas["macro_area_mm2"] == pytest.approx(element_mm2 * (codes == 2).sum())
        w = mesh.cell_data[f"wrinkling_strain_{face}"][0]
        assert (w <= 0).all()
    # histories: one row per output step; the summary's energy figures are their maxima
    # after the first 10 % of the stroke, and the punch reaches the stroke
    lines = (out / "history.csv").read_text().splitlines()
    assert tuple(lines[0].split(",")) == HISTORY_COLUMNS
    table = np.array([[float(v) if v else np.nan for v in line.split(",")]
                      for line in lines[1:]])
    col = {name: table[:, k] for k, name in enumerate(HISTORY_COLUMNS)}
    assert np.all(np.diff(col["time_s"]) > 0)
    assert col["punch_mm"][-1] == pytest.approx(10.0, abs=1e-3)
    after = col["punch_mm"] >= 1.0
    assert np.nanmax(col["kinetic_to_internal_percent"][after]) == pytest.approx(
        s["energy"]["kinetic_to_internal_max_percent"], rel=1e-5)
    assert col["balance_error_percent"][after].max() == pytest.approx(
        s["energy"]["balance_error_percent"], rel=1e-5, abs=1e-9)
    assert col["input_J"][-1] == pytest.approx(s["energy"]["input_J"], rel=1e-5)
    # the peak punch force and where it occurs, from the same histories (issue 21)
    k = int(np.argmax(col["punch_force_N"]))
    assert s["peak_punch_force_N"] == pytest.approx(col["punch_force_N"][k], rel=1e-5)
    assert s["peak_punch_force_at_mm"] == pytest.approx(col["punch_mm"][k], rel=1e-5)
    assert s["peak_punch_force_N"] >= max(f["punch_force_N"] for f in s["frames"])
    # the run's own limits are kept, and each exceeded one is warned about
    assert s["limits"]["kinetic_to_internal_percent"] == 5.0
    assert s["limits"]["balance_error_stop_percent"] == 10.0
    exceeded = s["energy"]["hourglass_to_internal_max_percent"] > 5.0
    assert any("hourglass" in w for w in s["warnings"]) == exceeded
    assert ("warning: hourglass" in result.stderr) == exceeded
    assert s["energy"]["ratios_from_punch_mm"] >= 1.0


def test_form_refuses_a_punch_that_does_not_fit(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[tools]\npunch_diameter_mm = 103.5\n")
    result = CliRunner().invoke(app, ["form", str(cfg), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert "does not fit" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_form_refuses_a_yarn_modulus_factor_below_the_compression_ratio(tmp_path):
    # f·E·t below κ·E·t would make the yarns stiffer in compression than in tension
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[numerics]\nyarn_modulus_factor = 0.0005\n")
    result = CliRunner().invoke(app, ["form", str(cfg), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert "numerics.yarn_modulus_factor" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_form_refuses_the_yarn_stiffness_scaling_with_the_stiff_penalty(tmp_path):
    """The scaled scheme runs with the compaction law only; with the stiff penalty the
    default is the plain scheme and a factor below 1 is refused in one line."""
    cfg = tmp_path / "penalty.toml"
    cfg.write_text("[tools]\nfabric_compaction = false\n[numerics]\n"
                   "yarn_modulus_factor = 0.1\n")
    result = CliRunner().invoke(app, ["form", str(cfg), "--out", str(tmp_path / "run"),
                                      "--no-progress"])
    assert result.exit_code == 2
    assert "numerics.yarn_modulus_factor" in result.stderr
    assert "compaction" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "run").exists()
    from drapesim.config import FormConfig
    from drapesim.forming.setup import yarn_modulus_factor
    from drapesim.materials import load_material

    penalty = FormConfig.model_validate({"tools": {"fabric_compaction": False}})
    assert yarn_modulus_factor(penalty, load_material("fcim359")) == 1.0
    assert yarn_modulus_factor(FormConfig(), load_material("fcim359")) == 0.1


def test_a_punch_read_from_stl_runs_like_the_analytic_one_and_travels_with_the_run(
        tmp_path, tiny_forming_config):
    import shutil
    import tomllib
    from pathlib import Path

    from drapesim.forming.inputs import inputs_digest

    stl = Path(__file__).resolve().parents[2] / "examples" / "hemisphere_punch.stl"
    folder = tmp_path / "case"
    folder.mkdir()
    shutil.copyfile(stl, folder / "punch.stl")
    cfg = folder / "stl.toml"
    cfg.write_text(tiny_forming_config.read_text()
                   + '\n[[tool]]\nrole = "punch"\nshape = "stl"\nfile = "punch.stl"\n')
    runs = {}
    for name, path in (("stl", cfg), ("analytic", tiny_forming_config)):
        out = tmp_path / name
        result = CliRunner().invoke(app, ["form", str(path), "--out", str(out),
                                          "--no-progress"])
        assert result.exit_code == 0, result.output
        runs[name] = json.loads((out / "summary.json").read_text())
    out = tmp_path / "stl"
    assert runs["analytic"]["punch"] == "hemisphere of 100 mm"
    assert runs["stl"]["punch"] == "surface of 10,496 triangles (punch.stl)"
    # the run keeps its own copy of the surface and its config names that copy
    assert (out / "tool_punch.stl").read_bytes() == stl.read_bytes()
    written = tomllib.loads((out / "config.toml").read_text())
    assert written["tool"][0]["file"] == "tool_punch.stl"
    assert "tool" not in tomllib.loads((tmp_path / "analytic" / "config.toml").read_text())
    # within the facets' 25 µm the same forming: shear statistics within 0.2°, force 2 %
    a, b = runs["stl"]["frames"][-1], runs["analytic"]["frames"][-1]
    for pa, pb in zip(a["plies"], b["plies"], strict=True):
        for key, value in pb["shear_deg"].items():
            assert abs(pa["shear_deg"][key] - value) < 0.2, key
    assert a["punch_force_N"] == pytest.approx(b["punch_force_N"], rel=0.02)
    # the inputs' digest (what --resume checks) covers the surface file
    before = inputs_digest(out)
    with (out / "tool_punch.stl").open("ab") as f:
        f.write(b"\0")
    assert inputs_digest(out) != before


def test_the_die_and_blank_holder_given_as_tools_are_those_of_the_tools_section(
        tmp_path, tiny_forming_config):
    platen = 'shape = "holed_platen"\nhole_diameter_mm = 104.0\nedge_radius_mm = 5.0\n'
    cfg = tmp_path / "platens.toml"
    cfg.write_text(tiny_forming_config.read_text() + '\n[[tool]]\nrole = "die"\n' + platen
                   + '[[tool]]\nrole = "blank_holder"\n' + platen)
    runs = {}
    for name, path in (("tools", cfg), ("section", tiny_forming_config)):
        out = tmp_path / name
        result = CliRunner().invoke(app, ["form", str(path), "--out", str(out),
                                          "--no-progress"])
        assert result.exit_code == 0, result.output
        s = json.loads((out / "summary.json").read_text())
        runs[name] = {k: v for k, v in s.items() if k not in ("wall_s", "ns_per_element_cycle")}
    # the same tools: the same run, to the last digit
    assert runs["tools"] == runs["section"]
    assert (tmp_path / "tools" / "history.csv").read_bytes() == \
        (tmp_path / "section" / "history.csv").read_bytes()
