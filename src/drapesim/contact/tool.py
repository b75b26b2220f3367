"""Contact of the fabric with one rigid tool: its per-node state (stick forces, energy
sums), the penalty or compaction forces of kernels.contact.rigid_contact, and, where the
penalty is stiffer than the run's step allows explicitly, the implicit normal
correction after the update. The tool itself is any shape of drapesim.contact.shapes;
the contact's history and the tool's pose are State (ToolContactState)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from drapesim.kernels.contact import (
    compaction_cap_thicknesses,
    implicit_normal_correction,
    rigid_contact,
)
from drapesim.state import Part


class _ContactEnergies(Part):
    """Energy sums of a contact's per-node (or per-slave) state arrays [J]."""

    penalty_energy: np.ndarray
    friction_loss: np.ndarray
    damping_loss: np.ndarray

    def held_J(self) -> float:
        """Elastic penalty/stick energy now plus friction and damping losses so far."""
        return float(np.sum(self.penalty_energy) + np.sum(self.friction_loss)
                     + np.sum(self.damping_loss))

    def friction_J(self) -> float:
        return float(np.sum(self.friction_loss))


IMPLICIT_DAMPING_RATE = 0.5
"""Cap on a tool contact's explicit damper, c·Δt/m, when the contact is implicit (its
stiff penalty would otherwise give up to 2·ξ·√(kΔt²/m) = 1.3 at f = 0.01, and with the
ply–ply damper on the same node pass the damper's own explicit limit of 2)."""


def penalty_time_step_s(model, dt: float) -> float:
    """The step the contact penalties k = α·m/Δt² are taken at [s]: the plain explicit
    step of the model (Model.reference_time_step_s) when the yarn stiffness scaling or
    the selective mass scaling lengthens the run's step ``dt``, else ``dt`` itself."""
    if model.long_step:
        return min(model.reference_time_step_s, dt)
    return dt


@dataclass
class ToolContactState(_ContactEnergies):
    """A rigid tool's pose along its direction and its per-node contact history [n]:
    what carries from step to step (stick forces, energy sums) or is read after the
    step (forces)."""

    distance: np.ndarray
    """Signed distance of each node from the tool's surface [m]."""
    normal: np.ndarray
    """The surface's outward normal at each node's closest point [n, 3]."""
    friction_force: np.ndarray
    """Stick (friction) force on each node [n, 3] (N)."""
    normal_force: np.ndarray
    """Normal contact force on each node [N]."""
    force_along: np.ndarray
    """Force of the tool on each node along the tool's direction [N]: for the
    reference case's tools, which move along z, its z-component."""
    tool_work: np.ndarray
    friction_loss: np.ndarray
    damping_loss: np.ndarray
    penalty_energy: np.ndarray
    offset_m: float = 0.0
    """The tool's pose: its offset along its direction from where it was built [m]."""
    velocity_m_per_s: float = 0.0
    """Its velocity along its direction [m/s]."""

    ARRAYS = ("distance", "normal", "friction_force", "normal_force", "force_along",
              "tool_work", "friction_loss", "damping_loss", "penalty_energy")
    SCALARS = ("offset_m", "velocity_m_per_s")
    OPTIONAL = SCALARS
    """(older checkpoints kept the platen's pose with the stage, the punch's not at all:
    it follows from the time)"""
    LEGACY = {"force_along": "force_z"}
    """Names that checkpoints written before tools moved in any direction used."""

    @classmethod
    def initial(cls, n: int) -> ToolContactState:
        return cls(np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n),
                   np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n))


@dataclass
class ToolContact:
    """One rigid tool (drapesim.contact.shapes.Tool) in contact with every node: its
    fixed data and the work arrays of a step. The per-node history and the tool's
    pose live in the run's State (ToolContactState, made by initial_state)."""

    tool: object
    friction: float
    node_count: int
    node_area_m2: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Reference area per node [n] (m²): what a compaction law's pressure acts on."""
    compaction: np.ndarray = field(default_factory=lambda: np.zeros(5))
    """The fabric's compaction law (kernels.contact.COMPACTION_*); zeros: penalty."""
    nodes: tuple[int, int] | None = None
    """The contiguous range [first, end) of the nodes the tool can touch (None: every
    node): the outer ply on the tool's side of the stack. A node of an inner ply would
    have to pass through the outer ply first, which the ply–ply contact prevents, so
    the kernels need not look at it; its contact arrays stay zero (no contact)."""

    def __post_init__(self):
        n = self.node_count
        if self.compaction[0] > 0.0 and self.node_area_m2.shape[0] != n:
            raise ValueError("a compaction law needs the reference area of every node")
        if self.node_area_m2.shape[0] != n:
            self.node_area_m2 = np.zeros(n)  # read only with a compaction law
        # where the law hands over to the penalty: fixed by α, Δt and the node (computed
        # at the first step, for the step the penalty is taken at)
        self._cap_thickness = np.zeros(n)
        self._cap_dt = None
        # work arrays: written by the step's forces, read by its implicit correction
        self.normal_stiffness = np.zeros(n)
        self.push = np.zeros(n)
        self.energy_slope = np.zeros(n)
        # J per node (FormingStage shares its array when the areal density is followed)
        self.node_area_ratio = np.ones(n)
        self._lambda = np.zeros(n)
        self._direction = np.asarray(self.tool.direction, dtype=float)
        lo, hi = (0, n) if self.nodes is None else (int(self.nodes[0]), int(self.nodes[1]))
        if not 0 <= lo < hi <= n:
            raise ValueError(f"tool node range {self.nodes} outside the {n} nodes")
        self._rows = slice(lo, hi)
        self._view_key = None
        self._view = None

    def initial_state(self) -> ToolContactState:
        """The contact's state before the first step: no contact, the tool as built."""
        return ToolContactState.initial(self.node_count)

    def apply(self, model, state, part: ToolContactState, dt: float, offset: float,
              alpha: float, damping: float, stick_alpha: float | None = None) -> None:
        """The contact forces at the tool's pose (``part.offset_m`` along its direction,
        moving at ``part.velocity_m_per_s``), added to ``state.node_ext_force``."""
        penalty_dt = penalty_time_step_s(model, dt)
        implicit = penalty_dt < dt
        if self.compaction[0] > 0.0 and self._cap_dt != penalty_dt:
            compaction_cap_thicknesses(self.node_area_m2, model.node_mass, alpha, penalty_dt,
                                       self.compaction, self._cap_thickness)
            self._cap_dt = penalty_dt
        v = self._views(model, state, part)
        self.tool.distance(v.x, part.offset_m, v.distance, v.normal)
        rigid_contact(v.distance, v.normal, v.v, v.mass, v.area, v.cap, v.area_ratio, v.free,
                      offset, self.compaction, alpha,
                      alpha if stick_alpha is None else stick_alpha, damping, self.friction,
                      self._direction, part.velocity_m_per_s, dt, penalty_dt,
                      IMPLICIT_DAMPING_RATE if implicit else math.inf,
                      v.friction_force, v.normal_force, v.ext_force, v.force_along,
                      v.tool_work, v.friction_loss, v.damping_loss, v.penalty_energy,
                      v.normal_stiffness, v.push, v.energy_slope)

    def _views(self, model, state, part: ToolContactState) -> SimpleNamespace:
        """Views of the rows of the nodes the tool can touch, of every array its kernels
        take; made once and kept while the model, State, part and the shared area ratio
        are the same objects (a restore copies into the arrays, it does not replace
        them)."""
        key = (model, state, part, self.node_area_ratio)
        if self._view_key is not None and all(
                a is b for a, b in zip(self._view_key, key, strict=True)):
            return self._view
        r = self._rows
        self._view = SimpleNamespace(
            x=state.node_x[r], v=state.node_v[r], ext_force=state.node_ext_force[r],
            ext_work=state.node_ext_work[r], mass=model.node_mass[r],
            free=model.node_free[r], area=self.node_area_m2[r], cap=self._cap_thickness[r],
            area_ratio=self.node_area_ratio[r], normal_stiffness=self.normal_stiffness[r],
            push=self.push[r], energy_slope=self.energy_slope[r], lam=self._lambda[r],
            **{name: getattr(part, name)[r] for name in ToolContactState.ARRAYS})
        self._view_key = key
        return self._view

    def correct(self, model, state, part: ToolContactState, dt: float,
                sweep: int = 0) -> bool:
        """After the update: the normal contact made implicit where the penalty is
        stiffer than the step allows explicitly (kernels.contact.implicit_normal_correction);
        nothing in the plain explicit scheme. True if it corrected (force_along changed).
        ``sweep`` 0 starts the step's correction, later sweeps refine it. The tool's
        velocity is the one its forces were computed with (the pose is moved after)."""
        if not penalty_time_step_s(model, dt) < dt:
            return False
        v = self._views(model, state, part)
        if sweep == 0:
            v.lam[:] = 0.0
        implicit_normal_correction(v.normal, v.normal_stiffness, v.push, v.mass, v.free,
                                   self._direction, part.velocity_m_per_s, dt, v.lam, v.x,
                                   v.v, v.force_along, v.tool_work, v.ext_work,
                                   v.damping_loss)
        return True
