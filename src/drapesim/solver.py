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

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from drapesim.errors import InputError
from drapesim.kernels.integrate import advance_affine, gather_and_advance, kinetic_energy
from drapesim.kernels.membrane import FLAG_COLLAPSED, element_fields, membrane_corner_forces
from drapesim.model import Model
from drapesim.state import ElementFields, State


class SimulationUnstable(RuntimeError):
    """The run diverged (non-finite values, energy created from nothing, collapse)."""

    def __init__(self, message: str, step: int, time_s: float):
        super().__init__(f"step {step}, t = {time_s:.6g} s: {message}")
        self.step = step
        self.time_s = time_s


class Stage(Protocol):
    """Extra physics between the internal forces and the update (contact, tools)."""

    def apply_forces(self, solver: ExplicitSolver) -> None:
        """Add external forces to ``solver.state.node_ext_force`` (zeroed before)."""

    def after_advance(self, solver: ExplicitSolver) -> None:
        """Move what the stage owns (tools) to the end of the step."""

    def energy_terms(self, solver: ExplicitSolver) -> tuple[float, float]:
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

    @property
    def input_J(self) -> float:
        """Energy put in: prescribed-node work, tool work and the initial energy."""
        return self.external_J + self.tool_work_J + self.initial_J

    @property
    def internal_J(self) -> float:
        """Internal energy: stored + damage dissipation (hourglass kept apart)."""
        return self.stored_J + self.dissipated_J

    @property
    def balance_error_percent(self) -> float:
        total = (self.kinetic_J + self.internal_J + self.hourglass_J + self.viscous_J
                 + self.contact_J)
        scale = max(abs(self.input_J), total)
        return 0.0 if scale == 0.0 else 100.0 * abs(self.input_J - total) / scale


def energy_ratio_maxima(energies: list[EnergySample], after: np.ndarray) -> dict:
    """Maxima over the samples selected by ``after`` (a mask, e.g. past the first 10 % of
    the prescribed motion) of kinetic/internal and hourglass/internal (%) and of the
    balance error (%)."""
    kin = np.array([e.kinetic_J for e in energies])
    internal = np.array([e.internal_J for e in energies])
    hg = np.array([e.hourglass_J for e in energies])
    balance = np.array([e.balance_error_percent for e in energies])
    with np.errstate(divide="ignore", invalid="ignore"):
        k_ratio = np.where(internal > 0, kin / internal, np.inf)
        h_ratio = np.where(internal > 0, hg / internal, np.inf)
    return {"kinetic_to_internal_max_percent": 100.0 * float(k_ratio[after].max()),
            "hourglass_to_internal_max_percent": 100.0 * float(h_ratio[after].max()),
            "balance_error_percent": float(balance[after].max())}


@dataclass
class RunStats:
    steps: int = 0
    wall_s: float = 0.0
    loop_wall_s: float = 0.0
    energies: list[EnergySample] = field(default_factory=list)

    def ns_per_element_cycle(self, element_count: int) -> float:
        return 1e9 * self.loop_wall_s / max(1, self.steps * element_count)


class ExplicitSolver:
    """Run a Model under a Control; call ``on_output(solver, fields)`` at output steps."""

    def __init__(self, model: Model, control: Control, *, output_every: int = 100,
                 on_output: Callable[[ExplicitSolver, ElementFields], None] | None = None,
                 time_step_s: float | None = None, energy_growth_limit: float = 1.5,
                 energy_floor_J: float | None = None, stages: list[Stage] | None = None):
        self.model = model
        self.control = control
        self.stages = list(stages or [])
        self.state = State.initial(model)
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
        self._affine = np.eye(3)
        self._initial_J = 0.0
        self._law = model.law_args()
        self._nodes = np.ascontiguousarray(control.prescribed_nodes, dtype=np.int64)
        self._ref = np.ascontiguousarray(control.prescribed_reference, dtype=np.float64)
        self._centre = np.ascontiguousarray(control.centre, dtype=np.float64)

    @property
    def step_count(self) -> int:
        return int(np.ceil(self.control.duration_s / self.dt - 1e-9))

    # -- stages -------------------------------------------------------------------------
    def internal_forces(self) -> None:
        m, s = self.model, self.state
        membrane_corner_forces(s.node_x, s.node_v, m.elem_nodes, m.elem_area0, m.elem_dNdG,
                               m.elem_hg_vector, m.elem_hg_stiffness, m.elem_viscosity,
                               m.elem_yarn_weight, m.elem_shear_weight, s.elem_gamma_max,
                               s.elem_dissipation, s.elem_viscous_work, s.elem_flag,
                               self.dt, m.hourglass_out_of_plane, *self._law,
                               s.corner_force)

    def advance(self) -> None:
        m, s, dt = self.model, self.state, self.dt
        gather_and_advance(s.corner_force, m.node_corner_ptr, m.node_corner_index,
                           s.node_ext_force, m.node_mass, m.node_free, s.node_force,
                           s.node_x, s.node_v, s.node_ext_work, dt)
        self.control.fill_affine(s.time_s + dt, self._affine)
        s.external_work_J += advance_affine(self._nodes, self._ref, self._centre,
                                            self._affine, s.node_force, s.node_x, s.node_v,
                                            dt)
        s.time_s += dt
        s.step += 1

    def step(self) -> None:
        self.internal_forces()
        if self.stages:
            self.state.node_ext_force[:] = 0.0
            for stage in self.stages:
                stage.apply_forces(self)
        self.advance()
        for stage in self.stages:
            stage.after_advance(self)

    def evaluate_fields(self) -> None:
        """Element fields at the current positions (stored energy, hourglass, shear...)."""
        m, s, f = self.model, self.state, self.fields
        element_fields(s.node_x, m.elem_nodes, m.elem_area0, m.elem_dNdG, m.elem_hg_vector,
                       m.elem_hg_stiffness, m.elem_yarn_weight, m.elem_shear_weight,
                       s.elem_gamma_max, m.hourglass_out_of_plane, *self._law,
                       f.shear_rad, f.strain, f.damage, f.directions, f.stored_J,
                       f.hourglass_J)

    def output_step(self) -> EnergySample:
        """One step that also samples fields and energies at its start time t_n."""
        s = self.state
        self.internal_forces()
        if self.stages:
            s.node_ext_force[:] = 0.0
            for stage in self.stages:
                stage.apply_forces(self)
        self.evaluate_fields()
        t_n = s.time_s
        work_before = s.external_work_J
        np.copyto(s.scratch_v, s.node_v)
        self.advance()
        for stage in self.stages:
            stage.after_advance(self)
        tool_work = contact = 0.0
        for stage in self.stages:
            w, c = stage.energy_terms(self)
            tool_work += w
            contact += c
        # the prescribed work booked in this step spans [t_n − dt/2, t_n + dt/2]
        external = 0.5 * (work_before + s.external_work_J)
        sample = EnergySample(
            time_s=t_n, external_J=external,
            kinetic_J=float(kinetic_energy(self.model.node_mass, self.model.node_free,
                                           s.scratch_v, s.node_v)),
            stored_J=float(np.sum(self.fields.stored_J)),
            hourglass_J=float(np.sum(self.fields.hourglass_J)),
            dissipated_J=float(np.sum(s.elem_dissipation)),
            viscous_J=float(np.sum(s.elem_viscous_work)),
            contact_J=contact, tool_work_J=tool_work)
        if not self.stats.energies:
            self._initial_J = sample.kinetic_J + sample.internal_J + sample.hourglass_J
        sample.initial_J = self._initial_J
        self.stats.energies.append(sample)
        self._check(sample, t_n)
        if self.on_output is not None:
            self.on_output(self, self.fields)
        return sample

    def _check(self, e: EnergySample, t_n: float) -> None:
        s = self.state
        values = (e.kinetic_J, e.stored_J, e.hourglass_J, e.external_J)
        if not all(np.isfinite(v) for v in values):
            raise SimulationUnstable("non-finite energies: the solution diverged (time "
                                     "step too large?)", s.step, t_n)
        total = e.kinetic_J + e.internal_J + e.hourglass_J
        floor = self._energy_floor if self._energy_floor is not None else 1e-9
        if total > self.energy_growth_limit * abs(e.input_J) + floor:
            raise SimulationUnstable(
                f"the model holds {total:.3g} J but only {e.input_J:.3g} J were put in: "
                "energy is being created numerically (time step above the stability "
                "limit?)", s.step, t_n)
        if np.any(s.elem_flag & FLAG_COLLAPSED):
            bad = int(np.argmax(s.elem_flag & FLAG_COLLAPSED))
            raise SimulationUnstable(f"element {bad} collapsed (yarns parallel)", s.step,
                                     t_n)

    def run(self, progress: bool = True, description: str = "simulating") -> RunStats:
        """Advance through the control's duration; returns the run statistics.

        Output steps fall on step 0, every ``output_every`` steps and the last step.
        """
        n_steps = self.step_count
        start = time.perf_counter()
        bar = _Progress(n_steps, description) if progress else None
        try:
            done = 0
            extra = sorted(self.extra_output_steps)
            while done < n_steps:
                self.output_step()
                done += 1
                chunk = min(self.output_every - 1, n_steps - done - 1)
                # stop the chunk at the next requested output step
                pending = [k for k in extra if k >= done]
                if pending:
                    chunk = min(chunk, pending[0] - done)
                for _ in range(chunk):
                    self.step()
                done += max(chunk, 0)
                if bar is not None:
                    bar.update(done, self.state.time_s, self.stats.energies[-1])
        finally:
            if bar is not None:
                bar.close()
        self.stats.steps = n_steps
        self.stats.wall_s = self.stats.loop_wall_s = time.perf_counter() - start
        return self.stats


class _Progress:
    """A rich progress bar: step, step rate, simulated time, kinetic/internal energy,
    ETA."""

    def __init__(self, total: int, description: str):
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._progress = Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("steps  {task.fields[rate]} steps/s  t = {task.fields[t_ms]:.3f} ms  "
                       "K/U {task.fields[ratio]}"),
            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(), transient=False)
        self._progress.start()
        self._task = self._progress.add_task(description, total=total, t_ms=0.0, ratio="-",
                                             rate="-")
        self._last = 0.0
        self._start = time.perf_counter()

    def update(self, done: int, time_s: float, energy: EnergySample) -> None:
        now = time.perf_counter()
        if now - self._last < 0.2 and done < self._progress.tasks[0].total:
            return
        self._last = now
        ratio = (f"{100 * energy.kinetic_J / energy.internal_J:.2f} %"
                 if energy.internal_J > 0 else "-")
        rate = f"{done / (now - self._start):,.0f}" if now > self._start else "-"
        self._progress.update(self._task, completed=done, t_ms=1e3 * time_s, ratio=ratio,
                              rate=rate)

    def close(self) -> None:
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
        out[:, :] = 0.0
        out[0, 0] = out[1, 1] = out[2, 2] = 1.0
