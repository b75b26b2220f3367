"""Calibration recovers a known law from synthetic raw tests (issue acceptance).

The campaigns are generated from the FCIM359 law with per-test scale scatter (3 %),
misalignment offsets (0.008 rad), load-cell noise (0.3 N) and two planted outliers per
direction; every seed must meet the tolerances.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from drapesim.characterise import characterise
from drapesim.materials import load_material
from tests.conftest import make_campaign


@pytest.fixture(scope="module", params=[11, 22, 33])
def calibrated(request, tmp_path_factory):
    base = tmp_path_factory.mktemp(f"seed{request.param}")
    manifest, tests = make_campaign(base / "raw", request.param)
    summary = characterise(manifest, base / "out")
    return summary, tests, base / "out"


def test_planted_outliers_rejected(calibrated):
    summary, tests, _ = calibrated
    planted = {t.file for t in tests if t.outlier}
    rejected = set(summary["tests_rejected"])
    assert planted <= rejected
    for label, group in summary["groups"].items():
        extra = set(group["rejected"]) - planted
        assert len(extra) <= 1, f"{label} rejected good tests {extra}"
    assert summary["tests_used"] == len(tests) - len(rejected)


def test_stitch_break_points_and_peak(calibrated):
    st = calibrated[0]["stitch"]
    assert st["slack_rad"] == pytest.approx(0.06, abs=0.02)
    assert st["damage_onset_rad"] == pytest.approx(0.50, abs=0.02)
    assert st["failure_rad"] == pytest.approx(0.75, abs=0.03)
    assert st["peak_N_per_m"] == pytest.approx(880.0, rel=0.07)


def test_yarn_rotation_curve(calibrated, fcim359):
    coeffs = calibrated[0]["yarn_rotation"]["coefficients_N_per_m"]
    g = np.linspace(-1.0, 1.0, 401)
    fitted = np.sign(g) * np.polynomial.polynomial.polyval(np.abs(g), [0.0, *coeffs])
    true = fcim359.shear.yarn_fnorm(g)
    rmse = np.sqrt(np.mean((fitted - true) ** 2)) / np.max(np.abs(true)) * 100
    assert rmse < 5.0


def test_fit_rmse_and_outputs(calibrated, fcim359):
    summary, _, out = calibrated
    assert summary["fit_rmse_percent"] < 5.0
    # the material file is one the simulations accept, and it carries the fitted law
    mat = load_material(out / "material.toml")
    assert float(mat.shear.fnorm(0.5)) == pytest.approx(float(fcim359.shear.fnorm(0.5)),
                                                        rel=0.05)
    assert mat.young_modulus_Pa == fcim359.young_modulus_Pa
    with (out / "curves.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {"gamma_rad", "positive_stitched_N_per_m", "negative_stitched_N_per_m",
            "yarn_N_per_m", "stitch_N_per_m", "total_N_per_m"} <= set(rows[0])
    row = min(rows, key=lambda r: abs(float(r["gamma_rad"]) - 0.5))
    assert float(row["total_N_per_m"]) == pytest.approx(float(mat.shear.fnorm(0.5)), rel=1e-4)
    assert float(row["positive_stitched_N_per_m"]) == pytest.approx(974.0, rel=0.05)
    assert json.loads((out / "summary.json").read_text()) == summary
    for png in ("tests.png", "decomposition.png", "fit.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_example_data_set_calibrates(tmp_path):
    """The shipped example campaign (synthetic) gives back the FCIM359 stitch law."""
    from pathlib import Path

    manifest = Path(__file__).parents[2] / "examples" / "picture_frame" / "manifest.toml"
    summary = characterise(manifest, tmp_path)
    assert sorted(summary["tests_rejected"]) == ["neg_stitched_12.csv", "pos_stitched_12.csv"]
    assert summary["stitch"]["damage_onset_rad"] == pytest.approx(0.5, abs=0.02)
