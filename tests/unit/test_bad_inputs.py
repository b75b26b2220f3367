"""Every kind of user mistake meets one line naming the file and field, and exit code 2.

One table: forming configs, materials, manifests and raw CSV files, measured grids, CLI
options, resume folders. Each case writes its files into a fresh folder and gives the
command line; the test checks the exit code, that stderr is a single line holding the
expected words (file, field, what was expected), that no traceback is printed and that
no output folder was created.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from drapesim.cli import app

from ..conftest import TINY_FORMING_TOML

GOOD_CONFIG = TINY_FORMING_TOML

GOOD_MATERIAL = """
name = "mine"
areal_density_g_per_m2 = 330.0
thickness_mm = 0.4
[tension]
young_modulus_GPa = 240.0
compression_ratio = 0.01
[shear]
law = "woven"
odd_coefficients_N_per_m = [100.0, 0.0, 300.0]
"""

GOOD_MANIFEST = """
[frame]
frame_length_mm = 145.0
fabric_length_mm = 110.0
[[test]]
file = "t1.csv"
direction = "positive"
stitched = true
"""

GOOD_RAW = "displacement_mm,force_N\n" + "".join(f"{0.5 * i:.1f},{0.2 * i:.2f}\n"
                                                  for i in range(40))

GOOD_GRID = "row,col,x_mm,y_mm,z_mm\n" + "".join(
    f"{r},{c},{10.0 * c:.1f},{10.0 * r:.1f},0.0\n" for r in range(5) for c in range(5))


def _config(tmp: Path, text: str) -> list[str]:
    (tmp / "c.toml").write_text(text)
    return ["form", str(tmp / "c.toml"), "--out", str(tmp / "out"), "--no-progress"]


def _stl_config(edit):
    """The tiny config with the shipped STL punch, its vertices and triangles edited by
    ``edit(vertices, triangles) -> (vertices, triangles)``, written as punch.stl."""
    def make(tmp: Path) -> list[str]:
        import meshio

        mesh = meshio.read(Path(__file__).resolve().parents[2] / "examples"
                           / "hemisphere_punch.stl")
        v, t = edit(mesh.points, mesh.cells_dict["triangle"])
        meshio.write(tmp / "punch.stl", meshio.Mesh(v, [("triangle", t)]), binary=True)
        return _config(tmp, GOOD_CONFIG + '[[tool]]\nrole = "punch"\nshape = "stl"\n'
                                          'file = "punch.stl"\n')
    return make


def _replace_config(old: str, new: str):
    assert old in GOOD_CONFIG
    return lambda tmp: _config(tmp, GOOD_CONFIG.replace(old, new))


def _add_config(extra: str):
    return lambda tmp: _config(tmp, GOOD_CONFIG + extra)


def _material(text: str):
    def build(tmp: Path) -> list[str]:
        (tmp / "m.toml").write_text(text)
        return ["material", str(tmp / "m.toml")]
    return build


def _material_edit(old: str, new: str):
    assert old in GOOD_MATERIAL
    return _material(GOOD_MATERIAL.replace(old, new))


def _characterise(manifest: str = GOOD_MANIFEST, raw: str | bytes = GOOD_RAW):
    def build(tmp: Path) -> list[str]:
        (tmp / "manifest.toml").write_text(manifest)
        path = tmp / "t1.csv"
        path.write_bytes(raw if isinstance(raw, bytes) else raw.encode())
        return ["characterise", str(tmp / "manifest.toml"), "--out", str(tmp / "out")]
    return build


def _grid(measured: str | bytes, simulated: str = GOOD_GRID):
    def build(tmp: Path) -> list[str]:
        (tmp / "sim.csv").write_text(simulated)
        path = tmp / "meas.csv"
        path.write_bytes(measured if isinstance(measured, bytes) else measured.encode())
        return ["compare-grid", str(tmp / "sim.csv"), str(path), "--out", str(tmp / "out")]
    return build


def _args(*argv: str):
    def build(tmp: Path) -> list[str]:
        return [a.replace("{tmp}", str(tmp)) for a in argv]
    return build


def _resume_without_checkpoint(tmp: Path) -> list[str]:
    (tmp / "run").mkdir()
    (tmp / "run" / "ply1_10mm.vtu").write_text("<VTKFile/>")
    return ["form", "--resume", str(tmp / "run")]


def _resume_damaged_checkpoint(tmp: Path) -> list[str]:
    (tmp / "run").mkdir()
    (tmp / "run" / "checkpoint.npz").write_bytes(b"PK\x03\x04 not really a zip")
    return ["form", "--resume", str(tmp / "run")]


def _report_unfinished(tmp: Path) -> list[str]:
    (tmp / "run").mkdir()
    (tmp / "run" / "checkpoint.npz").write_bytes(b"")
    return ["report", str(tmp / "run")]


def _report_measured_bad_ply(tmp: Path) -> list[str]:
    (tmp / "run").mkdir()
    (tmp / "run" / "summary.json").write_text(
        '{"energy": {}, "frames": [{"punch_mm": 10.0, "plies": [{}, {}]}]}')
    (tmp / "m.csv").write_text(GOOD_GRID)
    return ["report", str(tmp / "run"), "--measured", str(tmp / "m.csv"), "--ply", "7"]


def _report_ply_alone(tmp: Path) -> list[str]:
    (tmp / "run").mkdir()
    (tmp / "run" / "summary.json").write_text(
        '{"energy": {}, "frames": [{"punch_mm": 10.0, "plies": [{}, {}]}]}')
    return ["report", str(tmp / "run"), "--ply", "7"]


CASES = {
    # --- forming configuration ----------------------------------------------------------
    "config: misspelt section": (_add_config("[proces]\nfriction_tool_fabric = 0.2\n"),
                                 ["c.toml", "proces", "did you mean 'process'"]),
    "config: misspelt key": (_replace_config("element_size_mm", "element_size"),
                             ["c.toml", "mesh.element_size", "'element_size_mm'"]),
    "config: metres where mm belong": (_replace_config("punch_stroke_mm", "punch_stroke_m"),
                                       ["c.toml", "punch_stroke_m", "'punch_stroke_mm'"]),
    "config: number as text": (_replace_config("= 20.0", '= "20 mm"'),
                               ["c.toml", "mesh.element_size_mm", "number"]),
    "config: negative friction": (
        _replace_config("punch_time_ms = 10.0", "punch_time_ms = 10.0\n"
                        "friction_tool_fabric = -0.1"),
        ["c.toml", "process.friction_tool_fabric", "greater than or equal to 0"]),
    "config: punch does not fit the hole": (
        _add_config("[tools]\npunch_diameter_mm = 110.0\n"), ["c.toml", "must fit through"]),
    "config: frame beyond the stroke": (_replace_config("frames_mm = [10.0]",
                                                        "frames_mm = [5.0, 12.0]"),
                                        ["c.toml", "process", "within the punch stroke"]),
    "config: frames not increasing": (_replace_config("frames_mm = [10.0]",
                                                      "frames_mm = [8.0, 4.0]"),
                                      ["c.toml", "process.frames_mm", "must increase"]),
    "config: no frames": (_replace_config("frames_mm = [10.0]", "frames_mm = []"),
                          ["c.toml", "process.frames_mm", "at least 1"]),
    "config: blank-holder table not increasing": (
        _replace_config("[[0.0, 1200.0], [10.0, 1000.0]]", "[[5.0, 1000.0], [2.0, 900.0]]"),
        ["c.toml", "process.blank_holder_force", "must increase"]),
    "config: blank-holder pair of three": (
        _replace_config("[[0.0, 1200.0], [10.0, 1000.0]]", "[[0.0, 1000.0, 3.0]]"),
        ["c.toml", "process.blank_holder_force[0]", "at most 2"]),
    "config: orientation per ply": (_add_config("[blank]\nplies = 2\norientation_deg = "
                                                "[0.0, 45.0, 90.0]\n"),
                                    ["c.toml", "one value per ply"]),
    "config: blank outline crossing itself": (
        _add_config("[blank]\noutline_mm = [[-150.0, -150.0], [150.0, 150.0], "
                    "[150.0, -150.0], [-150.0, 150.0]]\n"),
        ["c.toml", "blank.outline_mm", "crosses itself"]),
    "config: ply material missing": (
        _add_config('[[plies]]\n[[plies]]\nmaterial = "nope.toml"\n'), ["nope.toml", "not found"]),
    "config: plies against blank.plies": (
        _add_config("[blank]\nplies = 3\n[[plies]]\n[[plies]]\n"),
        ["c.toml", "[[plies]] lists 2"]),
    "config: zero plies": (_add_config("[blank]\nplies = 0\n"),
                           ["c.toml", "blank.plies", "greater than or equal to 1"]),
    "config: fillet larger than the hole": (_add_config("[tools]\nhole_edge_radius_mm = "
                                                        "60.0\n"),
                                            ["c.toml", "hole_edge_radius_mm"]),
    "config: blank smaller than the hole": (_add_config("[blank]\nsize_mm = 90.0\n"),
                                            ["c.toml", "blank must be larger"]),
    "config: mesh too coarse": (_replace_config("element_size_mm = 20.0",
                                                "element_size_mm = 40.0"),
                                ["c.toml", "too coarse", "at most 26 mm"]),
    "config: material name and file": (_add_config('[material]\nname = "fcim359"\n'
                                                   'file = "m.toml"\n'),
                                       ["c.toml", "material", "not both"]),
    "config: material file missing": (_add_config('[material]\nfile = "nope.toml"\n'),
                                      ["nope.toml", "not found"]),
    "config: tool surface file missing": (
        _add_config('[[tool]]\nrole = "punch"\nshape = "stl"\nfile = "nope.stl"\n'),
        ["nope.stl", "no such file"]),
    "config: tool surface open": (_stl_config(lambda v, t: (v, t[1:])),
                                  ["punch.stl", "not closed"]),
    "config: tool surface inside out": (_stl_config(lambda v, t: (v, t[:, ::-1])),
                                        ["punch.stl", "point into the solid"]),
    "config: tool surface in metres": (_stl_config(lambda v, t: (v * 1e-3, t)),
                                       ["punch.stl", "looks like metres"]),
    "config: tool without its shape's field": (
        _add_config('[[tool]]\nrole = "punch"\nshape = "cylinder"\ndiameter_mm = 80.0\n'),
        ["c.toml", "tool", "needs length_mm"]),
    "config: tool field of another shape": (
        _add_config('[[tool]]\nrole = "punch"\nshape = "hemisphere"\ndiameter_mm = 80.0\n'
                    'size_mm = [1.0, 2.0, 3.0]\n'),
        ["c.toml", "size_mm", "not a field of a tool of shape hemisphere"]),
    "config: two punches": (
        _add_config('[[tool]]\nrole = "punch"\nshape = "hemisphere"\ndiameter_mm = 80.0\n'
                    '[[tool]]\nrole = "punch"\nshape = "hemisphere"\ndiameter_mm = 90.0\n'),
        ["c.toml", "2 tools of role punch"]),
    "config: a die of a punch's shape": (
        _add_config('[[tool]]\nrole = "die"\nshape = "hemisphere"\ndiameter_mm = 80.0\n'),
        ["c.toml", "a die can be of shape", "holed_platen"]),
    "config: a holed platen's edge wider than its hole": (
        _add_config('[[tool]]\nrole = "blank_holder"\nshape = "holed_platen"\n'
                    'hole_diameter_mm = 104.0\nedge_radius_mm = 60.0\n'),
        ["c.toml", "edge_radius_mm must be smaller"]),
    "config: STL punch too wide for the hole": (
        _stl_config(lambda v, t: (v * 1.1, t)), ["field 'tool'", "110 mm", "does not fit through"]),
    "config: not TOML": (lambda tmp: _config(tmp, "[mesh\nelement_size_mm = 2\n"),
                         ["c.toml", "not valid TOML"]),
    "config: file missing": (_args("form", "{tmp}/none.toml", "--out", "{tmp}/out"),
                             ["none.toml", "not found"]),
    # --- material files -----------------------------------------------------------------
    "material: missing thickness": (_material_edit("thickness_mm = 0.4\n", ""),
                                    ["m.toml", "thickness_mm", "missing"]),
    "material: thickness in metres": (_material_edit("thickness_mm = 0.4",
                                                     "thickness_m = 0.0004"),
                                      ["m.toml", "thickness_m", "'thickness_mm'"]),
    "material: modulus in Pa": (_material_edit("240.0", "240e9"),
                                ["m.toml", "tension.young_modulus_GPa", "less than or equal"]),
    "material: unknown law": (_material_edit('law = "woven"', 'law = "knitted"'),
                              ["m.toml", "shear", "'knitted'", "'ncf', 'woven', 'tabulated'"]),
    "material: stitch angles out of order": (
        _material(GOOD_MATERIAL.split("[shear]")[0] + '[shear]\nlaw = "ncf"\n'
                  "[shear.yarn_rotation]\ncoefficients_N_per_m = [1.0, 2.0]\n"
                  "[shear.stitch]\nslack_rad = 0.3\ndamage_onset_rad = 0.2\n"
                  "failure_rad = 0.5\npeak_N_per_m = 100.0\n"),
        ["m.toml", "shear.ncf.stitch", "slack_rad < damage_onset_rad"]),
    "material: compaction fibre density in g/cm³": (
        _material(GOOD_MATERIAL + "[compaction]\nfibre_density_kg_per_m3 = 1.78\n"
                  "free_fibre_volume_fraction = 0.35\nreference_fibre_volume_fraction = 0.5\n"
                  "reference_pressure_kPa = 100.0\nexponent = 10.0\n"),
        ["m.toml", "compaction.fibre_density_kg_per_m3", "greater than"]),
    "material: compaction fractions out of order": (
        _material(GOOD_MATERIAL + "[compaction]\nfibre_density_kg_per_m3 = 1780.0\n"
                  "free_fibre_volume_fraction = 0.6\nreference_fibre_volume_fraction = 0.5\n"
                  "reference_pressure_kPa = 100.0\nexponent = 10.0\n"),
        ["m.toml", "compaction", "free_fibre_volume_fraction <"]),
    "material: unknown name": (_args("material", "fcim999"),
                               ["unknown material 'fcim999'", "fcim359"]),
    "material: form --material file missing": (
        lambda tmp: _config(tmp, GOOD_CONFIG)[:2] + ["--material", str(tmp / "x.toml"),
                                                     "--out", str(tmp / "out")],
        ["x.toml", "not found"]),
    # --- manifests and raw picture-frame CSV files ----------------------------------------
    "manifest: misspelt key": (_characterise(GOOD_MANIFEST.replace("stitched", "stiched")),
                               ["manifest.toml", "test[0].stiched", "'stitched'"]),
    "manifest: no frame section": (_characterise(GOOD_MANIFEST.split("[[test]]")[0]
                                                 .replace("[frame]", "[fram]")
                                                 + "[[test]]" + GOOD_MANIFEST.split(
                                                     "[[test]]")[1]),
                                   ["manifest.toml", "fram", "did you mean 'frame'"]),
    "raw csv: infinite force": (_characterise(raw=GOOD_RAW.replace("1.0,0.40", "1.0,inf")),
                                ["t1.csv", "line 4", "not finite"]),
    "raw csv: not text": (_characterise(raw=b"\xff\xfe\x00\x01\x02"),
                          ["t1.csv", "UTF-8"]),
    "raw csv: a column twice": (_characterise(raw=GOOD_RAW.replace(
        "displacement_mm,force_N", "displacement_mm,force_N,force_N").replace(
        "\n", ",0\n").replace("force_N,force_N,0", "force_N,force_N")),
        ["t1.csv", "line 1", "force_N", "more than once"]),
    # --- measured grids -----------------------------------------------------------------
    "grid: missing column": (_grid(GOOD_GRID.replace(",z_mm", "")),
                             ["meas.csv", "missing column", "z_mm"]),
    "grid: text in a cell": (_grid(GOOD_GRID.replace("0,0,0.0,0.0,0.0", "0,0,0.0,abc,0.0")),
                             ["meas.csv", "'abc' is not a number"]),
    "grid: duplicate point": (_grid(GOOD_GRID + "0,0,1.0,1.0,0.0\n"),
                              ["meas.csv", "0", "twice"]),
    "grid: metres instead of mm": (_grid("row,col,x_mm,y_mm,z_mm\n" + "".join(
        f"{r},{c},{0.01 * c:.3f},{0.01 * r:.3f},0.0\n" for r in range(5) for c in range(5))),
        ["measured points span", "must be in mm"]),
    "grid: a column twice": (_grid(GOOD_GRID.replace("z_mm", "z_mm,x_mm").replace(
        ",0.0\n", ",0.0,0.0\n")), ["meas.csv", "line 1", "x_mm", "more than once"]),
    "grid: point beyond the simulated grid": (_grid(GOOD_GRID + "999,2,20.0,9990.0,0.0\n"),
                                              ["meas.csv", "outside the simulated grid",
                                               "rows 0–4", "row 999"]),
    "config: a folder": (_args("form", "{tmp}", "--out", "{tmp}/out"),
                         ["is a folder", "TOML"]),
    "option: sweep --workers 0": (_args("sweep", "--vary", "mesh.element_size_mm=20",
                                        "--workers", "0", "--out", "{tmp}/out"),
                                  ["--workers", "at least 1"]),
    "option: report --ply without --measured": (_report_ply_alone,
                                                ["--ply", "--measured"]),
    "grid: simulated file missing": (_args("compare-grid", "{tmp}/none.csv", "{tmp}/m.csv",
                                           "--out", "{tmp}/out"),
                                     ["none.csv", "not found"]),
    # --- command-line options -----------------------------------------------------------
    "option: misspelt": (_args("form", "--elment-size", "5", "--out", "{tmp}/out"),
                         ["No such option: --elment-size", "--element-size"]),
    "option: not a number": (_args("form", "--element-size", "five", "--out", "{tmp}/out"),
                             ["'--element-size'", "valid number"]),
    "option: negative element size": (_args("form", "--element-size", "-5", "--out",
                                            "{tmp}/out"),
                                      ["mesh.element_size_mm", "greater than 0"]),
    "option: thread count": (_args("form", "--threads", "0", "--out", "{tmp}/out"),
                             ["--threads", "must lie in 1.."]),
    "option: direction": (_args("picture-frame", "--direction", "sideways", "--out",
                                "{tmp}/out"),
                          ["'--direction'", "'positive', 'negative'"]),
    "option: unload fraction": (_args("picture-frame", "--direction", "positive",
                                      "--unload-to", "1.5", "--out", "{tmp}/out"),
                                ["--unload-to", "[0, 1)"]),
    "option: sweep key": (_args("sweep", "--vary", "mesh.element_sise_mm=10,20", "--out",
                                "{tmp}/out"),
                          ["element_sise_mm", "'element_size_mm'"]),
    "option: sweep without values": (_args("sweep", "--vary", "mesh.element_size_mm",
                                           "--out", "{tmp}/out"),
                                     ["--vary", "KEY=V1,V2"]),
    "option: report --ply": (_report_measured_bad_ply, ["--ply", "1..2"]),
    "option: report of no run": (_args("report", "{tmp}"), ["summary.json"]),
    "option: report of an unfinished run": (_report_unfinished, ["unfinished",
                                                                 "--resume"]),
    # --- resuming -----------------------------------------------------------------------
    "resume: with a config": (_args("form", "{tmp}/c.toml", "--resume", "{tmp}/run"),
                              ["--resume", "drop CONFIG"]),
    "resume: no checkpoint": (_resume_without_checkpoint, ["run", "no checkpoint"]),
    "resume: damaged checkpoint": (_resume_damaged_checkpoint,
                                   ["checkpoint.npz", "damaged checkpoint"]),
    "resume: missing folder": (_args("form", "--resume", "{tmp}/nowhere"),
                               ["nowhere", "not found"]),
}


def test_the_table_is_large_enough():
    assert len(CASES) >= 30


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_gives_one_line_and_exit_2(tmp_path, case):
    build, needles = CASES[case]
    argv = build(tmp_path)
    result = CliRunner().invoke(app, argv)
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ")
    assert "Traceback" not in result.output
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert not (tmp_path / "out").exists(), "no half-written results"
