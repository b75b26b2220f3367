"""Rigid tools as shapes at poses (spec §5.2; issue 19).

A shape is immutable geometry in its own frame; it answers, for every node, the signed
distance to its surface (positive outside the solid, m) and the outward unit normal,
through a numba kernel of drapesim.kernels.shapes. A ``Tool`` is a shape at a pose —
the world position of the shape's origin and the rotation of its axes — that moves
rigidly along a direction: at an offset u along it the origin lies at
origin + u·direction, and every point of the surface moves with the tool's velocity
(the surface velocity the friction works against). The contact law
(kernels.contact) is the same for every shape.

Kinds: ``HemisphericalPunch`` (on its shank), ``HoledPlaten``, ``Plane``, ``Cylinder``,
``Box`` and ``TriangulatedSurface`` (a closed surface read from STL or OBJ,
drapesim.contact.surface_mesh).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from drapesim.errors import InputError
from drapesim.kernels import shapes as kernels

IDENTITY = np.eye(3)


@dataclass(frozen=True)
class Pose:
    """Where a shape sits: ``origin_m`` [3] (m), the world position of its origin, and
    ``rotation`` [3, 3], whose columns are its local axes in world coordinates (None:
    aligned with the world axes)."""

    origin_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation: np.ndarray | None = None

    def __post_init__(self):
        if len(self.origin_m) != 3 or not all(math.isfinite(v) for v in self.origin_m):
            raise InputError(f"a pose's origin must be three finite numbers "
                             f"(got {self.origin_m})")
        if self.rotation is not None:
            r = np.asarray(self.rotation, dtype=float)
            if r.shape != (3, 3) or not np.allclose(r.T @ r, np.eye(3), atol=1e-9) \
                    or np.linalg.det(r) < 0.0:
                raise InputError("a pose's rotation must be a proper rotation matrix "
                                 "(orthonormal, determinant +1)")
            object.__setattr__(self, "rotation", np.ascontiguousarray(r))

    @property
    def aligned(self) -> bool:
        return self.rotation is None

    @property
    def matrix(self) -> np.ndarray:
        return IDENTITY if self.rotation is None else self.rotation

    def to_world(self, local: np.ndarray) -> np.ndarray:
        """A local vector [3] in world coordinates."""
        return np.asarray(local, dtype=float) if self.rotation is None \
            else self.rotation @ np.asarray(local, dtype=float)


def rotation_about(axis, angle_deg: float) -> np.ndarray:
    """Rotation matrix [3, 3] by ``angle_deg`` about the unit vector along ``axis``."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    t = math.radians(angle_deg)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(t) * k + (1.0 - math.cos(t)) * (k @ k)


class Shape:
    """Geometry in its own frame. ``anchor_local`` [3] is the point of the shape the
    kernel measures from (the frame's origin unless stated); ``evaluate`` writes the
    signed distance and outward normal of every node for the shape anchored at
    ``anchor`` [3] (world) with ``rotation``. The analytic shapes name their kernel
    case (``kind``, a kernels.shapes.SHAPE_*) and its ``params``; one kernel serves them
    all."""

    anchor_local: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kind: int = -1

    def params(self) -> tuple[float, ...]:
        """The kernel's parameters of the shape (m, or ±1 for an orientation)."""
        return ()

    def __post_init__(self):
        # the kernel's argument, made once (a shape is immutable)
        object.__setattr__(self, "_params", np.array([*self.params(), 0.0, 0.0, 0.0,
                                                      0.0][:4], dtype=np.float64))

    def evaluate(self, node_x, anchor, rotation, aligned, out_distance, out_normal):
        kernels.analytic_distance(node_x, anchor, rotation, aligned, self.kind,
                                  self._params, out_distance, out_normal)

    def support_local(self, direction_local: np.ndarray) -> float:
        """Largest extent of the solid along a local unit direction (m): max p·d over
        the solid (used to place a tool against the blank)."""
        raise NotImplementedError

    @property
    def description(self) -> str:
        return type(self).__name__


@dataclass(frozen=True)
class HemisphericalPunch(Shape):
    """Hemispherical punch on a cylindrical shank: apex at the local origin, pointing
    along local ``axis``·z (+1 or −1); the sphere's centre lies ``radius_m`` behind it."""

    radius_m: float
    axis: int = 1
    kind = kernels.SHAPE_HEMISPHERE

    def __post_init__(self):
        if not self.radius_m > 0:
            raise InputError(f"punch radius must be positive (got {self.radius_m})")
        if self.axis not in (1, -1):
            raise InputError("punch axis must be +1 or -1")
        super().__post_init__()

    def params(self):
        return (self.radius_m, float(self.axis))

    @property
    def anchor_local(self):
        return (0.0, 0.0, -self.axis * self.radius_m)

    def support_local(self, direction_local):
        d = np.asarray(direction_local, dtype=float)
        centre = np.array(self.anchor_local)
        if d[2] * self.axis >= 0.0:  # towards the apex side: the sphere
            return float(centre @ d + self.radius_m)
        return math.inf  # the shank has no end

    @property
    def description(self):
        return f"hemisphere of {2e3 * self.radius_m:g} mm"


@dataclass(frozen=True)
class HoledPlaten(Shape):
    """Blank-holder platen: the half-space behind its face (the local plane z = 0) with
    a central hole about the local z axis, its edge on the face filleted."""

    hole_radius_m: float
    fillet_radius_m: float
    facing: int
    """+1: the platen lies below its face (a die, the lower platen); −1: above."""

    def __post_init__(self):
        if not self.hole_radius_m > 0 or self.fillet_radius_m < 0:
            raise InputError("platen hole radius must be positive, fillet radius ≥ 0")
        if self.fillet_radius_m >= self.hole_radius_m:
            raise InputError("the hole edge radius must be smaller than the hole radius")
        if self.facing not in (1, -1):
            raise InputError("facing must be +1 or -1")
        super().__post_init__()

    kind = kernels.SHAPE_HOLED_PLATEN

    def params(self):
        return (self.hole_radius_m, self.fillet_radius_m, float(self.facing))

    def support_local(self, direction_local):
        d = np.asarray(direction_local, dtype=float)
        return 0.0 if d[2] * self.facing >= 0.0 and abs(d[2]) == 1.0 else math.inf

    @property
    def description(self):
        return f"platen with a {2e3 * self.hole_radius_m:g} mm hole"


@dataclass(frozen=True)
class Plane(Shape):
    """The half-space below the local plane z = 0."""

    kind = kernels.SHAPE_PLANE

    def support_local(self, direction_local):
        d = np.asarray(direction_local, dtype=float)
        return 0.0 if d[2] == 1.0 else math.inf


@dataclass(frozen=True)
class Cylinder(Shape):
    """Solid capped cylinder about the local z axis, centred on the origin."""

    radius_m: float
    length_m: float

    def __post_init__(self):
        if not (self.radius_m > 0 and self.length_m > 0):
            raise InputError("a cylinder needs a positive radius and length "
                             f"(got {self.radius_m} m, {self.length_m} m)")
        super().__post_init__()

    kind = kernels.SHAPE_CYLINDER

    def params(self):
        return (self.radius_m, 0.5 * self.length_m)

    def support_local(self, direction_local):
        d = np.asarray(direction_local, dtype=float)
        return float(0.5 * self.length_m * abs(d[2]) + self.radius_m * math.hypot(d[0], d[1]))


@dataclass(frozen=True)
class Box(Shape):
    """Solid box centred on the origin with the given edge lengths along the local
    axes."""

    size_m: tuple[float, float, float]

    def __post_init__(self):
        if len(self.size_m) != 3 or not all(s > 0 for s in self.size_m):
            raise InputError(f"a box needs three positive edge lengths (got {self.size_m})")
        super().__post_init__()

    kind = kernels.SHAPE_BOX

    def params(self):
        return tuple(0.5 * s for s in self.size_m)

    def support_local(self, direction_local):
        d = np.abs(np.asarray(direction_local, dtype=float))
        return float(0.5 * np.dot(self.size_m, d))


@dataclass(frozen=True)
class Tool:
    """A shape at a pose, moving rigidly along ``direction`` (a world unit vector)."""

    shape: Shape
    pose: Pose = field(default_factory=Pose)
    direction: tuple[float, float, float] = (0.0, 0.0, 1.0)
    name: str = "tool"

    def __post_init__(self):
        length = math.sqrt(sum(c * c for c in self.direction))
        if not abs(length - 1.0) < 1e-12:
            raise InputError(f"{self.name}: the motion direction must be a unit vector "
                             f"(got {self.direction})")
        rotation = self.pose.matrix
        anchor = tuple(float(v) for v in rotation @ np.asarray(self.shape.anchor_local))
        object.__setattr__(self, "_anchor_offset", anchor)
        object.__setattr__(self, "_rotation", np.ascontiguousarray(rotation))
        # the anchor of the current step, rewritten in place by distance (called every
        # step: no array made in the time loop)
        object.__setattr__(self, "_anchor", np.zeros(3))

    def anchor_m(self, offset_m: float, out: np.ndarray | None = None) -> np.ndarray:
        """World position [3] of the shape's anchor at offset u along the direction:
        origin + u·direction, plus the anchor's place in the shape (m); into ``out``
        if given."""
        out = np.empty(3) if out is None else out
        o, d, a = self.pose.origin_m, self.direction, self._anchor_offset
        for k in range(3):
            out[k] = (o[k] + offset_m * d[k]) + a[k]
        return out

    def distance(self, node_x: np.ndarray, offset_m: float, out_distance: np.ndarray,
                 out_normal: np.ndarray) -> None:
        """Signed distance [n] (m) and outward normal [n, 3] of every node, the tool
        displaced by ``offset_m`` along its direction."""
        self.shape.evaluate(node_x, self.anchor_m(offset_m, self._anchor), self._rotation,
                            self.pose.aligned, out_distance, out_normal)

    def surface_velocity(self, speed_m_per_s: float) -> np.ndarray:
        """Velocity [3] (m/s) of every point of the surface at the given speed along
        the direction (a rigid translation)."""
        return speed_m_per_s * np.asarray(self.direction, dtype=float)

    def point_distance(self, p: np.ndarray, offset_m: float = 0.0):
        """(signed distance, outward normal [3]) of one point (for the drape)."""
        d = np.empty(1)
        n = np.empty((1, 3))
        self.distance(np.ascontiguousarray(np.asarray(p, dtype=float).reshape(1, 3)),
                      offset_m, d, n)
        return float(d[0]), n[0].copy()

    def support(self, direction_world) -> float:
        """Largest extent of the solid at zero offset along a world unit direction (m)."""
        d = np.asarray(direction_world, dtype=float)
        local = self.pose.matrix.T @ d
        return float(np.dot(self.pose.origin_m, d) + self.shape.support_local(local))
