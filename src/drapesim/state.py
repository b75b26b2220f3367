"""The dynamic State of a run and the preallocated work arrays of the time loop."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from drapesim.model import Model
from drapesim.part import Part  # noqa: F401  (the stages' parts subclass it from here)


@dataclass
class State:
    """Everything that changes with each step. Arrays are allocated once here."""

    node_x: np.ndarray
    """Current positions [m], shape [n, 3]."""
    node_v: np.ndarray
    """Half-step velocities v(t − dt/2) [m/s], shape [n, 3]."""
    node_force: np.ndarray
    """Internal (resisting) nodal forces at t [N], shape [n, 3]."""
    node_ext_force: np.ndarray
    """External nodal forces at t (contact, loads) [N], shape [n, 3]."""
    node_ext_work: np.ndarray
    """Work of the external forces on each free node so far [J], shape [n]."""
    corner_force: np.ndarray
    """Per-element corner forces [N], shape [m, 4, 3]."""
    elem_gamma_max: np.ndarray
    """Stitch history: largest positive shear reached [rad], shape [m]."""
    elem_dissipation: np.ndarray
    """Energy dissipated by stitch damage so far [J], shape [m]."""
    elem_viscous_work: np.ndarray
    """Energy dissipated by the yarn bulk viscosity so far [J], shape [m]."""
    elem_flag: np.ndarray
    """Diagnostic flags (kernels.membrane.FLAG_*), shape [m], int64."""
    time_s: float = 0.0
    step: int = 0
    external_work_J: float = 0.0
    scratch_v: np.ndarray = field(default=None)
    """Copy of the velocities before an output step [m/s], shape [n, 3]."""
    scratch_x: np.ndarray = field(default=None)
    """Copy of the positions at an output step's start [m], shape [n, 3]."""
    mass_matrix: object = None
    """With selective mass scaling: the coupled mass matrix (massmatrix.CoupledMass),
    also the State part "mass"; None with lumped masses."""
    parts: dict[str, Part] = field(default_factory=dict)
    """The stages' state by name (Stage.initial_state): contact history, tool poses and
    velocities, the force-controlled platen's account."""

    @classmethod
    def initial(cls, model: Model) -> State:
        n, m = model.node_count, model.element_count
        return cls(node_x=model.node_X.copy(), node_v=np.zeros((n, 3)),
                   node_force=np.zeros((n, 3)), node_ext_force=np.zeros((n, 3)),
                   node_ext_work=np.zeros(n),
                   corner_force=np.zeros((m, 4, 3)), elem_gamma_max=np.zeros(m),
                   elem_dissipation=np.zeros(m), elem_viscous_work=np.zeros(m),
                   elem_flag=np.zeros(m, dtype=np.int64),
                   scratch_v=np.zeros((n, 3)), scratch_x=model.node_X.copy(),
                   mass_matrix=(model.selective_mass.workspace(model)
                                if model.selective_mass is not None else None))

    def __post_init__(self):
        if self.mass_matrix is not None:  # checkpointed with the stages' parts
            self.parts["mass"] = self.mass_matrix


@dataclass
class ElementFields:
    """Output fields per element (spec §6), filled at output steps only."""

    shear_rad: np.ndarray
    strain: np.ndarray
    damage: np.ndarray
    directions: np.ndarray
    stored_J: np.ndarray
    hourglass_J: np.ndarray
    tension_J: np.ndarray
    """The part of stored_J held by stretched yarns [m] (J)."""

    @classmethod
    def allocate(cls, m: int) -> ElementFields:
        return cls(np.zeros(m), np.zeros((m, 2)), np.zeros(m), np.zeros((m, 2, 3)),
                   np.zeros(m), np.zeros(m), np.zeros(m))
