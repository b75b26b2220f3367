"""ParaView output: VTU files per ply and frame (meshio) and a PVD collection."""

from __future__ import annotations

from pathlib import Path

import meshio
import numpy as np

from drapesim.io.results import atomic_write, write_text


def write_vtu(path: Path, points_m: np.ndarray, quads: np.ndarray,
              cell_data: dict[str, np.ndarray], point_data: dict[str, np.ndarray]) -> Path:
    """Write one quad mesh with its fields (points in mm, as users view them)."""
    mesh = meshio.Mesh(points=np.asarray(points_m) * 1e3, cells=[("quad", quads)],
                       point_data={k: np.asarray(v) for k, v in point_data.items()},
                       cell_data={k: [np.asarray(v)] for k, v in cell_data.items()})
    return atomic_write(path, lambda p: meshio.write(p, mesh, file_format="vtu",
                                                     binary=True))


def write_pvd(path: Path, entries: list[tuple[float, int, str]]) -> Path:
    """A ParaView collection: (time, part, file name) per dataset."""
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    for t, part, name in entries:
        lines.append(f'    <DataSet timestep="{t:g}" group="" part="{part}" file="{name}"/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    return write_text(path, "\n".join(lines))


def membrane_fields(model, state, fields) -> tuple[dict, dict]:
    """Spec §6 fields of a membrane run: (cell_data, point_data)."""
    cell = {
        "shear_deg": np.degrees(fields.shear_rad),
        "fibre_strain_1": fields.strain[:, 0].copy(),
        "fibre_strain_2": fields.strain[:, 1].copy(),
        "stitch_damage": fields.damage.copy(),
        "yarn_direction_1": fields.directions[:, 0].copy(),
        "yarn_direction_2": fields.directions[:, 1].copy(),
        "ply": model.elem_ply.astype(np.int32),
    }
    point = {
        "displacement_mm": (state.node_x - model.node_X) * 1e3,
        "position_mm": state.node_x * 1e3,
    }
    return cell, point
