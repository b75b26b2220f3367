"""Rigid tools as exact signed-distance surfaces (spec §5.2).

Each tool is a small class: immutable geometry, the press-axis (z) offset of its current
position as the only state, and a numba kernel that writes, for every node, the signed
distance to the tool surface (positive outside the tool) and the outward unit normal.
A new analytic tool is one more class of this shape; the contact law
(kernels.contact) is the same for all of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from drapesim.errors import InputError


@njit(parallel=True, cache=True)
def _punch_distance(node_x, radius, centre_z, axis, out_distance, out_normal):
    """Hemisphere of ``radius`` centred on (0, 0, centre_z), its pole towards ``axis``
    (+1: +z, −1: −z), on a cylindrical shank of the same radius behind it."""
    for n in prange(node_x.shape[0]):
        x = node_x[n, 0]
        y = node_x[n, 1]
        h = axis * (node_x[n, 2] - centre_z)
        if h >= 0.0:
            r = math.sqrt(x * x + y * y + h * h)
            out_distance[n] = r - radius
            if r > 0.0:
                out_normal[n, 0] = x / r
                out_normal[n, 1] = y / r
                out_normal[n, 2] = axis * h / r
            else:
                out_normal[n, 0] = 0.0
                out_normal[n, 1] = 0.0
                out_normal[n, 2] = axis
        else:
            r = math.sqrt(x * x + y * y)
            out_distance[n] = r - radius
            if r > 0.0:
                out_normal[n, 0] = x / r
                out_normal[n, 1] = y / r
            else:
                out_normal[n, 0] = 1.0
                out_normal[n, 1] = 0.0
            out_normal[n, 2] = 0.0


@njit(parallel=True, cache=True)
def _holed_platen_distance(node_x, hole_radius, fillet_radius, face_z, facing, out_distance,
                           out_normal):
    """Plate filling the half-space beyond its face (facing = +1: solid below z = face_z;
    −1: solid above) with a central hole whose edge on the face is rounded.

    In the meridian plane (s = r − hole_radius, w = facing·(face_z − z) ≥ 0 inside the
    plate) the solid is the quarter plane s ≥ 0, w ≥ 0 with its corner rounded: the exact
    distance is that of the quarter plane shrunk by the fillet radius, minus the radius.
    """
    for n in prange(node_x.shape[0]):
        x = node_x[n, 0]
        y = node_x[n, 1]
        r = math.sqrt(x * x + y * y)
        s = r - hole_radius
        w = facing * (face_z - node_x[n, 2])
        # distances outside the shrunk quarter plane {s ≥ f, w ≥ f}
        qs = fillet_radius - s
        qw = fillet_radius - w
        if qs > 0.0 and qw > 0.0:
            length = math.sqrt(qs * qs + qw * qw)
            d = length
            gs = -qs / length
            gw = -qw / length
        elif qs > qw:
            d = qs
            gs = -1.0
            gw = 0.0
        else:
            d = qw
            gs = 0.0
            gw = -1.0
        out_distance[n] = d - fillet_radius
        # ∂/∂x = gs·x/r, ∂/∂z = gw·∂w/∂z = −facing·gw
        if r > 0.0:
            out_normal[n, 0] = gs * x / r
            out_normal[n, 1] = gs * y / r
        else:
            out_normal[n, 0] = 0.0
            out_normal[n, 1] = 0.0
        out_normal[n, 2] = -facing * gw


@dataclass(frozen=True)
class HemisphericalPunch:
    """Hemispherical punch on a cylindrical shank; its apex points along ``axis``."""

    radius_m: float
    apex_z_m: float
    """Apex height at zero offset [m]."""
    axis: int = 1
    """+1: apex up (the punch moves along +z to form); −1: apex down."""
    name: str = "punch"

    def __post_init__(self):
        if not self.radius_m > 0:
            raise InputError(f"punch radius must be positive (got {self.radius_m})")
        if self.axis not in (1, -1):
            raise InputError("punch axis must be +1 or -1")

    def distance(self, node_x: np.ndarray, offset_m: float, out_distance: np.ndarray,
                 out_normal: np.ndarray) -> None:
        """Signed distance [m] and outward normal of every node, tool displaced by
        ``offset_m`` along +z."""
        centre = self.apex_z_m + offset_m - self.axis * self.radius_m
        _punch_distance(node_x, self.radius_m, centre, float(self.axis), out_distance,
                        out_normal)


@dataclass(frozen=True)
class HoledPlaten:
    """Blank-holder platen with a central hole whose edge on the fabric side is filleted."""

    hole_radius_m: float
    fillet_radius_m: float
    face_z_m: float
    """Height of the face that touches the fabric, at zero offset [m]."""
    facing: int
    """+1: the platen lies below its face (lower platen); −1: above (upper platen)."""
    name: str = "platen"

    def __post_init__(self):
        if not self.hole_radius_m > 0 or self.fillet_radius_m < 0:
            raise InputError("platen hole radius must be positive, fillet radius ≥ 0")
        if self.fillet_radius_m >= self.hole_radius_m:
            raise InputError("the hole edge radius must be smaller than the hole radius")
        if self.facing not in (1, -1):
            raise InputError("facing must be +1 or -1")

    def distance(self, node_x: np.ndarray, offset_m: float, out_distance: np.ndarray,
                 out_normal: np.ndarray) -> None:
        _holed_platen_distance(node_x, self.hole_radius_m, self.fillet_radius_m,
                               self.face_z_m + offset_m, float(self.facing), out_distance,
                               out_normal)
