"""A forming configuration built into its model, tools, contacts and motion."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drapesim.config import FormConfig
from drapesim.contact.plyply import PlyPlyContact
from drapesim.contact.shapes import Pose, Tool
from drapesim.contact.tool import ToolContact
from drapesim.control import FlangeDamping, ForceControl, PrescribedMotion, ToolControl
from drapesim.errors import InputError
from drapesim.forming.motion import (
    CLAMP_FRACTION,
    PunchMotion,
    TableMotion,
    punch_table,
    punch_time_s,
)
from drapesim.forming.stage import FormingStage
from drapesim.forming.tools import (
    hole_of,
    platen_tool,
    punch_direction,
    punch_radius_m,
    punch_shape_of,
)
from drapesim.materials import Fabric
from drapesim.mesh import outline_cells, outline_ply_mesh, square_ply_mesh
from drapesim.model import Model, build_model


@dataclass(frozen=True)
class FormingSetup:
    """A forming case: the Model, the stage that adds the tools and contacts to the
    step, the Control that drives them (``motion``: the punch's travel), and which
    elements and nodes are whose ply."""

    config: FormConfig
    fabric: Fabric
    model: Model
    stage: FormingStage
    control: ToolControl
    motion: PunchMotion | TableMotion
    ply_element_ranges: list[tuple[int, int]]
    ply_node_ranges: list[tuple[int, int]]

    @property
    def ply_fabrics(self) -> list[Fabric]:
        """The material of each ply from the top."""
        return [self.model.fabric_of_ply(k) for k in range(len(self.ply_element_ranges))]

    def solver(self, duration_s: float | None = None, **options):
        """An ExplicitSolver of this case at its start, run to the end of the motion or
        to ``duration_s`` [s] (``options``: ExplicitSolver's)."""
        import dataclasses

        from drapesim.solver import ExplicitSolver

        control = (self.control if duration_s is None
                   else dataclasses.replace(self.control, duration_s=duration_s))
        return ExplicitSolver(self.model, control, stages=[self.stage], **options)


def element_count(config: FormConfig) -> int:
    """Elements of the model ``build`` makes of ``config`` (all plies), without building
    it: for the memory estimate before anything is allocated."""
    if config.blank.outline_mm is not None:
        _, _, keep = outline_cells(_outline_m(config), config.mesh.element_size_mm * 1e-3)
        return config.blank.plies * int(keep.sum())
    n = max(1, int(round(config.blank.size_mm / config.mesh.element_size_mm)))
    return config.blank.plies * n * n


def _outline_m(config: FormConfig) -> np.ndarray:
    """The blank's outline [k, 2] in metres, counter-clockwise."""
    return np.asarray(config.blank.outline(), dtype=float) * 1e-3


def ply_mesh(config: FormConfig, ply, z_m: float):
    """One ply's mesh: the square of blank.size_mm, or the polygon of blank.outline_mm.
    (The square keeps its own path: its element count is rounded in mm, the outline's
    in metres, which can part where size / element size falls on a half.)"""
    h = config.mesh.element_size_mm * 1e-3
    if config.blank.outline_mm is None:
        return square_ply_mesh(config.blank.size_mm * 1e-3, h,
                               orientation_deg=ply.orientation_deg,
                               stitch_angle_deg=ply.stitch_angle_deg, z_m=z_m)
    return outline_ply_mesh(_outline_m(config), h, orientation_deg=ply.orientation_deg,
                            stitch_angle_deg=ply.stitch_angle_deg, z_m=z_m)


def ply_fabrics(config: FormConfig, fabric: Fabric) -> list[Fabric]:
    """The material of each ply from the top: [[plies]]' material where given (one
    object per distinct name or file), else ``fabric`` (the run's [material]). The plies
    must share the thickness and, where the tools press through it, the compaction law:
    the contacts take one of each."""
    from drapesim.materials import load_material

    loaded: dict[str, Fabric] = {}
    fabrics = []
    for k, ply in enumerate(config.layup()):
        if ply.material is None:
            fabrics.append(fabric)
            continue
        if ply.material not in loaded:
            loaded[ply.material] = load_material(ply.material)
        other = loaded[ply.material]
        field = f"plies[{k}].material"
        if other.thickness_m != fabric.thickness_m:
            raise InputError(f"ply {k + 1}'s material {other.name} is "
                             f"{other.thickness_m * 1e3:g} mm thick, the run's "
                             f"{fabric.name} {fabric.thickness_m * 1e3:g} mm: the plies "
                             "must share the thickness (the contacts take one)", field=field)
        if config.tools.fabric_compaction and not _same_compaction(other, fabric):
            raise InputError(f"ply {k + 1}'s material {other.name} has another compaction "
                             f"law ([compaction]) than the run's {fabric.name}: the plies "
                             "must share it (the tools press the stack through one)",
                             field=field)
        fabrics.append(other)
    return fabrics


def _same_compaction(a: Fabric, b: Fabric) -> bool:
    if a.compaction is None or b.compaction is None:
        return a.compaction is b.compaction
    return bool(np.array_equal(a.compaction.kernel_args(), b.compaction.kernel_args()))


def build(config: FormConfig, fabric: Fabric) -> FormingSetup:
    """Meshes, model, tools and stage of a forming configuration."""
    t = fabric.thickness_m
    fabrics = ply_fabrics(config, fabric)
    tools = config.tools
    punch_shape, punch_xy_m, punch_field = punch_shape_of(config)
    reach_mm = 2e3 * punch_radius_m(punch_shape, punch_xy_m)
    radius_hole, fillet = hole_of(config)
    if reach_mm + 2 * config.blank.plies * t * 1e3 >= 2e3 * radius_hole:
        raise InputError(f"the punch ({reach_mm:g} mm across its axis) with "
                         f"{config.blank.plies} plies of {t * 1e3:g} mm does not fit "
                         f"through the {2e3 * radius_hole:g} mm hole",
                         field=punch_field)
    h = config.mesh.element_size_mm * 1e-3
    n_plies = config.blank.plies
    compaction = fabric.compaction if tools.fabric_compaction else None
    # the tools touch the outer plies' mid-surfaces at half a ply's thickness: the
    # unloaded one with a compaction law (they start in contact without pressure)
    # (a clearance of 1e-9 of it, so that rounding does not start the stack under a
    # pressure of 1e-12 Pa, whose energies of 1e-30 J would read as a balance error)
    half = (0.5 * (1.0 + 1e-9) * compaction.free_thickness_m if compaction is not None
            else 0.5 * t)
    meshes = [ply_mesh(config, ply, half + (n_plies - k - 1) * t)
              for k, ply in enumerate(config.layup())]
    stack_top_m = 2.0 * half + (n_plies - 1) * t
    num = config.numerics
    factor = yarn_modulus_factor(config, fabric)
    target = num.mass_scaling_time_step_us * 1e-6 if num.mass_scaling_time_step_us else None
    model = build_model(meshes, fabric, ply_fabrics=fabrics,
                        hourglass_coefficient=num.hourglass_coefficient,
                        safety=num.time_step_safety, bulk_viscosity=num.bulk_viscosity,
                        hourglass_out_of_plane=num.hourglass_out_of_plane,
                        target_time_step_s=target,
                        yarn_modulus_factor=factor,
                        selective_mass_step_factor=selective_mass_factor(config, fabric))
    n = model.node_count
    # the punch's lowest point starts on the top ply (for the hemisphere: its apex)
    punch = Tool(punch_shape, Pose((punch_xy_m[0], punch_xy_m[1],
                                    stack_top_m + punch_shape.support_local((0.0, 0.0, -1.0)))),
                 direction=punch_direction(config), name="punch")
    lower = platen_tool(config, "die", 0.0)
    upper = platen_tool(config, "blank_holder", stack_top_m)
    duration = punch_time_s(config)
    clamp_s = CLAMP_FRACTION * duration / (1 - CLAMP_FRACTION)
    travel = punch_table(config)
    pr = config.process
    motion = (PunchMotion.of_duration(pr.punch_stroke_mm * 1e-3, clamp_s, duration,
                                      pr.punch_ramp_start_level, pr.punch_ramp_stop_level,
                                      pr.punch_ramp_rate_exponent) if travel is None
              else TableMotion.of_table(travel, clamp_s))
    table = np.array(config.process.blank_holder_force, dtype=float)
    mu_tool = config.process.friction_tool_fabric
    node_area = np.bincount(model.elem_nodes.ravel(),
                            weights=np.repeat(0.25 * model.elem_area0, 4), minlength=n)
    law = compaction.kernel_args() if compaction is not None else np.zeros(5)

    mu_punch = config.process.friction_punch_fabric
    mu_punch = mu_tool if mu_punch is None else mu_punch

    e_off = np.cumsum([0] + [m.element_count for m in meshes])
    n_off = np.cumsum([0] + [m.node_count for m in meshes])
    # the punch and the blank holder come from above, onto ply 1; the die lies under
    # the last ply: each tool touches the outer ply on its side only
    top_ply = (int(n_off[0]), int(n_off[1]))
    bottom_ply = (int(n_off[-2]), int(n_off[-1]))

    def tool_contact(tool, nodes, mu=mu_tool):
        return ToolContact(tool, mu, n, node_area_m2=node_area, compaction=law,
                           nodes=nodes)

    ply_pairs = []
    for k in range(len(meshes) - 1):
        # ply k lies above ply k + 1: a slave above its master sits on the master's
        # normal side (+1), one below on the other (−1)
        for slave, master, side in ((k, k + 1, 1.0), (k + 1, k, -1.0)):
            ply_pairs.append(PlyPlyContact(
                slave_nodes=np.arange(n_off[slave], n_off[slave + 1], dtype=np.int64),
                master_elem_nodes=np.ascontiguousarray(
                    model.elem_nodes[e_off[master]:e_off[master + 1]]),
                friction=config.process.friction_fabric_fabric, element_size_m=h,
                node_count=n, side=side, contact_distance_m=t,
                geometry_every=num.contact_geometry_every,
                implicit=num.plyply_contact_implicit,
                # updated every step, no slot is needed for a contact not yet begun: a
                # margin would only let such elements take the MAX_ACTIVE slots
                geometry_margin_m=(GEOMETRY_MARGIN * t if num.contact_geometry_every > 1
                                   else 0.0)))
    stage = FormingStage(
        punch=tool_contact(punch, top_ply, mu_punch), lower=tool_contact(lower, bottom_ply),
        upper=tool_contact(upper, top_ply), contact_offset_m=0.5 * t, alpha=num.contact_penalty,
        damping=num.contact_damping, ply_pairs=ply_pairs,
        plyply_alpha=num.plyply_contact_penalty, stick_alpha=num.contact_stick_penalty,
        implicit_sweeps=implicit_sweeps(num, factor))
    punch_motion = PrescribedMotion("punch", tuple(0.0 - c for c in punch.direction), motion)
    control = ToolControl(
        duration_s=motion.duration_s, punch=punch_motion,
        blank_holder=ForceControl("upper", tuple(0.0 - c for c in upper.direction),
                                  punch_motion,
                                  travel_m=table[:, 0] * 1e-3, force_N=table[:, 1],
                                  ramp_s=motion.clamp_s,
                                  mass_kg=tools.blank_holder_mass_kg),
        flange_damping=FlangeDamping(num.flange_damping_per_s, (
            num.flange_damping_from_mm * 1e-3 if num.flange_damping_from_mm
            else radius_hole + fillet)))
    if tools.compaction_areal_density and compaction is not None:
        stage.use_areal_density(model.element_count, node_area)
    if num.flange_damping_per_s * model.time_step_s > 0.1:
        raise InputError(f"flange damping of {num.flange_damping_per_s:g} /s is too strong for "
                         f"the time step of {model.time_step_s * 1e6:.3g} µs: keep "
                         "rate × step below 0.1", field="numerics.flange_damping_per_s")
    return FormingSetup(config, fabric, model, stage, control, motion,
                        [(int(a), int(b)) for a, b in zip(e_off[:-1], e_off[1:], strict=True)],
                        [(int(a), int(b)) for a, b in zip(n_off[:-1], n_off[1:], strict=True)])


GEOMETRY_MARGIN = 0.1
"""Between ply–ply geometry updates, elements up to this share of the contact distance
beyond it keep their slot (at the 1 mm reference step, 40 µm in ten steps is a closing
speed of 10 m/s; at f = 0.1's step, about three times longer, 3.3 m/s at 1 mm and
1.7 m/s at 10 mm elements; the reference case's energy balance, ≤ 0.05 %, shows no
missed contact)."""


IMPLICIT_SWEEPS_BELOW_0_1 = 3
"""Gauss–Seidel sweeps of the implicit contact by default for a yarn modulus factor
below 0.1 (at 0.1 and above one sweep is stable and cheaper: docs/decisions.md)."""


DEFAULT_YARN_MODULUS_FACTOR = 0.1
"""The yarn stiffness scaling of forming with the compaction law (docs/decisions.md)."""


def yarn_modulus_factor(config: FormConfig, fabric: Fabric) -> float:
    """The run's yarn modulus factor: the configured one, else DEFAULT_YARN_MODULUS_FACTOR
    where the tools press the fabric through its compaction law and 1 (the plain
    explicit scheme) with the stiff penalty or with selective mass scaling. A factor
    below 1 with the stiff penalty is refused: its implicit correction has no rule for
    contacts that close within a step, and a clamped stack then chatters apart (balance
    errors past 100 % at 10 mm)."""
    compliant = config.tools.fabric_compaction and fabric.compaction is not None
    factor = config.numerics.yarn_modulus_factor
    selective = config.numerics.selective_mass_step_factor > 1.0
    if factor is None:
        # one way to lengthen the step at a time: with the selective mass scaling the
        # yarns keep their stiffness
        return DEFAULT_YARN_MODULUS_FACTOR if compliant and not selective else 1.0
    if factor < 1.0 and selective:
        raise InputError(f"a yarn modulus factor below 1 (got {factor:g}) and selective "
                         "mass scaling lengthen the step in two ways at once, which has "
                         "not been verified: use one (numerics.selective_mass_step_factor "
                         "= 1, or yarn_modulus_factor = 1)",
                         field="numerics.yarn_modulus_factor")
    if factor < 1.0 and not compliant:
        raise InputError(f"a yarn modulus factor below 1 (got {factor:g}) needs the tools "
                         "to press the fabric through its compaction law "
                         "(tools.fabric_compaction = true and a material with "
                         "[compaction]); with the stiff penalty set it to 1",
                         field="numerics.yarn_modulus_factor")
    return factor


def selective_mass_factor(config: FormConfig, fabric: Fabric) -> float:
    """The run's selective mass scaling step factor (1: off); above 1 it needs the
    compaction law, as a yarn modulus factor below 1 does (yarn_modulus_factor)."""
    factor = config.numerics.selective_mass_step_factor
    compliant = config.tools.fabric_compaction and fabric.compaction is not None
    if factor > 1.0 and not compliant:
        raise InputError(f"a selective mass step factor above 1 (got {factor:g}) needs "
                         "the tools to press the fabric through its compaction law "
                         "(tools.fabric_compaction = true and a material with "
                         "[compaction]); with the stiff penalty set it to 1",
                         field="numerics.selective_mass_step_factor")
    return factor


def implicit_sweeps(numerics, factor: float) -> int:
    """Sweeps of the implicit normal contact per step for the yarn modulus factor
    ``factor``: the configured number, else 1 for a factor of 0.1 or more and
    IMPLICIT_SWEEPS_BELOW_0_1 below."""
    if numerics.implicit_contact_sweeps is not None:
        return numerics.implicit_contact_sweeps
    return 1 if factor >= 0.1 else IMPLICIT_SWEEPS_BELOW_0_1
