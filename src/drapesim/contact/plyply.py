"""Contact between neighbouring plies, one direction of the two-pass pair: the slave
ply's nodes against the master ply's element surface (kernels.plyply), with its
pairing, geometry updates, ordered reaction scatter and implicit normal correction. The
contact's history (pairs, contact points, stick forces, energy sums) is State
(PlyPlyState)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drapesim.contact.tool import _ContactEnergies, penalty_time_step_s
from drapesim.kernels.plyply import (
    MAX_ACTIVE,
    PATCH_WIDTH,
    apply_plyply_impulses,
    build_hash,
    build_reaction_lists,
    element_neighbours,
    master_patches,
    pair_slaves,
    plyply_contact,
    plyply_contact_frozen,
    plyply_implicit_impulses,
    scatter_plyply_lists,
    slot_inverse_masses,
)


@dataclass
class PlyPlyState(_ContactEnergies):
    """The history of one ply–ply contact, per slave node [s]: what carries from step
    to step or is read after it (the contact points between two geometry updates)."""

    pair: np.ndarray
    """The master element each slave was last paired with (−1: none), int64."""
    friction_force: np.ndarray
    normal_force: np.ndarray
    slave_force: np.ndarray
    friction_loss: np.ndarray
    damping_loss: np.ndarray
    penalty_energy: np.ndarray
    contact_elems: np.ndarray
    """The master elements in contact with each slave [s, MAX_ACTIVE] (−1: free slot)."""
    contact_weights: np.ndarray
    contact_normal: np.ndarray
    steps_since: int = 0
    """Steps since the last global pairing."""
    since_geometry: int = 0
    """Steps since the last closest-point update."""
    lists_valid: bool = False
    """Whether the reaction lists (below) are those of the current slots: derived from
    contact_elems and contact_weights, so not checkpointed."""
    node_start: np.ndarray = None
    entry_slot: np.ndarray = None
    entry_weight: np.ndarray = None

    ARRAYS = ("pair", "friction_force", "normal_force", "slave_force", "friction_loss",
              "damping_loss", "penalty_energy", "contact_elems", "contact_weights",
              "contact_normal")
    """contact_force is rewritten by every step before it is read, the spatial hash by
    every pairing, the patches by every geometry update: work arrays of the contact."""
    SCALARS = ("steps_since", "since_geometry")
    OPTIONAL = ("contact_elems", "contact_weights", "contact_normal", "since_geometry")
    """Absent from checkpoints written before the geometry updates existed (those runs
    updated it every step: the next step then updates it)."""

    def after_restore(self) -> None:
        self.lists_valid = False  # the slots came from the checkpoint


@dataclass
class PlyPlyContact:
    """Contact of one ply's nodes (slaves) with the other ply's surface (master). Each
    pair of neighbouring plies gets two, one each way (two-pass contact), so that
    neither ply's nodes can poke through the other's surface between its nodes.

    Holds the fixed data (nodes, elements, neighbour table) and the work arrays of a
    step; its history is a PlyPlyState (initial_state)."""

    slave_nodes: np.ndarray
    master_elem_nodes: np.ndarray
    friction: float
    element_size_m: float
    node_count: int
    side: float = 1.0
    """+1: slaves lie on the side the master's normal points to (the ply above)."""
    contact_distance_m: float = 0.0
    """Distance of the two mid-surfaces in contact (the ply thickness) [m]."""
    search_interval: int = 500
    """Steps between global pairings; in between, nodes walk to neighbouring elements."""
    geometry_every: int = 1
    """Steps between closest-point updates; in between, the contact points found last
    (element, weights, normal) carry the forces (kernels.plyply.plyply_contact_frozen)."""
    geometry_margin_m: float = 0.0
    """Elements this much beyond the contact distance keep a slot at an update, so that
    a contact that begins between two updates acts from its first step [m]."""
    implicit: bool = True
    """With a step longer than the plain explicit one: the normal penalty taken at the
    plain step and corrected implicitly after the update (True), or taken at the run's
    own step and left explicit (False: α must then keep it stable at that step)."""

    def __post_init__(self):
        ns = self.slave_nodes.shape[0]
        me = self.master_elem_nodes.shape[0]
        if self.geometry_every < 1:
            raise ValueError("geometry_every must be at least 1")
        self.master_node_lo = int(self.master_elem_nodes.min())
        self.master_node_hi = int(self.master_elem_nodes.max()) + 1
        self.neighbours = element_neighbours(self.master_elem_nodes)
        self.cell_size = 1.5 * self.element_size_m
        # work arrays
        self.contact_force = np.zeros((ns, MAX_ACTIVE, 3))
        self.patch = np.zeros((me, PATCH_WIDTH))
        table = 1
        while table < 2 * me:
            table *= 2
        self.cell_start = np.zeros(table + 1, dtype=np.int64)
        self.cell_items = np.zeros(me, dtype=np.int64)
        self.scratch = np.zeros(table, dtype=np.int64)
        self.slot_impulse = np.zeros((ns, MAX_ACTIVE, 3))
        self.slot_lambda = np.zeros((ns, MAX_ACTIVE))
        self.slot_inverse_mass = np.zeros((ns, MAX_ACTIVE))
        self.slave_impulse = np.zeros((ns, 3))
        self._alpha = 0.0
        self._offset = 0.0

    def initial_state(self) -> PlyPlyState:
        """Before the first step: no pairs, pairing and geometry due at once."""
        ns = self.slave_nodes.shape[0]
        return PlyPlyState(
            pair=np.full(ns, -1, dtype=np.int64), friction_force=np.zeros((ns, 3)),
            normal_force=np.zeros(ns), slave_force=np.zeros((ns, 3)),
            friction_loss=np.zeros(ns), damping_loss=np.zeros(ns),
            penalty_energy=np.zeros(ns),
            contact_elems=np.full((ns, MAX_ACTIVE), -1, dtype=np.int64),
            contact_weights=np.zeros((ns, MAX_ACTIVE, 4)),
            contact_normal=np.zeros((ns, MAX_ACTIVE, 3)),
            steps_since=self.search_interval, since_geometry=self.geometry_every,
            node_start=np.zeros(self.master_node_hi - self.master_node_lo + 1,
                                dtype=np.int64),
            entry_slot=np.zeros(ns * MAX_ACTIVE * 4, dtype=np.int64),
            entry_weight=np.zeros(ns * MAX_ACTIVE * 4))

    def _pair(self, part: PlyPlyState, node_x: np.ndarray) -> None:
        build_hash(self.patch, self.cell_size, self.cell_start, self.cell_items,
                   self.scratch)
        pair_slaves(self.slave_nodes, node_x, self.master_elem_nodes, self.patch,
                    self.cell_size, self.cell_size, self.cell_start, self.cell_items,
                    self.side, self.contact_distance_m, part.pair)
        # a slave that changes element keeps its stick force (same surface)
        part.friction_force[part.pair < 0] = 0.0
        part.steps_since = 0

    def _penalty_dt(self, model, dt: float) -> float:
        """The step the normal penalty is taken at: the plain explicit one of the model
        where the implicit correction makes up for a longer run step, else the run's."""
        return penalty_time_step_s(model, dt) if self.implicit else dt

    def apply(self, model, state, part: PlyPlyState, dt: float, offset: float,
              alpha: float, damping: float, stick_alpha: float | None = None) -> None:
        stick = alpha if stick_alpha is None else stick_alpha
        penalty_dt = self._penalty_dt(model, dt)
        self._alpha = alpha
        self._offset = offset
        if penalty_dt < dt:
            # the explicit damper keeps the damping coefficient of a penalty taken at
            # the run's step (c ∝ √k): on the stiff one it would exceed its own
            # stability limit (c·Δt/m < 2) where four slots and two passes meet
            damping = damping * penalty_dt / dt
        x, v = state.node_x, state.node_v
        if part.since_geometry >= self.geometry_every:
            master_patches(x, self.master_elem_nodes, self.patch)
            if part.steps_since >= self.search_interval:
                self._pair(part, x)
            plyply_contact(self.slave_nodes, part.pair, self.master_elem_nodes,
                           self.neighbours, self.patch, x, v, model.node_mass,
                           self.side, offset, self.geometry_margin_m, alpha, stick, damping,
                           self.friction, dt, penalty_dt, part.friction_force,
                           part.normal_force,
                           part.slave_force, part.contact_elems, self.contact_force,
                           part.contact_weights, part.contact_normal, part.friction_loss,
                           part.damping_loss, part.penalty_energy)
            part.since_geometry = 0
            part.lists_valid = False  # the slots changed
        else:
            plyply_contact_frozen(self.slave_nodes, self.master_elem_nodes, x, v,
                                  model.node_mass, offset, alpha, stick, damping,
                                  self.friction, dt, penalty_dt, part.friction_force,
                                  part.normal_force, part.slave_force, part.contact_elems,
                                  self.contact_force, part.contact_weights,
                                  part.contact_normal, part.friction_loss,
                                  part.damping_loss, part.penalty_energy)
        part.since_geometry += 1
        part.steps_since += 1
        self._scatter(part, model.node_mass, part.slave_force, self.contact_force,
                      state.node_ext_force)

    def _lists(self, part: PlyPlyState, node_mass: np.ndarray) -> None:
        """The reaction lists and the slots' reduced masses of the current slots
        (rebuilt after the slots changed)."""
        if not part.lists_valid:
            build_reaction_lists(self.master_elem_nodes, self.master_node_lo,
                                 self.master_node_hi, part.contact_elems,
                                 part.contact_weights, part.node_start, part.entry_slot,
                                 part.entry_weight)
            if self.implicit:  # (the explicit contact has no correction to weigh)
                slot_inverse_masses(self.slave_nodes, self.master_elem_nodes, node_mass,
                                    part.contact_elems, part.contact_weights,
                                    self.slot_inverse_mass)
            part.lists_valid = True

    def _scatter(self, part: PlyPlyState, node_mass, slave_force, slot_force,
                 node_out) -> None:
        """Slave forces [s, 3] and the master reactions of their slots
        [s, MAX_ACTIVE, 3] added to node_out [n, 3] (kernels.plyply.scatter_plyply_lists)."""
        self._lists(part, node_mass)
        scatter_plyply_lists(self.slave_nodes, self.master_node_lo, part.node_start,
                             part.entry_slot, part.entry_weight, slave_force, slot_force,
                             node_out)

    def correct(self, model, state, part: PlyPlyState, dt: float, sweep: int = 0) -> bool:
        """After the update: the normal penalty made implicit where it is stiffer than
        the step allows explicitly (kernels.plyply.plyply_implicit_impulses); nothing in
        the plain explicit scheme or with ``implicit`` False (the penalty then taken at
        the run's step). ``sweep`` 0 starts the step's correction, later
        sweeps refine it. True if it corrected."""
        penalty_dt = self._penalty_dt(model, dt)
        if not penalty_dt < dt:
            return False
        if sweep == 0:
            self.slot_lambda[:] = 0.0
        plyply_implicit_impulses(self.slave_nodes, self.master_elem_nodes, state.node_x,
                                 state.node_v, model.node_mass, self._offset, self._alpha,
                                 dt, penalty_dt, part.contact_elems,
                                 self.contact_force, part.contact_weights,
                                 part.contact_normal, self.slot_lambda,
                                 self.slot_inverse_mass, self.slave_impulse,
                                 self.slot_impulse)
        self._lists(part, model.node_mass)
        apply_plyply_impulses(self.slave_nodes, self.master_node_lo, part.node_start,
                              part.entry_slot, part.entry_weight, self.slave_impulse,
                              self.slot_impulse, model.node_mass, model.node_free, dt,
                              state.node_x, state.node_v)
        return True
