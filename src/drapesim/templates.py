"""Commented configuration templates (`drapesim init`), written from the configuration's
own models so that every key, its default and its description stay in step with what
`drapesim form` reads."""

from __future__ import annotations

import textwrap

TEMPLATES = ("hemisphere",)
"""Cases `drapesim init` can write."""

_HEADERS = {
    "hemisphere": (
        "drapesim form configuration: the reference case (spec §5.2), two 300 mm FCIM359\n"
        "plies at [0°/90°], stitch at 45°, formed over a 100 mm hemispherical punch\n"
        "through 104 mm blank-holder holes. Every key is shown at its default; delete the\n"
        "ones you keep. Run: drapesim form THIS.toml"),
}

_SHOWN = {("material", "name"): "fcim359"}
"""Keys written with the value their unset default stands for."""

_TOOL_EXAMPLE = """\
# Tools of other shapes (each replaces the one of its role of [tools]); see README:
# [[tool]]
# role = "punch"
# shape = "stl"                  # hemisphere | cylinder | box | stl
# file = "punch.stl"             # relative to this file
# units = "mm"
# grid_mm = 0.5
# axis_mm = [0.0, 0.0]
# stroke_direction = [0.0, 0.0, -1.0]
# travel_table = [[0.0, 0.0], [100.0, 10.0], [250.0, 50.0]]   # [time_ms, travel_mm]
#
# [[tool]]
# role = "die"                   # or "blank_holder"
# shape = "holed_platen"         # holed_platen | plane | box | stl
# hole_diameter_mm = 104.0
# edge_radius_mm = 5.0
# press_direction = [0.0, 0.0, -1.0]   # a blank holder's: where its force presses
"""

_PLIES_EXAMPLE = """\
# The layup ply by ply from the top (ply 1 touches the punch); it sets blank.plies, and a
# key left out takes [blank]'s (or [material]'s) value. The plies' materials must share
# the thickness and the compaction law.
# [[plies]]
# orientation_deg = 0.0
# stitch_angle_deg = 45.0
# material = "fcim359"           # a shipped name or a material file (relative to this file)
#
# [[plies]]
# orientation_deg = 90.0
"""


def _comment(text: str, width: int = 88) -> str:
    return "".join(f"# {line}\n" if line else "#\n"
                   for para in text.split("\n")
                   for line in (textwrap.wrap(para, width - 2) or [""]))


def _toml(value) -> str:
    """A value as inline TOML (lists on one line)."""
    import tomli_w

    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return tomli_w.dumps({"v": value}).strip()[len("v = "):]


def render_template(kind: str = "hemisphere") -> str:
    """The commented TOML of a case (one of TEMPLATES)."""
    from pydantic import BaseModel

    from drapesim.config import FormConfig

    if kind not in TEMPLATES:
        raise ValueError(f"no template {kind!r} (expected one of {', '.join(TEMPLATES)})")
    defaults = FormConfig()
    out = [_comment(_HEADERS[kind])]
    for section in FormConfig.model_fields:
        model = getattr(defaults, section)
        if not isinstance(model, BaseModel):
            continue
        out.append(f"\n[{section}]\n")
        for name, f in type(model).model_fields.items():
            if f.description:
                out.append(_comment(f.description))
            value = _SHOWN.get((section, name), getattr(model, name))
            if value is None:
                out.append(f"# {name} = ...   (optional; unset by default)\n")
            else:
                out.append(f"{name} = {_toml(value)}\n")
    out.append("\n" + _TOOL_EXAMPLE)
    out.append("\n" + _PLIES_EXAMPLE)
    return "".join(out)
