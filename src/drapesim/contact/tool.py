"""Contact of the fabric with one rigid tool: its per-node state (stick forces, energy
sums), the penalty or compaction forces of kernels.contact.rigid_contact, and, where the
penalty is stiffer than the run's step allows explicitly, the implicit normal
correction after the update. The tool itself is any shape of drapesim.contact.shapes."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from drapesim.kernels.contact import (
    compaction_cap_thicknesses,
    implicit_normal_correction,
    rigid_contact,
)


class _ContactEnergies:
    """Energy sums of a contact's per-node (or per-slave) state arrays [J]."""

    penalty_energy: np.ndarray
    friction_loss: np.ndarray
    damping_loss: np.ndarray
    OPTIONAL_STATE: tuple[str, ...] = ()
    """Arrays of STATE that checkpoints of older versions lack (restored if present)."""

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


def penalty_time_step_s(solver) -> float:
    """The step the contact penalties k = α·m/Δt² are taken at [s]: the plain explicit
    step of the model (Model.reference_time_step_s) when the yarn stiffness scaling
    lengthens the run's step, else the run's step itself."""
    m = solver.model
    if m.yarn_modulus_factor != 1.0 and m.reference_time_step_s > 0.0:
        return min(m.reference_time_step_s, solver.dt)
    return solver.dt


@dataclass
class ToolContact(_ContactEnergies):
    """One rigid tool (drapesim.contact.shapes.Tool) in contact with every node, and its
    per-node contact state."""

    tool: object
    friction: float
    node_count: int
    node_area_m2: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Reference area per node [n] (m²): what a compaction law's pressure acts on."""
    compaction: np.ndarray = field(default_factory=lambda: np.zeros(5))
    """The fabric's compaction law (kernels.contact.COMPACTION_*); zeros: penalty."""
    distance: np.ndarray = field(init=False)
    normal: np.ndarray = field(init=False)
    friction_force: np.ndarray = field(init=False)
    normal_force: np.ndarray = field(init=False)
    force_along: np.ndarray = field(init=False)
    """Force of the tool on each node along the tool's direction [n] (N): for the
    reference case's tools, which move along z, its z-component."""
    tool_work: np.ndarray = field(init=False)
    friction_loss: np.ndarray = field(init=False)
    damping_loss: np.ndarray = field(init=False)
    penalty_energy: np.ndarray = field(init=False)

    def __post_init__(self):
        n = self.node_count
        if self.compaction[0] > 0.0 and self.node_area_m2.shape[0] != n:
            raise ValueError("a compaction law needs the reference area of every node")
        if self.node_area_m2.shape[0] != n:
            self.node_area_m2 = np.zeros(n)  # read only with a compaction law
        self._cap_thickness = np.zeros(n)
        self._cap_dt = None
        self.distance = np.zeros(n)
        self.normal = np.zeros((n, 3))
        self.friction_force = np.zeros((n, 3))
        self.normal_force = np.zeros(n)
        self.force_along = np.zeros(n)
        self.tool_work = np.zeros(n)
        self.friction_loss = np.zeros(n)
        self.damping_loss = np.zeros(n)
        self.penalty_energy = np.zeros(n)
        self.normal_stiffness = np.zeros(n)
        self.push = np.zeros(n)
        self.energy_slope = np.zeros(n)
        # J per node (FormingStage shares its array when the areal density is followed)
        self.node_area_ratio = np.ones(n)
        self._lambda = np.zeros(n)
        self._speed = 0.0
        self._direction = np.asarray(self.tool.direction, dtype=float)
        self._implicit = False

    STATE = ("distance", "normal", "friction_force", "normal_force", "force_along",
             "tool_work", "friction_loss", "damping_loss", "penalty_energy")
    """Arrays that carry over from step to step (stick forces, energy sums) or are read
    after the step (forces): the checkpoint keeps all of them."""
    LEGACY_STATE = {"force_along": "force_z"}
    """Names that checkpoints written before tools moved in any direction used."""

    def apply(self, solver, offset_m: float, speed_m_per_s: float, offset: float,
              alpha: float, damping: float, stick_alpha: float | None = None) -> None:
        """The contact forces at the tool's offset along its direction (m) and its speed
        along it (m/s), added to the solver's external forces."""
        s, m = solver.state, solver.model
        penalty_dt = penalty_time_step_s(solver)
        self._implicit = penalty_dt < solver.dt
        if self.compaction[0] > 0.0 and self._cap_dt != penalty_dt:
            # where the law hands over to the penalty: fixed by α, Δt and the node
            compaction_cap_thicknesses(self.node_area_m2, m.node_mass, alpha, penalty_dt,
                                       self.compaction, self._cap_thickness)
            self._cap_dt = penalty_dt
        self.tool.distance(s.node_x, offset_m, self.distance, self.normal)
        self._speed = speed_m_per_s
        rigid_contact(self.distance, self.normal, s.node_v, m.node_mass, self.node_area_m2,
                      self._cap_thickness, self.node_area_ratio, m.node_free, offset,
                      self.compaction, alpha,
                      alpha if stick_alpha is None else stick_alpha, damping, self.friction,
                      self._direction, speed_m_per_s, solver.dt, penalty_dt,
                      IMPLICIT_DAMPING_RATE if self._implicit else math.inf,
                      self.friction_force, self.normal_force, s.node_ext_force,
                      self.force_along,
                      self.tool_work, self.friction_loss, self.damping_loss,
                      self.penalty_energy, self.normal_stiffness, self.push,
                      self.energy_slope)

    def correct(self, solver, sweep: int = 0) -> bool:
        """After the update: the normal contact made implicit where the penalty is
        stiffer than the step allows explicitly (kernels.contact.implicit_normal_correction);
        nothing in the plain explicit scheme. True if it corrected (force_along changed).
        ``sweep`` 0 starts the step's correction, later sweeps refine it."""
        if not self._implicit:
            return False
        s, m = solver.state, solver.model
        if sweep == 0:
            self._lambda[:] = 0.0
        implicit_normal_correction(self.normal, self.normal_stiffness, self.push, m.node_mass,
                                   m.node_free, self._direction, self._speed, solver.dt,
                                   self._lambda, s.node_x, s.node_v,
                                   self.force_along, self.tool_work, s.node_ext_work,
                                   self.damping_loss)
        return True
