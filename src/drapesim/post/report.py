"""The preform report: one self-contained HTML page of a forming run (figures embedded),
to be mailed as it is (`drapesim report RUN_DIR`)."""

from __future__ import annotations

import base64
import html
import json
import tomllib
from datetime import datetime
from pathlib import Path

from drapesim.criteria import QualityLimits
from drapesim.errors import InputError

STYLE = """
body { font-family: sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.8em;
  border-bottom: 1px solid #ccc; } h3 { font-size: 1.05em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.9em; }
td, th { border: 1px solid #ccc; padding: 3px 8px; text-align: right; }
th { background: #f2f2f2; } td.l, th.l { text-align: left; }
img { max-width: 100%; margin: 0.4em 0; } .pair img { max-width: 49%; }
.bad { color: #b00; font-weight: bold; } .ok { color: #070; }
"""


def _img(path: Path, alt: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(alt)}">'


def _table(header: list[str], rows: list[list], left: int = 1) -> str:
    def cell(tag, k, v):
        cls = ' class="l"' if k < left else ""
        return f"<{tag}{cls}>{html.escape(str(v))}</{tag}>"

    head = "".join(cell("th", k, h) for k, h in enumerate(header))
    body = "".join("<tr>" + "".join(cell("td", k, v) for k, v in enumerate(r)) + "</tr>"
                   for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _check(value: float | None, limit: float) -> str:
    if value is None:
        return "–"
    mark = "ok" if value <= limit else "bad"
    return f'<span class="{mark}">{value:.2f} %</span> (limit {limit:g} %)'


def read_run(run_dir: Path) -> tuple[dict, dict, dict]:
    summary_path = run_dir / "summary.json"
    if not run_dir.is_dir():
        raise InputError("not a folder (expected the output folder of drapesim form)",
                         path=run_dir)
    if not summary_path.is_file():
        if (run_dir / "failure.json").is_file():
            raise InputError("this run stopped as unstable (see failure.json); no results "
                             "to report", path=run_dir)
        if (run_dir / "checkpoint.npz").is_file():
            raise InputError("this run is unfinished; continue it with drapesim form "
                             f"--resume {run_dir}", path=run_dir)
        raise InputError("no summary.json: not a finished forming run (drapesim form "
                         "writes it last)", path=run_dir)
    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"summary.json is not valid JSON ({exc})", path=summary_path) from None
    if "frames" not in summary or "energy" not in summary:
        raise InputError("summary.json has no 'frames'/'energy': not a forming run",
                         path=summary_path)
    config, material = {}, {}
    for name, target in (("config.toml", config), ("material.toml", material)):
        path = run_dir / name
        if path.is_file():
            target.update(tomllib.loads(path.read_text(encoding="utf-8")))
    return summary, config, material


def missing_inputs(run_dir: Path, summary: dict) -> list[str]:
    """The files of a finished run that the report reads but the folder lacks (the
    report leaves their rows or maps out and says so)."""
    run_dir = Path(run_dir)
    names = ["config.toml", "material.toml", "energies.png", "forces.png"]
    for frame in summary.get("frames", []):
        label = f"{frame['punch_mm']:g}mm"
        for k in range(1, len(frame.get("plies", [])) + 1):
            names += [f"shear_ply{k}_{label}.png", f"defects_ply{k}_{label}.png"]
    return [n for n in names if not (run_dir / n).is_file()]


def read_drape(drape_dir: Path) -> dict:
    """The summary of a ``drapesim drape`` folder; InputError when it is not one."""
    drape_dir = Path(drape_dir)
    path = drape_dir / "summary.json"
    if not path.is_file():
        raise InputError("no summary.json: not a drapesim drape folder", path=drape_dir)
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"summary.json is not valid JSON ({exc})", path=path) from None
    if "plies" not in summary or "method" not in summary:
        raise InputError("summary.json has no 'plies'/'method': not a drape", path=path)
    return summary


def _drape_section(run_dir: Path, summary: dict, drape_dir: Path, drape: dict) -> list[str]:
    """The drape estimate beside the forming result: statistics and the two maps of each
    ply side by side (the forming run's last frame)."""
    last = summary["frames"][-1]
    label = f"{last['punch_mm']:g}mm"
    parts = [f"<h2>Drape estimate beside the forming result ({html.escape(drape['method'])}"
             f", pre-shear {drape['plies'][0]['pre_shear_deg']:+.2f}°)</h2>",
             f"<p>Drape folder <code>{html.escape(str(Path(drape_dir).resolve()))}</code>; "
             f"net spacing {drape['spacing_mm']:g} mm on the {html.escape(drape['tool'])}; "
             f"the forming run at {last['punch_mm']:g} mm.</p>"]
    rows = []
    for k, (net, ply) in enumerate(zip(drape["plies"], last["plies"], strict=False), 1):
        d, f = net["shear_deg"], ply["shear_deg_in_hole"] if "shear_deg_in_hole" in ply \
            else ply["shear_deg"]
        rows.append([f"ply {k}", f"{d['max_negative']:.1f} / {d['max_positive']:.1f}",
                     f"{f['max_negative']:.1f} / {f['max_positive']:.1f}",
                     f"{d['median']:.1f}", f"{f['median']:.1f}"])
    parts.append(_table(["", "drape min / max γ °", "forming (in the hole) min / max γ °",
                         "drape median", "forming median"], rows))
    for k in range(1, len(drape["plies"]) + 1):
        maps = [(Path(drape_dir) / f"shear_ply{k}.png", f"drape ply {k}"),
                (run_dir / f"shear_ply{k}_{label}.png", f"forming ply {k} at {label}")]
        shown = [_img(path, alt) for path, alt in maps if path.is_file()]
        if shown:
            parts.append(f"<h3>Ply {k}: drape (left), forming (right)</h3>"
                         '<div class="pair">' + "".join(shown) + "</div>")
    return parts


def render(run_dir: Path, comparison: dict | None = None,
           comparison_dir: Path | None = None, drape_dir: Path | None = None) -> str:
    """The report's HTML text. ``comparison``: a compare-grid summary whose plots lie
    in ``comparison_dir``; ``drape_dir``: a drapesim drape folder shown beside the run."""
    run_dir = Path(run_dir)
    summary, config, material = read_run(run_dir)
    e = summary["energy"]
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>drapesim preform "
             f"report</title><style>{STYLE}</style></head><body>",
             "<h1>Preform report: hemisphere matched-tool forming</h1>",
             f"<p>Run folder <code>{html.escape(str(run_dir.resolve()))}</code>; report "
             f"written {datetime.now():%Y-%m-%d %H:%M}.</p>"]

    missing = missing_inputs(run_dir, summary)
    if missing:
        parts.append('<p class="bad">Missing from the run folder and left out of this '
                     f"report: {html.escape(', '.join(missing))}.</p>")

    parts.append("<h2>Set-up</h2>")
    tools = config.get("tools", {})
    process, blank = config.get("process", {}), config.get("blank", {})
    rows = [["element size", f"{summary['element_size_mm']:g} mm"],
            ["elements", f"{summary['elements']:,} ({summary.get('plies', '?')} plies)"],
            ["material", f"{summary.get('material', material.get('name', '?'))}: "
                         f"{material.get('description', '')}"]]
    if tools:
        rows += [["punch diameter", f"{tools['punch_diameter_mm']:g} mm"],
                 ["blank-holder hole", f"{tools['hole_diameter_mm']:g} mm, edge radius "
                                       f"{tools['hole_edge_radius_mm']:g} mm"]]
    if process:
        bhf = ", ".join(f"{p:g} mm: {f:g} N" for p, f in process["blank_holder_force"])
        rows += [["punch stroke", f"{process['punch_stroke_mm']:g} mm in "
                                  f"{summary.get('punch_time_s', 0) * 1e3:.0f} ms"],
                 ["friction tool–fabric / fabric–fabric",
                  f"{process['friction_tool_fabric']:g} / {process['friction_fabric_fabric']:g}"],
                 ["blank-holder force", bhf]]
    outline = blank.get("outline_mm")
    shape = (f"{blank.get('size_mm', 0):g} mm square" if not outline else
             f"polygon of {len(outline)} corners ("
             + ", ".join(f"{x:g}, {y:g}" for x, y in outline) + " mm)")
    if blank and config.get("plies"):
        names = summary.get("ply_materials") or []
        rows += [["blank", shape]]
        for k, ply in enumerate(config["plies"]):
            orientation = ply.get("orientation_deg", blank["orientation_deg"])
            stitch = ply.get("stitch_angle_deg", blank["stitch_angle_deg"])
            name = names[k] if k < len(names) else ply.get("material", "")
            rows += [[f"ply {k + 1}", f"orientation {orientation}°, stitch at {stitch:g}°"
                                      + (f", {name}" if name else "")]]
    elif blank:
        rows += [["blank", f"{shape}, orientation {blank['orientation_deg']}°, stitch at "
                           f"{blank['stitch_angle_deg']:g}°"]]
    rows += [["steps, wall time", f"{summary['steps']:,} steps, {summary['wall_s']:.0f} s "
                                  f"({summary['ns_per_element_cycle']:.0f} ns per element-"
                                  "cycle)"]]
    parts.append(_table(["", ""], rows, left=2))

    parts.append("<h2>Energy checks</h2>")
    # the run's own limits (summaries written before they were stored: the defaults)
    limits = {**QualityLimits().as_dict(), **summary.get("limits", {})}
    since = e.get("ratios_from_punch_mm")
    window = ("after the first 10 % of the stroke" if since is None else
              f"from {since:.3g} mm of punch travel on (past the first 10 % of the stroke, "
              "once the internal energy reached 0.01 % of its largest value)")
    parts.append(f"<p>Maxima {window}. Kinetic/internal: "
                 f"{_check(e.get('kinetic_to_internal_max_percent'), limits['kinetic_to_internal_percent'])}; "  # noqa: E501
                 f"hourglass/internal: {_check(e.get('hourglass_to_internal_max_percent'), limits['hourglass_to_internal_percent'])}; "  # noqa: E501
                 f"energy balance error: {_check(e.get('balance_error_percent'), limits['balance_error_percent'])}; "  # noqa: E501
                 f"friction dissipation {e.get('friction_dissipation_J', 0):.2f} J of "
                 f"{e.get('input_J', 0):.2f} J put in.</p>")
    pair = [p for p in ("energies.png", "forces.png") if (run_dir / p).is_file()]
    parts.append('<div class="pair">' + "".join(_img(run_dir / p, p) for p in pair)
                 + "</div>")

    for frame in summary["frames"]:
        punch = frame["punch_mm"]
        label = f"{punch:g}mm"
        parts.append(f"<h2>Punch at {punch:g} mm (punch force "
                     f"{frame['punch_force_N']:.0f} N)</h2>")
        rows = []
        for k, ply in enumerate(frame["plies"], start=1):
            s = ply["shear_deg"]
            d = ply.get("defects", {})
            meso = d.get("meso_area_mm2", {})
            rows.append([f"ply {k}", f"{s['max_negative']:.1f}", f"{s['p5']:.1f}",
                         f"{s['p25']:.1f}", f"{s['median']:.1f}", f"{s['p75']:.1f}",
                         f"{s['p95']:.1f}", f"{s['max_positive']:.1f}",
                         f"{d.get('macro_area_mm2', 0):.0f}",
                         f"{meso.get('convex', 0):.0f}", f"{meso.get('concave', 0):.0f}"])
        parts.append(_table(["", "min γ °", "p5", "p25", "median", "p75", "p95", "max γ °",
                             "macro mm²", "meso convex mm²", "meso concave mm²"], rows))
        for k in range(1, len(frame["plies"]) + 1):
            shear = run_dir / f"shear_ply{k}_{label}.png"
            defects = run_dir / f"defects_ply{k}_{label}.png"
            parts.append(f"<h3>Ply {k}</h3>")
            if shear.is_file():
                parts.append(_img(shear, f"shear map ply {k} at {label}"))
            if defects.is_file():
                parts.append(_img(defects, f"defect map ply {k} at {label}"))

    if comparison is not None and comparison_dir is not None:
        c = comparison
        parts.append("<h2>Grid strain analysis: simulated against measured</h2>")
        parts.append(f"<p>Simulated grid <code>{html.escape(c['simulated'])}</code>; "
                     f"measured: {html.escape(', '.join(c['measured']))}.</p>")
        rows = [["points compared", c["points_compared"]],
                ["distance mean / max", f"{c['distance_mm']['mean']:.2f} / "
                                        f"{c['distance_mm']['max']:.2f} mm"],
                ["shear difference |mean| / max |·|",
                 "–" if c["shear_diff_deg"]["mean_abs"] is None else
                 f"{c['shear_diff_deg']['mean_abs']:.2f} / {c['shear_diff_deg']['max_abs']:.2f}°"],
                ["density RMSE", "–" if c["pdf_rmse_percent"] is None else
                 f"{c['pdf_rmse_percent']:.1f} % of the measured peak"],
                ["repeatability", "–" if c["repeatability_rmse_percent"] is None else
                 f"{c['repeatability_rmse_percent']:.1f} % of the range"]]
        parts.append(_table(["", ""], rows, left=2))
        for name in ("distance.png", "shear_difference.png", "densities.png"):
            parts.append(_img(comparison_dir / name, name))
    if drape_dir is not None:
        parts += _drape_section(run_dir, summary, drape_dir, read_drape(drape_dir))
    parts.append("</body></html>")
    return "\n".join(parts)
