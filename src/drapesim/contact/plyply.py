"""Contact between neighbouring plies, one direction of the two-pass pair: the slave
ply's nodes against the master ply's element surface (kernels.plyply), with its
pairing, geometry updates, ordered reaction scatter and implicit normal correction."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drapesim.contact.tool import _ContactEnergies, penalty_time_step_s
from drapesim.kernels.plyply import (
    MAX_ACTIVE,
    PATCH_WIDTH,
    apply_impulses,
    build_hash,
    build_reaction_lists,
    element_neighbours,
    master_patches,
    pair_slaves,
    plyply_contact,
    plyply_contact_frozen,
    plyply_implicit_impulses,
    scatter_plyply_lists,
)


@dataclass
class PlyPlyContact(_ContactEnergies):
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

    def __post_init__(self):
        ns = self.slave_nodes.shape[0]
        me = self.master_elem_nodes.shape[0]
        self.pair = np.full(ns, -1, dtype=np.int64)
        self.friction_force = np.zeros((ns, 3))
        self.normal_force = np.zeros(ns)
        self.slave_force = np.zeros((ns, 3))
        self.contact_elems = np.full((ns, MAX_ACTIVE), -1, dtype=np.int64)
        self.contact_force = np.zeros((ns, MAX_ACTIVE, 3))
        self.contact_weights = np.zeros((ns, MAX_ACTIVE, 4))
        self.contact_normal = np.zeros((ns, MAX_ACTIVE, 3))
        if self.geometry_every < 1:
            raise ValueError("geometry_every must be at least 1")
        self._since_geometry = self.geometry_every
        self.master_node_lo = int(self.master_elem_nodes.min())
        self.master_node_hi = int(self.master_elem_nodes.max()) + 1
        self.friction_loss = np.zeros(ns)
        self.damping_loss = np.zeros(ns)
        self.penalty_energy = np.zeros(ns)
        self.patch = np.zeros((me, PATCH_WIDTH))
        table = 1
        while table < 2 * me:
            table *= 2
        self.cell_start = np.zeros(table + 1, dtype=np.int64)
        self.cell_items = np.zeros(me, dtype=np.int64)
        self.scratch = np.zeros(table, dtype=np.int64)
        self.cell_size = 1.5 * self.element_size_m
        self._steps_since = self.search_interval
        self.neighbours = element_neighbours(self.master_elem_nodes)
        self.slot_impulse = np.zeros((ns, MAX_ACTIVE, 3))
        self.slot_lambda = np.zeros((ns, MAX_ACTIVE))
        self.slave_impulse = np.zeros((ns, 3))
        self.node_impulse = np.zeros((self.node_count, 3))
        self._implicit = False
        self._lists_valid = False
        self._node_start = np.zeros(self.master_node_hi - self.master_node_lo + 1,
                                    dtype=np.int64)
        self._entry_slot = np.zeros(ns * MAX_ACTIVE * 4, dtype=np.int64)
        self._entry_weight = np.zeros(ns * MAX_ACTIVE * 4)
        self._alpha = 0.0
        self._offset = 0.0
        self._penalty_dt = 0.0

    STATE = ("pair", "friction_force", "normal_force", "slave_force", "friction_loss",
             "damping_loss", "penalty_energy", "contact_elems", "contact_weights",
             "contact_normal")
    """Arrays that carry over from step to step or are read after it (the contact points
    between two geometry updates); contact_force is rewritten by every step before it is
    read, the spatial hash by every pairing, the patches by every geometry update."""
    OPTIONAL_STATE = ("contact_elems", "contact_weights", "contact_normal")
    """Absent from checkpoints written before the geometry updates existed (those runs
    updated it every step: the next step then updates it)."""

    def _pair(self, node_x: np.ndarray) -> None:
        build_hash(self.patch, self.cell_size, self.cell_start, self.cell_items,
                   self.scratch)
        pair_slaves(self.slave_nodes, node_x, self.master_elem_nodes, self.patch,
                    self.cell_size, self.cell_size, self.cell_start, self.cell_items,
                    self.side, self.contact_distance_m, self.pair)
        # a slave that changes element keeps its stick force (same surface)
        self.friction_force[self.pair < 0] = 0.0
        self._steps_since = 0

    def apply(self, solver, offset: float, alpha: float, damping: float,
              stick_alpha: float | None = None) -> None:
        s, m = solver.state, solver.model
        stick = alpha if stick_alpha is None else stick_alpha
        penalty_dt = self._penalty_dt = penalty_time_step_s(solver)
        self._implicit = penalty_dt < solver.dt
        self._alpha = alpha
        self._offset = offset
        if self._implicit:
            # the explicit damper keeps the damping coefficient of a penalty taken at
            # the run's step (c ∝ √k): on the stiff one it would exceed its own
            # stability limit (c·Δt/m < 2) where four slots and two passes meet
            damping = damping * penalty_dt / solver.dt
        if self._since_geometry >= self.geometry_every:
            master_patches(s.node_x, self.master_elem_nodes, self.patch)
            if self._steps_since >= self.search_interval:
                self._pair(s.node_x)
            plyply_contact(self.slave_nodes, self.pair, self.master_elem_nodes,
                           self.neighbours, self.patch, s.node_x, s.node_v, m.node_mass,
                           self.side, offset, self.geometry_margin_m, alpha, stick, damping,
                           self.friction, solver.dt, penalty_dt, self.friction_force,
                           self.normal_force,
                           self.slave_force, self.contact_elems, self.contact_force,
                           self.contact_weights, self.contact_normal, self.friction_loss,
                           self.damping_loss, self.penalty_energy)
            self._since_geometry = 0
            self._lists_valid = False  # the slots changed
        else:
            plyply_contact_frozen(self.slave_nodes, self.master_elem_nodes, s.node_x,
                                  s.node_v, m.node_mass, offset, alpha, stick, damping,
                                  self.friction, solver.dt, penalty_dt, self.friction_force,
                                  self.normal_force, self.slave_force, self.contact_elems,
                                  self.contact_force, self.contact_weights,
                                  self.contact_normal, self.friction_loss,
                                  self.damping_loss, self.penalty_energy)
        self._since_geometry += 1
        self._steps_since += 1
        self._scatter(self.slave_force, self.contact_force, s.node_ext_force)

    def _scatter(self, slave_force, slot_force, node_out) -> None:
        """Slave forces (or impulses) [s, 3] and the master reactions of their slots
        [s, MAX_ACTIVE, 3] added to node_out [n, 3] (kernels.plyply.scatter_plyply_lists,
        with the lists rebuilt after the slots changed)."""
        if not self._lists_valid:
            build_reaction_lists(self.master_elem_nodes, self.master_node_lo,
                                 self.master_node_hi, self.contact_elems,
                                 self.contact_weights, self._node_start, self._entry_slot,
                                 self._entry_weight)
            self._lists_valid = True
        scatter_plyply_lists(self.slave_nodes, self.master_node_lo, self._node_start,
                             self._entry_slot, self._entry_weight, slave_force, slot_force,
                             node_out)

    def correct(self, solver, sweep: int = 0) -> None:
        """After the update: the normal penalty made implicit where it is stiffer than
        the step allows explicitly (kernels.plyply.plyply_implicit_impulses); nothing in
        the plain explicit scheme. ``sweep`` 0 starts the step's correction, later
        sweeps refine it."""
        if not self._implicit:
            return
        s, m = solver.state, solver.model
        if sweep == 0:
            self.slot_lambda[:] = 0.0
        plyply_implicit_impulses(self.slave_nodes, self.master_elem_nodes, s.node_x,
                                 s.node_v, m.node_mass, self._offset, self._alpha, solver.dt,
                                 self._penalty_dt, self.contact_elems,
                                 self.contact_force, self.contact_weights,
                                 self.contact_normal, self.slot_lambda, self.slave_impulse,
                                 self.slot_impulse)
        self._scatter(self.slave_impulse, self.slot_impulse, self.node_impulse)
        apply_impulses(self.node_impulse, m.node_mass, m.node_free, solver.dt, s.node_x,
                       s.node_v)
