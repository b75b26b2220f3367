"""`drapesim report`: the page renders in headless Chromium and shows its figures."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
from typer.testing import CliRunner

from drapesim.cli import app

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def _screenshot(page, png, profile):
    subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                    "--disable-quic", "--no-first-run", "--disable-background-networking",
                    "--disable-component-update", "--disable-sync",
                    f"--user-data-dir={profile}", "--window-size=1200,3000",
                    f"--screenshot={png}", page.resolve().as_uri()],
                   check=True, capture_output=True, timeout=120)
    import matplotlib.image

    return matplotlib.image.imread(png)[..., :3]


def _colourful_share(rgb):
    """Share of pixels with a clearly saturated colour (figure maps and curves; the
    page's text is black on white)."""
    saturation = rgb.max(axis=2) - rgb.min(axis=2)
    return float(np.mean(saturation > 0.25))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, tiny_forming_config):
    out = tmp_path_factory.mktemp("report") / "run"
    result = CliRunner().invoke(app, ["form", str(tiny_forming_config), "--out", str(out),
                                      "--no-progress"])
    assert result.exit_code == 0, result.output
    return out


def test_report_is_self_contained(run_dir, tmp_path):
    result = CliRunner().invoke(app, ["report", str(run_dir)])
    assert result.exit_code == 0, result.output
    text = (run_dir / "report.html").read_text()
    assert text.count("data:image/png;base64,") >= 5  # energies, forces, maps per ply
    assert "src=\"http" not in text and "src='http" not in text  # nothing fetched
    for word in ("Set-up", "Energy checks", "Punch at 10 mm", "fcim359"):
        assert word in text


@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium (.ci/run installs it)")
def test_report_renders_with_its_figures_in_chromium(run_dir, tmp_path):
    assert CliRunner().invoke(app, ["report", str(run_dir)]).exit_code == 0
    page = run_dir / "report.html"
    shown = _screenshot(page, tmp_path / "page.png", tmp_path / "profile1")
    # the same page with its images removed: what the text alone colours
    bare = tmp_path / "bare.html"
    import re

    bare.write_text(re.sub(r"<img [^>]*>", "", page.read_text()))
    blank = _screenshot(bare, tmp_path / "bare.png", tmp_path / "profile2")
    assert shown.shape[0] >= 2000
    assert _colourful_share(shown) > 0.03
    assert _colourful_share(shown) > 10 * _colourful_share(blank)


def test_report_of_a_folder_that_is_not_a_run(tmp_path):
    result = CliRunner().invoke(app, ["report", str(tmp_path)])
    assert result.exit_code == 2
    assert "summary.json" in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_report_with_a_measured_grid(run_dir, tmp_path):
    # a "measured" grid: the simulated one lifted by 1 mm, two points missing
    lines = (run_dir / "grid_ply1_10mm.csv").read_text().splitlines()
    measured = ["row,col,x_mm,y_mm,z_mm"]
    for line in lines[1:]:
        r, c, x, y, z, _ = line.split(",")
        if (r, c) in (("3", "4"), ("10", "10")):
            continue
        measured.append(f"{r},{c},{x},{y},{float(z) + 1.0}")
    path = tmp_path / "measured.csv"
    path.write_text("\n".join(measured) + "\n")
    result = CliRunner().invoke(app, ["report", str(run_dir), "--measured", str(path)])
    assert result.exit_code == 0, result.output
    import json

    s = json.loads((run_dir / "grid_comparison" / "summary.json").read_text())
    assert s["points_compared"] == 959
    assert s["distance_mm"]["mean"] == pytest.approx(1.0, abs=1e-3)
    assert s["shear_diff_deg"]["max_abs"] == pytest.approx(0.0, abs=0.05)
    text = (run_dir / "report.html").read_text()
    assert "Grid strain analysis" in text and text.count("data:image/png") >= 8
