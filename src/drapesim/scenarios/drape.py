"""`drapesim drape`: the kinematic (and energy-based) drape of a forming configuration's
plies on its punch (spec §9, drapesim.drape), with the forming run's file conventions.

The net is laid on the punch at the end of a full stroke: the hemisphere's equator in
the flange plane z = 0, its apex (the first contact point, under the blank centre) at
z = −R. The spacing is the GSA grid's 10 mm, or the element size where that is finer,
adjusted so that an even number of cells tiles the blank (the blank centre is a node).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from drapesim.config import FormConfig
from drapesim.drape import (
    Net,
    SphereCap,
    ToolSurface,
    drape_net,
    min_energy_pre_shear_deg,
    net_shear_energy_J,
)
from drapesim.materials import Fabric
from drapesim.mesh import yarn_directions

GSA_SPACING_MM = 10.0
DRAPE_CSV_HEADER = "row,col,x_mm,y_mm,z_mm,shear_deg,on_tool"


def net_spacing_mm(config: FormConfig) -> tuple[float, int]:
    """(spacing in mm, cells per side of the net, even): the net spans the blank's side,
    or for a polygonal outline the square round the press axis that holds it."""
    wanted = min(GSA_SPACING_MM, config.mesh.element_size_mm)
    side = 2.0 * max(max(abs(x), abs(y)) for x, y in config.blank.outline())
    cells = max(2, 2 * int(round(side / (2.0 * wanted))))
    return side / cells, cells


def punch_surface(config: FormConfig):
    """The punch at the end of its stroke, as a drape surface: the hemisphere of
    [tools] as the exact SphereCap; a [[tool]] punch as a ToolSurface, placed as
    `drapesim form` places it with its lowest point at z = −stroke."""
    entry = next((e for e in config.tool if e.role == "punch"), None)
    if entry is None:
        radius = 0.5 * config.tools.punch_diameter_mm * 1e-3
        return SphereCap(centre=np.array([0.0, 0.0, 0.0]), radius_m=radius,
                         pole=np.array([0.0, 0.0, -1.0]))
    from drapesim.contact.shapes import Pose, Tool
    from drapesim.forming.tools import punch_shape_of

    shape, xy, _ = punch_shape_of(config)
    low = -config.process.punch_stroke_mm * 1e-3
    tool = Tool(shape, Pose((xy[0], xy[1], low + shape.support_local((0.0, 0.0, -1.0)))),
                name="punch")
    return ToolSurface(tool, pole=np.array([0.0, 0.0, -1.0]), axis_xy=xy)


def punch_description(config: FormConfig) -> str:
    """The punch in words, for the summary."""
    entry = next((e for e in config.tool if e.role == "punch"), None)
    if entry is None:
        return f"hemisphere of {config.tools.punch_diameter_mm:g} mm"
    if entry.shape == "stl":
        return f"{entry.shape} punch ({Path(entry.file).name})"
    return f"{entry.shape} punch"


def drape_plies(config: FormConfig, fabric: Fabric, *, pre_shear_deg: float = 0.0,
                min_energy: bool = False, surface=None) -> tuple[list[Net], float]:
    """One net per ply and the wall time of the draping alone (s), on ``surface`` (by
    default the configuration's punch_surface)."""
    import numba

    spacing_mm, cells = net_spacing_mm(config)
    surface = punch_surface(config) if surface is None else surface
    # the net asks the tool one point at a time: on one thread a call does not wait
    # for the others to wake (on a loaded machine that made the drape ten times slower)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return _drape_plies(config, fabric, surface, spacing_mm, cells, pre_shear_deg,
                            min_energy)
    finally:
        numba.set_num_threads(threads)


def _drape_plies(config, fabric, surface, spacing_mm, cells, pre_shear_deg, min_energy):
    from drapesim.forming.setup import ply_fabrics

    start = surface.apex
    nets = []
    wall0 = time.perf_counter()
    cache: dict[tuple, tuple[float, Net]] = {}
    for ply, ply_fabric in zip(config.layup(), ply_fabrics(config, fabric), strict=True):
        orientation = ply.orientation_deg
        g1, g2 = yarn_directions(orientation, ply.stitch_angle_deg)

        def lay(pre, g1=g1, g2=g2):
            return drape_net(surface, start, g1, g2, spacing_m=spacing_mm * 1e-3,
                             rows=cells + 1, cols=cells + 1,
                             start_index=(cells // 2, cells // 2), pre_shear_deg=pre)

        if min_energy:
            # plies of one orientation, stitch angle and material share their net
            key = (orientation, ply.stitch_angle_deg, id(ply_fabric))
            if key not in cache:
                cache[key] = min_energy_pre_shear_deg(lay, ply_fabric.shear)
            net = cache[key][1]
        else:
            net = lay(pre_shear_deg)
        # (a polygonal outline covers the hole, so the net on the punch lies within it)
        nets.append(net)
    return nets, time.perf_counter() - wall0


def drape_csv(net: Net) -> str:
    """The net as a grid file: the forming grids' columns plus on_tool; positions and
    shear empty beyond the net's reach (compare-grid skips those points)."""
    lines = [DRAPE_CSV_HEADER]
    for r, c, p, g, on in zip(net.row, net.col, net.xyz_m * 1e3, net.shear_deg,
                              net.on_tool, strict=True):
        if not on:
            lines.append(f"{int(r)},{int(c)},,,,,0")
            continue
        shear = f"{g:.4f}" if math.isfinite(g) else ""
        lines.append(f"{int(r)},{int(c)},{p[0]:.4f},{p[1]:.4f},{p[2]:.4f},{shear},1")
    return "\n".join(lines) + "\n"


def run(config: FormConfig, fabric: Fabric, out: Path, *, pre_shear_deg: float = 0.0,
        min_energy: bool = False) -> dict:
    """Drape every ply and write grid_ply<k>.csv, ply<k>.vtu, shear_ply<k>.png and
    summary.json (last) to ``out`` (an owned folder). Returns the summary."""
    from drapesim.io.results import save_figure, write_json, write_text
    from drapesim.io.vtk import write_vtu
    from drapesim.post.maps import top_view_map
    from drapesim.post.statistics import shear_statistics

    surface = punch_surface(config)
    nets, wall_s = drape_plies(config, fabric, pre_shear_deg=pre_shear_deg,
                               min_energy=min_energy, surface=surface)
    if isinstance(surface, SphereCap):
        radius_mm = 1e3 * surface.radius_m
    else:
        from drapesim.forming.tools import punch_radius_m

        radius_mm = 1e3 * punch_radius_m(surface.tool.shape, surface.axis_xy)
    from drapesim.forming.setup import ply_fabrics

    plies = []
    for k, (net, ply_fabric) in enumerate(zip(nets, ply_fabrics(config, fabric),
                                              strict=True), start=1):
        write_text(out / f"grid_ply{k}.csv", drape_csv(net))
        quads = net.quads()
        points = np.where(net.on_tool[:, None], net.xyz_m, 0.0)
        cell_shear = np.nanmean(net.shear_deg[quads], axis=1) if quads.size else np.zeros(0)
        write_vtu(out / f"ply{k}.vtu", points, quads, {"shear_deg": cell_shear},
                  {"shear_deg": np.nan_to_num(net.shear_deg),
                   "on_tool": net.on_tool.astype(np.int8)})
        if quads.size:
            save_figure(top_view_map(points, quads, cell_shear,
                                     title=f"Drape, ply {k}: pre-shear "
                                           f"{net.pre_shear_deg:+.2f}°",
                                     label="shear angle γ [deg]",
                                     outlines_mm=[(radius_mm, "punch")]),
                        out / f"shear_ply{k}.png")
        shear = net.shear_deg[np.isfinite(net.shear_deg)]
        plies.append({"shear_deg": shear_statistics(shear),
                      "pre_shear_deg": net.pre_shear_deg,
                      "nodes": int(net.row.size), "nodes_on_tool": int(net.on_tool.sum()),
                      "material": ply_fabric.name,
                      "shear_energy_J": net_shear_energy_J(net, ply_fabric.shear)})
    summary = {"method": "min-energy" if min_energy else "kinematic",
               "spacing_mm": nets[0].spacing_m * 1e3,
               "tool": punch_description(config),
               "material": fabric.name, "wall_s": wall_s, "plies": plies}
    write_json(out / "summary.json", summary)
    return summary
