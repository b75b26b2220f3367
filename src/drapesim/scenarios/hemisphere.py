"""Matched-tool forming over a hemispherical punch (spec §5.2), the reference case.

Set-up (z is the press axis): the lower platen (the die: fixed; the fabric is drawn over
its filleted hole edge) has its face at z = 0; the plies are stacked on it, ply 1 on top
touching the punch (ply k's mid-plane at (n − k + ½)·t for n plies); the upper platen's
face rests on them, free along z under the blank-holder force. The punch comes from above
through the upper platen's hole: its apex starts on ply 1 and descends by the stroke with
a smooth step, after a clamping phase in which the blank-holder force ramps up smoothly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from drapesim.amplitudes import smooth_step
from drapesim.config import FormConfig
from drapesim.errors import InputError
from drapesim.kernels.contact import rigid_contact
from drapesim.kernels.plyply import (
    build_hash,
    element_centroids,
    element_neighbours,
    node_normals,
    pair_slaves,
    plyply_contact,
    scatter_plyply,
)
from drapesim.materials import Fabric
from drapesim.mesh import square_ply_mesh
from drapesim.model import Model, build_model
from drapesim.tools import HemisphericalPunch, HoledPlaten

CLAMP_FRACTION = 0.05
"""Share of the run spent clamping (blank-holder force ramping up) before the punch moves."""


@dataclass(frozen=True)
class PunchMotion:
    """Punch offset u(t): 0 during clamping, then stroke·S((t − t_c)/(T − t_c))."""

    stroke_m: float
    clamp_s: float
    duration_s: float

    def offset_m(self, t: float) -> float:
        return self.stroke_m * smooth_step((t - self.clamp_s) / (self.duration_s - self.clamp_s))

    def velocity_m_per_s(self, t: float) -> float:
        s = (t - self.clamp_s) / (self.duration_s - self.clamp_s)
        if s <= 0.0 or s >= 1.0:
            return 0.0
        return self.stroke_m / (self.duration_s - self.clamp_s) * 30.0 * s * s * (1 - s) ** 2

    def time_at(self, offset_m: float) -> float:
        """Inverse of offset_m (bisection; S is monotone)."""
        lo, hi = self.clamp_s, self.duration_s
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            if self.offset_m(mid) < offset_m:
                lo = mid
            else:
                hi = mid
        return hi


@dataclass
class ToolContact:
    """One rigid tool in contact with every node, and its per-node contact state."""

    tool: object
    friction: float
    node_count: int
    distance: np.ndarray = field(init=False)
    normal: np.ndarray = field(init=False)
    friction_force: np.ndarray = field(init=False)
    normal_force: np.ndarray = field(init=False)
    force_z: np.ndarray = field(init=False)
    tool_work: np.ndarray = field(init=False)
    friction_loss: np.ndarray = field(init=False)
    damping_loss: np.ndarray = field(init=False)
    penalty_energy: np.ndarray = field(init=False)

    def __post_init__(self):
        n = self.node_count
        self.distance = np.zeros(n)
        self.normal = np.zeros((n, 3))
        self.friction_force = np.zeros((n, 3))
        self.normal_force = np.zeros(n)
        self.force_z = np.zeros(n)
        self.tool_work = np.zeros(n)
        self.friction_loss = np.zeros(n)
        self.damping_loss = np.zeros(n)
        self.penalty_energy = np.zeros(n)

    def apply(self, solver, offset_m: float, velocity_m_per_s: float, offset: float,
              alpha: float, damping: float) -> None:
        s, m = solver.state, solver.model
        self.tool.distance(s.node_x, offset_m, self.distance, self.normal)
        rigid_contact(self.distance, self.normal, s.node_v, m.node_mass, m.node_free, offset,
                      alpha, damping, self.friction, velocity_m_per_s, solver.dt,
                      self.friction_force, self.normal_force, s.node_ext_force, self.force_z,
                      self.tool_work, self.friction_loss, self.damping_loss,
                      self.penalty_energy)

    def held_J(self) -> float:
        return float(np.sum(self.penalty_energy) + np.sum(self.friction_loss)
                     + np.sum(self.damping_loss))

    def friction_J(self) -> float:
        return float(np.sum(self.friction_loss))


@dataclass
class PlyPlyContact:
    """Contact of one ply's nodes (slaves) with the other ply's surface (master). Each
    pair of neighbouring plies gets two, one each way (two-pass contact), so that
    neither ply's nodes can poke through the other's surface between its nodes."""

    slave_nodes: np.ndarray
    master_elem_nodes: np.ndarray
    friction: float
    element_size_m: float
    node_count: int
    side: float = 1.0
    """+1: slaves lie on the side the master's normal points to (the ply above)."""
    search_interval: int = 500
    """Steps between global pairings; in between, nodes walk to neighbouring elements."""

    def __post_init__(self):
        ns = self.slave_nodes.shape[0]
        me = self.master_elem_nodes.shape[0]
        self.pair = np.full(ns, -1, dtype=np.int64)
        self.friction_force = np.zeros((ns, 3))
        self.normal_force = np.zeros(ns)
        self.slave_force = np.zeros((ns, 3))
        self.master_force = np.zeros((ns, 4, 3))
        self.friction_loss = np.zeros(ns)
        self.damping_loss = np.zeros(ns)
        self.penalty_energy = np.zeros(ns)
        self.centroids = np.zeros((me, 3))
        table = 1
        while table < 2 * me:
            table *= 2
        self.cell_start = np.zeros(table + 1, dtype=np.int64)
        self.cell_items = np.zeros(me, dtype=np.int64)
        self.scratch = np.zeros(table, dtype=np.int64)
        self.cell_size = 1.5 * self.element_size_m
        self._steps_since = self.search_interval
        self.neighbours = element_neighbours(self.master_elem_nodes)

    def _pair(self, node_x: np.ndarray) -> None:
        element_centroids(node_x, self.master_elem_nodes, self.centroids)
        build_hash(self.centroids, self.cell_size, self.cell_start, self.cell_items,
                   self.scratch)
        pair_slaves(self.slave_nodes, node_x, self.master_elem_nodes, self.centroids,
                    self.cell_size, self.cell_size, self.cell_start, self.cell_items,
                    self.pair)
        # a slave that changes element keeps its stick force (same surface)
        self.friction_force[self.pair < 0] = 0.0
        self._steps_since = 0

    def apply(self, solver, offset: float, alpha: float, damping: float,
              normals: np.ndarray) -> None:
        s, m = solver.state, solver.model
        if self._steps_since >= self.search_interval:
            self._pair(s.node_x)
        self._steps_since += 1
        plyply_contact(self.slave_nodes, self.pair, self.master_elem_nodes, self.neighbours,
                       s.node_x, s.node_v, m.node_mass, normals, self.side, offset, alpha,
                       damping, self.friction,
                       solver.dt, self.friction_force, self.normal_force, self.slave_force,
                       self.master_force, self.friction_loss, self.damping_loss,
                       self.penalty_energy)
        scatter_plyply(self.slave_nodes, self.pair, self.master_elem_nodes,
                       self.slave_force, self.master_force, s.node_ext_force)

    def held_J(self) -> float:
        return float(np.sum(self.penalty_energy) + np.sum(self.friction_loss)
                     + np.sum(self.damping_loss))

    def friction_J(self) -> float:
        return float(np.sum(self.friction_loss))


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
    node_normal: np.ndarray | None = None
    elem_normal: np.ndarray | None = None
    platen_z_m: float = 0.0
    """Upper platen offset from its initial position [m]."""
    platen_v_m_per_s: float = 0.0
    bhf_work_J: float = 0.0
    _reaction_N: float = 0.0

    def blank_holder_force_N(self, t: float) -> float:
        """Schedule in punch displacement, ramped up smoothly during clamping."""
        f = float(np.interp(self.motion.offset_m(t), self.bhf_punch_m, self.bhf_force_N))
        return f * smooth_step(t / self.motion.clamp_s)

    def punch_force_N(self) -> float:
        """Force of the punch on the fabric along the stroke (−z) [N] at the last step."""
        return -float(np.sum(self.punch.force_z))

    def apply_forces(self, solver) -> None:
        t = solver.state.time_s
        args = (self.contact_offset_m, self.alpha, self.damping)
        self.punch.apply(solver, -self.motion.offset_m(t),
                         -self.motion.velocity_m_per_s(t), *args)
        self.lower.apply(solver, 0.0, 0.0, *args)
        self.upper.apply(solver, self.platen_z_m, self.platen_v_m_per_s, *args)
        if self.ply_pairs:
            m = solver.model
            if self.node_normal is None:
                self.node_normal = np.zeros((m.node_count, 3))
                self.elem_normal = np.zeros((m.element_count, 3))
            node_normals(solver.state.node_x, m.elem_nodes, m.node_corner_ptr,
                         m.node_corner_index, self.elem_normal, self.node_normal)
        for pair in self.ply_pairs:
            pair.apply(solver, 2.0 * self.contact_offset_m, self.alpha, self.damping,
                       self.node_normal)
        self._reaction_N = -float(np.sum(self.upper.force_z))

    def after_advance(self, solver) -> None:
        dt = solver.dt
        t_n = solver.state.time_s - dt
        f_bh = self.blank_holder_force_N(t_n)
        v_new = self.platen_v_m_per_s + dt * (self._reaction_N - f_bh) / self.platen_mass_kg
        self.bhf_work_J += -f_bh * 0.5 * (self.platen_v_m_per_s + v_new) * dt
        self.platen_v_m_per_s = v_new
        self.platen_z_m += dt * v_new

    def energy_terms(self, solver) -> tuple[float, float]:
        work = float(np.sum(self.punch.tool_work)) + self.bhf_work_J
        held = (self.punch.held_J() + self.lower.held_J() + self.upper.held_J()
                + sum(p.held_J() for p in self.ply_pairs)
                + 0.5 * self.platen_mass_kg * self.platen_v_m_per_s**2)
        return work, held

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


def build(config: FormConfig, fabric: Fabric) -> FormingSetup:
    """Meshes, model, tools and stage of a forming configuration."""
    t = fabric.thickness_m
    tools = config.tools
    if tools.punch_diameter_mm + 2 * config.blank.plies * t * 1e3 >= tools.hole_diameter_mm:
        raise InputError(f"the punch ({tools.punch_diameter_mm:g} mm) with "
                         f"{config.blank.plies} plies of {t * 1e3:g} mm does not fit "
                         f"through the {tools.hole_diameter_mm:g} mm hole",
                         field="tools.punch_diameter_mm")
    h = config.mesh.element_size_mm * 1e-3
    size = config.blank.size_mm * 1e-3
    n_plies = config.blank.plies
    meshes = [square_ply_mesh(size, h, orientation_deg=o,
                              stitch_angle_deg=config.blank.stitch_angle_deg,
                              z_m=(n_plies - k - 0.5) * t)
              for k, o in enumerate(config.blank.orientations())]
    num = config.numerics
    target = num.mass_scaling_time_step_us * 1e-6 if num.mass_scaling_time_step_us else None
    model = build_model(meshes, fabric, hourglass_coefficient=num.hourglass_coefficient,
                        safety=num.time_step_safety, bulk_viscosity=num.bulk_viscosity,
                        target_time_step_s=target)
    n = model.node_count
    radius_hole = 0.5 * tools.hole_diameter_mm * 1e-3
    fillet = tools.hole_edge_radius_mm * 1e-3
    punch = HemisphericalPunch(radius_m=0.5 * tools.punch_diameter_mm * 1e-3,
                               apex_z_m=n_plies * t, axis=-1)
    lower = HoledPlaten(radius_hole, fillet, face_z_m=0.0, facing=1, name="lower platen")
    upper = HoledPlaten(radius_hole, fillet, face_z_m=config.blank.plies * t, facing=-1,
                        name="upper platen")
    duration = (config.process.punch_time_ms * 1e-3 if config.process.punch_time_ms
                else default_punch_time_s(config))
    motion = PunchMotion(config.process.punch_stroke_mm * 1e-3,
                         CLAMP_FRACTION * duration / (1 - CLAMP_FRACTION),
                         duration / (1 - CLAMP_FRACTION))
    table = np.array(config.process.blank_holder_force, dtype=float)
    mu_tool = config.process.friction_tool_fabric
    stage = FormingStage(
        punch=ToolContact(punch, mu_tool, n), lower=ToolContact(lower, mu_tool, n),
        upper=ToolContact(upper, mu_tool, n), motion=motion,
        bhf_punch_m=table[:, 0] * 1e-3, bhf_force_N=table[:, 1],
        platen_mass_kg=tools.blank_holder_mass_kg, contact_offset_m=0.5 * t,
        alpha=num.contact_penalty, damping=num.contact_damping)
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
                node_count=n, side=side))
    return FormingSetup(config, fabric, model, stage, motion,
                        [(int(a), int(b)) for a, b in zip(e_off[:-1], e_off[1:], strict=True)],
                        [(int(a), int(b)) for a, b in zip(n_off[:-1], n_off[1:], strict=True)])


def default_punch_time_s(config: FormConfig) -> float:
    """Stroke duration for kinetic/internal energy below 5 % (docs/validation.md):
    scaled with the stroke so that the punch's peak speed stays 1.875·50 mm/25 ms."""
    return 0.025 * config.process.punch_stroke_mm / 50.0
