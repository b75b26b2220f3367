"""Pydantic models of the forming configuration (TOML, mm/N/degrees at the edges)."""

from __future__ import annotations

import difflib
import math
from typing import Annotated, Literal, NamedTuple

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class MeshSection(_Strict):
    element_size_mm: float = Field(
        default=10.0, gt=0.0, le=100.0,
        description="default 10 mm: the reference case in about 2 minutes on 2 cores; "
                    "5 mm takes 13–17, the source's 1 mm hours (docs/benchmarks.md)")


class ToolsSection(_Strict):
    punch_diameter_mm: float = Field(default=100.0, gt=0.0, le=2000.0)
    hole_diameter_mm: float = Field(default=104.0, gt=0.0, le=2000.0)
    hole_edge_radius_mm: float = Field(default=5.0, ge=0.0, le=500.0)
    blank_holder_mass_kg: float = Field(
        default=1.0, gt=0.0, description="mass of the force-controlled upper platen "
        "(assumed; only its dynamics, not the quasi-static result, depends on it)")
    fabric_compaction: bool = Field(
        default=True, description="the tools press the fabric through its own "
        "compaction law (the material's [compaction]); false, or a material without "
        "one: a stiff penalty at half the ply thickness")
    compaction_areal_density: bool = Field(
        default=False, description="the compaction law follows the fabric's areal "
        "density: where the ply is sheared or its yarns are compressed (current over "
        "reference area J < 1) it holds 1/J times the fibres per area, so it is thicker "
        "at a given pressure and takes more of the blank-holder force; the conjugate "
        "in-plane force is applied (docs/model.md)")


SHAPES_OF_ROLE = {"punch": ("hemisphere", "cylinder", "box", "stl"),
                  "die": ("holed_platen", "plane", "box", "stl"),
                  "blank_holder": ("holed_platen", "plane", "box", "stl")}
"""The shape kinds each role of [[tool]] accepts."""


class ToolEntry(_Strict):
    """One rigid tool of ``[[tool]]``: a role, a shape kind with its own fields and its
    place in the blank plane; it replaces the tool of that role of [tools]. The punch
    moves by the stroke along stroke_direction, its lowest point starting on the top
    ply; the die stays put with its highest point at z = 0, under the bottom ply; the
    blank holder rests with its lowest point on the top ply and presses along −z with
    the blank-holder force."""

    role: Literal["punch", "die", "blank_holder"] = Field(
        description="what the tool does: punch (displacement-controlled by the stroke), "
        "die (fixed, under the blank) or blank_holder (force-controlled, on the blank)")
    shape: Literal["hemisphere", "cylinder", "box", "stl", "holed_platen", "plane"] = Field(
        description="punch: hemisphere (on a shank: diameter_mm), cylinder (flat end: "
        "diameter_mm, length_mm), box (size_mm = [x, y, z]) or stl (a closed triangulated "
        "surface in file, STL or OBJ); die and blank holder: holed_platen "
        "(hole_diameter_mm, edge_radius_mm), plane, box or stl")
    diameter_mm: float | None = Field(default=None, gt=0.0, le=2000.0)
    hole_diameter_mm: float | None = Field(default=None, gt=0.0, le=2000.0)
    edge_radius_mm: float | None = Field(default=None, ge=0.0, le=500.0)
    length_mm: float | None = Field(default=None, gt=0.0, le=2000.0)
    size_mm: list[float] | None = Field(default=None, min_length=3, max_length=3)
    file: str | None = Field(default=None, description="surface file (STL or OBJ), "
                             "relative to the configuration file's folder")
    units: Literal["mm", "m"] = Field(default="mm", description="units of the file's "
                                      "coordinates")
    grid_mm: float = Field(default=0.5, gt=0.0, le=10.0, description="spacing of the "
                           "signed-distance grid of a surface file (finer than the "
                           "tool's smallest radius)")
    stroke_direction: list[float] = Field(
        default_factory=lambda: [0.0, 0.0, -1.0], min_length=3, max_length=3,
        description="direction the punch travels by the stroke (normalised; it must have a "
        "downward component): [0, 0, -1] is the press axis")
    press_direction: list[float] = Field(
        default_factory=lambda: [0.0, 0.0, -1.0], min_length=3, max_length=3,
        description="direction the blank holder presses along with the blank-holder force "
        "and moves along under it (normalised; it must have a downward component): "
        "[0, 0, -1] is the press axis")
    travel_table: list[Annotated[list[float], Field(min_length=2, max_length=2)]] | None = \
        Field(default=None, description="the punch's prescribed motion as [time_ms, "
              "travel_mm] pairs along stroke_direction, the time counted from the end of "
              "the clamping: from [0, 0], times increasing, the travel never decreasing, "
              "to process.punch_stroke_mm at the punch phase's end (monotone cubic in "
              "between). Unset: the smooth geometric ramp over process.punch_time_ms")
    axis_mm: list[float] = Field(default_factory=lambda: [0.0, 0.0], min_length=2,
                                 max_length=2, description="x, y of the tool's axis (its "
                                 "local origin) over the blank, whose centre is 0, 0; for "
                                 "a surface file the file's own x, y are kept and this "
                                 "shifts them")

    @model_validator(mode="after")
    def _fields_of_the_shape(self):
        if self.shape not in SHAPES_OF_ROLE[self.role]:
            raise ValueError(f"a {self.role} can be of shape "
                             f"{', '.join(SHAPES_OF_ROLE[self.role])} (got {self.shape})")
        needs = {"hemisphere": ("diameter_mm",), "cylinder": ("diameter_mm", "length_mm"),
                 "box": ("size_mm",), "stl": ("file",),
                 "holed_platen": ("hole_diameter_mm", "edge_radius_mm"),
                 "plane": ()}[self.shape]
        for name in needs:
            if getattr(self, name) is None:
                raise ValueError(f"a tool of shape {self.shape} needs {name}")
        allowed = set(needs) | {"role", "shape", "axis_mm"} | (
            {"stroke_direction", "travel_table"} if self.role == "punch" else set()) | (
            {"press_direction"} if self.role == "blank_holder" else set()) | (
            {"units", "grid_mm"} if self.shape == "stl" else set())
        # (a field at its default says nothing: a dumped and reloaded entry has them all)
        extra = sorted(n for n, f in type(self).model_fields.items()
                       if n not in allowed and getattr(self, n) != f.get_default(
                           call_default_factory=True))
        if extra:
            raise ValueError(f"{', '.join(extra)}: not a field of a tool of shape {self.shape}")
        if self.travel_table is not None:
            table = self.travel_table
            times, travels = [t for t, _ in table], [u for _, u in table]
            if len(table) < 2 or table[0] != [0.0, 0.0]:
                raise ValueError("travel_table starts with [0, 0] and has two rows or more")
            if any(b <= a for a, b in zip(times, times[1:], strict=False)):
                raise ValueError("travel_table times must increase")
            if any(b < a for a, b in zip(travels, travels[1:], strict=False)):
                raise ValueError("travel_table travels must not decrease (the frames are "
                                 "taken at travels)")
        for name in ("stroke_direction", "press_direction"):
            d = getattr(self, name)
            length = sum(v * v for v in d) ** 0.5
            if not length > 0 or d[2] / length > -0.1:
                raise ValueError(f"{name} must point down into the blank (its z "
                                 f"component below -0.1 of its length; got {d})")
        if self.size_mm is not None and not all(v > 0 for v in self.size_mm):
            raise ValueError("size_mm needs three positive edge lengths")
        if self.shape == "holed_platen" and self.edge_radius_mm >= 0.5 * self.hole_diameter_mm:
            raise ValueError("edge_radius_mm must be smaller than the hole radius")
        return self


class ProcessSection(_Strict):
    punch_stroke_mm: float = Field(default=50.0, gt=0.0, le=1000.0)
    frames_mm: list[float] = Field(default_factory=lambda: [10.0, 30.0, 50.0], min_length=1)
    friction_tool_fabric: float = Field(default=0.23, ge=0.0, le=2.0)
    friction_punch_fabric: float | None = Field(
        default=None, ge=0.0, le=2.0, description="friction coefficient between the "
        "punch and the fabric where it differs from the platens' (default: "
        "friction_tool_fabric, the source's one value for every tool)")
    friction_fabric_fabric: float = Field(default=0.36, ge=0.0, le=2.0)
    blank_holder_force: list[Annotated[list[float], Field(min_length=2, max_length=2)]] = \
        Field(default_factory=lambda: [[0.0, 1200.0], [50.0, 600.0]], min_length=1,
              description="[punch_mm, force_N] pairs, linear in between")
    punch_time_ms: float | None = Field(
        default=None, gt=0.0, description="duration of the punch stroke (time scaling); "
        "default: chosen for kinetic/internal energy below 5 %")
    punch_ramp_start_level: float = Field(
        default=0.05, gt=0.0, lt=1.0, description="share of the stroke that the punch "
        "reaches from rest (a quintic start) before its relative speed u̇/u takes over "
        "(amplitudes.GeometricRamp)")
    punch_ramp_stop_level: float = Field(
        default=0.5, gt=0.0, lt=1.0, description="share of the stroke from which the "
        "punch slows down smoothly to rest at the end")
    punch_ramp_rate_exponent: float = Field(
        default=0.0, ge=0.0, le=2.0, description="q: between the start and stop levels "
        "the relative speed u̇/u grows as (u/u_start)^q; 0 holds it constant")

    @field_validator("frames_mm")
    @classmethod
    def _frames_increasing(cls, v):
        if any(b <= a for a, b in zip(v, v[1:], strict=False)):
            raise ValueError("frames_mm must increase")
        if v[0] <= 0.0:
            raise ValueError("frames_mm must be positive")
        return v

    @model_validator(mode="after")
    def _ramp_levels(self):
        if self.punch_ramp_stop_level <= self.punch_ramp_start_level:
            raise ValueError("punch_ramp_stop_level must exceed punch_ramp_start_level")
        return self

    @field_validator("blank_holder_force")
    @classmethod
    def _bhf_table(cls, v):
        punch = [p for p, _ in v]
        if any(b <= a for a, b in zip(punch, punch[1:], strict=False)):
            raise ValueError("blank_holder_force punch_mm values must increase")
        if any(f < 0.0 for _, f in v):
            raise ValueError("blank_holder_force values must be ≥ 0 N")
        return v

    @model_validator(mode="after")
    def _frames_in_stroke(self):
        if self.frames_mm[-1] > self.punch_stroke_mm + 1e-9:
            raise ValueError(f"frames_mm must lie within the punch stroke "
                             f"({self.punch_stroke_mm:g} mm)")
        return self


class BlankSection(_Strict):
    size_mm: float = Field(default=300.0, gt=0.0, le=5000.0, description="side of the "
                           "square blank, centred on the press axis (unless outline_mm)")
    outline_mm: list[list[float]] | None = Field(
        default=None, description="the blank's outline as a polygon of any shape: its "
        "corners [[x, y], ...] in order (closed implicitly), the press axis at 0, 0; the "
        "mesh keeps the elements whose centre lies inside. Unset: the square of size_mm")
    plies: int = Field(default=2, ge=1, le=8)
    orientation_deg: list[float] | float = Field(
        default=0.0, description="G1 angle from x per ply (one value: all plies)")
    stitch_angle_deg: float = Field(default=45.0, gt=0.0, lt=90.0)
    concave_face_family: int = Field(
        default=2, ge=1, le=2, description="yarn family visible on the concave (punch) "
        "side; the other family shows on the convex side (spec §5.2)")

    @field_validator("outline_mm")
    @classmethod
    def _simple_polygon(cls, outline):
        if outline is None:
            return outline
        if len(outline) < 3 or any(len(p) != 2 for p in outline):
            raise ValueError("outline_mm needs three or more corners, each [x, y]")
        if any(not math.isfinite(v) or abs(v) > 5000.0 for p in outline for v in p):
            raise ValueError("outline_mm: corners within ±5000 mm of the press axis")
        crossing = polygon_self_crossing(outline)
        if crossing is not None:
            i, j = crossing
            raise ValueError(f"outline_mm crosses itself (edges {i + 1} and {j + 1}): give "
                             "the corners in order around the blank")
        if abs(polygon_area_mm2(outline)) < 1.0:
            raise ValueError("outline_mm encloses no area")
        return outline

    def outline(self) -> list[tuple[float, float]]:
        """The blank's corners [mm] counter-clockwise: outline_mm, else the square."""
        if self.outline_mm is None:
            a = 0.5 * self.size_mm
            return [(-a, -a), (a, -a), (a, a), (-a, a)]
        pts = [(float(x), float(y)) for x, y in self.outline_mm]
        return pts if polygon_area_mm2(pts) > 0 else pts[::-1]

    def orientations(self) -> list[float]:
        if isinstance(self.orientation_deg, list):
            if len(self.orientation_deg) != self.plies:
                raise ValueError("orientation_deg needs one value per ply")
            return list(self.orientation_deg)
        return [float(self.orientation_deg)] * self.plies


def polygon_area_mm2(points) -> float:
    """Signed area of a polygon (shoelace; > 0 counter-clockwise)."""
    n = len(points)
    return 0.5 * sum(points[i][0] * points[(i + 1) % n][1]
                     - points[(i + 1) % n][0] * points[i][1] for i in range(n))


def polygon_self_crossing(points) -> tuple[int, int] | None:
    """The first pair of non-adjacent edges of a polygon that cross or touch, else
    None (edge i runs from corner i to corner i + 1)."""
    n = len(points)

    def orient(a, b, c):
        v = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        return (v > 0) - (v < 0)

    def on_segment(a, b, c):  # c on segment ab, given collinear
        return (min(a[0], b[0]) <= c[0] <= max(a[0], b[0])
                and min(a[1], b[1]) <= c[1] <= max(a[1], b[1]))

    for i in range(n):
        a, b = points[i], points[(i + 1) % n]
        for j in range(i + 1, n):
            if j == i or (j + 1) % n == i or (i + 1) % n == j:
                continue  # adjacent edges share a corner
            c, d = points[j], points[(j + 1) % n]
            o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
            if (o1 != o2 and o3 != o4) or (o1 == 0 and on_segment(a, b, c)) or (
                    o2 == 0 and on_segment(a, b, d)) or (o3 == 0 and on_segment(c, d, a)) or (
                    o4 == 0 and on_segment(c, d, b)):
                return i, j
    return None


def distance_to_outline_mm(points, x: float, y: float) -> float:
    """Distance [mm] from (x, y) to the nearest edge of a polygon."""
    n = len(points)
    best = math.inf
    for i in range(n):
        (ax, ay), (bx, by) = points[i], points[(i + 1) % n]
        ex, ey = bx - ax, by - ay
        t = max(0.0, min(1.0, ((x - ax) * ex + (y - ay) * ey) / (ex * ex + ey * ey)))
        best = min(best, math.hypot(ax + t * ex - x, ay + t * ey - y))
    return best


class PlyEntry(_Strict):
    """One ply of ``[[plies]]``, from the top (ply 1, on the punch side) down: its
    orientation, stitch angle and material; a key left out takes [blank]'s (or
    [material]'s) value."""

    orientation_deg: float | None = Field(
        default=None, ge=-360.0, le=360.0, description="G1 angle from x [deg]")
    stitch_angle_deg: float | None = Field(
        default=None, gt=0.0, lt=90.0, description="angle of the stitch from G1 [deg] "
        "(it bisects G1 and G2)")
    material: str | None = Field(
        default=None, description="a shipped material's name or a material file "
        "(relative to the configuration file's folder); the plies' materials must share "
        "the thickness and the compaction law (the contacts take one)")


class Ply(NamedTuple):
    """A ply of the layup as the run takes it (FormConfig.layup)."""

    orientation_deg: float
    stitch_angle_deg: float
    material: str | None
    """None: the run's [material]."""


class MaterialSection(_Strict):
    name: str | None = None
    file: str | None = None

    @model_validator(mode="after")
    def _one(self):
        if self.name is not None and self.file is not None:
            raise ValueError("give either [material] name or file, not both")
        return self


class NumericsSection(_Strict):
    time_step_safety: float = Field(
        default=0.9, gt=0.0, le=10.0, description="share of the stable time-step estimate "
        "used; above 1 the run is expected to become unstable (and is stopped with a "
        "diagnostic)")
    hourglass_coefficient: float = Field(default=0.01, ge=0.0, le=1.0)
    hourglass_out_of_plane: float = Field(
        default=0.0, ge=0.0, le=1.0, description="share of the hourglass stiffness "
        "kept for the out-of-plane (warping) hourglass")
    bulk_viscosity: float = Field(default=0.06, ge=0.0, lt=1.0)
    contact_penalty: float = Field(default=0.1, gt=0.0, le=0.25,
                                   description="α in k = α·m/Δt²")
    plyply_contact_penalty: float | None = Field(
        default=None, gt=0.0, le=0.25, description="α of the ply–ply penalty "
        "(default: contact_penalty)")
    plyply_contact_implicit: bool = Field(
        default=False, description="with a step longer than the plain explicit one (yarn "
        "stiffness or selective mass scaling): the ply–ply normal penalty taken at the "
        "run's own step, explicitly (false, the default since 2026-12-25: "
        "plyply_contact_penalty is α of that step and must keep the contact stable on "
        "its own), or taken at the plain step and corrected implicitly after each "
        "update (true, the default before), docs/decisions.md")
    contact_stick_penalty: float | None = Field(
        default=None, gt=0.0, le=0.25, description="α of the friction's stick springs, "
        "k = α·m/Δt² (default: that of the penalty they belong to)")
    contact_damping: float = Field(default=0.2, ge=0.0, le=1.0)
    flange_damping_per_s: float = Field(
        default=0.0, ge=0.0, description="in-plane mass-proportional damping rate c [1/s] "
        "of the flange (the fabric beyond the blank holder's hole edge), force "
        "−c·m·(v_x, v_y); it damps stick–slip bursts of a flange the blank holder does "
        "not press (off by default: with the fabric's compaction the blank holder presses "
        "the whole flange; 1000 was the default before), its dissipation booked in the "
        "energy balance (summary: flange_damping_J)")
    flange_damping_from_mm: float | None = Field(
        default=None, gt=0.0, description="radius from the press axis beyond which the "
        "flange damping acts; default: the hole radius plus the hole edge radius")
    mass_scaling_time_step_us: float | None = Field(default=None, gt=0.0)
    yarn_modulus_factor: float | None = Field(
        default=None, gt=0.0, le=1.0, description="yarn stiffness scaling: the yarns' "
        "tensile stiffness E·t is taken this many times, so that the stable step, set "
        "by the tension wave, grows by 1/√factor; the compressive stiffness κ·E·t and "
        "the hourglass stiffness stay the material's (at least the compression ratio κ; "
        "1 is the plain explicit reference). Default: 0.1 where the tools press the "
        "fabric through its compaction law (since 2026-12-16; within 0.5° of the plain "
        "scheme at 10 and 5 mm in half the time), 1 with the stiff penalty, which the "
        "scaled scheme does not support; docs/decisions.md")
    selective_mass_step_factor: float = Field(
        default=1.0, ge=1.0, le=100.0, description="selective mass scaling: mass added "
        "to the relative motion of neighbouring nodes along the mesh lines (the inertia "
        "of any uniform motion stays the lumped masses'), so that the stable step grows "
        "by this factor; 1 is off (lumped masses). Needs the tools to press the fabric "
        "through its compaction law, like the yarn stiffness scaling; docs/decisions.md")
    implicit_contact_sweeps: int | None = Field(
        default=None, ge=1, le=20, description="with yarn stiffness scaling: Gauss–Seidel "
        "sweeps per step over the contacts whose normal penalty is taken implicitly "
        "(each ply–ply pass, then each tool); 1 corrects each contact once, more solve "
        "the coupled backward-Euler step more closely; default: 1 for a yarn modulus "
        "factor of 0.1 or more, 3 below (one sweep broke at the die edge at 0.01), "
        "docs/decisions.md")
    contact_geometry_every: int = Field(
        default=10, ge=1, le=50, description="steps between the ply–ply contact's "
        "closest-point updates; in between, the contact points found last carry the "
        "penalty, damping and friction (the forces stay the exact gradient of their "
        "energy); 1 updates every step (before 2026-12-16), docs/decisions.md")
    energy_balance_limit_percent: float = Field(
        default=10.0, gt=0.0, le=100.0, description="energy-balance error that stops the "
        "run as unstable (reference runs stay below 2 %)")
    kinetic_to_internal_limit_percent: float = Field(
        default=5.0, gt=0.0, description="quality criterion (spec §4): a larger "
        "kinetic/internal energy ratio is warned about at the end and marked in the report")
    hourglass_to_internal_limit_percent: float = Field(
        default=5.0, gt=0.0, description="quality criterion (spec §4) for the hourglass "
        "energy, warned about and marked like the kinetic one")
    energy_balance_warning_percent: float = Field(
        default=1.0, gt=0.0, le=100.0, description="energy-balance error warned about at "
        "the end and marked in the report (the run stops only at "
        "energy_balance_limit_percent)")
    max_node_speed_m_per_s: float = Field(
        default=200.0, gt=0.0, description="a fabric node faster than this stops the run "
        "as unstable (runaway kinetic energy; the punch moves at about 1 m/s, stick–slip "
        "bursts of the flange reach 13 m/s at 10 mm elements)")


class CheckpointSection(_Strict):
    """When a forming run writes DIR/checkpoint.npz (drapesim form --resume DIR)."""

    every_min: float = Field(
        default=10.0, ge=0.0, description="wall-clock minutes between checkpoints "
        "(0: only at frames and on SIGINT/SIGTERM)")
    at_frames: bool = Field(default=True, description="also write one after each frame")


class DefectsSection(_Strict):
    """Defect classification (spec §7; drapesim.post.defects)."""

    wrinkling_threshold: float = Field(
        default=-0.03, ge=-1.0, lt=0.0, description="wrinkling strain at or below which "
        "a face shows in-plane waviness (the source: −0.03)")
    positive_onset_deg: float | None = Field(
        default=None, gt=0.0, lt=90.0, description="positive shear taken as excessive; "
        "default: the material's stitch damage onset (the negative locking angle for a "
        "law without a stitch)")
    negative_locking_deg: float = Field(
        default=60.0, gt=0.0, lt=90.0, description="magnitude of negative shear taken as "
        "excessive (the source's picture-frame tests show no defects in negative shear "
        "up to 60°)")


class FormConfig(_Strict):
    mesh: MeshSection = MeshSection()
    tools: ToolsSection = ToolsSection()
    process: ProcessSection = ProcessSection()
    blank: BlankSection = BlankSection()
    material: MaterialSection = MaterialSection()
    numerics: NumericsSection = NumericsSection()
    defects: DefectsSection = DefectsSection()
    checkpoint: CheckpointSection = CheckpointSection()
    tool: list[ToolEntry] = Field(default_factory=list, description="tools given by "
                                  "shape ([[tool]]), each replacing the one of its role "
                                  "of [tools]")
    plies: list[PlyEntry] = Field(default_factory=list, max_length=8, description="the "
                                  "layup ply by ply from the top ([[plies]]): orientation, "
                                  "stitch angle, material; it sets blank.plies")

    def hole_mm(self) -> tuple[float, float]:
        """(diameter, edge radius) of the blank-holder hole [mm]: the die's of [[tool]]
        where it is a holed platen, else [tools]' (which also stands for a die of another
        shape in the statistics "inside the hole" and the maps' outline)."""
        die = next((e for e in self.tool if e.role == "die"), None)
        if die is not None and die.shape == "holed_platen":
            return die.hole_diameter_mm, die.edge_radius_mm
        return self.tools.hole_diameter_mm, self.tools.hole_edge_radius_mm

    def layup(self) -> list[Ply]:
        """Each ply's orientation, stitch angle and material (None: [material]), from
        the top: [[plies]] where given, else [blank]'s values."""
        b = self.blank
        if not self.plies:
            return [Ply(o, b.stitch_angle_deg, None) for o in b.orientations()]
        return [Ply(b.orientations()[0] if p.orientation_deg is None else p.orientation_deg,
                    b.stitch_angle_deg if p.stitch_angle_deg is None else p.stitch_angle_deg,
                    p.material) for p in self.plies]

    @model_validator(mode="after")
    def _geometry(self):
        t = self.tools
        if t.hole_edge_radius_mm >= 0.5 * t.hole_diameter_mm:
            raise ValueError("tools.hole_edge_radius_mm must be smaller than the hole radius")
        roles = [entry.role for entry in self.tool]
        for role in set(roles):
            if roles.count(role) > 1:
                raise ValueError(f"[[tool]] gives {roles.count(role)} tools of role {role}; "
                                 "one is expected")
        if "punch" not in roles and t.punch_diameter_mm >= t.hole_diameter_mm:
            raise ValueError(f"the punch ({t.punch_diameter_mm:g} mm) must fit through the "
                             f"hole ({t.hole_diameter_mm:g} mm)")
        if self.blank.outline_mm is None and t.hole_diameter_mm >= self.blank.size_mm:
            raise ValueError("the blank must be larger than the blank-holder hole")
        if self.blank.outline_mm is not None:
            from matplotlib.path import Path

            hole = self.hole_mm()[0]

            outline = self.blank.outline()
            margin = distance_to_outline_mm(outline, 0.0, 0.0)
            if not Path(outline).contains_point((0.0, 0.0)) or margin <= 0.5 * hole:
                raise ValueError("blank.outline_mm must cover the blank-holder hole (the "
                                 f"{hole:g} mm circle round the press axis at 0, 0)")
        if self.mesh.element_size_mm > 0.25 * t.hole_diameter_mm:
            raise ValueError("mesh.element_size_mm is too coarse for the hole "
                             f"(at most {0.25 * t.hole_diameter_mm:g} mm)")
        if self.plies:
            if "plies" in self.blank.model_fields_set and \
                    self.blank.plies != len(self.plies):
                raise ValueError(f"blank.plies = {self.blank.plies} but [[plies]] lists "
                                 f"{len(self.plies)}: give one of them")
            if isinstance(self.blank.orientation_deg, list):
                raise ValueError("give the orientations either in blank.orientation_deg or "
                                 "in [[plies]], not both")
            # [[plies]] sets the count (the blank's other keys read it)
            self.blank = self.blank.model_copy(update={"plies": len(self.plies)})
        if isinstance(self.blank.orientation_deg, list) and \
                len(self.blank.orientation_deg) != self.blank.plies:
            raise ValueError("blank.orientation_deg needs one value per ply")
        punch = next((e for e in self.tool if e.role == "punch"), None)
        if punch is not None and punch.travel_table is not None:
            end_ms, end_mm = punch.travel_table[-1]
            p = self.process
            if abs(end_mm - p.punch_stroke_mm) > 1e-9 * max(1.0, p.punch_stroke_mm):
                raise ValueError(f"the punch's travel_table ends at {end_mm:g} mm, the "
                                 f"stroke (process.punch_stroke_mm) is {p.punch_stroke_mm:g} "
                                 "mm: they must agree")
            if p.punch_time_ms is not None and \
                    abs(p.punch_time_ms - end_ms) > 1e-9 * max(1.0, end_ms):
                raise ValueError(f"the punch's travel_table lasts {end_ms:g} ms, "
                                 f"process.punch_time_ms says {p.punch_time_ms:g} ms: leave "
                                 "punch_time_ms out (the table sets it) or make them agree")
        return self


def load_form_config(path=None):
    """The forming configuration: built-in defaults (the reference case) or a TOML file.

    Returns (config, folder relative to which a [material] file is resolved). The
    surface files of [[tool]] and the material files of [[plies]] come back as absolute
    paths, resolved against the file's folder.
    """
    from pathlib import Path

    from drapesim.io.inputs import read_toml, validate

    if path is None:
        return FormConfig(), Path.cwd()
    path = Path(path)
    config = validate(FormConfig, read_toml(path), path)
    if any(entry.file is not None for entry in config.tool):
        tools = [entry.model_copy(update={"file": str((path.parent / entry.file).resolve())})
                 if entry.file is not None else entry for entry in config.tool]
        config = config.model_copy(update={"tool": tools})
    if any(is_material_file(p.material) for p in config.plies):
        plies = [p.model_copy(update={"material": str((path.parent / p.material).resolve())})
                 if is_material_file(p.material) else p for p in config.plies]
        config = config.model_copy(update={"plies": plies})
    return config, path.parent


def is_material_file(material: str | None) -> bool:
    """Whether a material entry names a file (a .toml, or a path), not a shipped name."""
    return material is not None and (material.endswith(".toml") or "/" in material
                                     or "\\" in material)


def with_overrides(config: FormConfig, **dotted) -> FormConfig:
    """A copy of the config with dotted keys replaced (``mesh.element_size_mm=2``),
    validated again; None values are ignored."""
    from drapesim.errors import InputError
    from drapesim.io.inputs import validate

    data = config.model_dump()
    for key, value in dotted.items():
        if value is None:
            continue
        section, _, name = key.partition(".")
        if section not in data or not name:
            close = difflib.get_close_matches(section, list(data), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise InputError(f"unknown config section '{section}' (expected one of "
                             f"{', '.join(data)}){hint}", field=key)
        target = data[section]
        if isinstance(target, list):  # [[tool]], [[plies]]: "plies.1.orientation_deg"
            index, _, name = name.partition(".")
            if not target:
                raise InputError(f"the configuration has no [[{section}]] entries to set "
                                 "a key of", field=key)
            if not index.isdigit() or int(index) >= len(target) or not name:
                raise InputError(f"a key of [[{section}]] is named by its entry's index "
                                 f"from 0 (0 to {len(target) - 1} here) and the key, e.g. "
                                 f"{section}.0.<key>", field=key)
            target = target[int(index)]
        target[name] = value
    return validate(FormConfig, data, None)
