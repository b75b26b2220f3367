"""Find the lines of single sheared elements in forming runs (docs/validation.md, issue 17).

    python docs/scripts/shear_lines.py RUN [RUN ...] [--row-mm 100] [--figure OUT.png]

For each RUN (a `drapesim form` output folder) and each of its frames: the most negative
and most positive shear of ply 1 and the radius where they sit, the number of
neighbouring element pairs whose shear differs by more than 20°, and at 50 mm the
draw-in (−u_y, mm) of the yarn lines along the reference row y = --row-mm for
x = −45 … 0 mm, where a line shows as a step. --figure draws ply 1's shear at 50 mm
around the die edge of the quadrant x < 0, y > 0, one panel per run.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import meshio
import numpy as np

JUMP_DEG = 20.0


def frames(run: Path) -> list[float]:
    found = (re.fullmatch(r"ply1_(\d+(?:\.\d+)?)mm", p.stem) for p in run.glob("ply1_*mm.vtu"))
    return sorted(float(m.group(1)) for m in found if m)


def read(run: Path, punch_mm: float, ply: int = 1) -> meshio.Mesh:
    return meshio.read(run / f"ply{ply}_{punch_mm:g}mm.vtu")


def neighbour_jumps(mesh: meshio.Mesh) -> int:
    """Pairs of edge-neighbouring elements of the structured ply whose shear differs by
    more than JUMP_DEG."""
    shear = mesh.cell_data["shear_deg"][0]
    n = int(round(np.sqrt(shear.size)))
    grid = shear.reshape(n, n)
    return int((np.abs(np.diff(grid, axis=0)) > JUMP_DEG).sum()
               + (np.abs(np.diff(grid, axis=1)) > JUMP_DEG).sum())


def draw_in_along_row(mesh: meshio.Mesh, row_mm: float) -> list[tuple[float, float]]:
    """(reference x, −u_y) in mm of the nodes on the reference row nearest row_mm."""
    u = mesh.point_data["displacement_mm"]
    ref = mesh.points - u
    rows = np.unique(np.round(ref[:, 1], 6))
    y = rows[np.argmin(np.abs(rows - row_mm))]
    on = np.flatnonzero((np.abs(ref[:, 1] - y) < 1e-6) & (ref[:, 0] >= -45.0)
                        & (ref[:, 0] <= 0.0))
    on = on[np.argsort(ref[on, 0])]
    return [(float(ref[i, 0]), float(-u[i, 1])) for i in on]


def report(run: Path, row_mm: float) -> None:
    print(run)
    for punch in frames(run):
        mesh = read(run, punch)
        shear = mesh.cell_data["shear_deg"][0]
        centre = mesh.points[mesh.cells[0].data].mean(axis=1)
        radius = np.hypot(centre[:, 0], centre[:, 1])
        lo, hi = int(np.argmin(shear)), int(np.argmax(shear))
        print(f"  {punch:g} mm: min {shear[lo]:6.1f}° at r = {radius[lo]:5.1f} mm, "
              f"max {shear[hi]:5.1f}° at r = {radius[hi]:5.1f} mm, "
              f"neighbour pairs > {JUMP_DEG:g}° apart: {neighbour_jumps(mesh)}")
    if 50.0 in frames(run):
        profile = draw_in_along_row(read(run, 50.0), row_mm)
        print(f"  draw-in at 50 mm along y = {row_mm:g} mm (x: mm):",
              " ".join(f"{x:.0f}:{d:.1f}" for x, d in profile))


def figure(runs: list[Path], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    fig, axes = plt.subplots(1, len(runs), figsize=(4.2 * len(runs) + 1, 6), squeeze=False)
    for ax, run in zip(axes[0], runs, strict=True):
        mesh = read(run, 50.0)
        points, cells = mesh.points, mesh.cells[0].data
        shear = mesh.cell_data["shear_deg"][0]
        centre = points[cells].mean(axis=1)
        near = (centre[:, 0] > -60) & (centre[:, 0] < 10) & (centre[:, 1] > 20)
        quads = PolyCollection(points[cells[near]][:, :, :2], array=shear[near],
                               cmap="RdBu_r", edgecolors="k", linewidths=0.15)
        quads.set_clim(-80, 80)
        ax.add_collection(quads)
        t = np.linspace(0.0, 2.0 * np.pi, 400)
        for r in (52.0, 57.0):  # the hole and the end of its 5 mm edge radius
            ax.plot(r * np.cos(t), r * np.sin(t), "g--", lw=0.8)
        ax.set(xlim=(-60, 10), ylim=(20, 150), aspect="equal", xlabel="x [mm]",
               title=run.name)
    axes[0][0].set_ylabel("y [mm]")
    fig.colorbar(quads, ax=axes[0].tolist(), label="shear angle γ, ply 1, 50 mm [deg]")
    fig.savefig(out, dpi=110)
    print("wrote", out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--row-mm", type=float, default=100.0)
    parser.add_argument("--figure", type=Path, default=None)
    args = parser.parse_args()
    for run in args.runs:
        report(run, args.row_mm)
    if args.figure is not None:
        figure(args.runs, args.figure)


if __name__ == "__main__":
    main()
