"""The rigid tools of a forming configuration as shapes at poses (drapesim.contact.shapes):
the punch, the die and the blank holder, from [[tool]] or the hemisphere's [tools]."""

from __future__ import annotations

import math

import numpy as np

from drapesim.config import FormConfig
from drapesim.contact.shapes import HemisphericalPunch, HoledPlaten, Pose, Tool


def hole_of(config: FormConfig) -> tuple[float, float]:
    """(radius, edge radius) of the blank-holder hole [m] (FormConfig.hole_mm)."""
    diameter_mm, edge_mm = config.hole_mm()
    return 0.5 * diameter_mm * 1e-3, edge_mm * 1e-3


def tool_shape(entry, facing: int = 1):
    """The shape of a [[tool]] entry (config.ToolEntry) in metres; ``facing`` orients a
    holed platen (+1: the solid below its face, a die; −1: above, a blank holder). A
    hemisphere points its apex down (−z)."""
    from drapesim.contact.shapes import Box, Cylinder, Plane
    from drapesim.contact.surface_mesh import TriangulatedSurface

    if entry.shape == "hemisphere":
        return HemisphericalPunch(radius_m=0.5 * entry.diameter_mm * 1e-3, axis=-1)
    if entry.shape == "cylinder":
        return Cylinder(radius_m=0.5 * entry.diameter_mm * 1e-3,
                        length_m=entry.length_mm * 1e-3)
    if entry.shape == "box":
        return Box(size_m=tuple(v * 1e-3 for v in entry.size_mm))
    if entry.shape == "holed_platen":
        return HoledPlaten(0.5 * entry.hole_diameter_mm * 1e-3, entry.edge_radius_mm * 1e-3,
                           facing=facing)
    if entry.shape == "plane":
        return Plane()
    return TriangulatedSurface.from_file(entry.file, units=entry.units,
                                         grid_spacing_m=entry.grid_mm * 1e-3)


def platen_tool(config: FormConfig, role: str, face_z_m: float) -> Tool:
    """The die (role "die": under the blank, its highest point at ``face_z_m``) or the
    blank holder ("blank_holder": on it, its lowest point at ``face_z_m``): the [[tool]]
    of that role, else [tools]' holed platen. The die stays put; the blank holder moves
    under its force along its press_direction (the press axis by default)."""
    from drapesim.contact.shapes import Plane

    facing = 1 if role == "die" else -1
    name = "lower platen" if role == "die" else "upper platen"
    entry = next((e for e in config.tool if e.role == role), None)
    if entry is None:
        t = config.tools
        return Tool(HoledPlaten(0.5 * t.hole_diameter_mm * 1e-3, t.hole_edge_radius_mm * 1e-3,
                                facing=facing), Pose((0.0, 0.0, face_z_m)), name=name)
    shape = tool_shape(entry, facing)
    rotation = None
    if isinstance(shape, Plane) and role == "blank_holder":
        rotation = np.diag([1.0, -1.0, -1.0])  # the half-space above its face
    toward_blank = (0.0, 0.0, float(facing))
    # the point of the solid nearest the blank at the face height
    z = face_z_m - facing * Tool(shape, Pose((0.0, 0.0, 0.0), rotation)).support(toward_blank)
    return Tool(shape, Pose((entry.axis_mm[0] * 1e-3, entry.axis_mm[1] * 1e-3, z), rotation),
                direction=(platen_direction(config) if role == "blank_holder"
                           else (0.0, 0.0, 1.0)), name=name)


def platen_direction(config: FormConfig) -> tuple[float, float, float]:
    """The unit direction the blank holder's offset follows (+ away from the blank): the
    opposite of its press_direction, +z for the reference case."""
    return _offset_direction(config, "blank_holder", "press_direction")


def _offset_direction(config: FormConfig, role: str, key: str) -> tuple[float, float, float]:
    """The unit direction a tool's offset follows: the opposite of the direction ``key``
    of the [[tool]] of ``role`` (where it travels or presses), +z without one."""
    entry = next((e for e in config.tool if e.role == role), None)
    if entry is None:
        return (0.0, 0.0, 1.0)
    d = np.asarray(getattr(entry, key), dtype=float)
    d = -d / np.linalg.norm(d)
    return (float(d[0]), float(d[1]), float(d[2]))


def punch_shape_of(config: FormConfig):
    """(shape, (x, y) of its origin [m], the config field it comes from) of the punch:
    the [[tool]] of role punch, else [tools]' hemisphere (apex down)."""
    entry = next((e for e in config.tool if e.role == "punch"), None)
    if entry is None:
        return (HemisphericalPunch(radius_m=0.5 * config.tools.punch_diameter_mm * 1e-3,
                                   axis=-1), (0.0, 0.0), "tools.punch_diameter_mm")
    return tool_shape(entry), (entry.axis_mm[0] * 1e-3, entry.axis_mm[1] * 1e-3), "tool"


def punch_direction(config: FormConfig) -> tuple[float, float, float]:
    """The unit direction of the punch's offset (the opposite of its stroke, which the
    offset −u·direction follows): +z for the reference case."""
    return _offset_direction(config, "punch", "stroke_direction")


def punch_radius_m(shape, xy_m) -> float:
    """Largest distance of the punch from the press axis through the hole's centre
    [m], for the check that it fits through the hole."""
    from drapesim.contact.shapes import Box, Cylinder
    from drapesim.contact.surface_mesh import TriangulatedSurface

    if isinstance(shape, TriangulatedSurface):
        v = shape.vertices_m[:, :2] + np.asarray(xy_m)
        return float(np.sqrt((v * v).sum(axis=1)).max())
    offset = math.hypot(*xy_m)
    if isinstance(shape, Box):
        return offset + 0.5 * math.hypot(shape.size_m[0], shape.size_m[1])
    if isinstance(shape, (Cylinder, HemisphericalPunch)):
        return offset + shape.radius_m
    raise TypeError(f"no radius for a punch of {type(shape).__name__}")
