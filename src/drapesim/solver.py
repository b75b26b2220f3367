"""The explicit time loop: step() is a flat list of kernel calls.

Per step (central differences, constant dt):

1. membrane corner forces at x_n (and stitch history) — kernels.membrane
2. gather per node and advance the free nodes — kernels.integrate
3. move the prescribed nodes to their position at t_{n+1}; book their work

Output steps additionally evaluate the element fields and the energy account (spec §4):
external work W (+ initial energy) = kinetic K + stored strain energy U + hourglass H +
damage dissipation D + viscous dissipation V; the balance error is
|W − (K + U + H + D + V)| in % of the larger side.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from drapesim.control import fill_identity
from drapesim.criteria import QualityLimits  # noqa: F401 (re-exported)
from drapesim.errors import InputError
from drapesim.kernels.bending import add_node_forces_to_corners, bending_node_forces
from drapesim.kernels.integrate import advance_affine, gather_and_advance, kinetic_energy
from drapesim.kernels.membrane import (
    FLAG_COLLAPSED,
    element_fields,
    membrane_corner_forces,
    shear_angles,
    shear_gradient_moments,
)
from drapesim.kernels.quality import (
    element_corner_quality,
    fastest_node,
    first_non_finite_node,
)
from drapesim.model import Model
from drapesim.part import copy_into  # noqa: F401 (re-exported: drapesim.solver.copy_into)
from drapesim.state import ElementFields, State


class SimulationUnstable(RuntimeError):
    """The run diverged (non-finite values, energy created from nothing, collapse).

    Carries a diagnostic a user can act on: the step and time, where in the model
    (``where``), the likely ``cause`` and a ``remedy``. ``str()`` is its first line.
    """

    def __init__(self, message: str, step: int, time_s: float, *, where: str = "",
                 cause: str = "", remedy: str = ""):
        super().__init__(f"step {step}, t = {time_s:.6g} s: {message}")
        self.problem = message
        self.step = step
        self.time_s = time_s
        self.where = where
        self.cause = cause
        self.remedy = remedy

    def diagnostic(self) -> dict:
        return {"step": self.step, "time_s": self.time_s, "problem": self.problem,
                "where": self.where, "likely_cause": self.cause, "remedy": self.remedy}


class RunInterrupted(RuntimeError):
    """The run was stopped by a signal (SIGINT, SIGTERM) after writing a checkpoint."""

    def __init__(self, signum: int, step: int, time_s: float, checkpoint=None):
        import signal

        name = signal.Signals(signum).name
        super().__init__(f"{name} at step {step} (t = {time_s:.6g} s)")
        self.signum = signum
        self.signal_name = name
        self.step = step
        self.time_s = time_s
        self.checkpoint = checkpoint


class Stage(Protocol):
    """Extra physics between the internal forces and the update (contact, tools).

    A stage is called with the run's (model, state, control, dt): the fixed Model, the
    State it advances (its own parts in ``state.parts``, made by ``initial_state``), the
    Control that prescribes the inputs, and the step [s]. It keeps no state of its own
    beyond work arrays that a step rewrites before it reads them.
    """

    def initial_state(self, model: Model) -> dict:
        """The stage's parts of the State before the first step (state.Part by name)."""

    def apply_forces(self, model: Model, state: State, control: Control, dt: float) -> None:
        """Add external forces to ``state.node_ext_force`` (zeroed before)."""

    def after_advance(self, model: Model, state: State, control: Control, dt: float) -> None:
        """Move what the stage drives (tools) to the end of the step."""

    def energy_terms(self, model: Model, state: State, control: Control, dt: float
                     ) -> tuple[float, float]:
        """(work put in by the stage's tools so far, energy it holds or dissipated) [J]."""


class Control(Protocol):
    """What the user drives: here a group of nodes moved by a time-dependent affine map."""

    duration_s: float
    prescribed_nodes: np.ndarray
    """Global node indices [p], int64."""
    prescribed_reference: np.ndarray
    """Their reference positions [m], shape [p, 3]."""
    centre: np.ndarray
    """Centre of the affine map [m], shape [3]."""

    def fill_affine(self, time_s: float, out: np.ndarray) -> None:
        """Write A(t) [3, 3] into ``out`` (no allocation)."""

    def describe(self) -> dict:
        """The Control as plain numbers: what a checkpoint keeps, and a resume compares
        with the one it rebuilds (drapesim.control.check_same_control)."""


@dataclass
class EnergySample:
    time_s: float
    external_J: float
    kinetic_J: float
    stored_J: float
    hourglass_J: float
    dissipated_J: float
    viscous_J: float = 0.0
    """Energy dissipated by the bulk viscosity [J] (numerical damping, kept apart)."""
    contact_J: float = 0.0
    """Energy held in penalty springs or dissipated by friction and contact damping [J]."""
    tool_work_J: float = 0.0
    """Work of the tools (contact stages) on the model [J]; part of the input."""
    initial_J: float = 0.0
    """Energy the model held at the start (initial velocities or strains) [J]."""
    scaled_tension_excess_J: float = 0.0
    """With yarn stiffness scaling f < 1: the tensile energy the softened yarns hold
    beyond what the real ones would at the same tension, (1 − f)·(their tensile energy)
    [J]; 0 in the plain scheme."""

    @property
    def input_J(self) -> float:
        """Energy put in: prescribed-node work, tool work and the initial energy."""
        return self.external_J + self.tool_work_J + self.initial_J

    @property
    def internal_J(self) -> float:
        """Internal energy: stored + damage dissipation (hourglass kept apart)."""
        return self.stored_J + self.dissipated_J

    @property
    def judged_internal_J(self) -> float:
        """The internal energy the quality ratios divide by: with yarn stiffness scaling
        the yarns' tensile part as the real yarns would hold it at the same tension
        (f times the scaled one: the same T, T²/(2·E·t)), so that kinetic/internal and
        hourglass/internal mean what they mean in the plain scheme."""
        return self.internal_J - self.scaled_tension_excess_J

    @property
    def balance_error_percent(self) -> float:
        total = (self.kinetic_J + self.internal_J + self.hourglass_J + self.viscous_J
                 + self.contact_J)
        scale = max(abs(self.input_J), total)
        return 0.0 if scale == 0.0 else 100.0 * abs(self.input_J - total) / scale


MEANINGFUL_INTERNAL_FRACTION = 1e-4
"""Energy ratios are judged only where the internal energy has reached this fraction of
its largest value in the run: far below it, kinetic/internal divides by almost nothing
(a 20 mm stroke read 573,019 % at 2 mm of punch travel, with 1e-9 J stored). The
reference case holds 1.4e-4 of its final internal energy at 10 % of the stroke, where
spec §4 starts judging, so its figures are judged as before."""


def ratio_window(energies: list[EnergySample], after: np.ndarray,
                 fraction: float = MEANINGFUL_INTERNAL_FRACTION) -> np.ndarray:
    """Mask of the samples at which energy ratios mean something: selected by ``after``
    (e.g. past the first 10 % of the prescribed motion, spec §4) and from the first
    sample on whose internal energy reaches ``fraction`` of the run's largest."""
    internal = np.array([e.judged_internal_J for e in energies])
    window = np.asarray(after, dtype=bool).copy()
    top = float(internal.max()) if internal.size else 0.0
    reached = internal >= fraction * top if top > 0.0 else np.zeros_like(window)
    first = int(np.argmax(reached)) if reached.any() else internal.size
    window[:first] = False
    return window


def energy_ratio_maxima(energies: list[EnergySample], after: np.ndarray) -> dict:
    """Maxima of kinetic/internal and hourglass/internal (%) over ``ratio_window`` and of
    the balance error (%) over the samples selected by ``after`` (a mask, e.g. past the
    first 10 % of the prescribed motion). A ratio is None (not applicable) when no sample
    qualifies; ``ratios_from_sample`` is the first sample judged and
    ``kinetic_to_internal_max_sample`` the one where kinetic/internal peaks (None
    likewise)."""
    kin = np.array([e.kinetic_J for e in energies])
    internal = np.array([e.judged_internal_J for e in energies])
    hg = np.array([e.hourglass_J for e in energies])
    balance = np.array([e.balance_error_percent for e in energies])
    window = ratio_window(energies, after)
    if window.any():
        k_ratio = kin[window] / internal[window]
        k_max = 100.0 * float(k_ratio.max())
        h_max = 100.0 * float((hg[window] / internal[window]).max())
        first = int(np.argmax(window))
        k_at = int(np.flatnonzero(window)[np.argmax(k_ratio)])
    else:
        k_max = h_max = first = k_at = None
    after = np.asarray(after, dtype=bool)
    return {"kinetic_to_internal_max_percent": k_max,
            "hourglass_to_internal_max_percent": h_max,
            "balance_error_percent": float(balance[after].max()) if after.any() else None,
            "ratios_from_sample": first, "kinetic_to_internal_max_sample": k_at}


def progress_figures(energies: list[EnergySample], after: np.ndarray,
                     limits: QualityLimits) -> dict:
    """The energy account of a run in progress, for its checkpoints (``drapesim
    status``): the last sample's internal energy [J], kinetic/internal, hourglass/internal
    and balance error [%] (the ratios None while ``ratio_window`` does not judge that
    sample yet), their maxima so far (energy_ratio_maxima over the samples so far; the
    ratios' from sample ``ratios_from_sample`` on) and the sentence of a balance error
    that already breaks its criterion.

    The ratios' maxima so far can exceed what the finished run reports: its window
    starts where the internal energy reaches a fraction of the run's largest, which
    grows, so it can start later than the window so far. So only the balance error,
    judged on the samples ``after`` selects alone, is warned about here. ``after``: the
    mask energy_ratio_maxima takes. Empty for no sample."""
    if not energies:
        return {}
    last = energies[-1]
    judged = bool(ratio_window(energies, after)[-1])
    maxima = energy_ratio_maxima(energies, after)
    balance = {"balance_error_percent": maxima["balance_error_percent"]}
    return {
        "internal_J": last.internal_J,
        "kinetic_to_internal_percent": (100.0 * last.kinetic_J / last.judged_internal_J
                                        if judged else None),
        "hourglass_to_internal_percent": (100.0 * last.hourglass_J / last.judged_internal_J
                                          if judged else None),
        "balance_error_percent": last.balance_error_percent,
        "kinetic_to_internal_max_percent": maxima["kinetic_to_internal_max_percent"],
        "hourglass_to_internal_max_percent": maxima["hourglass_to_internal_max_percent"],
        "balance_error_max_percent": maxima["balance_error_percent"],
        "ratios_from_sample": maxima["ratios_from_sample"],
        "warnings": limits.warnings(balance)}


@dataclass
class RunStats:
    steps: int = 0
    wall_s: float = 0.0
    loop_wall_s: float = 0.0
    """Time spent in the time loop [s], over all sessions of a resumed run."""
    energies: list[EnergySample] = field(default_factory=list)

    def ns_per_element_cycle(self, element_count: int) -> float:
        return 1e9 * self.loop_wall_s / max(1, self.steps * element_count)


ENERGY_FIELDS = tuple(f.name for f in dataclasses.fields(EnergySample))
"""Column order of an energy history stored as an array (checkpoints)."""


def energies_to_array(energies: list[EnergySample]) -> np.ndarray:
    """Energy samples as an array [k, len(ENERGY_FIELDS)] (exact float64 round trip)."""
    return np.array([[getattr(e, n) for n in ENERGY_FIELDS] for e in energies],
                    dtype=np.float64).reshape(len(energies), len(ENERGY_FIELDS))


def energies_from_array(table: np.ndarray) -> list[EnergySample]:
    """The inverse of energies_to_array. A table with fewer columns (a checkpoint written
    before the last fields existed) fills the first ones; the rest keep their defaults."""
    names = ENERGY_FIELDS[:table.shape[1]]
    return [EnergySample(**{n: float(v) for n, v in zip(names, row, strict=True)})
            for row in table]


@dataclass
class Diagnostics:
    """Limits of the health checks made at every output step (beyond non-finite values,
    energy created from nothing and collapsed or folded elements, which always stop a
    run)."""

    speed_limit_m_per_s: float | None = None
    """A free node faster than this is taken as runaway kinetic energy."""
    balance_limit_percent: float | None = None
    """Energy-balance error that stops the run, checked once the larger side of the
    balance exceeds ``balance_floor_J``."""
    balance_floor_J: float = 1e-4
    describe_node: Callable[[int], str] | None = None
    """Words for a node (its ply, reference position); default: index and position."""
    describe_element: Callable[[int], str] | None = None
    remedy_beyond_step: str = "lower numerics.time_step_safety to 0.9 or less"
    """What to do when the step exceeds the stability estimate (in the words of the
    scenario's own inputs: these are a forming configuration's)."""
    remedy_within_step: str = ("lower numerics.time_step_safety (e.g. to 0.5), slow the "
                               "process down (process.punch_time_ms) or refine the mesh "
                               "where it fails")
    """What to do after a blow-up within the stability estimate."""
    remedy_long_step: str = ("with a step longer than the plain explicit one, a "
                             "smaller numerics.plyply_contact_penalty (the explicit "
                             "ply–ply contact), more numerics.implicit_contact_sweeps "
                             "(e.g. 3), a smaller numerics.selective_mass_step_factor "
                             "or a larger numerics.yarn_modulus_factor")
    """Added to remedy_within_step where yarn stiffness scaling or selective mass scaling
    lengthens the step (Model.long_step)."""


class ExplicitSolver:
    """Run a Model under a Control; call ``on_output(solver, fields)`` at output steps.

    Long runs: ``checkpointer(solver, reason)`` (which writes everything a resume needs
    and returns its path) is called after the output steps in ``checkpoint_steps``,
    after an output step once ``checkpoint_every_s`` of wall time have passed since the
    last one, and when ``stop_signal`` is set (by a signal handler) — then the run
    raises RunInterrupted. The run resumes from ``state.step`` (restored state).
    """

    def __init__(self, model: Model, control: Control, *, output_every: int = 100,
                 on_output: Callable[[ExplicitSolver, ElementFields], None] | None = None,
                 time_step_s: float | None = None, energy_growth_limit: float = 1.5,
                 energy_floor_J: float | None = None, stages: list[Stage] | None = None,
                 diagnostics: Diagnostics | None = None):
        self.model = model
        self.control = control
        self.stages = list(stages or [])
        self.state = State.initial(model)
        for stage in self.stages:
            parts = stage.initial_state(model)
            if set(parts) & set(self.state.parts):
                raise ValueError(f"stages name the same State parts: {sorted(parts)}")
            self.state.parts.update(parts)
        self.fields = ElementFields.allocate(model.element_count)
        self.dt = float(time_step_s if time_step_s is not None else model.time_step_s)
        if not self.dt > 0:
            raise InputError("time step must be positive")
        self.output_every = max(1, int(output_every))
        self.extra_output_steps: set[int] = set()
        """Step indices that must be output steps as well (frames)."""
        self.on_output = on_output
        self.stats = RunStats()
        self.energy_growth_limit = energy_growth_limit
        self._energy_floor = energy_floor_J
        self.diagnostics = diagnostics or Diagnostics()
        self.checkpointer: Callable[[ExplicitSolver, str], object] | None = None
        self.checkpoint_steps: set[int] = set()
        self.checkpoint_every_s: float | None = None
        self.stop_signal: int | None = None
        """Set (to the signal number) by a signal handler: checkpoint and stop."""
        self.last_good_step = -1
        """Start step of the last output step that passed the health checks."""
        self.last_good_time_s = 0.0
        self.last_good_x = model.node_X.copy()
        """Positions [m] [n, 3] at that step's start."""
        self.last_good_fields = ElementFields.allocate(model.element_count)
        self._quality = np.zeros(model.element_count)
        self._affine = np.eye(3)
        self._initial_J = 0.0
        self._laws = model.law_slices()
        """(first element, end, law_args) per run of plies of one material."""
        m_count = model.element_count
        self._gradient_gamma = np.zeros(m_count)
        self._gradient_moment = np.zeros(m_count)
        """Shear-gradient moments [J/m²] (all zero without a gradient stiffness)."""
        self._gradient_energy = np.zeros(m_count)
        terms = model.bending.stencil.shape[0] if model.has_bending else 0
        self._bending_force = np.zeros((model.node_count if terms else 0, 3))
        """The bending terms' forces summed per node [N] (kernels.bending; rows of nodes
        without a term stay 0)."""
        self._bending_energy = np.zeros(terms)
        """Each bending term's energy [J] at the last internal-force evaluation."""
        self._element_rows()
        self._nodes = np.ascontiguousarray(control.prescribed_nodes, dtype=np.int64)
        self._ref = np.ascontiguousarray(control.prescribed_reference, dtype=np.float64)
        self._centre = np.ascontiguousarray(control.centre, dtype=np.float64)

    @property
    def step_count(self) -> int:
        return int(np.ceil(self.control.duration_s / self.dt - 1e-9))

    # -- stages -------------------------------------------------------------------------
    def internal_forces(self) -> None:
        s, m = self.state, self.model
        if s.mass_matrix is not None:  # rebuilt every few steps (massmatrix)
            s.mass_matrix.prepare(s.step, s.node_x)
        if m.has_shear_gradient:
            self.shear_gradient()
        for rows, law, corner_force in self._membrane_calls:
            membrane_corner_forces(s.node_x, s.node_v, *rows, self.dt,
                                   m.hourglass_out_of_plane, *law, corner_force)
        if m.has_bending:
            b = m.bending
            bending_node_forces(s.node_x, b.stencil, b.coefficient, b.stiffness,
                                b.colour_ptr, b.nodes, self._bending_force,
                                self._bending_energy)
            add_node_forces_to_corners(self._bending_force, b.nodes, m.node_corner_ptr,
                                       m.node_corner_index, s.corner_force)

    @property
    def bending_energy_J(self) -> float:
        """The yarn lines' bending energy [J] at the last internal-force evaluation."""
        return float(np.sum(self._bending_energy))

    def shear_gradient(self) -> None:
        """The shear-gradient moments and energies at the current positions (they couple
        neighbouring elements, so every γ is needed before any element's forces)."""
        s, m = self.state, self.model
        shear_angles(s.node_x, m.elem_nodes, m.elem_dNdG, self._gradient_gamma)
        shear_gradient_moments(self._gradient_gamma, m.elem_area0, m.elem_neighbour,
                               m.elem_neighbour_weight, self._gradient_moment,
                               self._gradient_energy)

    def _element_rows(self) -> None:
        """Per run of plies of one material, the rows of the element arrays that the
        membrane and field kernels take, with that material's law_args: the whole arrays
        where every ply has the same material (one call), else views of each run's rows.
        The State's and the fields' arrays are never replaced (a restore copies into
        them), so the views stay theirs."""
        m, s, f = self.model, self.state, self.fields
        whole = len(self._laws) == 1
        self._membrane_calls, self._field_calls = [], []
        for e0, e1, law in self._laws:
            def rows(*arrays, e0=e0, e1=e1):
                return arrays if whole else tuple(a[e0:e1] for a in arrays)

            self._membrane_calls.append((rows(
                m.elem_nodes, m.elem_area0, m.elem_dNdG, m.elem_hg_vector,
                m.elem_hg_stiffness, m.elem_viscosity, m.elem_yarn_weight,
                m.elem_shear_weight, self._gradient_moment, s.elem_gamma_max,
                s.elem_dissipation,
                s.elem_viscous_work, s.elem_flag), law, *rows(s.corner_force)))
            self._field_calls.append((rows(
                m.elem_nodes, m.elem_area0, m.elem_dNdG, m.elem_hg_vector,
                m.elem_hg_stiffness, m.elem_yarn_weight, m.elem_shear_weight,
                s.elem_gamma_max), law, rows(
                f.shear_rad, f.strain, f.damage, f.directions, f.stored_J, f.hourglass_J,
                f.tension_J)))

    def advance(self) -> None:
        m, s, dt = self.model, self.state, self.dt
        if s.mass_matrix is not None:
            # (built at the step's start positions in internal_forces)
            s.mass_matrix.advance(s.corner_force, m.node_corner_ptr, m.node_corner_index,
                                  s.node_ext_force, m.node_free, s.node_force, s.node_x,
                                  s.node_v, s.node_ext_work, dt)
        else:
            gather_and_advance(s.corner_force, m.node_corner_ptr, m.node_corner_index,
                               s.node_ext_force, m.node_mass, m.node_free, s.node_force,
                               s.node_x, s.node_v, s.node_ext_work, dt)
        self.control.fill_affine(s.time_s + dt, self._affine)
        s.external_work_J += advance_affine(self._nodes, self._ref, self._centre,
                                            self._affine, s.node_force, s.node_x, s.node_v,
                                            dt)
        s.time_s += dt
        s.step += 1

    def apply_stage_forces(self) -> None:
        """The stages' external forces at the step's start (zeroed first)."""
        args = (self.model, self.state, self.control, self.dt)
        self.state.node_ext_force[:] = 0.0
        for stage in self.stages:
            stage.apply_forces(*args)

    def after_advance(self) -> None:
        """The stages' corrections and tool moves to the step's end."""
        args = (self.model, self.state, self.control, self.dt)
        for stage in self.stages:
            stage.after_advance(*args)

    def step(self) -> None:
        self.internal_forces()
        if self.stages:
            self.apply_stage_forces()
        self.advance()
        self.after_advance()

    def evaluate_fields(self) -> None:
        """Element fields at the current positions (stored energy, hourglass, shear...)."""
        s = self.state
        for rows, law, outputs in self._field_calls:
            element_fields(s.node_x, *rows, self.model.hourglass_out_of_plane, *law,
                           *outputs)
        if self.model.has_shear_gradient:
            # the gradient energy at these positions, half of each edge's to each side
            self.shear_gradient()
            self.fields.stored_J += self._gradient_energy

    def output_step(self) -> EnergySample:
        """One step that also samples fields and energies at its start time t_n."""
        s = self.state
        self.internal_forces()
        if self.stages:
            self.apply_stage_forces()
        self.evaluate_fields()
        t_n = s.time_s
        work_before = s.external_work_J
        np.copyto(s.scratch_v, s.node_v)
        np.copyto(s.scratch_x, s.node_x)
        self.advance()
        self.after_advance()
        tool_work = contact = 0.0
        for stage in self.stages:
            w, c = stage.energy_terms(self.model, s, self.control, self.dt)
            tool_work += w
            contact += c
        # the prescribed work booked in this step spans [t_n − dt/2, t_n + dt/2]
        external = 0.5 * (work_before + s.external_work_J)
        sample = EnergySample(
            time_s=t_n, external_J=external,
            kinetic_J=self.kinetic_J(s.scratch_v, s.node_v),
            stored_J=float(np.sum(self.fields.stored_J)) + self.bending_energy_J,
            hourglass_J=float(np.sum(self.fields.hourglass_J)),
            scaled_tension_excess_J=((1.0 - self.model.yarn_modulus_factor)
                                     * float(np.sum(self.fields.tension_J))),
            dissipated_J=float(np.sum(s.elem_dissipation)),
            viscous_J=float(np.sum(s.elem_viscous_work)),
            contact_J=contact, tool_work_J=tool_work)
        if not self.stats.energies:
            self._initial_J = sample.kinetic_J + sample.internal_J + sample.hourglass_J
        sample.initial_J = self._initial_J
        self.stats.energies.append(sample)
        self._check(sample, t_n)
        self._keep_last_good(t_n)
        if self.on_output is not None:
            self.on_output(self, self.fields)
        return sample

    def kinetic_J(self, v_old: np.ndarray, v_new: np.ndarray) -> float:
        """Kinetic energy [J] at the mean of two half-step velocities, with the model's
        mass matrix (lumped, or the selective mass scaling's)."""
        m, s = self.model, self.state
        if s.mass_matrix is not None:
            return s.mass_matrix.kinetic_energy(m.node_free, v_old, v_new)
        return float(kinetic_energy(m.node_mass, m.node_free, v_old, v_new))

    def _keep_last_good(self, t_n: float) -> None:
        """Copy the positions (at t_n) and fields that just passed the checks."""
        self.last_good_step = self.state.step - 1
        self.last_good_time_s = t_n
        np.copyto(self.last_good_x, self.state.scratch_x)
        for name in ("shear_rad", "strain", "damage", "directions", "stored_J",
                     "hourglass_J", "tension_J"):
            np.copyto(getattr(self.last_good_fields, name), getattr(self.fields, name))

    # -- health checks ------------------------------------------------------------------
    def _node_words(self, node: int) -> str:
        d = self.diagnostics
        if d.describe_node is not None:
            return d.describe_node(node)
        x = self.model.node_X[node] * 1e3
        return f"node {node} (reference position {x[0]:.1f}, {x[1]:.1f}, {x[2]:.1f} mm)"

    def _element_words(self, elem: int) -> str:
        d = self.diagnostics
        if d.describe_element is not None:
            return d.describe_element(elem)
        x = self.model.node_X[self.model.elem_nodes[elem]].mean(axis=0) * 1e3
        return f"element {elem} (reference centre {x[0]:.1f}, {x[1]:.1f} mm)"

    def _step_remedy(self) -> tuple[str, str]:
        """(likely cause, remedy) of a blow-up, from how the step was chosen."""
        m = self.model
        stable = float(m.elem_critical_step_s.min())
        if m.selective_mass is not None:  # its estimate: the lumped one times ≈ g
            stable *= m.selective_mass.stable_step_gain
        if self.dt > stable:
            return (f"the time step {self.dt:.3g} s exceeds the stability limit "
                    f"{stable:.3g} s (time-step safety factor {self.dt / stable:.3g} > 1)",
                    self.diagnostics.remedy_beyond_step)
        remedy = self.diagnostics.remedy_within_step
        if m.long_step and self.diagnostics.remedy_long_step:
            remedy = f"{remedy}; {self.diagnostics.remedy_long_step}"
        return ("strong local distortion or contact impact (the step is within the "
                f"stability estimate: {self.dt / stable:.2f} of it)", remedy)

    def _unstable(self, problem: str, t_n: float, where: str, cause: str = "",
                  remedy: str = "") -> SimulationUnstable:
        if not cause:
            cause, remedy = self._step_remedy()
        return SimulationUnstable(problem, self.state.step - 1, t_n, where=where,
                                  cause=cause, remedy=remedy)

    def _check(self, e: EnergySample, t_n: float) -> None:
        s, m, d = self.state, self.model, self.diagnostics
        bad_node = int(first_non_finite_node(s.node_x, s.node_v))
        if bad_node >= 0:
            raise self._unstable("non-finite positions or velocities: the solution "
                                 "diverged", t_n, self._node_words(bad_node))
        values = (e.kinetic_J, e.stored_J, e.hourglass_J, e.external_J, e.contact_J,
                  e.tool_work_J)
        if not all(np.isfinite(v) for v in values):
            raise self._unstable("non-finite energies: the solution diverged", t_n,
                                 "the energy account")
        node, speed = fastest_node(s.node_v, m.node_free)
        fastest = (f"fastest at {self._node_words(int(node))}, {speed:.3g} m/s"
                   if node >= 0 else "the energy account")
        if d.speed_limit_m_per_s is not None:
            if speed > d.speed_limit_m_per_s:
                raise self._unstable(
                    f"runaway kinetic energy: a node moves at {speed:.3g} m/s (limit "
                    f"{d.speed_limit_m_per_s:g} m/s)", t_n, self._node_words(int(node)))
        total = e.kinetic_J + e.internal_J + e.hourglass_J
        floor = self._energy_floor if self._energy_floor is not None else 1e-9
        if total > self.energy_growth_limit * abs(e.input_J) + floor:
            raise self._unstable(
                f"the model holds {total:.3g} J but only {e.input_J:.3g} J were put in: "
                "energy is being created numerically", t_n, fastest)
        if d.balance_limit_percent is not None:
            scale = max(abs(e.input_J), total + e.viscous_J + e.contact_J)
            if scale > d.balance_floor_J and e.balance_error_percent > d.balance_limit_percent:
                raise self._unstable(
                    f"energy balance error {e.balance_error_percent:.3g} % above the limit "
                    f"of {d.balance_limit_percent:g} %", t_n, fastest)
        if np.any(s.elem_flag & FLAG_COLLAPSED):
            bad = int(np.argmax(s.elem_flag & FLAG_COLLAPSED))
            raise self._unstable("an element collapsed (its yarns became parallel)", t_n,
                                 self._element_words(bad))
        element_corner_quality(s.scratch_x, m.elem_nodes, m.elem_area0, self._quality)
        worst = int(np.argmin(self._quality))
        if self._quality[worst] <= 0.0:
            raise self._unstable("an element folded through itself (a corner Jacobian "
                                 f"of {self._quality[worst]:.3g} of its reference area)",
                                 t_n, self._element_words(worst))

    # -- the time loop ------------------------------------------------------------------
    def output_schedule(self, n_steps: int) -> list[int]:
        """Output steps of a run of ``n_steps``: step 0, then every ``output_every`` steps
        counted from the previous output step, each extra output step, and the last."""
        extra = sorted(k for k in self.extra_output_steps if 0 <= k < n_steps)
        steps, done, j = [], 0, 0
        while done < n_steps:
            steps.append(done)
            done += 1
            nxt = min(done + self.output_every - 1, n_steps - 1)
            while j < len(extra) and extra[j] < done:
                j += 1
            if j < len(extra):
                nxt = min(nxt, extra[j])
            done = max(nxt, done)
        return steps

    def checkpoint_now(self, reason: str):
        """Call the checkpointer (if any) at this step boundary; returns its result."""
        if self.checkpointer is None:
            return None
        path = self.checkpointer(self, reason)
        self._last_checkpoint = time.perf_counter()
        return path

    def run(self, progress: bool = True, description: str = "simulating") -> RunStats:
        """Advance from ``state.step`` (0, or a restored step) to the end of the
        control's duration; returns the run statistics."""
        n_steps = self.step_count
        outputs = set(self.output_schedule(n_steps))
        start = self._last_checkpoint = time.perf_counter()
        k = self.state.step
        bar = _Progress(n_steps, description, k) if progress else None
        try:
            while k < n_steps:
                if k in outputs:
                    self.output_step()
                    if bar is not None:
                        bar.update(k + 1, self.state.time_s, self.stats.energies[-1])
                    if k in self.checkpoint_steps or (
                            self.checkpoint_every_s is not None and time.perf_counter()
                            - self._last_checkpoint >= self.checkpoint_every_s):
                        self._add_wall(start)
                        start = time.perf_counter()
                        self.checkpoint_now("frame" if k in self.checkpoint_steps
                                            else "periodic")
                else:
                    self.step()
                k += 1
                if self.stop_signal is not None:
                    self._add_wall(start)
                    start = time.perf_counter()
                    path = self.checkpoint_now("signal")
                    raise RunInterrupted(self.stop_signal, self.state.step,
                                         self.state.time_s, path)
        finally:
            if bar is not None:
                bar.close()
        self.stats.steps = n_steps
        self._add_wall(start)
        return self.stats

    def _add_wall(self, since: float) -> None:
        spent = time.perf_counter() - since
        self.stats.wall_s += spent
        self.stats.loop_wall_s += spent

    # -- checkpoint content ---------------------------------------------------------------
    STATE_ARRAYS = ("node_x", "node_v", "node_force", "node_ext_force", "node_ext_work",
                    "corner_force", "elem_gamma_max", "elem_dissipation",
                    "elem_viscous_work", "elem_flag")

    def checkpoint_data(self) -> tuple[dict[str, np.ndarray], dict]:
        """(arrays, scalars) that restore() needs to continue bitwise: the State (its
        parts' arrays as "state.<part>.<name>", their numbers under "parts") and the
        energy history."""
        s = self.state
        arrays = {f"state.{n}": getattr(s, n) for n in self.STATE_ARRAYS}
        parts = {}
        for name, part in s.parts.items():
            part_arrays, parts[name] = part.checkpoint_data()
            arrays.update({f"state.{name}.{a}": v for a, v in part_arrays.items()})
        arrays["stats.energies"] = energies_to_array(self.stats.energies)
        scalars = {"step": s.step, "time_s": s.time_s, "external_work_J": s.external_work_J,
                   "initial_J": self._initial_J, "loop_wall_s": self.stats.loop_wall_s,
                   "wall_s": self.stats.wall_s, "dt": self.dt, "parts": parts}
        return arrays, scalars

    def part_array_names(self) -> list[str]:
        """The checkpoint's keys of the parts' arrays that a restore needs."""
        return [f"state.{name}.{a}" for name, part in self.state.parts.items()
                for a in part.ARRAYS if a not in part.OPTIONAL]

    def restore(self, arrays: dict[str, np.ndarray], scalars: dict) -> None:
        """Put back what checkpoint_data() returned (same model)."""
        if scalars["dt"] != self.dt:
            raise InputError(f"the checkpoint was written with a time step of "
                             f"{scalars['dt']!r} s, this model has {self.dt!r} s")
        s = self.state
        for n in self.STATE_ARRAYS:
            copy_into(getattr(s, n), arrays[f"state.{n}"], f"state.{n}")
        part_scalars = scalars.get("parts", {})
        for name, part in s.parts.items():
            prefix = f"state.{name}."
            part.restore({k[len(prefix):]: v for k, v in arrays.items()
                          if k.startswith(prefix)}, part_scalars.get(name, {}), name)
        s.step = int(scalars["step"])
        s.time_s = float(scalars["time_s"])
        s.external_work_J = float(scalars["external_work_J"])
        self._initial_J = float(scalars["initial_J"])
        self.stats.energies = energies_from_array(arrays["stats.energies"])
        self.stats.loop_wall_s = float(scalars["loop_wall_s"])
        self.stats.wall_s = float(scalars["wall_s"])


PLAIN_PROGRESS_EVERY_S = 60.0
"""Seconds between the plain progress lines written when the output is not a terminal."""

WIDE_PROGRESS_COLUMNS = 110
"""Terminal width from which the bar shows every field; narrower ones show fewer."""


def _clock(seconds: float) -> str:
    seconds = int(max(0.0, seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


class _Progress:
    """Progress of a run: step, step rate, simulated time, kinetic/internal energy, ETA.

    On a terminal a rich bar, with fewer fields below WIDE_PROGRESS_COLUMNS so that
    nothing is cut off; elsewhere (a log file, a pipe) one plain line every
    PLAIN_PROGRESS_EVERY_S seconds and one at the end, never a bar's control codes."""

    def __init__(self, total: int, description: str, initial: int = 0, console=None):
        from rich.console import Console

        self._console = console or Console(highlight=False, markup=False, emoji=False)
        self._total = total
        self._description = description
        self._initial = initial
        self._last = 0.0
        self._start = time.perf_counter()
        self._plain = not self._console.is_terminal
        self._first: tuple[float, int] | None = None
        """(time, step) of the first update: rates and the ETA count from there, not
        from before the kernels were compiled."""
        if self._plain:
            self._last_line = self._start
            return
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TaskProgressColumn,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        if self._console.width >= WIDE_PROGRESS_COLUMNS:
            columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                       TextColumn("steps  {task.fields[rate]} steps/s  t = "
                                  "{task.fields[t_ms]:.3f} ms  K/U {task.fields[ratio]}"),
                       TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn()]
        else:
            columns = [TextColumn("{task.description}"), BarColumn(bar_width=None),
                       TaskProgressColumn(), TextColumn("ETA"), TimeRemainingColumn()]
        self._progress = Progress(*columns, console=self._console, transient=False)
        self._progress.start()
        self._task = self._progress.add_task(description, total=total, t_ms=0.0, ratio="-",
                                             rate="-", completed=initial)

    def _fields(self, done: int, now: float, energy: EnergySample) -> tuple[str, str]:
        # (the ratio is not shown over the first 10 % of the run, where the internal
        # energy is too small for it to mean anything: spec §4)
        ratio = (f"{100 * energy.kinetic_J / energy.judged_internal_J:.2f} %"
                 if energy.judged_internal_J > 0 and done >= 0.1 * self._total else "-")
        t0, k0 = self._first
        rate = f"{(done - k0) / (now - t0):,.0f}" if now > t0 and done > k0 else "-"
        return ratio, rate

    def update(self, done: int, time_s: float, energy: EnergySample) -> None:
        now = time.perf_counter()
        if self._first is None:
            self._first = (now, done)
            if self._plain:
                self._last_line = now
            if done < self._total:
                return
        if self._plain:
            if now - self._last_line < PLAIN_PROGRESS_EVERY_S and done < self._total:
                return
            self._last_line = now
            ratio, rate = self._fields(done, now, energy)
            t0, k0 = self._first
            elapsed = now - self._start
            share = (done - k0) / max(1, self._total - k0)
            eta = _clock((now - t0) / share - (now - t0)) if share > 0 else "-"
            self._console.print(
                f"{self._description}: {100 * done / max(1, self._total):.1f} % "
                f"({done:,} of {self._total:,} steps, {rate} steps/s), t = "
                f"{1e3 * time_s:.3f} ms, K/U {ratio}, elapsed {_clock(elapsed)}, ETA {eta}",
                soft_wrap=True)  # one line per report, whatever the width
            return
        if now - self._last < 0.2 and done < self._total:
            return
        self._last = now
        ratio, rate = self._fields(done, now, energy)
        self._progress.update(self._task, completed=done, t_ms=1e3 * time_s, ratio=ratio,
                              rate=rate)

    def close(self) -> None:
        if not self._plain:
            self._progress.stop()


@dataclass
class HeldNodes:
    """A Control that holds the given nodes at their reference positions (identity map)."""

    duration_s: float
    prescribed_nodes: np.ndarray
    prescribed_reference: np.ndarray
    centre: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def of(cls, model: Model, nodes, duration_s: float) -> HeldNodes:
        nodes = np.asarray(nodes, dtype=np.int64)
        return cls(duration_s, nodes, model.node_X[nodes].copy())

    def fill_affine(self, time_s: float, out: np.ndarray) -> None:
        fill_identity(out)

    def describe(self) -> dict:
        """The Control as plain numbers (what a checkpoint keeps)."""
        return {"kind": "held_nodes", "duration_s": self.duration_s,
                "nodes": self.prescribed_nodes.tolist()}
