"""Fabric calibration from raw picture-frame tests (spec §2).

:func:`characterise` reads a manifest and its raw files, normalises every test, averages
each group (direction × stitched) after automatic outlier rejection, decomposes the
stitched curve into yarn rotation and stitch, fits both and writes the results.
"""

from __future__ import annotations

import csv
import datetime as _dt
import io
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from drapesim import __version__
from drapesim.characterise.fit import Decomposition, decompose
from drapesim.characterise.reader import Campaign, read_campaign
from drapesim.characterise.reduce import (
    GRID_STEP_RAD,
    OUTLIER_FLOOR_PERCENT,
    OUTLIER_Z,
    GroupAverage,
    NormalisedTest,
    average_group,
    group_label,
    group_tests,
    normalise,
)
from drapesim.io.results import prepare_out_dir, save_figure, write_json, write_text
from drapesim.materials import Fabric, fabric_to_toml, load_material

GROUP_ORDER = (("positive", True), ("negative", True), ("positive", False),
               ("negative", False))


@dataclass(frozen=True)
class Calibration:
    campaign: Campaign
    tests: list[NormalisedTest]
    averages: dict[tuple[str, bool], GroupAverage]
    decomposition: Decomposition
    fabric: Fabric
    """The calibrated material: fitted shear law, the base material's other properties."""


def calibrate(manifest_path: Path) -> Calibration:
    """Read, reduce and fit a campaign; nothing is written."""
    campaign = read_campaign(Path(manifest_path))
    tests = [normalise(t, campaign) for t in campaign.tests]
    groups = group_tests(tests)
    averages = {key: average_group(groups[key]) for key in GROUP_ORDER if key in groups}
    dec = decompose(averages)
    base_spec = campaign.fabric.base_material
    base_path = campaign.manifest_path.parent / base_spec
    base = load_material(base_path if base_spec.endswith(".toml") else base_spec)
    fabric = replace(base, name=campaign.fabric.name, shear=dec.law, source_file=None,
                     description=(f"calibrated by drapesim {__version__} from "
                                  f"{campaign.manifest_path.name}; tension, thickness, "
                                  f"density, compaction and shear gradient from "
                                  f"'{base.name}'"))
    return Calibration(campaign, tests, averages, dec, fabric)


def curves_table(cal: Calibration) -> str:
    """CSV text of ``curves.csv``: gamma_rad, the four group means, yarn, stitch, total."""
    avgs = cal.averages
    neg = max((float(-a.shear_rad.min()) for a in avgs.values() if a.direction == "negative"),
              default=0.0)
    pos = max((float(a.shear_rad.max()) for a in avgs.values() if a.direction == "positive"),
              default=0.0)
    n_neg = int(round(neg / GRID_STEP_RAD))
    n_pos = int(round(pos / GRID_STEP_RAD))
    gamma = np.arange(-n_neg, n_pos + 1) * GRID_STEP_RAD
    columns = {"gamma_rad": gamma}
    for key in GROUP_ORDER:
        values = np.full(gamma.shape, np.nan)
        a = avgs.get(key)
        if a is not None:
            order = np.argsort(a.shear_rad)
            g, f = a.shear_rad[order], a.fnorm_N_per_m[order]
            inside = (gamma >= g[0] - 1e-12) & (gamma <= g[-1] + 1e-12)
            values[inside] = np.interp(gamma[inside], g, f)
        columns[f"{group_label(*key)}_N_per_m"] = values
    law = cal.decomposition.law
    columns["yarn_N_per_m"] = law.yarn_fnorm(gamma)
    columns["stitch_N_per_m"] = law.stitch_fnorm(gamma)
    columns["total_N_per_m"] = law.fnorm(gamma)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for i in range(gamma.size):
        writer.writerow(["" if np.isnan(col[i]) else f"{col[i]:.6g}" for col in
                         columns.values()])
    return buf.getvalue()


def summary_dict(cal: Calibration) -> dict:
    dec = cal.decomposition
    st = dec.law.stitch
    groups = {}
    rejections = []
    for a in cal.averages.values():
        limit = a.decisions[0].limit_percent
        groups[a.label] = {
            "tests": len(a.decisions), "used": a.files_used, "rejected": a.files_rejected,
            "max_abs_shear_rad": float(np.max(np.abs(a.shear_rad))),
            "deviation_percent": {d.file: round(d.deviation_percent, 3) for d in a.decisions},
            "rejection_limit_percent": None if limit is None else round(limit, 3),
        }
        rejections += [{"file": d.file, "group": a.label, "reason": d.reason}
                       for d in a.decisions if d.rejected]
    return {
        "drapesim_version": __version__,
        "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "manifest": str(cal.campaign.manifest_path),
        "frame": {"frame_length_mm": cal.campaign.frame_length_mm,
                  "fabric_length_mm": cal.campaign.fabric_length_mm},
        "tests_used": sum(len(a.files_used) for a in cal.averages.values()),
        "tests_rejected": [r["file"] for r in rejections],
        "rejections": rejections,
        "outlier_rule": {"reference": "pointwise group median",
                         "robust_z_limit": OUTLIER_Z,
                         "floor_percent_of_peak": OUTLIER_FLOOR_PERCENT},
        "groups": groups,
        "yarn_rotation": {
            "coefficients_N_per_m": [float(c) for c in dec.law.poly_N_per_m],
            "fit_points": int(dec.yarn_points_gamma_rad.size),
            "rmse_percent_vs_unstitched": dec.yarn_rmse_percent_vs_unstitched,
        },
        "stitch": {"slack_rad": st.slack_rad, "damage_onset_rad": st.damage_onset_rad,
                   "failure_rad": st.failure_rad, "peak_N_per_m": st.peak_N_per_m},
        "fit_rmse_percent": dec.fit_rmse_percent,
        "material": {"name": cal.fabric.name, "file": "material.toml"},
    }


def characterise(manifest_path: Path, out_dir: Path) -> dict:
    """Calibrate and write material.toml, curves.csv, the plots and summary.json (last).

    Returns the summary dictionary.
    """
    from drapesim.characterise import plots

    cal = calibrate(manifest_path)
    summary = summary_dict(cal)
    out = prepare_out_dir(out_dir)
    write_text(out / "material.toml", fabric_to_toml(cal.fabric))
    write_text(out / "curves.csv", curves_table(cal))
    save_figure(plots.plot_tests(cal.tests, cal.averages), out / "tests.png")
    save_figure(plots.plot_decomposition(cal.averages, cal.decomposition),
                out / "decomposition.png")
    save_figure(plots.plot_fit(cal.averages, cal.decomposition), out / "fit.png")
    write_json(out / "summary.json", summary)
    return summary
