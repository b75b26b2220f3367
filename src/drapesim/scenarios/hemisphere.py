"""Matched-tool forming over a hemispherical punch (spec §5.2), the reference case.

Set-up (z is the press axis): the lower platen (the die: fixed; the fabric is drawn over
its filleted hole edge) has its face at z = 0; the plies are stacked on it, ply 1 on top
touching the punch (ply k's mid-plane at (n − k + ½)·t for n plies); the upper platen's
face rests on them, free along z under the blank-holder force. The punch comes from above
through the upper platen's hole: its apex starts on ply 1 and descends by the stroke with
a smooth step, after a clamping phase in which the blank-holder force ramps up smoothly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from drapesim.amplitudes import GeometricRamp, smooth_step
from drapesim.config import FormConfig
from drapesim.contact.plyply import PlyPlyContact
from drapesim.contact.shapes import HemisphericalPunch, HoledPlaten, Pose, Tool
from drapesim.contact.tool import ToolContact
from drapesim.errors import InputError
from drapesim.kernels.contact import (
    areal_density_forces,
    element_area_ratios,
    node_area_ratios,
)
from drapesim.kernels.integrate import flange_damping_forces, flange_damping_loss
from drapesim.materials import Fabric
from drapesim.mesh import square_ply_mesh
from drapesim.model import Model, build_model
from drapesim.post.statistics import shear_statistics

CLAMP_FRACTION = 0.05
"""Share of the run spent clamping (blank-holder force ramping up) before the punch moves."""


RUN_INPUTS = ("config.toml", "material.toml")
"""Inputs a forming run keeps beside its results (what resumes or reruns it)."""

PUNCH_START_LEVEL = 0.05
"""Share of the stroke reached from rest before the punch speed grows with its travel."""
PUNCH_STOP_LEVEL = 0.5
"""Share of the stroke after which the punch slows down smoothly to rest at the end."""


@dataclass(frozen=True)
class PunchMotion:
    """Punch displacement u(t): 0 during clamping, then stroke·a(t − t_c) with a the
    geometric ramp (amplitudes.GeometricRamp): a quintic start from rest to 5 % of the
    stroke, then a speed proportional to the travel (u̇/u = R) to half the stroke, then
    a smooth stop (u̇ = ü = 0 at the end).

    Why: the kinetic energy of the fabric moving with the punch grows with u̇², its
    internal energy at least with u³ (the dome barely strains at first); a bounded u̇/u
    keeps kinetic/internal low from the start of the stroke at the least duration. The
    quintic smooth step, at the same duration, goes fastest at mid-stroke's start and
    had kinetic/internal of 40–70 % just after 10 % of the stroke (docs/validation.md).
    """

    stroke_m: float
    clamp_s: float
    ramp: GeometricRamp

    @classmethod
    def of_duration(cls, stroke_m: float, clamp_s: float, punch_s: float) -> PunchMotion:
        """The motion whose punch phase (after clamping) lasts ``punch_s``."""
        unit = GeometricRamp(1.0, PUNCH_START_LEVEL, PUNCH_STOP_LEVEL)
        return cls(stroke_m, clamp_s,
                   GeometricRamp(unit.duration_s / punch_s, PUNCH_START_LEVEL,
                                 PUNCH_STOP_LEVEL))

    @property
    def duration_s(self) -> float:
        return self.clamp_s + self.ramp.duration_s

    def offset_m(self, t: float) -> float:
        return self.stroke_m * self.ramp(t - self.clamp_s)

    def velocity_m_per_s(self, t: float) -> float:
        return self.stroke_m * self.ramp.derivative_per_s(t - self.clamp_s)

    def time_at(self, offset_m: float) -> float:
        """Inverse of offset_m (bisection; the ramp is monotone)."""
        lo, hi = self.clamp_s, self.duration_s
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            if self.offset_m(mid) < offset_m:
                lo = mid
            else:
                hi = mid
        return hi


@dataclass
class FormingStage:
    """Tools, contact and the force-controlled blank holder (a solver Stage)."""

    punch: ToolContact
    lower: ToolContact
    upper: ToolContact
    motion: PunchMotion
    bhf_punch_m: np.ndarray
    bhf_force_N: np.ndarray
    platen_mass_kg: float
    contact_offset_m: float
    alpha: float
    damping: float
    ply_pairs: list = field(default_factory=list)
    plyply_alpha: float | None = None
    """α of the ply–ply penalty (None: ``alpha``, the tools')."""
    stick_alpha: float | None = None
    """α of the friction's stick springs, k = α·m/Δt² (None: that of the penalty)."""
    implicit_sweeps: int = 1
    """Gauss–Seidel sweeps over the implicit normal contacts per step (implicit_sweeps
    picks it from the configuration)."""
    platen_z_m: float = 0.0
    """Upper platen offset from its initial position [m]."""
    platen_v_m_per_s: float = 0.0
    bhf_work_J: float = 0.0
    _reaction_N: float = 0.0
    flange_damping_per_s: float = 0.0
    """In-plane mass-proportional damping rate c [1/s] of the flange nodes (0: none)."""
    flange_damping_loss_J: float = 0.0
    """Energy the flange damping has dissipated so far [J]."""
    flange_radius_m: float = 0.0
    """Radius [m] beyond which a node lies under the flat of the blank holder (hole
    radius + edge radius): the region the damping acts on."""
    _damping_force: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    """Flange damping force per node [n, 3] (N) of the current step (sized in build)."""
    areal_density: bool = False
    """The compaction follows the areal density (config tools.compaction_areal_density):
    node J computed at every step, shared with the tools, and the in-plane forces of
    the energy's J-dependence applied (switched on by use_areal_density)."""

    def use_areal_density(self, element_count: int, node_area_m2: np.ndarray) -> None:
        """Switch the areal-density coupling on and size its per-step arrays: the node
        area ratio J [n] the three tools share, the element ratios [E] and their
        gradients [E, 2, 3], the corner scratch of the in-plane forces [E, 4, 3], the
        nodes' area weights 4·A_node [n] (m²) and the summed energy slope [n]."""
        n = node_area_m2.shape[0]
        self.areal_density = True
        ratio = np.ones(n)
        for contact in (self.punch, self.lower, self.upper):
            contact.node_area_ratio = ratio  # one array, written once a step
        self._elem_ratio = np.ones(element_count)
        self._elem_ratio_gradient = np.zeros((element_count, 2, 3))
        self._corner_scratch = np.zeros((element_count, 4, 3))
        self._node_area_weight = 4.0 * node_area_m2
        self._slope = np.zeros(n)

    def blank_holder_force_N(self, t: float) -> float:
        """Schedule in punch displacement, ramped up smoothly during clamping."""
        f = float(np.interp(self.motion.offset_m(t), self.bhf_punch_m, self.bhf_force_N))
        return f * smooth_step(t / self.motion.clamp_s)

    def punch_force_N(self) -> float:
        """Force of the punch on the fabric along the stroke (−z) [N] at the last step."""
        return -float(np.sum(self.punch.force_along))

    def apply_forces(self, solver) -> None:
        self.apply_tools(solver)
        self.apply_plyply(solver)
        self._reaction_N = -float(np.sum(self.upper.force_along))
        if self.flange_damping_per_s > 0.0:
            m, s = solver.model, solver.state
            flange_damping_forces(m.node_mass, m.node_free, s.node_x, s.node_v,
                                  self.flange_damping_per_s, self.flange_radius_m,
                                  self._damping_force, s.node_ext_force)

    def apply_tools(self, solver) -> None:
        """The three tools' contact forces (with the areal density's in-plane forces)."""
        t = solver.state.time_s
        m, s = solver.model, solver.state
        if self.areal_density:
            element_area_ratios(s.node_x, m.elem_nodes, m.elem_dNdG, self._elem_ratio,
                                self._elem_ratio_gradient)
            node_area_ratios(self._elem_ratio, m.elem_area0, m.node_corner_ptr,
                             m.node_corner_index, self.punch.node_area_ratio)
        args = (self.contact_offset_m, self.alpha, self.damping, self.stick_alpha)
        self.punch.apply(solver, -self.motion.offset_m(t),
                         -self.motion.velocity_m_per_s(t), *args)
        self.lower.apply(solver, 0.0, 0.0, *args)
        self.upper.apply(solver, self.platen_z_m, self.platen_v_m_per_s, *args)
        if self.areal_density:
            np.add(self.punch.energy_slope, self.lower.energy_slope, out=self._slope)
            self._slope += self.upper.energy_slope
            areal_density_forces(self._slope, m.elem_nodes, m.elem_area0, m.elem_dNdG,
                                 self._elem_ratio_gradient, self._node_area_weight,
                                 m.node_corner_ptr, m.node_corner_index,
                                 self._corner_scratch, s.node_ext_force)

    def apply_plyply(self, solver) -> None:
        """Contact between neighbouring plies (both ways)."""
        for pair in self.ply_pairs:
            pair.apply(solver, 2.0 * self.contact_offset_m,
                       self.alpha if self.plyply_alpha is None else self.plyply_alpha,
                       self.damping, self.stick_alpha)

    def after_advance(self, solver) -> None:
        upper_corrected = False
        for sweep in range(self.implicit_sweeps):
            # one contact after the other (Gauss–Seidel): each corrects what is left
            for pair in self.ply_pairs:
                pair.correct(solver, sweep)
            self.punch.correct(solver, sweep)
            self.lower.correct(solver, sweep)
            upper_corrected = self.upper.correct(solver, sweep)
        if upper_corrected:  # the platen's reaction after the last sweep
            self._reaction_N = -float(np.sum(self.upper.force_along))
        dt = solver.dt
        t_n = solver.state.time_s - dt
        f_bh = self.blank_holder_force_N(t_n)
        v_new = self.platen_v_m_per_s + dt * (self._reaction_N - f_bh) / self.platen_mass_kg
        self.bhf_work_J += -f_bh * 0.5 * (self.platen_v_m_per_s + v_new) * dt
        self.platen_v_m_per_s = v_new
        self.platen_z_m += dt * v_new
        if self.flange_damping_per_s > 0.0:
            self.flange_damping_loss_J += flange_damping_loss(
                solver.model.node_mass, solver.model.node_free, self._damping_force,
                solver.state.node_v, self.flange_damping_per_s, dt)

    def energy_terms(self, solver) -> tuple[float, float]:
        work = float(np.sum(self.punch.tool_work)) + self.bhf_work_J
        held = (self.punch.held_J() + self.lower.held_J() + self.upper.held_J()
                + sum(p.held_J() for p in self.ply_pairs)
                + 0.5 * self.platen_mass_kg * self.platen_v_m_per_s**2
                + self.flange_damping_loss_J)
        return work, held

    SCALARS = ("platen_z_m", "platen_v_m_per_s", "bhf_work_J", "_reaction_N",
               "flange_damping_loss_J")
    OPTIONAL_SCALARS = ("flange_damping_loss_J",)
    """Absent from checkpoints written before they existed (then 0)."""

    def checkpoint_data(self) -> tuple[dict[str, np.ndarray], dict]:
        """(arrays, scalars) of the contact and blank-holder state."""
        arrays, scalars = {}, {n: getattr(self, n) for n in self.SCALARS}
        for name, contact in self._contacts():
            arrays.update({f"{name}.{a}": getattr(contact, a) for a in contact.STATE})
            if isinstance(contact, PlyPlyContact):
                scalars[f"{name}.steps_since"] = contact._steps_since
                scalars[f"{name}.since_geometry"] = contact._since_geometry
        return arrays, scalars

    def restore(self, arrays: dict[str, np.ndarray], scalars: dict) -> None:
        from drapesim.solver import copy_into

        for n in self.SCALARS:
            if n in self.OPTIONAL_SCALARS and n not in scalars:
                setattr(self, n, 0.0)
                continue
            setattr(self, n, float(scalars[n]))
        for name, contact in self._contacts():
            for a in contact.STATE:
                if a in contact.OPTIONAL_STATE and f"{name}.{a}" not in arrays:
                    continue
                key = f"{name}.{a}"
                legacy = getattr(contact, "LEGACY_STATE", {}).get(a)
                if key not in arrays and legacy is not None:
                    key = f"{name}.{legacy}"  # a checkpoint of an earlier version
                copy_into(getattr(contact, a), arrays[key], key)
            if isinstance(contact, PlyPlyContact):
                contact._steps_since = int(scalars[f"{name}.steps_since"])
                key = f"{name}.since_geometry"
                contact._since_geometry = (int(scalars[key]) if key in scalars
                                           else contact.geometry_every)
                contact._lists_valid = False  # the slots came from the checkpoint

    def _contacts(self):
        yield "punch", self.punch
        yield "lower", self.lower
        yield "upper", self.upper
        for k, pair in enumerate(self.ply_pairs):
            yield f"plyply{k}", pair

    def friction_dissipation_J(self) -> float:
        return (self.punch.friction_J() + self.lower.friction_J() + self.upper.friction_J()
                + sum(p.friction_J() for p in self.ply_pairs))


@dataclass(frozen=True)
class FormingSetup:
    config: FormConfig
    fabric: Fabric
    model: Model
    stage: FormingStage
    motion: PunchMotion
    ply_element_ranges: list[tuple[int, int]]
    ply_node_ranges: list[tuple[int, int]]


def element_count(config: FormConfig) -> int:
    """Elements of the model ``build`` makes of ``config`` (all plies), without building
    it: for the memory estimate before anything is allocated."""
    n = max(1, int(round(config.blank.size_mm / config.mesh.element_size_mm)))
    return config.blank.plies * n * n


def build(config: FormConfig, fabric: Fabric) -> FormingSetup:
    """Meshes, model, tools and stage of a forming configuration."""
    t = fabric.thickness_m
    tools = config.tools
    punch_shape, punch_xy_m, punch_field = punch_shape_of(config)
    reach_mm = 2e3 * punch_radius_m(punch_shape, punch_xy_m)
    radius_hole, fillet = hole_of(config)
    if reach_mm + 2 * config.blank.plies * t * 1e3 >= 2e3 * radius_hole:
        raise InputError(f"the punch ({reach_mm:g} mm across its axis) with "
                         f"{config.blank.plies} plies of {t * 1e3:g} mm does not fit "
                         f"through the {2e3 * radius_hole:g} mm hole",
                         field=punch_field)
    h = config.mesh.element_size_mm * 1e-3
    size = config.blank.size_mm * 1e-3
    n_plies = config.blank.plies
    compaction = fabric.compaction if tools.fabric_compaction else None
    # the tools touch the outer plies' mid-surfaces at half a ply's thickness: the
    # unloaded one with a compaction law (they start in contact without pressure)
    # (a clearance of 1e-9 of it, so that rounding does not start the stack under a
    # pressure of 1e-12 Pa, whose energies of 1e-30 J would read as a balance error)
    half = (0.5 * (1.0 + 1e-9) * compaction.free_thickness_m if compaction is not None
            else 0.5 * t)
    meshes = [square_ply_mesh(size, h, orientation_deg=o,
                              stitch_angle_deg=config.blank.stitch_angle_deg,
                              z_m=half + (n_plies - k - 1) * t)
              for k, o in enumerate(config.blank.orientations())]
    stack_top_m = 2.0 * half + (n_plies - 1) * t
    num = config.numerics
    factor = yarn_modulus_factor(config, fabric)
    target = num.mass_scaling_time_step_us * 1e-6 if num.mass_scaling_time_step_us else None
    model = build_model(meshes, fabric, hourglass_coefficient=num.hourglass_coefficient,
                        safety=num.time_step_safety, bulk_viscosity=num.bulk_viscosity,
                        hourglass_out_of_plane=num.hourglass_out_of_plane,
                        target_time_step_s=target,
                        yarn_modulus_factor=factor)
    n = model.node_count
    # the punch's lowest point starts on the top ply (for the hemisphere: its apex)
    punch = Tool(punch_shape, Pose((punch_xy_m[0], punch_xy_m[1],
                                    stack_top_m + punch_shape.support_local((0.0, 0.0, -1.0)))),
                 direction=punch_direction(config), name="punch")
    lower = platen_tool(config, "die", 0.0)
    upper = platen_tool(config, "blank_holder", stack_top_m)
    duration = (config.process.punch_time_ms * 1e-3 if config.process.punch_time_ms
                else default_punch_time_s(config))
    motion = PunchMotion.of_duration(config.process.punch_stroke_mm * 1e-3,
                                     CLAMP_FRACTION * duration / (1 - CLAMP_FRACTION),
                                     duration)
    table = np.array(config.process.blank_holder_force, dtype=float)
    mu_tool = config.process.friction_tool_fabric
    node_area = np.bincount(model.elem_nodes.ravel(),
                            weights=np.repeat(0.25 * model.elem_area0, 4), minlength=n)
    law = compaction.kernel_args() if compaction is not None else np.zeros(5)

    mu_punch = config.process.friction_punch_fabric
    mu_punch = mu_tool if mu_punch is None else mu_punch

    def tool_contact(tool, mu=mu_tool):
        return ToolContact(tool, mu, n, node_area_m2=node_area, compaction=law)

    stage = FormingStage(
        punch=tool_contact(punch, mu_punch), lower=tool_contact(lower),
        upper=tool_contact(upper), motion=motion,
        bhf_punch_m=table[:, 0] * 1e-3, bhf_force_N=table[:, 1],
        platen_mass_kg=tools.blank_holder_mass_kg, contact_offset_m=0.5 * t,
        alpha=num.contact_penalty, damping=num.contact_damping,
        plyply_alpha=num.plyply_contact_penalty, stick_alpha=num.contact_stick_penalty,
        implicit_sweeps=implicit_sweeps(num, factor),
        flange_damping_per_s=num.flange_damping_per_s, flange_radius_m=(
            num.flange_damping_from_mm * 1e-3 if num.flange_damping_from_mm
            else radius_hole + fillet))
    stage._damping_force = np.zeros((n, 3))
    if tools.compaction_areal_density and compaction is not None:
        stage.use_areal_density(model.element_count, node_area)
    if num.flange_damping_per_s * model.time_step_s > 0.1:
        raise InputError(f"flange damping of {num.flange_damping_per_s:g} /s is too strong for "
                         f"the time step of {model.time_step_s * 1e6:.3g} µs: keep "
                         "rate × step below 0.1", field="numerics.flange_damping_per_s")
    e_off = np.cumsum([0] + [m.element_count for m in meshes])
    n_off = np.cumsum([0] + [m.node_count for m in meshes])
    stage.ply_pairs = []
    for k in range(len(meshes) - 1):
        # ply k lies above ply k + 1: a slave above its master sits on the master's
        # normal side (+1), one below on the other (−1)
        for slave, master, side in ((k, k + 1, 1.0), (k + 1, k, -1.0)):
            stage.ply_pairs.append(PlyPlyContact(
                slave_nodes=np.arange(n_off[slave], n_off[slave + 1], dtype=np.int64),
                master_elem_nodes=np.ascontiguousarray(
                    model.elem_nodes[e_off[master]:e_off[master + 1]]),
                friction=config.process.friction_fabric_fabric, element_size_m=h,
                node_count=n, side=side, contact_distance_m=t,
                geometry_every=num.contact_geometry_every,
                # updated every step, no slot is needed for a contact not yet begun: a
                # margin would only let such elements take the MAX_ACTIVE slots
                geometry_margin_m=(GEOMETRY_MARGIN * t if num.contact_geometry_every > 1
                                   else 0.0)))
    return FormingSetup(config, fabric, model, stage, motion,
                        [(int(a), int(b)) for a, b in zip(e_off[:-1], e_off[1:], strict=True)],
                        [(int(a), int(b)) for a, b in zip(n_off[:-1], n_off[1:], strict=True)])


def hole_of(config: FormConfig) -> tuple[float, float]:
    """(radius, edge radius) of the blank-holder hole [m]: the die's of [[tool]] where it
    is a holed platen, else [tools]' (which also stands for a die of another shape in
    the statistics "inside the hole" and the maps' outline)."""
    entry = next((e for e in config.tool if e.role == "die"), None)
    if entry is not None and entry.shape == "holed_platen":
        return 0.5 * entry.hole_diameter_mm * 1e-3, entry.edge_radius_mm * 1e-3
    return 0.5 * config.tools.hole_diameter_mm * 1e-3, config.tools.hole_edge_radius_mm * 1e-3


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
    of that role, else [tools]' holed platen. Both move along z only (the die not at
    all, the blank holder under the force)."""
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
                name=name)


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
    entry = next((e for e in config.tool if e.role == "punch"), None)
    if entry is None:
        return (0.0, 0.0, 1.0)
    d = np.asarray(entry.stroke_direction, dtype=float)
    d = -d / np.linalg.norm(d)
    return (float(d[0]), float(d[1]), float(d[2]))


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


GEOMETRY_MARGIN = 0.1
"""Between ply–ply geometry updates, elements up to this share of the contact distance
beyond it keep their slot (at the 1 mm reference step, 40 µm in ten steps is a closing
speed of 10 m/s, far above any in forming)."""

DEFAULT_PUNCH_TIME_S = 0.25
"""Punch phase of the reference case (FCIM359, 50 mm): u̇/u = 18.8 /s, peak speed
about 0.55 m/s; with the default flange damping the shortest tried whose
kinetic/internal stays below 5 % and whose extremes change by less than 1° when it is
doubled (docs/validation.md)."""

LEGACY_PUNCH_TIME_S = 0.14
"""The default punch phase (50 mm) of the runs whose config.toml did not write it."""


IMPLICIT_SWEEPS_BELOW_0_1 = 3
"""Gauss–Seidel sweeps of the implicit contact by default for a yarn modulus factor
below 0.1 (at 0.1 and above one sweep is stable and cheaper: docs/decisions.md)."""


DEFAULT_YARN_MODULUS_FACTOR = 0.1
"""The yarn stiffness scaling of forming with the compaction law (docs/decisions.md)."""


def yarn_modulus_factor(config: FormConfig, fabric: Fabric) -> float:
    """The run's yarn modulus factor: the configured one, else DEFAULT_YARN_MODULUS_FACTOR
    where the tools press the fabric through its compaction law and 1 (the plain
    explicit scheme) with the stiff penalty. A factor below 1 with the stiff penalty is
    refused: its implicit correction has no rule for contacts that close within a step,
    and a clamped stack then chatters apart (balance errors past 100 % at 10 mm)."""
    compliant = config.tools.fabric_compaction and fabric.compaction is not None
    factor = config.numerics.yarn_modulus_factor
    if factor is None:
        return DEFAULT_YARN_MODULUS_FACTOR if compliant else 1.0
    if factor < 1.0 and not compliant:
        raise InputError(f"a yarn modulus factor below 1 (got {factor:g}) needs the tools "
                         "to press the fabric through its compaction law "
                         "(tools.fabric_compaction = true and a material with "
                         "[compaction]); with the stiff penalty set it to 1",
                         field="numerics.yarn_modulus_factor")
    return factor


def implicit_sweeps(numerics, factor: float) -> int:
    """Sweeps of the implicit normal contact per step for the yarn modulus factor
    ``factor``: the configured number, else 1 for a factor of 0.1 or more and
    IMPLICIT_SWEEPS_BELOW_0_1 below."""
    if numerics.implicit_contact_sweeps is not None:
        return numerics.implicit_contact_sweeps
    return 1 if factor >= 0.1 else IMPLICIT_SWEEPS_BELOW_0_1


def default_punch_time_s(config: FormConfig) -> float:
    """The reference duration, scaled with √stroke (same peak acceleration)."""
    return DEFAULT_PUNCH_TIME_S * math.sqrt(config.process.punch_stroke_mm / 50.0)


def _punch_label(punch_mm: float) -> str:
    return f"{punch_mm:g}mm"


def defect_criteria(config: FormConfig, fabric: Fabric):
    """The defect classification's thresholds from the [defects] settings; the positive
    onset defaults to the material's stitch damage onset."""
    from drapesim.post.defects import DefectCriteria

    d = config.defects
    negative = math.radians(d.negative_locking_deg)
    if d.positive_onset_deg is not None:
        positive = math.radians(d.positive_onset_deg)
    elif fabric.shear.stitch is not None:
        positive = fabric.shear.stitch.damage_onset_rad
    else:
        positive = negative
    return DefectCriteria(positive_onset_rad=positive, negative_locking_rad=negative,
                          wrinkling_threshold=d.wrinkling_threshold,
                          concave_family=config.blank.concave_face_family)


POLE_RADIUS_MM = 10.0
"""Reference radius of the elements whose mean shear is the pole's (at least the four
elements around the axis)."""
CORNER_SIZE_MM = 50.0
"""Side of the square at each blank corner whose elements are the flange corners: on
the diagonals, away from the draw-in bands along the yarns through the punch axis."""


def region_shear(ply_shear_deg: np.ndarray, reference_centres_m: np.ndarray,
                 setup: FormingSetup) -> dict:
    """Shear of a ply's pole and flange corners for the summary (degrees, signed).

    ply_shear_deg [E]; reference_centres_m [E, 3] the elements' reference centres.
    ``shear_deg_at_pole``: mean over the elements within POLE_RADIUS_MM of the axis
    (in the reference); ``shear_deg_at_corners``: mean, min and max over the elements
    in the CORNER_SIZE_MM squares at the four blank corners.
    """
    h_mm = setup.config.mesh.element_size_mm
    xy_mm = reference_centres_m[:, :2] * 1e3
    r = np.hypot(xy_mm[:, 0], xy_mm[:, 1])
    pole = r <= max(POLE_RADIUS_MM, 0.75 * h_mm)
    reach = 0.5 * setup.config.blank.size_mm - max(CORNER_SIZE_MM, h_mm)
    corner = np.all(np.abs(xy_mm) >= reach, axis=1)
    c = ply_shear_deg[corner]
    return {"shear_deg_at_pole": float(np.mean(ply_shear_deg[pole])),
            "shear_deg_at_corners": {"mean": float(np.mean(c)), "min": float(np.min(c)),
                                     "max": float(np.max(c))}}


def run_tool_files(config: FormConfig) -> list[tuple[str, str]]:
    """(name in the run folder, source path) of each surface file the tools read: a run
    keeps a copy beside its results (tool_<role>.<ext>), so that it resumes and reruns
    without the original."""
    from pathlib import Path

    return [(f"tool_{e.role}{Path(e.file).suffix.lower()}", e.file)
            for e in config.tool if e.file is not None]


def render_run_inputs(config: FormConfig, fabric: Fabric) -> tuple[str, str]:
    """Texts of config.toml (the resolved configuration: what reruns the case, its tool
    files named by their copies in the run folder) and material.toml (the material as
    used), in the order of RUN_INPUTS."""
    import tomli_w

    from drapesim.materials import fabric_to_toml

    data = resolved_config(config, fabric).model_dump(exclude_none=True)
    if not config.tool:
        data.pop("tool")  # (the files of runs without [[tool]] stay as they were)
    else:
        copies = iter(run_tool_files(config))
        for entry in data["tool"]:
            if "file" in entry:
                entry["file"] = next(copies)[0]
    return ("# resolved configuration of this run (drapesim form)\n" + tomli_w.dumps(data),
            fabric_to_toml(fabric))


def resolved_config(config: FormConfig, fabric: Fabric) -> FormConfig:
    """``config`` with the defaults that are computed from other keys and the material
    written out (the punch time, the yarn modulus factor, the implicit contact's
    sweeps), so that the rendered file reruns the same case under later defaults."""
    from drapesim.config import with_overrides

    computed = {}
    if config.process.punch_time_ms is None:
        computed["process.punch_time_ms"] = default_punch_time_s(config) * 1e3
    factor = yarn_modulus_factor(config, fabric)
    if config.numerics.yarn_modulus_factor is None:
        computed["numerics.yarn_modulus_factor"] = factor
    if config.numerics.implicit_contact_sweeps is None and factor != 1.0:
        # (the plain scheme has no implicit contact: nothing to write)
        computed["numerics.implicit_contact_sweeps"] = implicit_sweeps(config.numerics,
                                                                       factor)
    return with_overrides(config, **computed) if computed else config


LEGACY_DEFAULTS = {
    ("process", "punch_time_ms"): lambda raw: LEGACY_PUNCH_TIME_S * 1e3 * math.sqrt(
        raw.get("process", {}).get("punch_stroke_mm", 50.0) / 50.0),
    ("numerics", "flange_damping_per_s"): lambda raw: 0.0,
    ("tools", "fabric_compaction"): lambda raw: False,
    ("numerics", "contact_geometry_every"): lambda raw: 1,
    ("numerics", "implicit_contact_sweeps"): lambda raw: 1,
    ("numerics", "yarn_modulus_factor"): lambda raw: 1.0,
}
"""What runs used before config.toml named these keys: a resolved config.toml without
one resumes with this value, not with today's default."""


def write_run_inputs(out, config: FormConfig, fabric: Fabric) -> None:
    """The run's inputs (render_run_inputs) and copies of its tool files beside its
    results."""
    import shutil

    from drapesim.io.results import write_text

    for name, source in run_tool_files(config):
        shutil.copyfile(source, out / name)
    for name, text in zip(RUN_INPUTS, render_run_inputs(config, fabric), strict=True):
        write_text(out / name, text)


def ply_grids(setup: FormingSetup) -> list:
    """The 10 mm GSA grid of each ply located in its reference mesh (post.grid)."""
    from drapesim.mesh import yarn_directions
    from drapesim.post.grid import track_grid

    m, cfg = setup.model, setup.config
    grids = []
    for (e0, e1), orientation in zip(setup.ply_element_ranges, cfg.blank.orientations(),
                                     strict=True):
        g1, g2 = yarn_directions(orientation, cfg.blank.stitch_angle_deg)
        grids.append(track_grid(m.node_X, m.elem_nodes[e0:e1], g1, g2))
    return grids


@dataclass
class _Recorder:
    """Histories and frame outputs of a forming run."""

    setup: FormingSetup
    out: object
    frame_steps: dict[int, float]
    progress_every: int = 1
    rows: list = field(default_factory=list)
    frames: list = field(default_factory=list)
    pvd: list = field(default_factory=list)
    grids: list = field(default_factory=list)
    stitch_directions: list = field(default_factory=list)
    """Stitch direction S of each ply in the reference plane (unit, [3])."""

    def __post_init__(self):
        from drapesim.mesh import yarn_directions

        b = self.setup.config.blank
        self.stitch_directions = []
        for o in b.orientations():
            g1, g2 = (np.asarray(g, dtype=float) for g in yarn_directions(o, b.stitch_angle_deg))
            self.stitch_directions.append((g1 + g2) / np.linalg.norm(g1 + g2))

    def __call__(self, solver, fields) -> None:
        su = self.setup
        e = solver.stats.energies[-1]
        t = e.time_s
        st = su.stage
        self.rows.append((t, su.motion.offset_m(t) * 1e3, st.punch_force_N(),
                          st.blank_holder_force_N(t), st.platen_z_m * 1e3, e))
        step = solver.state.step - 1
        if step in self.frame_steps:
            self.write_frame(solver, fields, self.frame_steps[step])

    def write_frame(self, solver, fields, punch_mm: float) -> None:
        from drapesim.io.results import save_figure, write_text
        from drapesim.io.vtk import write_vtu
        from drapesim.post import defects
        from drapesim.post.grid import grid_csv, gsa_shear_deg
        from drapesim.post.maps import defect_map, top_view_map

        su, m, s = self.setup, self.setup.model, solver.state
        st = su.stage
        contact_N = (st.punch.normal_force + st.lower.normal_force + st.upper.normal_force)
        for pair in st.ply_pairs:
            np.add.at(contact_N, pair.slave_nodes, pair.normal_force)
        area = st.upper.node_area_m2
        shear_deg = np.degrees(fields.shear_rad)
        centres = s.node_x[m.elem_nodes].mean(axis=1)
        reference_centres = m.node_X[m.elem_nodes].mean(axis=1)
        hole = hole_of(su.config)[0]
        formed = np.hypot(centres[:, 0], centres[:, 1]) < hole
        plies = []
        punch = su.stage.punch.tool
        outlines = [(1e3 * punch_radius_m(punch.shape, punch.pose.origin_m[:2]), "punch"),
                    (1e3 * hole, "hole")]
        lim = float(np.max(np.abs(shear_deg))) or 1.0
        criteria = defect_criteria(su.config, su.fabric)
        classes = defects.classify(fields.shear_rad, fields.strain, criteria)
        faces_w = defects.face_wrinkling_strain(fields.strain, criteria.concave_family)
        g_concave = criteria.concave_family
        face_labels = (f"convex face (yarns G{3 - g_concave})",
                       f"concave face, punch side (yarns G{g_concave})")
        for k, ((e0, e1), (n0, n1)) in enumerate(zip(su.ply_element_ranges,
                                                     su.ply_node_ranges, strict=True)):
            name = f"ply{k + 1}_{_punch_label(punch_mm)}"
            quads = m.elem_nodes[e0:e1] - n0
            cell = {"shear_deg": shear_deg[e0:e1],
                    "fibre_strain_1": fields.strain[e0:e1, 0],
                    "fibre_strain_2": fields.strain[e0:e1, 1],
                    "stitch_damage": fields.damage[e0:e1],
                    "yarn_direction_1": fields.directions[e0:e1, 0],
                    "yarn_direction_2": fields.directions[e0:e1, 1],
                    "wrinkling_strain_convex": faces_w[e0:e1, 0],
                    "wrinkling_strain_concave": faces_w[e0:e1, 1],
                    "defect_convex": classes[e0:e1, 0].astype(np.int32),
                    "defect_concave": classes[e0:e1, 1].astype(np.int32)}
            point = {"displacement_mm": (s.node_x[n0:n1] - m.node_X[n0:n1]) * 1e3,
                     "contact_force_N": contact_N[n0:n1],
                     "contact_pressure_kPa": contact_N[n0:n1] / area[n0:n1] * 1e-3}
            write_vtu(self.out / f"{name}.vtu", s.node_x[n0:n1], quads, cell, point)
            self.pvd.append((punch_mm, k, f"{name}.vtu"))
            save_figure(top_view_map(
                s.node_x[n0:n1], quads, shear_deg[e0:e1], limit=lim,
                title=f"Signed shear angle, ply {k + 1}, punch {punch_mm:g} mm",
                label="shear angle γ [deg]", outlines_mm=outlines),
                self.out / f"shear_{name}.png")
            save_figure(defect_map(
                s.node_x[n0:n1], quads, classes[e0:e1],
                title=f"Defects, ply {k + 1}, punch {punch_mm:g} mm (meso: wrinkling "
                      f"strain ≤ {criteria.wrinkling_threshold:g}; macro: excessive shear "
                      "with compression)",
                face_labels=face_labels, outlines_mm=outlines),
                self.out / f"defects_{name}.png")
            grid = self.grids[k]
            grid_x = grid.positions_m(s.node_x)
            write_text(self.out / f"grid_{name}.csv",
                       grid_csv(grid.row, grid.col, grid_x,
                                gsa_shear_deg(grid.row, grid.col, grid_x)))
            sel = formed[e0:e1]
            damaged = fields.damage[e0:e1] > 0.0
            ply_shear = shear_deg[e0:e1]
            plies.append({
                "shear_deg": shear_statistics(ply_shear),
                "shear_deg_in_hole": shear_statistics(ply_shear[sel]),
                **region_shear(ply_shear, reference_centres[e0:e1], self.setup),
                "fibre_strain_min": [float(fields.strain[e0:e1, 0].min()),
                                     float(fields.strain[e0:e1, 1].min())],
                "stitch_damaged_area_mm2": float(np.sum(m.elem_area0[e0:e1][damaged]) * 1e6),
                "defects": defects.defect_areas_mm2(classes[e0:e1], m.elem_area0[e0:e1]),
                "defects_by_quadrant": defects.defect_areas_by_quadrant(
                    classes[e0:e1], m.elem_area0[e0:e1], defects.stitch_quadrant(
                        reference_centres[e0:e1, :2], self.stitch_directions[k])),
            })
        self.frames.append({"punch_mm": punch_mm, "punch_force_N": st.punch_force_N(),
                            "blank_holder_force_N": st.blank_holder_force_N(
                                solver.stats.energies[-1].time_s),
                            "plies": plies})


def run(config: FormConfig, fabric: Fabric, out_dir, *, progress: bool = True) -> dict:
    """Form the blank; write VTU/PVD per ply and frame, maps, histories and (last)
    summary.json in ``out_dir``. Returns the summary.

    Checkpoints go to ``out_dir/checkpoint.npz`` (config [checkpoint]); SIGINT or SIGTERM
    writes one and raises RunInterrupted; ``resume(out_dir)`` continues from it.
    """
    from drapesim.io.results import prepare_out_dir

    setup = build(config, fabric)  # geometry errors before anything is written
    from drapesim.checkpoint import CHECKPOINT_NAME
    from drapesim.run import FAILURE_NAME

    # a new run in an old folder must not resume or report the old one
    out = prepare_out_dir(out_dir, stale=("summary.json", CHECKPOINT_NAME, FAILURE_NAME))
    write_run_inputs(out, config, fabric)
    return _execute(setup, out, progress=progress)


def resume(out_dir, *, progress: bool = True) -> dict:
    """Continue the interrupted run in ``out_dir`` from its checkpoint, with the
    configuration and material it was started with; the results equal those of an
    uninterrupted run (bitwise, same machine and thread count)."""
    from pathlib import Path

    from drapesim.config import load_form_config
    from drapesim.materials import load_material
    from drapesim.run import read_resumable

    out = Path(out_dir)
    arrays, meta = read_resumable(out, "hemisphere", RUN_INPUTS, _inputs_digest,
                                  "drapesim form")
    config, _ = load_form_config(out / "config.toml")
    config = _with_legacy_defaults(config, out / "config.toml")
    fabric = load_material(out / "material.toml")
    return _execute(build(config, fabric), out, progress=progress,
                    checkpoint=(arrays, meta))


def _with_legacy_defaults(config: FormConfig, path) -> FormConfig:
    """Put LEGACY_DEFAULTS into ``config`` for the keys its file does not name."""
    import tomllib

    from drapesim.config import with_overrides

    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    missing = {f"{section}.{key}": value(raw)
               for (section, key), value in LEGACY_DEFAULTS.items()
               if key not in raw.get(section, {})}
    return with_overrides(config, **missing) if missing else config


def can_resume(config: FormConfig, fabric: Fabric, out) -> bool:
    """Whether ``out`` holds an unfinished run of exactly this config and material
    (its checkpoint and inputs intact)."""
    from pathlib import Path

    from drapesim.checkpoint import CHECKPOINT_NAME, read_checkpoint, text_digest

    out = Path(out)
    if (out / "summary.json").exists() or not (out / CHECKPOINT_NAME).is_file():
        return False
    try:
        _, meta = read_checkpoint(out / CHECKPOINT_NAME)
        on_disk = _inputs_digest(out)
    except (InputError, OSError):
        return False
    return on_disk == meta.get("inputs_sha256") == text_digest(
        *render_run_inputs(config, fabric),
        *(_file_sha256(source) for _, source in run_tool_files(config)))


def _inputs_digest(out) -> str:
    """Digest of the run's config.toml, material.toml and the tool files the config
    names (their SHA-256)."""
    import tomllib

    from drapesim.checkpoint import text_digest

    texts = [(out / n).read_text(encoding="utf-8") for n in RUN_INPUTS]
    files = [out / e["file"] for e in tomllib.loads(texts[0]).get("tool", []) if "file" in e]
    return text_digest(*texts, *(_file_sha256(f) for f in files))


def _file_sha256(path) -> str:
    import hashlib
    from pathlib import Path

    path = Path(path)
    if not path.is_file():
        raise InputError("a tool file of the run is missing (needed to resume)", path=path)
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _describers(su: FormingSetup):
    """Words for a node or element: ply and reference position (diagnostics)."""
    m = su.model

    def ply_of(index: int, ranges) -> int:
        return next(k for k, (a, b) in enumerate(ranges) if a <= index < b) + 1

    def node(i: int) -> str:
        x = m.node_X[i] * 1e3
        return (f"node {i} of ply {ply_of(i, su.ply_node_ranges)} (reference position "
                f"x = {x[0]:.1f}, y = {x[1]:.1f} mm, {np.hypot(x[0], x[1]):.1f} mm from "
                "the punch axis)")

    def element(e: int) -> str:
        x = m.node_X[m.elem_nodes[e]].mean(axis=0) * 1e3
        return (f"element {e} of ply {ply_of(e, su.ply_element_ranges)} (reference centre "
                f"x = {x[0]:.1f}, y = {x[1]:.1f} mm, {np.hypot(x[0], x[1]):.1f} mm from "
                "the punch axis)")

    return node, element


def _execute(su: FormingSetup, out, *, progress: bool, checkpoint=None) -> dict:
    from drapesim.io.results import save_figure, write_json, write_text
    from drapesim.io.vtk import write_pvd
    from drapesim.post.maps import history_plot
    from drapesim.run import Harness
    from drapesim.solver import (
        Diagnostics,
        ExplicitSolver,
        HeldNodes,
        QualityLimits,
        RunInterrupted,
        SimulationUnstable,
        energy_ratio_maxima,
    )

    config, fabric = su.config, su.fabric
    m = su.model
    control = HeldNodes.of(m, [], su.motion.duration_s)
    n_steps = int(np.ceil(su.motion.duration_s / m.time_step_s - 1e-9))
    frame_steps = {}
    for f_mm in config.process.frames_mm:
        k = int(round(su.motion.time_at(f_mm * 1e-3) / m.time_step_s))
        frame_steps[min(k, n_steps - 1)] = f_mm
    recorder = _Recorder(su, out, frame_steps, grids=ply_grids(su))
    num = config.numerics
    describe_node, describe_element = _describers(su)
    diagnostics = Diagnostics(speed_limit_m_per_s=num.max_node_speed_m_per_s,
                              balance_limit_percent=num.energy_balance_limit_percent,
                              describe_node=describe_node,
                              describe_element=describe_element)
    solver = ExplicitSolver(m, control, output_every=max(1, n_steps // 400),
                            on_output=recorder, stages=[su.stage], diagnostics=diagnostics)
    solver.extra_output_steps = set(frame_steps)

    def payload(solver_):
        stage_arrays, stage_scalars = su.stage.checkpoint_data()
        arrays = {f"stage.{k}": v for k, v in stage_arrays.items()}
        arrays["recorder.rows"] = np.array([r[:5] for r in recorder.rows],
                                           dtype=np.float64).reshape(-1, 5)
        return arrays, {"n_steps": n_steps, "elements": m.element_count,
                        "nodes": m.node_count,
                        "punch_mm": su.motion.offset_m(solver_.state.time_s) * 1e3,
                        "stage": stage_scalars,
                        "recorder": {"frames": recorder.frames, "pvd": recorder.pvd}}

    harness = Harness(out, "hemisphere", _inputs_digest(out), payload)
    if checkpoint is not None:
        arrays, meta = checkpoint
        _restore(out, solver, su, recorder, arrays, meta, n_steps)
        harness.earlier_wall_s = float(meta["run_wall_s"])
    ck = config.checkpoint
    harness.attach(solver, at_steps=frame_steps if ck.at_frames else (),
                   every_min=ck.every_min, resumed=checkpoint is not None)
    try:
        with harness.signals(solver):
            stats = solver.run(progress=progress, description="forming")
    except SimulationUnstable as exc:
        _write_failure(harness, su, solver, exc)
        raise
    except RunInterrupted as exc:
        exc.punch_mm = su.motion.offset_m(exc.time_s) * 1e3
        raise

    rows = recorder.rows
    punch = np.array([r[1] for r in rows])
    energies = [r[5] for r in rows]
    after = punch >= 0.1 * config.process.punch_stroke_mm
    kin = np.array([e.kinetic_J for e in energies])
    internal = np.array([e.internal_J for e in energies])
    hg = np.array([e.hourglass_J for e in energies])
    forces_N = np.array([r[2] for r in rows])
    peak = int(np.argmax(forces_N))
    ratios = energy_ratio_maxima(energies, after)
    limits = QualityLimits(
        kinetic_to_internal_percent=config.numerics.kinetic_to_internal_limit_percent,
        hourglass_to_internal_percent=config.numerics.hourglass_to_internal_limit_percent,
        balance_error_percent=config.numerics.energy_balance_warning_percent)
    save_figure(history_plot(punch, {"punch force": forces_N,
                                     "blank-holder force": np.array([r[3] for r in rows])},
                             xlabel="punch displacement [mm]", ylabel="force [N]",
                             title="Punch and blank-holder forces"), out / "forces.png")
    save_figure(history_plot(
        punch, {"work put in (punch, blank holder)": np.array([e.input_J for e in energies]),
                "internal (stored + damage)": internal, "kinetic": kin, "hourglass": hg,
                "viscous": np.array([e.viscous_J for e in energies]),
                "contact and damping (friction, penalty, flange damping)": np.array(
                    [e.contact_J for e in energies])},
        xlabel="punch displacement [mm]", ylabel="energy [J]", title="Energy account"),
        out / "energies.png")
    write_text(out / "history.csv", history_csv(rows))
    write_pvd(out / "results.pvd", recorder.pvd)
    summary = {
        "element_size_mm": config.mesh.element_size_mm,
        "elements": m.element_count,
        "plies": config.blank.plies,
        "steps": stats.steps,
        "time_step_s": m.time_step_s,
        "punch_time_s": su.motion.duration_s - su.motion.clamp_s,
        "wall_s": harness.wall_s(),
        "ns_per_element_cycle": stats.ns_per_element_cycle(m.element_count),
        "threads": numba.get_num_threads(),
        "added_mass_percent": m.added_mass_percent,
        "material": fabric.name,
        "punch": su.stage.punch.tool.shape.description,
        "resumed": checkpoint is not None,
        "peak_punch_force_N": float(forces_N[peak]),
        "peak_punch_force_at_mm": float(punch[peak]),
        "energy": {
            **ratios,
            "ratios_from_punch_mm": (None if ratios["ratios_from_sample"] is None
                                     else float(punch[ratios["ratios_from_sample"]])),
            "friction_dissipation_J": su.stage.friction_dissipation_J(),
            "flange_damping_J": su.stage.flange_damping_loss_J,
            "flange_damping_percent_of_input": 100.0 * su.stage.flange_damping_loss_J
            / max(energies[-1].input_J, 1e-300),
            "input_J": energies[-1].input_J,
        },
        "flange_damping_per_s": config.numerics.flange_damping_per_s,
        "limits": {**limits.as_dict(),
                   "balance_error_stop_percent": config.numerics.energy_balance_limit_percent},
        "warnings": limits.warnings(ratios),
        "frames": recorder.frames,
    }
    write_json(out / "summary.json", summary)
    harness.complete()
    return summary


HISTORY_COLUMNS = ("time_s", "punch_mm", "punch_force_N", "blank_holder_force_N",
                   "platen_z_mm", "input_J", "internal_J", "kinetic_J", "hourglass_J",
                   "viscous_J", "contact_J", "balance_error_percent",
                   "kinetic_to_internal_percent")
"""Columns of history.csv: one row per output step. The blank-holder force is the
schedule's; platen_z_mm the force-controlled platen's travel from its start (+ up);
kinetic_to_internal_percent is empty (not applicable) until the internal energy has reached
0.01 % of its largest value (drapesim.solver.ratio_window)."""


def history_csv(rows) -> str:
    """The run's histories (``_Recorder.rows``) as CSV text with HISTORY_COLUMNS."""
    from drapesim.solver import ratio_window

    lines = [",".join(HISTORY_COLUMNS)]
    meaningful = ratio_window([r[5] for r in rows], np.ones(len(rows), dtype=bool))
    for (t, punch_mm, punch_N, bhf_N, platen_mm, e), judged in zip(rows, meaningful,
                                                                   strict=True):
        ratio = f"{100.0 * e.kinetic_J / e.judged_internal_J:.6g}" if judged else ""
        lines.append(",".join([f"{t:.9g}", f"{punch_mm:.6g}", f"{punch_N:.6g}",
                               f"{bhf_N:.6g}", f"{platen_mm:.6g}", f"{e.input_J:.6g}",
                               f"{e.internal_J:.6g}", f"{e.kinetic_J:.6g}",
                               f"{e.hourglass_J:.6g}", f"{e.viscous_J:.6g}",
                               f"{e.contact_J:.6g}", f"{e.balance_error_percent:.6g}",
                               ratio]))
    return "\n".join(lines) + "\n"


def stage_arrays_of(arrays: dict) -> dict:
    """The forming stage's arrays of a checkpoint, without their "stage." prefix."""
    return {k[len("stage."):]: v for k, v in arrays.items() if k.startswith("stage.")}


def restore_state(solver, su: FormingSetup, arrays: dict, meta: dict) -> None:
    """Put a checkpoint's solver state and contact state into a freshly built run (no
    checks: _restore checks the checkpoint first; benchmarks use it to time a formed
    state)."""
    solver.restore(arrays, meta["solver"])
    su.stage.restore(stage_arrays_of(arrays), meta["stage"])


def _restore(out, solver, su: FormingSetup, recorder: _Recorder, arrays, meta,
             n_steps: int) -> None:
    """Put a checkpoint back into a freshly built run (same config and material)."""
    from drapesim.checkpoint import CHECKPOINT_NAME, require
    from drapesim.solver import energies_from_array

    path = out / CHECKPOINT_NAME
    m = su.model
    if (meta.get("elements"), meta.get("nodes"), meta.get("n_steps")) != (
            m.element_count, m.node_count, n_steps):
        raise InputError("checkpoint does not match the model rebuilt from config.toml "
                         f"({meta.get('elements')} elements, {meta.get('n_steps')} steps; "
                         f"rebuilt: {m.element_count}, {n_steps})", path=path)
    require(arrays, [f"state.{n}" for n in solver.STATE_ARRAYS] + ["stats.energies",
                                                                   "recorder.rows"],
            "solver", path)
    stage_names = [f"{name}.{a}" for name, c in su.stage._contacts() for a in c.STATE]
    require(stage_arrays_of(arrays), stage_names, "contact", path)
    restore_state(solver, su, arrays, meta)
    energies = energies_from_array(arrays["stats.energies"])
    solver.stats.energies = energies
    rows = arrays["recorder.rows"]
    if rows.shape[0] != len(energies):
        raise InputError("damaged checkpoint (histories of different lengths)", path=path)
    recorder.rows = [(*(float(v) for v in row), e) for row, e in zip(rows, energies,
                                                                       strict=True)]
    recorder.frames = meta["recorder"]["frames"]
    recorder.pvd = [tuple(p) for p in meta["recorder"]["pvd"]]


def _write_failure(harness, su: FormingSetup, solver, exc) -> None:
    """After an instability: the last state that passed the checks as
    last_good_ply<k>.vtu, and failure.json with the diagnostic (no summary.json)."""
    from drapesim.io.vtk import write_vtu

    m = su.model

    def keep(out):
        f = solver.last_good_fields
        x = solver.last_good_x
        kept = []
        for k, ((e0, e1), (n0, n1)) in enumerate(zip(su.ply_element_ranges,
                                                     su.ply_node_ranges, strict=True)):
            name = f"last_good_ply{k + 1}.vtu"
            write_vtu(out / name, x[n0:n1], m.elem_nodes[e0:e1] - n0,
                      {"shear_deg": np.degrees(f.shear_rad[e0:e1]),
                       "fibre_strain_1": f.strain[e0:e1, 0],
                       "fibre_strain_2": f.strain[e0:e1, 1],
                       "stitch_damage": f.damage[e0:e1]},
                      {"displacement_mm": (x[n0:n1] - m.node_X[n0:n1]) * 1e3})
            kept.append(name)
        return kept

    exc.punch_mm = su.motion.offset_m(exc.time_s) * 1e3
    harness.write_failure(solver, exc, keep, extra={"punch_mm": exc.punch_mm},
                          last_good_extra={
                              "punch_mm": su.motion.offset_m(solver.last_good_time_s) * 1e3})
