"""`drapesim compare-grid` on constructed grids with known answers, and its bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from drapesim.cli import app
from drapesim.post.grid import grid_csv, gsa_shear_deg


def _sheared_grid(gamma_deg, n=31, spacing=10.0):
    """Points of an n × n grid (mm) under the simple shear x += tan γ · y."""
    rows, cols = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    row, col = rows.ravel(), cols.ravel()
    x = row * spacing + np.tan(np.radians(gamma_deg)) * col * spacing
    y = col * spacing
    return row, col, np.column_stack([x, y, np.zeros_like(x)])


def _write(path, row, col, xyz_mm, with_shear=True):
    if with_shear:
        path.write_text(grid_csv(row, col, xyz_mm * 1e-3, gsa_shear_deg(row, col, xyz_mm)))
    else:
        lines = ["row,col,x_mm,y_mm,z_mm"] + [f"{r},{c},{x},{y},{z}" for r, c, (x, y, z)
                                               in zip(row, col, xyz_mm, strict=True)]
        path.write_text("\n".join(lines) + "\n")
    return path


def _run(args):
    return CliRunner().invoke(app, ["compare-grid", *map(str, args)])


def test_shifted_and_resheared_grid(tmp_path):
    # simulated: 10° of shear; measured: 8° of shear, lifted by 1.5 mm, with points
    # missing. Known: distances, a shear difference of exactly 2°
    row, col, xs = _sheared_grid(10.0)
    _, _, xm = _sheared_grid(8.0)
    xm = xm + [0.0, 0.0, 1.5]
    keep = (row + col) % 7 != 3
    sim = _write(tmp_path / "sim.csv", row, col, xs)
    meas = _write(tmp_path / "meas.csv", row[keep], col[keep], xm[keep], with_shear=False)
    out = tmp_path / "cmp"
    result = _run([sim, meas, "--out", out])
    assert result.exit_code == 0, result.output
    s = json.loads((out / "summary.json").read_text())
    assert s["points_compared"] == int(keep.sum())
    d = np.hypot((np.tan(np.radians(10)) - np.tan(np.radians(8))) * col[keep] * 10.0, 1.5)
    assert s["distance_mm"]["mean"] == pytest.approx(d.mean(), abs=0.01)
    assert s["distance_mm"]["max"] == pytest.approx(d.max(), abs=0.01)
    assert s["shear_diff_deg"]["mean_abs"] == pytest.approx(2.0, abs=0.05)
    assert s["shear_diff_deg"]["max_abs"] == pytest.approx(2.0, abs=0.05)
    assert s["pdf_rmse_percent"] > 10  # two separated narrow densities
    assert s["repeatability_rmse_percent"] is None
    for name in ("distance.png", "shear_difference.png", "densities.png"):
        assert (out / name).is_file()


def test_registration_removes_a_rigid_motion(tmp_path):
    row, col, xs = _sheared_grid(15.0)
    angle = np.radians(7.0)
    rotation = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle),
                                                               0], [0, 0, 1]])
    xm = xs @ rotation.T + [3.0, -2.0, 0.7]
    sim = _write(tmp_path / "sim.csv", row, col, xs)
    meas = _write(tmp_path / "meas.csv", row, col, xm, with_shear=False)
    plain = _run([sim, meas, "--out", tmp_path / "a"])
    registered = _run([sim, meas, "--out", tmp_path / "b", "--register"])
    assert plain.exit_code == 0 and registered.exit_code == 0
    a = json.loads((tmp_path / "a" / "summary.json").read_text())
    b = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert a["distance_mm"]["mean"] > 5.0
    assert b["distance_mm"]["max"] == pytest.approx(0.0, abs=0.01)
    # a rigid motion does not change angles: identical densities, no shear difference
    assert a["shear_diff_deg"]["max_abs"] == pytest.approx(0.0, abs=0.05)
    assert a["pdf_rmse_percent"] == pytest.approx(0.0, abs=0.1)


def test_repeated_measurements_are_averaged_and_their_repeatability_reported(tmp_path):
    row, col, xs = _sheared_grid(12.0)
    rng = np.random.default_rng(3)
    noisy = [xs + rng.normal(0.0, 0.2, xs.shape) for _ in range(3)]
    sim = _write(tmp_path / "sim.csv", row, col, xs)
    files = [_write(tmp_path / f"m{k}.csv", row, col, x, with_shear=False)
             for k, x in enumerate(noisy)]
    result = _run([sim, *files, "--out", tmp_path / "o"])
    assert result.exit_code == 0, result.output
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["measured_files"] == 3
    # the mean of 3 repeats lies closer to the truth than one repeat
    one = np.linalg.norm(noisy[0] - xs, axis=1).mean()
    assert s["distance_mm"]["mean"] < 0.75 * one
    assert s["repeatability_rmse_percent"] > 0


@pytest.mark.parametrize("text, expected", [
    ("", "empty"),
    ("row,col,x_mm,y_mm\n0,0,1,2\n", "missing column(s) z_mm"),
    ("row,col,x_mm,y_mm,z_mm\n0,0,1,2,abc\n1,0,1,2,3\n", "line 2, field 'z_mm'"),
    ("row,col,x_mm,y_mm,z_mm\n0,0,1,2,3\n0,0,1,2,3\n", "appears twice"),
    ("row,col,x_mm,y_mm,z_mm\n0.5,0,1,2,3\n1,0,1,2,3\n", "whole numbers"),
    ("row,col,x_mm,y_mm,z_mm\n0,0,1,2,nan\n1,0,1,2,3\n", "not finite"),
    ("row,col,x_mm,y_mm,z_mm\n0,0,1,2\n", "fields, expected 5"),
])
def test_bad_measured_grid_is_one_line_and_exit_2(tmp_path, text, expected):
    row, col, xs = _sheared_grid(5.0, n=4)
    sim = _write(tmp_path / "sim.csv", row, col, xs)
    bad = tmp_path / "bad.csv"
    bad.write_text(text)
    result = _run([sim, bad, "--out", tmp_path / "o"])
    assert result.exit_code == 2
    assert expected in result.stderr and "bad.csv" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
