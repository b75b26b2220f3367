"""What a forming run records: the histories at output steps, and at each frame the
ParaView files, maps, grids and the summary's statistics per ply."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from drapesim.config import FormConfig
from drapesim.forming.setup import FormingSetup
from drapesim.forming.tools import hole_of, punch_radius_m
from drapesim.materials import Fabric
from drapesim.post.statistics import shear_statistics


def _punch_label(punch_mm: float) -> str:
    return f"{punch_mm:g}mm"


def defect_criteria(config: FormConfig, fabric: Fabric):
    """The defect classification's thresholds from the [defects] settings; the positive
    onset defaults to the material's stitch damage onset."""
    from drapesim.post.defects import DefectCriteria

    d = config.defects
    negative = math.radians(d.negative_locking_deg)
    if d.positive_onset_deg is not None:
        positive = math.radians(d.positive_onset_deg)
    elif fabric.shear.stitch is not None:
        positive = fabric.shear.stitch.damage_onset_rad
    else:
        positive = negative
    return DefectCriteria(positive_onset_rad=positive, negative_locking_rad=negative,
                          wrinkling_threshold=d.wrinkling_threshold,
                          concave_family=config.blank.concave_face_family)


POLE_RADIUS_MM = 10.0
"""Reference radius of the elements whose mean shear is the pole's (at least the four
elements around the axis)."""
CORNER_SIZE_MM = 50.0
"""Side of the square at each blank corner whose elements are the flange corners: on
the diagonals, away from the draw-in bands along the yarns through the punch axis."""


def region_shear(ply_shear_deg: np.ndarray, reference_centres_m: np.ndarray,
                 setup: FormingSetup) -> dict:
    """Shear of a ply's pole and flange corners for the summary (degrees, signed).

    ply_shear_deg [E]; reference_centres_m [E, 3] the elements' reference centres.
    ``shear_deg_at_pole``: mean over the elements within POLE_RADIUS_MM of the axis
    (in the reference); ``shear_deg_at_corners``: mean, min and max over the elements
    in the CORNER_SIZE_MM squares at the four blank corners (a polygonal outline: at
    its convex corners).
    """
    h_mm = setup.config.mesh.element_size_mm
    xy_mm = reference_centres_m[:, :2] * 1e3
    r = np.hypot(xy_mm[:, 0], xy_mm[:, 1])
    pole = r <= max(POLE_RADIUS_MM, 0.75 * h_mm)
    # the squares of that side at the outline's convex corners (a square blank's four:
    # where |x| and |y| ≥ half its side − the square's, the differences exact)
    side = max(CORNER_SIZE_MM, h_mm)
    corner = np.zeros(len(xy_mm), dtype=bool)
    for vertex in convex_corners_mm(setup.config.blank.outline()):
        corner |= np.max(np.abs(xy_mm - vertex), axis=1) <= side
    c = ply_shear_deg[corner]
    corners = ({"mean": float(np.mean(c)), "min": float(np.min(c)), "max": float(np.max(c))}
               if c.size else {"mean": None, "min": None, "max": None})
    return {"shear_deg_at_pole": float(np.mean(ply_shear_deg[pole])),
            "shear_deg_at_corners": corners}


def convex_corners_mm(outline) -> list[tuple[float, float]]:
    """The corners of a counter-clockwise polygon whose interior angle is below 180°."""
    n = len(outline)
    out = []
    for i in range(n):
        (ax, ay), (bx, by), (cx, cy) = outline[i - 1], outline[i], outline[(i + 1) % n]
        if (bx - ax) * (cy - by) - (by - ay) * (cx - bx) > 0:
            out.append((bx, by))
    return out


def ply_grids(setup: FormingSetup) -> list:
    """The 10 mm GSA grid of each ply located in its reference mesh (post.grid)."""
    from drapesim.mesh import yarn_directions
    from drapesim.post.grid import track_grid

    m = setup.model
    grids = []
    for (e0, e1), ply in zip(setup.ply_element_ranges, setup.config.layup(), strict=True):
        g1, g2 = yarn_directions(ply.orientation_deg, ply.stitch_angle_deg)
        grids.append(track_grid(m.node_X, m.elem_nodes[e0:e1], g1, g2))
    return grids


@dataclass
class Recorder:
    """Histories and frame outputs of a forming run."""

    setup: FormingSetup
    out: object
    frame_steps: dict[int, float]
    progress_every: int = 1
    rows: list = field(default_factory=list)
    frames: list = field(default_factory=list)
    pvd: list = field(default_factory=list)
    grids: list = field(default_factory=list)
    stitch_directions: list = field(default_factory=list)
    """Stitch direction S of each ply in the reference plane (unit, [3])."""

    def __post_init__(self):
        from drapesim.mesh import yarn_directions

        self.stitch_directions = []
        for ply in self.setup.config.layup():
            g1, g2 = (np.asarray(g, dtype=float)
                      for g in yarn_directions(ply.orientation_deg, ply.stitch_angle_deg))
            self.stitch_directions.append((g1 + g2) / np.linalg.norm(g1 + g2))

    def __call__(self, solver, fields) -> None:
        su = self.setup
        e = solver.stats.energies[-1]
        t = e.time_s
        st, state = su.stage, solver.state
        self.rows.append((t, su.motion.offset_m(t) * 1e3, st.punch_force_N(state),
                          su.control.blank_holder_force_N(t),
                          st.platen_travel_m(state) * 1e3, e))
        step = solver.state.step - 1
        if step in self.frame_steps:
            self.write_frame(solver, fields, self.frame_steps[step])

    def write_frame(self, solver, fields, punch_mm: float) -> None:
        from drapesim.io.results import save_figure, write_text
        from drapesim.io.vtk import write_vtu
        from drapesim.post import defects
        from drapesim.post.grid import grid_csv, gsa_shear_deg
        from drapesim.post.maps import defect_map, top_view_map

        su, m, s = self.setup, self.setup.model, solver.state
        st, parts = su.stage, s.parts
        contact_N = (parts["punch"].normal_force + parts["lower"].normal_force
                     + parts["upper"].normal_force)
        for name, pair in st.plyply_contacts():
            np.add.at(contact_N, pair.slave_nodes, parts[name].normal_force)
        area = st.upper.node_area_m2
        shear_deg = np.degrees(fields.shear_rad)
        centres = s.node_x[m.elem_nodes].mean(axis=1)
        reference_centres = m.node_X[m.elem_nodes].mean(axis=1)
        hole = hole_of(su.config)[0]
        formed = np.hypot(centres[:, 0], centres[:, 1]) < hole
        plies = []
        punch = su.stage.punch.tool
        outlines = [(1e3 * punch_radius_m(punch.shape, punch.pose.origin_m[:2]), "punch"),
                    (1e3 * hole, "hole")]
        lim = float(np.max(np.abs(shear_deg))) or 1.0
        # each ply's positive onset is its own material's stitch damage onset
        ply_criteria = [defect_criteria(su.config, f) for f in su.ply_fabrics]
        criteria = ply_criteria[0]
        classes = np.concatenate([
            defects.classify(fields.shear_rad[e0:e1], fields.strain[e0:e1], c)
            for (e0, e1), c in zip(su.ply_element_ranges, ply_criteria, strict=True)])
        faces_w = defects.face_wrinkling_strain(fields.strain, criteria.concave_family)
        g_concave = criteria.concave_family
        face_labels = (f"convex face (yarns G{3 - g_concave})",
                       f"concave face, punch side (yarns G{g_concave})")
        for k, ((e0, e1), (n0, n1)) in enumerate(zip(su.ply_element_ranges,
                                                     su.ply_node_ranges, strict=True)):
            name = f"ply{k + 1}_{_punch_label(punch_mm)}"
            quads = m.elem_nodes[e0:e1] - n0
            cell = {"shear_deg": shear_deg[e0:e1],
                    "fibre_strain_1": fields.strain[e0:e1, 0],
                    "fibre_strain_2": fields.strain[e0:e1, 1],
                    "stitch_damage": fields.damage[e0:e1],
                    "yarn_direction_1": fields.directions[e0:e1, 0],
                    "yarn_direction_2": fields.directions[e0:e1, 1],
                    "wrinkling_strain_convex": faces_w[e0:e1, 0],
                    "wrinkling_strain_concave": faces_w[e0:e1, 1],
                    "defect_convex": classes[e0:e1, 0].astype(np.int32),
                    "defect_concave": classes[e0:e1, 1].astype(np.int32)}
            point = {"displacement_mm": (s.node_x[n0:n1] - m.node_X[n0:n1]) * 1e3,
                     "contact_force_N": contact_N[n0:n1],
                     "contact_pressure_kPa": contact_N[n0:n1] / area[n0:n1] * 1e-3}
            write_vtu(self.out / f"{name}.vtu", s.node_x[n0:n1], quads, cell, point)
            self.pvd.append((punch_mm, k, f"{name}.vtu"))
            save_figure(top_view_map(
                s.node_x[n0:n1], quads, shear_deg[e0:e1], limit=lim,
                title=f"Signed shear angle, ply {k + 1}, punch {punch_mm:g} mm",
                label="shear angle γ [deg]", outlines_mm=outlines),
                self.out / f"shear_{name}.png")
            save_figure(defect_map(
                s.node_x[n0:n1], quads, classes[e0:e1],
                title=f"Defects, ply {k + 1}, punch {punch_mm:g} mm (meso: wrinkling "
                      f"strain ≤ {criteria.wrinkling_threshold:g}; macro: excessive shear "
                      "with compression)",
                face_labels=face_labels, outlines_mm=outlines),
                self.out / f"defects_{name}.png")
            grid = self.grids[k]
            grid_x = grid.positions_m(s.node_x)
            write_text(self.out / f"grid_{name}.csv",
                       grid_csv(grid.row, grid.col, grid_x,
                                gsa_shear_deg(grid.row, grid.col, grid_x)))
            sel = formed[e0:e1]
            damaged = fields.damage[e0:e1] > 0.0
            ply_shear = shear_deg[e0:e1]
            plies.append({
                "shear_deg": shear_statistics(ply_shear),
                "shear_deg_in_hole": shear_statistics(ply_shear[sel]),
                **region_shear(ply_shear, reference_centres[e0:e1], self.setup),
                "fibre_strain_min": [float(fields.strain[e0:e1, 0].min()),
                                     float(fields.strain[e0:e1, 1].min())],
                "stitch_damaged_area_mm2": float(np.sum(m.elem_area0[e0:e1][damaged]) * 1e6),
                "defects": defects.defect_areas_mm2(classes[e0:e1], m.elem_area0[e0:e1]),
                "defects_by_quadrant": defects.defect_areas_by_quadrant(
                    classes[e0:e1], m.elem_area0[e0:e1], defects.stitch_quadrant(
                        reference_centres[e0:e1, :2], self.stitch_directions[k])),
            })
        self.frames.append({"punch_mm": punch_mm, "punch_force_N": st.punch_force_N(s),
                            "blank_holder_force_N": su.control.blank_holder_force_N(
                                solver.stats.energies[-1].time_s),
                            "plies": plies})


HISTORY_COLUMNS = ("time_s", "punch_mm", "punch_force_N", "blank_holder_force_N",
                   "platen_z_mm", "input_J", "internal_J", "kinetic_J", "hourglass_J",
                   "viscous_J", "contact_J", "balance_error_percent",
                   "kinetic_to_internal_percent")
"""Columns of history.csv: one row per output step. The blank-holder force is the
schedule's; platen_z_mm the force-controlled platen's travel from its start (+ up);
kinetic_to_internal_percent is empty (not applicable) until the internal energy has reached
0.01 % of its largest value (drapesim.solver.ratio_window)."""


def history_csv(rows) -> str:
    """The run's histories (``Recorder.rows``) as CSV text with HISTORY_COLUMNS."""
    from drapesim.solver import ratio_window

    lines = [",".join(HISTORY_COLUMNS)]
    meaningful = ratio_window([r[5] for r in rows], np.ones(len(rows), dtype=bool))
    for (t, punch_mm, punch_N, bhf_N, platen_mm, e), judged in zip(rows, meaningful,
                                                                   strict=True):
        ratio = f"{100.0 * e.kinetic_J / e.judged_internal_J:.6g}" if judged else ""
        lines.append(",".join([f"{t:.9g}", f"{punch_mm:.6g}", f"{punch_N:.6g}",
                               f"{bhf_N:.6g}", f"{platen_mm:.6g}", f"{e.input_J:.6g}",
                               f"{e.internal_J:.6g}", f"{e.kinetic_J:.6g}",
                               f"{e.hourglass_J:.6g}", f"{e.viscous_J:.6g}",
                               f"{e.contact_J:.6g}", f"{e.balance_error_percent:.6g}",
                               ratio]))
    return "\n".join(lines) + "\n"
