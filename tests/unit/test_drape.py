"""The drape estimate (issue 20, spec §9) against answers known without the code."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from drapesim.cli import app
from drapesim.config import FormConfig
from drapesim.drape import CylinderCap, SphereCap, drape_net, min_energy_pre_shear_deg
from drapesim.materials import load_material
from drapesim.materials.woven import woven_law
from drapesim.mesh import yarn_directions
from drapesim.scenarios import drape as scenario

R = 0.05  # m, the reference punch


def _hemisphere_net(spacing_mm=10.0, half_cells=15, pre_shear_deg=0.0, orientation=0.0):
    cap = SphereCap(np.zeros(3), R, np.array([0.0, 0.0, -1.0]))
    g1, g2 = yarn_directions(orientation, 45.0)
    n = 2 * half_cells + 1
    return cap, drape_net(cap, cap.apex, g1, g2, spacing_m=spacing_mm * 1e-3, rows=n,
                          cols=n, start_index=(half_cells, half_cells),
                          pre_shear_deg=pre_shear_deg)


def _grid(net):
    n_rows, n_cols = int(net.row.max()) + 1, int(net.col.max()) + 1
    g = np.full((n_rows, n_cols), np.nan)
    g[net.row, net.col] = net.shear_deg
    return g


def _cylinder_net(orientation, spacing_m, n):
    cyl = CylinderCap(np.zeros(3), R, np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    g1, g2 = yarn_directions(orientation, 45.0)
    net = drape_net(cyl, cyl.apex, g1, g2, spacing_m=spacing_m, rows=n, cols=n,
                    start_index=(n // 2, n // 2))
    return net, net.shear_deg[np.isfinite(net.shear_deg)]


def test_a_net_on_a_cylinder_has_no_shear():
    # a developable surface: the net is the flat one rolled on. Along the axis and the
    # circumference the chords are exact: no shear at all
    net, shear = _cylinder_net(0.0, 5e-3, 25)
    assert net.on_tool.sum() > 300 and shear.size > 300
    assert np.abs(shear).max() < 1e-6


def test_an_inclined_net_on_a_cylinder_loses_its_shear_with_the_chord_squared():
    # inclined yarns run on helices, which chords of the net cut: the reading is off by
    # O((spacing/R)²) and vanishes at the rate of a second-order error
    maxima = [np.abs(_cylinder_net(30.0, d, n)[1]).max()
              for d, n in ((10e-3, 13), (5e-3, 25), (2.5e-3, 49))]
    assert maxima[1] < 0.1
    for coarse, fine in zip(maxima, maxima[1:], strict=False):
        assert coarse / fine == pytest.approx(4.0, rel=0.1)


def test_every_edge_keeps_its_length_and_every_node_lies_on_the_surface():
    cap, net = _hemisphere_net(pre_shear_deg=-12.0)
    d = net.spacing_m
    index = {(r, c): k for k, (r, c) in enumerate(zip(net.row, net.col, strict=True))}
    edges = 0
    for (r, c), k in index.items():
        if not net.on_tool[k]:
            continue
        assert abs(cap.distance(net.xyz_m[k])[0]) * 1e3 < 1e-6  # mm
        for dr, dc in ((1, 0), (0, 1)):
            m = index.get((r + dr, c + dc))
            if m is not None and net.on_tool[m]:
                assert abs(np.linalg.norm(net.xyz_m[k] - net.xyz_m[m]) - d) < 1e-6 * d
                edges += 1
    assert edges > 250


def test_the_hemisphere_quadrants_mirror_each_other_and_the_generators_do_not_shear():
    _, net = _hemisphere_net()
    g = _grid(net)
    c = 15
    assert np.nanmax(np.abs(g)) > 30.0  # the net reaches the steep part
    compared = 0
    for a in range(-c, c + 1):
        for b in range(-c, c + 1):
            here = g[c + a, c + b]
            if not np.isfinite(here):
                continue
            for mirror in (g[c - a, c + b], g[c + a, c - b], g[c - a, c - b]):
                assert abs(abs(mirror) - abs(here)) < 0.01
            compared += 1
    assert compared > 100
    assert np.nanmax(np.abs(g[c, :])) < 1e-6 and np.nanmax(np.abs(g[:, c])) < 1e-6
    # the quadrants along the stitch (+x+y, −x−y) shear positively (spec §1)
    assert g[c + 3, c + 3] > 5.0 and g[c - 3, c - 3] > 5.0 and g[c + 3, c - 3] < -5.0


def test_refining_the_net_changes_the_shear_at_common_points_by_less_than_1_degree():
    _, coarse = _hemisphere_net(spacing_mm=10.0, half_cells=15)
    _, fine = _hemisphere_net(spacing_mm=5.0, half_cells=30)
    gc, gf = _grid(coarse), _grid(fine)
    # compared where the coarse net reads the angle between central differences (its rim
    # nodes have a neighbour on one side only, a one-sided and cruder reading)
    on = np.isfinite(gc)
    diffs = []
    for a in range(-14, 15):
        for b in range(-14, 15):
            i, j = 15 + a, 15 + b
            x, y = gc[i, j], gf[30 + 2 * a, 30 + 2 * b]
            central = on[i - 1, j] and on[i + 1, j] and on[i, j - 1] and on[i, j + 1]
            if central and np.isfinite(x) and np.isfinite(y):
                diffs.append(abs(x - y))
    assert len(diffs) > 100
    assert max(diffs) < 1.0


def test_a_symmetric_law_prefers_no_pre_shear_and_the_ncf_a_negative_one():
    cap = SphereCap(np.zeros(3), R, np.array([0.0, 0.0, -1.0]))
    g1, g2 = yarn_directions(0.0, 45.0)

    def lay(pre):
        return drape_net(cap, cap.apex, g1, g2, spacing_m=10e-3, rows=31, cols=31,
                         start_index=(15, 15), pre_shear_deg=pre)

    woven = woven_law([112.19, 137.06, 29.56])
    pre, _ = min_energy_pre_shear_deg(lay, woven)
    assert abs(pre) < 0.05
    ncf = load_material("fcim359").shear
    pre, net = min_energy_pre_shear_deg(lay, ncf)
    assert pre < -5.0  # the stitch makes positive shear dear
    from drapesim.drape import net_shear_energy_J

    best = net_shear_energy_J(net, ncf)
    for other in (pre - 1.0, pre + 1.0, 0.0):
        assert best <= net_shear_energy_J(lay(other), ncf)


def test_drape_command_writes_grids_maps_and_summary(tmp_path):
    out = tmp_path / "drape"
    result = CliRunner().invoke(app, ["drape", "--out", str(out)])
    assert result.exit_code == 0, result.output
    for name in ("grid_ply1.csv", "grid_ply2.csv", "ply1.vtu", "shear_ply1.png",
                 "summary.json"):
        assert (out / name).is_file(), name
    s = json.loads((out / "summary.json").read_text())
    assert s["spacing_mm"] == 10.0 and s["method"] == "kinematic" and s["wall_s"] > 0
    ply = s["plies"][0]
    assert ply["pre_shear_deg"] == 0.0 and ply["nodes"] == 961
    assert ply["shear_deg"]["max_positive"] == pytest.approx(
        -ply["shear_deg"]["max_negative"], abs=1e-6)
    lines = (out / "grid_ply1.csv").read_text().splitlines()
    assert lines[0] == "row,col,x_mm,y_mm,z_mm,shear_deg,on_tool" and len(lines) == 962
    centre = next(line for line in lines if line.startswith("15,15,"))
    assert centre.split(",")[2:5] == ["0.0000", "0.0000", "-50.0000"]
    assert centre.endswith(",1") and lines[1].endswith(",,,,,0")
    # compare-grid reads it like any grid: against itself, zero distance
    cmp = CliRunner().invoke(app, ["compare-grid", str(out / "grid_ply1.csv"),
                                   str(out / "grid_ply2.csv"), "--out", str(tmp_path / "c")])
    assert cmp.exit_code == 0, cmp.output
    c = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert c["points_compared"] == ply["nodes_on_tool"]
    assert c["distance_mm"]["max"] == pytest.approx(0.0, abs=1e-9)
    # a measured grid over the whole blank: the points beyond the net's reach lie inside
    # the drape grid's 31 × 31 extent and are simply not compared; a row 999 is refused
    whole = "row,col,x_mm,y_mm,z_mm\n" + "".join(
        f"{r},{c},{10.0 * r - 150.0},{10.0 * c - 150.0},0.0\n"
        for r in range(31) for c in range(31))
    (tmp_path / "whole.csv").write_text(whole)
    cmp = CliRunner().invoke(app, ["compare-grid", str(out / "grid_ply1.csv"),
                                   str(tmp_path / "whole.csv"), "--out", str(tmp_path / "w")])
    assert cmp.exit_code == 0, cmp.output
    assert json.loads((tmp_path / "w" / "summary.json").read_text())[
        "points_compared"] == ply["nodes_on_tool"]
    (tmp_path / "far.csv").write_text(whole + "999,3,0.0,0.0,0.0\n")
    cmp = CliRunner().invoke(app, ["compare-grid", str(out / "grid_ply1.csv"),
                                   str(tmp_path / "far.csv"), "--out", str(tmp_path / "f")])
    assert cmp.exit_code == 2 and "rows 0–30" in cmp.stderr


def test_drape_refuses_both_pre_shear_and_min_energy(tmp_path):
    result = CliRunner().invoke(app, ["drape", "--pre-shear-deg", "5", "--min-energy",
                                      "--out", str(tmp_path / "d")])
    assert result.exit_code == 2 and "either" in result.stderr
    assert not (tmp_path / "d").exists()


def test_the_net_spacing_follows_the_element_size_and_tiles_the_blank():
    cfg = FormConfig()
    assert scenario.net_spacing_mm(cfg) == (10.0, 30)
    fine = cfg.model_copy(update={"mesh": cfg.mesh.model_copy(update={"element_size_mm": 7.0})})
    spacing, cells = scenario.net_spacing_mm(fine)
    assert cells % 2 == 0 and math.isclose(spacing * cells, 300.0)
    assert spacing == pytest.approx(300.0 / 42)


def test_the_report_shows_a_drape_beside_the_forming_result(tmp_path):
    drape = tmp_path / "drape"
    assert CliRunner().invoke(app, ["drape", "--out", str(drape)]).exit_code == 0
    run = tmp_path / "run"
    run.mkdir()
    stats = {"max_negative": -52.0, "p5": -30.0, "p25": -10.0, "median": -2.0, "p75": 8.0,
             "p95": 20.0, "max_positive": 28.0}
    frame = {"punch_mm": 50.0, "punch_force_N": 850.0,
             "plies": [{"shear_deg": stats, "shear_deg_in_hole": stats}] * 2}
    (run / "summary.json").write_text(json.dumps({
        "element_size_mm": 10.0, "elements": 1800, "plies": 2, "steps": 10,
        "wall_s": 1.0, "ns_per_element_cycle": 1.0, "energy": {}, "frames": [frame]}))
    (run / "shear_ply1_50mm.png").write_bytes((drape / "shear_ply1.png").read_bytes())
    result = CliRunner().invoke(app, ["report", str(run), "--drape", str(drape)])
    assert result.exit_code == 0, result.output
    page = (run / "report.html").read_text()
    section = page.split("Drape estimate beside the forming result")[1]
    assert "kinematic" in section.split("</h2>")[0]
    assert "-36.1 / 36.1" in section and "-52.0 / 28.0" in section
    pair = section.split('<div class="pair">')[1].split("</div>")[0]
    assert pair.count("<img") == 2  # drape and forming map side by side
    # a folder that is not a drape's is refused before the report is written
    (run / "report.html").unlink()
    bad = CliRunner().invoke(app, ["report", str(run), "--drape", str(tmp_path)])
    assert bad.exit_code == 2 and "not a drapesim drape folder" in bad.stderr
    assert not (run / "report.html").exists()


def test_the_stl_hemisphere_gives_the_analytic_net_within_half_a_degree():
    # the shipped triangulated punch (128 × 40 facets, within 25 µm of the sphere),
    # through the [[tool]] table as `drapesim drape` reads it
    from pathlib import Path

    stl = Path(__file__).resolve().parents[2] / "examples" / "hemisphere_punch.stl"
    config = FormConfig.model_validate(
        {"tool": [{"role": "punch", "shape": "stl", "file": str(stl)}]})
    fabric = load_material("fcim359")
    surface = scenario.punch_surface(config)
    np.testing.assert_allclose(surface.apex, [0.0, 0.0, -R], atol=1e-6)
    (stl_net, _), _ = scenario.drape_plies(config, fabric, surface=surface)
    (net, _), _ = scenario.drape_plies(FormConfig(), fabric)
    both = stl_net.on_tool & net.on_tool & np.isfinite(stl_net.shear_deg) \
        & np.isfinite(net.shear_deg)
    # the same nodes reach the tool, but for the rim just at the equator
    assert both.sum() >= 0.95 * net.on_tool.sum()
    assert np.max(np.abs(stl_net.shear_deg[both] - net.shear_deg[both])) < 0.5
    # and every placed node lies on the triangulated surface
    d = np.array([surface.distance(p)[0] for p in stl_net.xyz_m[stl_net.on_tool]])
    assert np.abs(d).max() < 1e-9


def test_on_a_flat_ended_punch_the_net_covers_the_face_without_shear_and_stops_at_its_edge():
    # a 70 mm square face: the 10 mm net's 7 × 7 nodes within it, every one unsheared
    config = FormConfig.model_validate(
        {"tool": [{"role": "punch", "shape": "box", "size_mm": [70.0, 70.0, 60.0]}]})
    (net, _), _ = scenario.drape_plies(config, load_material("fcim359"))
    assert int(net.on_tool.sum()) == 49
    xy = net.xyz_m[net.on_tool, :2]
    assert np.abs(xy).max() <= 0.035 + 1e-9
    assert np.nanmax(np.abs(net.shear_deg)) < 1e-6
