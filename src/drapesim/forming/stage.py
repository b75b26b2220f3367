"""The forming stage: the tools' and the plies' contact and the force-controlled blank
holder, between the internal forces and the update (a solver Stage).

The stage holds what is fixed (the contacts' data and penalties) and the
work arrays of a step; what changes lives in the State's parts (``initial_state``): one
ToolContactState per tool (its pose along its direction and its contact history), one
PlyPlyState per ply–ply pass, and ``press`` (PressState: the blank holder's account). The
tools move as the Control (drapesim.control.ToolControl) says: the punch along its
prescribed travel, the blank holder under its force schedule, with its mass.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from drapesim.contact.tool import ToolContact
from drapesim.kernels.contact import areal_density_forces, element_area_ratios, node_area_ratios
from drapesim.kernels.integrate import flange_damping_forces, flange_damping_loss
from drapesim.state import Part

TOOLS = ("punch", "lower", "upper")
"""The State's part names of the three tools' contacts (the die is the lower platen,
the blank holder the upper one)."""


@dataclass
class PressState(Part):
    """The force-controlled blank holder's account and the flange damping's loss."""

    bhf_work_J: float = 0.0
    """Work of the blank-holder force on the platen so far [J]."""
    reaction_N: float = 0.0
    """The fabric's push on the platen along its direction at the last step [N]."""
    flange_damping_loss_J: float = 0.0
    """Energy the flange damping has dissipated so far [J]."""
    mass_coupling_J: float = 0.0
    """With selective mass scaling: the kinetic energy the implicit contact corrections
    booked with lumped masses and the coupled masses did not give, ½·Jᵀ(D⁻¹ − M⁻¹)·J
    summed over the corrections [J] (their impulses J are applied through M)."""

    SCALARS = ("bhf_work_J", "reaction_N", "flange_damping_loss_J", "mass_coupling_J")
    OPTIONAL = ("flange_damping_loss_J", "mass_coupling_J")
    """Absent from checkpoints written before it existed (then 0)."""


def plyply_name(k: int) -> str:
    return f"plyply{k}"


@dataclass
class FormingStage:
    """Tools, contact and the force-controlled blank holder (a solver Stage)."""

    punch: ToolContact
    lower: ToolContact
    upper: ToolContact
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
    areal_density: bool = False
    """The compaction follows the areal density (config tools.compaction_areal_density):
    node J computed at every step, shared with the tools, and the in-plane forces of
    the energy's J-dependence applied (switched on by use_areal_density)."""

    def __post_init__(self):
        self._pairs = [(plyply_name(k), pair) for k, pair in enumerate(self.ply_pairs)]
        """(part name, PlyPlyContact) of each ply–ply pass."""
        self._damping_force = np.zeros((self.punch.node_count, 3))
        """Flange damping force per node [n, 3] (N) of the current step."""
        self._v_before = np.zeros((self.punch.node_count, 3))
        """With selective mass scaling: the velocities before a sweep of the contacts'
        corrections [n, 3] (m/s), to apply its impulses through the coupled masses."""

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

    # -- State --------------------------------------------------------------------------
    def initial_state(self, model) -> dict[str, Part]:
        """The stage's parts of the State before the first step (the tools where they
        were built, no contact)."""
        parts = {name: contact.initial_state() for name, contact in self.tool_contacts()}
        for name, pair in self._pairs:
            parts[name] = pair.initial_state()
        parts["press"] = PressState()
        return parts

    def plyply_contacts(self):
        """(part name, PlyPlyContact) of each ply–ply pass."""
        return self._pairs

    def tool_contacts(self):
        """(part name, ToolContact) of the three tools."""
        return zip(TOOLS, (self.punch, self.lower, self.upper), strict=True)

    @staticmethod
    def punch_force_N(state) -> float:
        """Force of the punch on the fabric along the stroke [N] at the last step."""
        return -float(np.sum(state.parts["punch"].force_along))

    @staticmethod
    def platen_travel_m(state) -> float:
        """The blank holder's travel from its start along its direction [m] (+ up)."""
        return state.parts["upper"].offset_m

    def friction_dissipation_J(self, state) -> float:
        p = state.parts
        return (p["punch"].friction_J() + p["lower"].friction_J() + p["upper"].friction_J()
                + sum(p[name].friction_J() for name, _ in self._pairs))

    # -- the step -----------------------------------------------------------------------
    def apply_forces(self, model, state, control, dt: float) -> None:
        self.apply_tools(model, state, control, dt)
        self.apply_plyply(model, state, dt)
        state.parts["press"].reaction_N = -float(np.sum(state.parts["upper"].force_along))
        damping = control.flange_damping
        if damping.rate_per_s > 0.0:
            flange_damping_forces(model.node_mass, model.node_free, state.node_x,
                                  state.node_v, damping.rate_per_s, damping.from_radius_m,
                                  self._damping_force, state.node_ext_force)

    def apply_tools(self, model, state, control, dt: float) -> None:
        """The three tools' contact forces (with the areal density's in-plane forces);
        the punch first put where its prescribed travel has it at the step's time."""
        t = state.time_s
        parts = state.parts
        punch = parts["punch"]
        punch.offset_m = -control.punch.motion.offset_m(t)
        punch.velocity_m_per_s = -control.punch.motion.velocity_m_per_s(t)
        if self.areal_density:
            element_area_ratios(state.node_x, model.elem_nodes, model.elem_dNdG,
                                self._elem_ratio, self._elem_ratio_gradient)
            node_area_ratios(self._elem_ratio, model.elem_area0, model.node_corner_ptr,
                             model.node_corner_index, self.punch.node_area_ratio)
        args = (self.contact_offset_m, self.alpha, self.damping, self.stick_alpha)
        for name, contact in self.tool_contacts():
            contact.apply(model, state, parts[name], dt, *args)
        if self.areal_density:
            np.add(self.punch.energy_slope, self.lower.energy_slope, out=self._slope)
            self._slope += self.upper.energy_slope
            areal_density_forces(self._slope, model.elem_nodes, model.elem_area0,
                                 model.elem_dNdG, self._elem_ratio_gradient,
                                 self._node_area_weight, model.node_corner_ptr,
                                 model.node_corner_index, self._corner_scratch,
                                 state.node_ext_force)

    def apply_plyply(self, model, state, dt: float) -> None:
        """Contact between neighbouring plies (both ways)."""
        alpha = self.alpha if self.plyply_alpha is None else self.plyply_alpha
        for name, pair in self._pairs:
            pair.apply(model, state, state.parts[name], dt, 2.0 * self.contact_offset_m,
                       alpha, self.damping, self.stick_alpha)

    def after_advance(self, model, state, control, dt: float) -> None:
        """The implicit contact corrections, then the blank holder moved under its
        force and the fabric's reaction to the end of the step."""
        parts = state.parts
        upper_corrected = False
        coupled = state.mass_matrix
        press = parts["press"]
        for sweep in range(self.implicit_sweeps):
            if coupled is not None:
                np.copyto(self._v_before, state.node_v)
            # one contact after the other (Gauss–Seidel): each corrects what is left
            for name, pair in self._pairs:
                pair.correct(model, state, parts[name], dt, sweep)
            self.punch.correct(model, state, parts["punch"], dt, sweep)
            self.lower.correct(model, state, parts["lower"], dt, sweep)
            upper_corrected = self.upper.correct(model, state, parts["upper"], dt, sweep)
            if coupled is not None and upper_corrected:
                # the sweep's impulses, found with the lumped masses, applied through M
                press.mass_coupling_J += coupled.respread(
                    model.node_free, self._v_before, state.node_v, state.node_x, dt)
        platen = parts["upper"]
        if upper_corrected:  # the platen's reaction after the last sweep
            press.reaction_N = -float(np.sum(platen.force_along))
        t_n = state.time_s - dt
        f_bh = control.blank_holder_force_N(t_n)
        mass = control.blank_holder.mass_kg
        v_new = platen.velocity_m_per_s + dt * (press.reaction_N - f_bh) / mass
        press.bhf_work_J += -f_bh * 0.5 * (platen.velocity_m_per_s + v_new) * dt
        platen.velocity_m_per_s = v_new
        platen.offset_m += dt * v_new
        damping = control.flange_damping
        if damping.rate_per_s > 0.0:
            press.flange_damping_loss_J += flange_damping_loss(
                model.node_mass, model.node_free, self._damping_force, state.node_v,
                damping.rate_per_s, dt)

    def energy_terms(self, model, state, control, dt: float) -> tuple[float, float]:
        p = state.parts
        press, platen = p["press"], p["upper"]
        work = float(np.sum(p["punch"].tool_work)) + press.bhf_work_J
        held = (p["punch"].held_J() + p["lower"].held_J() + p["upper"].held_J()
                + sum(p[name].held_J() for name, _ in self._pairs)
                + 0.5 * control.blank_holder.mass_kg * platen.velocity_m_per_s**2
                + press.flange_damping_loss_J + press.mass_coupling_J)
        return work, held


LEGACY_PRESS_SCALARS = {"platen_z_m": ("upper", "offset_m"),
                        "platen_v_m_per_s": ("upper", "velocity_m_per_s"),
                        "bhf_work_J": ("press", "bhf_work_J"),
                        "_reaction_N": ("press", "reaction_N"),
                        "flange_damping_loss_J": ("press", "flange_damping_loss_J")}
"""Where the stage's own numbers of checkpoints written before the State held them
(meta "stage") belong now: (part, name)."""


def legacy_parts(arrays: dict[str, np.ndarray], stage_scalars: dict
                 ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
    """A checkpoint of the layout before the State held the stage's parts (arrays
    "stage.<contact>.<name>", numbers in meta "stage") in today's layout (arrays
    "state.<part>.<name>", numbers by part)."""
    parts: dict[str, dict] = {}
    for key, value in stage_scalars.items():
        if key in LEGACY_PRESS_SCALARS:
            part, name = LEGACY_PRESS_SCALARS[key]
        else:  # "plyply<k>.steps_since", "plyply<k>.since_geometry"
            part, name = key.split(".", 1)
        parts.setdefault(part, {})[name] = value
    renamed = {f"state.{k[len('stage.'):]}": v for k, v in arrays.items()
               if k.startswith("stage.")}
    return {**{k: v for k, v in arrays.items() if not k.startswith("stage.")}, **renamed}, parts
