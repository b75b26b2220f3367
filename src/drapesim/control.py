"""Control: every prescribed input of a run, as opposed to its Model (fixed) and its
State (what changes step by step).

A forming run is driven by its tools' motions and a damping schedule:

- PrescribedMotion: a tool moved along its direction by a given travel u(t);
- ForceControl: a tool pressed along its direction by a force schedule and free to
  move under it, with its own mass (the blank holder);
- FlangeDamping: mass-proportional in-plane damping of the flange nodes.

``describe()`` gives each as plain numbers; a checkpoint keeps it beside the State, and
a resume refuses a rebuilt Control that differs from the checkpoint's.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from drapesim.amplitudes import smooth_step
from drapesim.errors import InputError


def fill_identity(out: np.ndarray) -> None:
    """Write the identity map into ``out`` [3, 3] (no allocation): the affine map of a
    Control that moves no node directly."""
    out[:, :] = 0.0
    out[0, 0] = out[1, 1] = out[2, 2] = 1.0


@dataclass(frozen=True)
class PrescribedMotion:
    """A tool moved by the travel u(t) [m] of ``motion`` (offset_m, velocity_m_per_s,
    duration_s; drapesim.forming.motion.PunchMotion) along ``stroke_direction`` (unit,
    [3]): the tool's pose along its own direction, which points against the stroke, is
    −u(t)."""

    tool: str
    stroke_direction: tuple[float, float, float]
    motion: object

    def travel_m(self, time_s: float) -> float:
        """u(t) [m], along the stroke."""
        return self.motion.offset_m(time_s)

    def describe(self) -> dict:
        return {"kind": "prescribed", "tool": self.tool,
                "stroke_direction": list(self.stroke_direction),
                "motion": self.motion.describe()}


@dataclass(frozen=True)
class ForceControl:
    """A tool pressed onto the blank by F(u) [N] along ``press_direction`` (unit, [3]),
    a table against the travel u of the prescribed tool ``follows`` (linear in between,
    constant beyond), ramped up smoothly over the first ``ramp_s``; the tool moves under
    the force and the fabric's reaction with its mass ``mass_kg``."""

    tool: str
    press_direction: tuple[float, float, float]
    follows: PrescribedMotion
    travel_m: np.ndarray = field(repr=False)
    """The schedule's travels of the followed tool [k] (m), increasing."""
    force_N: np.ndarray = field(repr=False)
    """The force at each [k] (N)."""
    ramp_s: float
    mass_kg: float

    def force_at(self, time_s: float) -> float:
        """F at time t [N]."""
        f = float(np.interp(self.follows.travel_m(time_s), self.travel_m, self.force_N))
        return f * smooth_step(time_s / self.ramp_s)

    def describe(self) -> dict:
        return {"kind": "force", "tool": self.tool,
                "press_direction": list(self.press_direction), "follows": self.follows.tool,
                "travel_m": self.travel_m.tolist(), "force_N": self.force_N.tolist(),
                "ramp_s": self.ramp_s, "mass_kg": self.mass_kg}


@dataclass(frozen=True)
class FlangeDamping:
    """In-plane damping of rate ``rate_per_s`` [1/s] on the nodes farther than
    ``from_radius_m`` from the press axis (0: none)."""

    rate_per_s: float = 0.0
    from_radius_m: float = 0.0

    def describe(self) -> dict:
        return {"rate_per_s": self.rate_per_s, "from_radius_m": self.from_radius_m}


@dataclass(frozen=True)
class ToolControl:
    """The Control of a run driven by tools (the solver's Control: no node is moved
    directly, so the prescribed-node map is empty)."""

    duration_s: float
    punch: PrescribedMotion
    blank_holder: ForceControl
    flange_damping: FlangeDamping = FlangeDamping()
    prescribed_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64),
                                         repr=False)
    prescribed_reference: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)),
                                             repr=False)
    centre: np.ndarray = field(default_factory=lambda: np.zeros(3), repr=False)

    def fill_affine(self, time_s: float, out: np.ndarray) -> None:
        fill_identity(out)

    def blank_holder_force_N(self, time_s: float) -> float:
        return self.blank_holder.force_at(time_s)

    def describe(self) -> dict:
        """The Control as plain numbers (what a checkpoint keeps)."""
        return {"kind": "tools", "duration_s": self.duration_s,
                "motions": [self.punch.describe(), self.blank_holder.describe()],
                "flange_damping": self.flange_damping.describe()}


def check_same_control(control, recorded: dict | None, path) -> None:
    """Refuse to resume under a Control other than the checkpoint's (a checkpoint
    written before it kept one, ``recorded`` None, is taken as it is)."""
    if recorded is None:
        return
    now = json.loads(json.dumps(control.describe()))
    if now != recorded:
        changed = sorted(k for k in set(now) | set(recorded) if now.get(k) != recorded.get(k))
        raise InputError("the run's prescribed inputs rebuilt from its config.toml differ "
                         f"from the checkpoint's ({', '.join(changed)}): this version of "
                         "drapesim drives the run differently; finish it with the version "
                         "that started it, or start it anew", path=path)
