"""Picture-frame simulation (spec §5.1): cruciform specimen in a pin-jointed frame.

Geometry in the frame's reference coordinates (x, y along the undeformed bars, origin at
the fixed-corner hinge A, the cross-head pulling hinge C = (L, L) along the diagonal AC).
The central L_fabric square carries both yarn families; the four arms between it and the
bars carry only the yarns that run from the clamp into the square (the cross yarns are
removed in practice), and the corners are cut away. The arm ends are clamped to the bars.

The frame is a 4-bar linkage, so the bars and with them every clamped node follow the
affine map x = c + A(θ)·(X − c), A = √2·cos(θ/2)·u⊗u + √2·sin(θ/2)·v⊗v + e_z⊗e_z, with
u ∥ AC and v ⊥ AC. The frame centre c is held still (the cross-head displacement, the
change of |AC|, is what the test prescribes; holding the centre instead of A removes a
rigid translation and quarters the specimen's kinetic energy). The reaction force on the
cross-head follows from virtual work: F = Σ_clamped f_int·∂x/∂d.

Positive test: stitch along the cross-head travel, G1 = e_x, G2 = e_y (S ∥ AC).
Negative test: stitch across it, G1 = e_x, G2 = −e_y.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drapesim.amplitudes import GeometricRamp, smooth_step
from drapesim.criteria import QualityLimits
from drapesim.errors import InputError
from drapesim.frame_kinematics import (
    frame_shear_rad,
    max_displacement_mm,
    normalised_force_N_per_m,
)
from drapesim.materials import Fabric
from drapesim.mesh import PlyMesh, grid_mesh
from drapesim.model import Model, build_model

FRAME_LENGTH_MM = 145.0
FABRIC_LENGTH_MM = 110.0
_U = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
_V = np.array([-1.0, 1.0, 0.0]) / math.sqrt(2.0)
_UU = np.outer(_U, _U)
_VV = np.outer(_V, _V)
_ZZ = np.diag([0.0, 0.0, 1.0])


def element_count_bound(element_size_mm: float,
                        frame_length_mm: float = FRAME_LENGTH_MM) -> int:
    """At most as many elements as the cruciform of this size has (its bounding square),
    for the memory estimate before anything is allocated."""
    n = int(math.ceil(frame_length_mm / element_size_mm)) + 1
    return n * n


def _edges(a: float, b: float, h: float) -> np.ndarray:
    n = max(1, int(round((b - a) / h)))
    return np.linspace(a, b, n + 1)


def cruciform_mesh(frame_length_m: float, fabric_length_m: float, element_size_m: float,
                   direction: str) -> tuple[PlyMesh, np.ndarray, np.ndarray]:
    """The specimen mesh, the indices of the clamped nodes and a mask of the elements of
    the central square."""
    L, lf = frame_length_m, fabric_length_m
    arm = 0.5 * (L - lf)
    if arm <= 0.0:
        raise InputError("the fabric square must be smaller than the frame")
    if element_size_m > 0.25 * arm * (1.0 + 1e-9):  # (the limit itself is allowed)
        raise InputError(f"element size {element_size_m * 1e3:g} mm is too coarse for "
                         f"{arm * 1e3:g} mm arms (at most {0.25 * arm * 1e3:g} mm)")
    edges = np.concatenate([_edges(0.0, arm, element_size_m)[:-1],
                            _edges(arm, L - arm, element_size_m)[:-1],
                            _edges(L - arm, L, element_size_m)])
    centres = 0.5 * (edges[:-1] + edges[1:])
    in_sq = (centres > arm) & (centres < L - arm)
    cx, cy = np.meshgrid(in_sq, in_sq, indexing="ij")
    keep = cx | cy
    yarns = np.zeros((len(centres), len(centres), 2))
    yarns[cx & cy] = (1.0, 1.0)
    yarns[cx & ~cy] = (0.0, 1.0)  # bottom and top arms: the yarns along y
    yarns[~cx & cy] = (1.0, 0.0)  # left and right arms: the yarns along x
    g1 = np.array([1.0, 0.0, 0.0])
    g2 = np.array([0.0, 1.0, 0.0]) if direction == "positive" else np.array([0.0, -1.0, 0.0])
    mesh = grid_mesh(edges, edges, g1, g2, keep=keep, yarn_present=yarns)
    X = mesh.node_X
    tol = 1e-9
    clamped = np.nonzero((X[:, 0] < tol) | (X[:, 0] > L - tol) | (X[:, 1] < tol)
                         | (X[:, 1] > L - tol))[0]
    square = mesh.elem_yarn_present.min(axis=1) > 0
    return mesh, clamped, square


@dataclass
class FrameControl:
    """Cross-head displacement d(t) and the frame's affine map.

    Monotone loading follows a geometric ramp (amplitudes.GeometricRamp) to d_max. With
    ``unload_fraction`` > 0 the path continues with smooth steps down to that fraction of
    d_max and up to d_max again (load–unload–reload), each leg taking ``leg_duration_s``.
    """

    frame_length_m: float
    max_displacement_m: float
    ramp: GeometricRamp
    prescribed_nodes: np.ndarray
    prescribed_reference: np.ndarray
    centre: np.ndarray
    unload_fraction: float = 0.0
    leg_duration_s: float = 0.0

    @property
    def duration_s(self) -> float:
        legs = 2.0 * self.leg_duration_s if self.unload_fraction > 0.0 else 0.0
        return self.ramp.duration_s + legs

    @property
    def path_length_m(self) -> float:
        """The cross-head's whole travel [m]: up to d_max, and with unloading down to
        the unload fraction and up again."""
        legs = 2.0 * (1.0 - self.unload_fraction) if self.unload_fraction > 0.0 else 0.0
        return self.max_displacement_m * (1.0 + legs)

    def displacement_m(self, time_s: float) -> float:
        d_max = self.max_displacement_m
        t_load = self.ramp.duration_s
        if time_s <= t_load or self.unload_fraction <= 0.0:
            return d_max * self.ramp(time_s)
        lo = self.unload_fraction * d_max
        s = (time_s - t_load) / self.leg_duration_s
        if s < 1.0:
            return d_max + (lo - d_max) * smooth_step(s)
        return lo + (d_max - lo) * smooth_step(s - 1.0)

    def half_angle(self, d_m: float) -> float:
        """θ/2 of the frame for a cross-head displacement d."""
        return math.acos(1.0 / math.sqrt(2.0) + d_m / (2.0 * self.frame_length_m))

    def fill_affine(self, time_s: float, out: np.ndarray) -> None:
        # A = √2·cos(θ/2)·u⊗u + √2·sin(θ/2)·v⊗v + e_z⊗e_z with u = (1,1)/√2,
        # v = (−1,1)/√2, written element by element: the time loop allocates nothing
        h = self.half_angle(self.displacement_m(time_s))
        a = math.sqrt(2.0) * math.cos(h)
        b = math.sqrt(2.0) * math.sin(h)
        out[0, 0] = out[1, 1] = 0.5 * (a + b)
        out[0, 1] = out[1, 0] = 0.5 * (a - b)
        out[0, 2] = out[1, 2] = out[2, 0] = out[2, 1] = 0.0
        out[2, 2] = 1.0

    def affine_rate(self, d_m: float) -> np.ndarray:
        """∂A/∂d [1/m], shape [3, 3]."""
        h = self.half_angle(d_m)
        dh_dd = -1.0 / (2.0 * self.frame_length_m * math.sin(h))
        return math.sqrt(2.0) * dh_dd * (-math.sin(h) * _UU + math.cos(h) * _VV)

    def describe(self) -> dict:
        """The Control as plain numbers (what a checkpoint keeps)."""
        return {"kind": "picture_frame", "frame_length_m": self.frame_length_m,
                "max_displacement_m": self.max_displacement_m,
                "ramp": {"rate_per_s": self.ramp.rate_per_s,
                         "start_level": self.ramp.start_level,
                         "stop_level": self.ramp.stop_level},
                "unload_fraction": self.unload_fraction,
                "leg_duration_s": self.leg_duration_s,
                "clamped_nodes": len(self.prescribed_nodes)}

    def crosshead_force_N(self, d_m: float, node_force: np.ndarray) -> float:
        """F = Σ_clamped f_int·∂x/∂d [N]."""
        dx_dd = (self.prescribed_reference - self.centre) @ self.affine_rate(d_m).T
        return float(np.sum(node_force[self.prescribed_nodes] * dx_dd))


@dataclass(frozen=True)
class PictureFrameSetup:
    model: Model
    control: FrameControl
    square: np.ndarray
    """Mask of the central-square elements, shape [m]."""
    interior: np.ndarray
    """Mask of central-square elements farther than 10 % of the square from its edges."""
    direction: str
    element_size_mm: float
    frame_length_mm: float
    fabric_length_mm: float


QUASI_STATIC_TARGET = 0.007
"""Predicted kinetic/internal energy ratio of the affine motion the default ramp rate is
chosen for. The prediction (quasi_static_ramp_rate_per_s) overestimates the measured ratio
by a factor of 1.0 to 1.5 depending on the law (measured: positive 0.96 %, negative 0.68 %
for 1 % predicted), so 0.7 % predicted keeps the measured ratio below 0.7 %
(docs/validation.md)."""


def quasi_static_ramp_rate_per_s(model: Model, control: FrameControl, direction: str,
                                 target: float = QUASI_STATIC_TARGET,
                                 frame_length_mm: float = FRAME_LENGTH_MM) -> float:
    """Largest ramp rate R = ḋ/d [1/s] at which the affine motion's kinetic energy stays
    below ``target`` times the internal energy after the first 10 % of travel.

    Along the ramp ḋ = R·d, so K = ½·m_eff(d)·R²·d² with m_eff = Σ_free m·|∂x/∂d|², and
    the internal energy is the work of the law along the path, U = A·∫C dγ; hence
    R = √(target·min_d U/(½·m_eff·d²)). Computed from the model and its law, so the default
    adapts to any fabric and direction.
    """
    sign = 1.0 if direction == "positive" else -1.0
    law = model.fabric.shear
    d = np.linspace(0.1, 1.0, 60) * control.max_displacement_m
    gamma = sign * frame_shear_rad(d * 1e3, frame_length_mm)
    path = np.linspace(0.0, gamma[-1], 4001)
    c = law.fnorm(path, np.maximum(path, 0.0)) * np.cos(path)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (c[1:] + c[:-1]) * np.diff(path))])
    u = np.interp(np.abs(gamma), np.abs(path), work) * float(np.sum(
        model.elem_area0 * model.elem_shear_weight))
    free = model.node_free.astype(bool)
    rel = model.node_X[free] - control.centre
    m_eff = np.array([np.sum(model.node_mass[free]
                             * np.sum((rel @ control.affine_rate(x).T) ** 2, axis=1))
                      for x in d])
    return float(np.sqrt(target * np.min(u / (0.5 * m_eff * d * d))))


def setup(fabric: Fabric, direction: str, *, element_size_mm: float = 1.0,
          max_displacement_mm_: float | None = None, ramp_rate_per_s: float | None = None,
          frame_length_mm: float = FRAME_LENGTH_MM,
          fabric_length_mm: float = FABRIC_LENGTH_MM,
          unload_fraction: float = 0.0, hourglass_coefficient: float | None = None,
          safety: float | None = None, target_time_step_s: float | None = None,
          yarn_modulus_factor: float = 1.0,
          selective_mass_step_factor: float = 1.0) -> PictureFrameSetup:
    if direction not in ("positive", "negative"):
        raise InputError(f"direction must be 'positive' or 'negative' (got '{direction}')")
    if not element_size_mm > 0:
        raise InputError("element size must be positive")
    d_limit = max_displacement_mm(frame_length_mm)
    if max_displacement_mm_ is None:
        # about 1 rad of frame shear
        max_displacement_mm_ = 2.0 * frame_length_mm * (math.cos(0.5 * (math.pi / 2 - 1.0))
                                                        - 1.0 / math.sqrt(2.0))
    if not 0.0 < max_displacement_mm_ < 0.95 * d_limit:
        raise InputError(f"max displacement must lie in (0, {0.95 * d_limit:.1f}) mm for a "
                         f"{frame_length_mm:g} mm frame (got {max_displacement_mm_:g})")
    mesh, clamped, square = cruciform_mesh(frame_length_mm * 1e-3, fabric_length_mm * 1e-3,
                                           element_size_mm * 1e-3, direction)
    kwargs = {}
    if hourglass_coefficient is not None:
        kwargs["hourglass_coefficient"] = hourglass_coefficient
    if safety is not None:
        kwargs["safety"] = safety
    # The test is planar: the frame moves the clamps in their plane and a flat membrane's
    # forces lie in it, so the nodes keep z = 0 to the bit and the yarn lines' bending
    # (zero on any flat ply, kernels.bending) would only cost its kernel's time.
    planar = dataclasses.replace(fabric, bending_rigidity_N_m=0.0)
    model = build_model([mesh], planar, prescribed_nodes=clamped,
                        target_time_step_s=target_time_step_s,
                        yarn_modulus_factor=yarn_modulus_factor,
                        selective_mass_step_factor=selective_mass_step_factor, **kwargs)
    L = frame_length_mm * 1e-3
    if ramp_rate_per_s is not None and not ramp_rate_per_s > 0:
        raise InputError("ramp rate must be positive")
    ramp = GeometricRamp(ramp_rate_per_s or 1.0)
    control = FrameControl(
        frame_length_m=L, max_displacement_m=max_displacement_mm_ * 1e-3, ramp=ramp,
        prescribed_nodes=clamped, prescribed_reference=model.node_X[clamped].copy(),
        centre=np.array([0.5 * L, 0.5 * L, 0.0]), unload_fraction=unload_fraction,
        leg_duration_s=0.5 * ramp.duration_s)
    if ramp_rate_per_s is None:
        ramp = GeometricRamp(quasi_static_ramp_rate_per_s(model, control, direction,
                                                          frame_length_mm=frame_length_mm))
        control.ramp = ramp
        control.leg_duration_s = 0.5 * ramp.duration_s
    # elements of the square farther than 10 % of its side from its edges
    centres = model.node_X[model.elem_nodes].mean(axis=1)
    lo = 0.5 * (frame_length_mm - fabric_length_mm) * 1e-3 + 0.1 * fabric_length_mm * 1e-3
    hi = L - lo
    interior = square & np.all((centres[:, :2] > lo) & (centres[:, :2] < hi), axis=1)
    return PictureFrameSetup(model, control, square, interior, direction, element_size_mm,
                             frame_length_mm, fabric_length_mm)


@dataclass
class FrameSample:
    time_s: float
    displacement_mm: float
    force_N: float
    shear_rad: float
    """Signed frame shear (negative in a negative test)."""
    fnorm_N_per_m: float
    """Signed normalised force (eq. 1)."""
    square_shear_mean_rad: float
    square_shear_std_deg: float
    """Standard deviation of the shear over the square's interior, degrees."""


def sample(setup_: PictureFrameSetup, solver) -> FrameSample:
    """The test machine's reading at the solver's current output step."""
    c = setup_.control
    t = solver.stats.energies[-1].time_s  # forces and fields are those of the step's start
    d = c.displacement_m(t)
    force = c.crosshead_force_N(d, solver.state.node_force)
    sign = 1.0 if setup_.direction == "positive" else -1.0
    d_mm = d * 1e3
    shear = sign * float(frame_shear_rad(d_mm, setup_.frame_length_mm))
    fnorm = sign * float(normalised_force_N_per_m(force, d_mm, setup_.frame_length_mm,
                                                  setup_.fabric_length_mm))
    interior_shear = solver.fields.shear_rad[setup_.interior]
    return FrameSample(t, d_mm, force, shear, fnorm, float(interior_shear.mean()),
                       float(np.degrees(interior_shear.std())))


def _after_travel(displacement_mm: np.ndarray, fraction: float = 0.1,
                  total_mm: float | None = None) -> np.ndarray:
    """Mask of samples after the first ``fraction`` of the cumulative cross-head travel:
    of ``total_mm`` where given (a test in progress: the planned path), else of the
    samples' own."""
    travel = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(displacement_mm)))])
    return travel >= fraction * (travel[-1] if total_mm is None else total_mm)


QUALITY_LIMITS = QualityLimits(kinetic_to_internal_percent=1.0)
"""The picture frame's quality criteria: it is quasi-static, and its default ramp is
chosen for kinetic/internal < 1 %."""


def _latest(control: FrameControl, records: list[FrameSample], energies) -> dict:
    """The last sample of a test in progress for its checkpoint's meta data (what
    ``drapesim status`` prints): cross-head displacement [mm], force [N], frame shear
    [deg], drapesim.solver.progress_figures of the energy account so far (judged from
    the first 10 % of the planned cross-head travel on, like the finished test), and the
    cross-head displacement from which its ratios are judged so far [mm]."""
    from drapesim.solver import progress_figures

    if not records:
        return {}
    d_mm = np.array([r.displacement_mm for r in records])  # one per energy sample
    after = _after_travel(d_mm, total_mm=1e3 * control.path_length_m)
    figures = progress_figures(energies, after, QUALITY_LIMITS)
    first = figures.pop("ratios_from_sample")
    last = records[-1]
    return {"displacement_mm": last.displacement_mm, "force_N": last.force_N,
            "shear_deg": float(np.degrees(last.shear_rad)), **figures,
            "ratios_from_mm": None if first is None else float(d_mm[first])}


RUN_INPUTS = ("picture_frame.toml", "material.toml")
"""Inputs a picture-frame run keeps beside its results (what resumes it): its options
and its material."""
RUN_OPTIONS = ("direction", "samples", "every_min")
"""The keys of picture_frame.toml that are the run's, not setup()'s arguments."""
SETUP_NAMES = {"max_displacement_mm": "max_displacement_mm_"}
RECORD_FIELDS = tuple(FrameSample.__dataclass_fields__)
"""Columns of the checkpointed samples (FrameSample's fields, in order)."""


def run(fabric: Fabric, direction: str, out_dir, *, element_size_mm: float = 1.0,
        max_displacement_mm_: float | None = None, ramp_rate_per_s: float | None = None,
        unload_fraction: float = 0.0, progress: bool = True, samples: int = 400,
        every_min: float = 10.0, **setup_kwargs) -> dict:
    """Simulate the test, write curve.csv, picture_frame.png, energies.png, final.vtu
    and (last) summary.json in ``out_dir``; returns the summary.

    Through the run harness (drapesim.run): picture_frame.toml (the options, the ramp
    rate resolved) and material.toml beside the results, checkpoint.npz at the start,
    every ``every_min`` minutes and on SIGINT/SIGTERM (RunInterrupted), failure.json
    with last_good.vtu after an instability; ``resume(out_dir)`` continues bitwise."""
    from drapesim.checkpoint import CHECKPOINT_NAME
    from drapesim.io.results import prepare_out_dir
    from drapesim.run import FAILURE_NAME

    su = setup(fabric, direction, element_size_mm=element_size_mm,
               max_displacement_mm_=max_displacement_mm_, ramp_rate_per_s=ramp_rate_per_s,
               unload_fraction=unload_fraction, **setup_kwargs)
    out = prepare_out_dir(out_dir, stale=("summary.json", CHECKPOINT_NAME, FAILURE_NAME))
    # setup()'s own arguments, the ramp rate resolved (so that a resume rebuilds the
    # same test whatever the default), and the run's
    options = {"direction": direction, "samples": samples, "every_min": every_min,
               "element_size_mm": element_size_mm, "max_displacement_mm": max_displacement_mm_,
               "ramp_rate_per_s": su.control.ramp.rate_per_s,
               "unload_fraction": unload_fraction, **setup_kwargs}
    _write_inputs(out, options, fabric)
    return _execute(su, fabric, out, options, progress=progress)


def _write_inputs(out: Path, options: dict, fabric: Fabric) -> None:
    import tomli_w

    from drapesim.io.results import write_text
    from drapesim.materials import fabric_to_toml

    kept = {k: v for k, v in options.items() if v is not None}
    write_text(out / RUN_INPUTS[0], "# resolved options of this run (drapesim "
               "picture-frame)\n" + tomli_w.dumps(kept))
    write_text(out / RUN_INPUTS[1], fabric_to_toml(fabric))


def _digest(out) -> str:
    from drapesim.run import inputs_digest

    return inputs_digest(out, RUN_INPUTS)


def resume(out_dir, *, progress: bool = True) -> dict:
    """Continue the interrupted test in ``out_dir`` from its checkpoint, with the
    options and material it was started with; the results equal those of an
    uninterrupted run (bitwise, same machine and thread count)."""
    import tomllib

    from drapesim.materials import load_material
    from drapesim.run import read_resumable

    out = Path(out_dir)
    arrays, meta = read_resumable(out, "picture-frame", RUN_INPUTS, _digest,
                                  "drapesim picture-frame")
    options = tomllib.loads((out / RUN_INPUTS[0]).read_text(encoding="utf-8"))
    fabric = load_material(out / RUN_INPUTS[1])
    # (the file says max_displacement_mm, setup() max_displacement_mm_)
    setup_args = {SETUP_NAMES.get(k, k): v for k, v in options.items()
                  if k not in RUN_OPTIONS}
    su = setup(fabric, options["direction"], **setup_args)
    return _execute(su, fabric, out, options, progress=progress, checkpoint=(arrays, meta))


def _execute(su: PictureFrameSetup, fabric: Fabric, out: Path, options: dict, *,
             progress: bool, checkpoint=None) -> dict:
    import numba

    from drapesim.checkpoint import CHECKPOINT_NAME, require
    from drapesim.control import check_same_control
    from drapesim.io.results import save_figure, write_json, write_text
    from drapesim.io.vtk import membrane_fields, write_vtu
    from drapesim.post.plots import plot_energies, plot_picture_frame
    from drapesim.run import Harness
    from drapesim.solver import (
        Diagnostics,
        ExplicitSolver,
        SimulationUnstable,
        energy_ratio_maxima,
    )

    direction = su.direction
    records: list[FrameSample] = []
    n_steps = int(np.ceil(su.control.duration_s / su.model.time_step_s))
    # (the picture frame's inputs are command-line options: its remedies name those)
    diagnostics = Diagnostics(
        remedy_beyond_step="the command line sets no step of its own: lower the "
        "time-step safety passed to drapesim.scenarios.picture_frame.run (0.9 or less)",
        remedy_within_step="load more slowly (a smaller --ramp-rate) or refine the mesh "
        "(--element-size)",
        remedy_long_step="a smaller --mass-step-factor")
    solver = ExplicitSolver(su.model, su.control,
                            output_every=max(1, n_steps // options["samples"]),
                            on_output=lambda s, f: records.append(sample(su, s)),
                            diagnostics=diagnostics)

    def payload(solver_):
        table = np.array([[getattr(r, k) for k in RECORD_FIELDS] for r in records],
                         dtype=np.float64).reshape(-1, len(RECORD_FIELDS))
        return ({"records": table},
                {"n_steps": n_steps, "elements": su.model.element_count,
                 "displacement_mm": su.control.displacement_m(solver_.state.time_s) * 1e3,
                 "latest": _latest(su.control, records, solver_.stats.energies)})

    harness = Harness(out, "picture-frame", _digest(out), payload)
    if checkpoint is not None:
        arrays, meta = checkpoint
        path = out / CHECKPOINT_NAME
        if (meta.get("elements"), meta.get("n_steps")) != (su.model.element_count, n_steps):
            raise InputError("checkpoint does not match the test rebuilt from "
                             f"{RUN_INPUTS[0]} ({meta.get('elements')} elements, "
                             f"{meta.get('n_steps')} steps; rebuilt: "
                             f"{su.model.element_count}, {n_steps})", path=path)
        check_same_control(su.control, meta.get("control"), path)
        require(arrays, [f"state.{n}" for n in solver.STATE_ARRAYS]
                + ["stats.energies", "records"], "solver", path)
        solver.restore(arrays, meta["solver"])
        records.extend(FrameSample(*(float(v) for v in row)) for row in arrays["records"])
        harness.resume_from(meta)
    harness.attach(solver, every_min=options["every_min"], resumed=checkpoint is not None)
    try:
        with harness.signals(solver):
            stats = solver.run(progress=progress, description=f"picture frame ({direction})")
    except SimulationUnstable as exc:
        def keep(out_):
            f, x = solver.last_good_fields, solver.last_good_x
            write_vtu(out_ / "last_good.vtu", x, su.model.elem_nodes,
                      {"shear_deg": np.degrees(f.shear_rad), "stitch_damage": f.damage},
                      {"displacement_mm": (x - su.model.node_X) * 1e3})
            return ["last_good.vtu"]

        harness.write_failure(solver, exc, keep)
        raise

    d = np.array([r.displacement_mm for r in records])
    g = np.array([r.shear_rad for r in records])
    fn = np.array([r.fnorm_N_per_m for r in records])
    history = np.maximum.accumulate(np.maximum(g, 0.0))
    law = fabric.shear.fnorm(g, history)
    peak = float(np.max(np.abs(fabric.shear.fnorm(g, history))))
    rmse = 100.0 * float(np.sqrt(np.mean((fn - law) ** 2))) / peak
    e = stats.energies
    after = _after_travel(d)
    ratios = energy_ratio_maxima(e, after)
    limits = QUALITY_LIMITS
    kin = np.array([x.kinetic_J for x in e])
    internal = np.array([x.internal_J for x in e])
    hg = np.array([x.hourglass_J for x in e])
    lines = ["displacement_mm,force_N,shear_rad,fnorm_N_per_m"] + [
        f"{r.displacement_mm:.6g},{r.force_N:.6g},{r.shear_rad:.6g},{r.fnorm_N_per_m:.6g}"
        for r in records]
    write_text(out / "curve.csv", "\n".join(lines) + "\n")
    save_figure(plot_picture_frame(g, fn, fabric.shear, direction, rmse, history),
                out / "picture_frame.png")
    t = np.array([x.time_s for x in e])
    save_figure(plot_energies(t, {"external work": np.array([x.external_J for x in e]),
                                  "internal (stored + damage)": internal, "kinetic": kin,
                                  "hourglass": hg,
                                  "damage dissipation": np.array([x.dissipated_J for x in e])},
                              f"Energy account, picture frame ({direction})"),
                out / "energies.png")
    cell, point = membrane_fields(su.model, solver.state, solver.fields)
    write_vtu(out / "final.vtu", solver.state.node_x, su.model.elem_nodes, cell, point)
    std_interior = np.array([r.square_shear_std_deg for r in records])
    summary = {
        "direction": direction,
        "element_size_mm": su.element_size_mm,
        "elements": su.model.element_count,
        "yarn_modulus_factor": su.model.yarn_modulus_factor,
        "selective_mass_step_factor": (su.model.selective_mass.step_factor
                                       if su.model.selective_mass is not None else 1.0),
        "steps": stats.steps,
        "wall_s": harness.wall_s(),
        "solver_wall_s": stats.wall_s,
        "ns_per_element_cycle": stats.ns_per_element_cycle(su.model.element_count),
        "threads": numba.get_num_threads(),
        "resumed": checkpoint is not None,
        "code": harness.code,
        "rmse_percent": rmse,
        "max_shear_rad": float(g[np.argmax(np.abs(g))]),
        "energy_balance_error_percent": ratios["balance_error_percent"],
        "kinetic_to_internal_max_percent": ratios["kinetic_to_internal_max_percent"],
        "hourglass_to_internal_max_percent": ratios["hourglass_to_internal_max_percent"],
        "ratios_from_displacement_mm": (None if ratios["ratios_from_sample"] is None
                                        else float(d[ratios["ratios_from_sample"]])),
        "kinetic_to_internal_max_at_displacement_mm": (
            None if ratios["kinetic_to_internal_max_sample"] is None
            else float(d[ratios["kinetic_to_internal_max_sample"]])),
        "limits": limits.as_dict(),
        "warnings": limits.warnings(ratios),
        "square_shear_std_deg_max": float(std_interior[after].max()),
        "time_step_s": su.model.time_step_s,
        "duration_s": su.control.duration_s,
        "ramp_rate_per_s": su.control.ramp.rate_per_s,
        "added_mass_percent": su.model.added_mass_percent,
        "max_displacement_mm": su.control.max_displacement_m * 1e3,
        "unload_fraction": su.control.unload_fraction,
        "stitch_damage_interior_mean": float(solver.fields.damage[su.interior].mean()),
        "material": fabric.name,
        "files": ["curve.csv", "picture_frame.png", "energies.png", "final.vtu"],
    }
    write_json(out / "summary.json", summary)
    harness.complete()
    return summary
