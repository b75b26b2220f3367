"""Comparison of a simulated GSA grid with measured ones (spec §8, `drapesim compare-grid`).

Both grids go through the same GSA (post.grid.gsa_shear_deg) from their point positions.
Repeated measurements of one preform are averaged point by point (a point counts where
any repeat has it). Distances are taken in the common tool frame; a rigid registration
of the measured grid onto the simulated one (least squares, Kabsch) is optional.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drapesim.errors import InputError
from drapesim.post.grid import gsa_shear_deg

REQUIRED_COLUMNS = ("row", "col", "x_mm", "y_mm", "z_mm")
DENSITY_POINTS = 512


@dataclass(frozen=True)
class Grid:
    """Grid points: indices [p] (int) and positions [p, 3] (mm)."""

    row: np.ndarray
    col: np.ndarray
    xyz_mm: np.ndarray
    extent: tuple[int, int] | None = None
    """Largest row and col the file names, points off the tool included (a drape grid);
    None: those of the points."""

    def keys(self) -> list[tuple[int, int]]:
        return list(zip(self.row.tolist(), self.col.tolist(), strict=True))

    def shear_deg(self) -> np.ndarray:
        return gsa_shear_deg(self.row, self.col, self.xyz_mm)


def read_grid_csv(path: str | Path) -> Grid:
    """Read a grid CSV with at least the columns row,col,x_mm,y_mm,z_mm (more allowed,
    e.g. shear_deg, which is ignored: angles are recomputed). Raises InputError naming the
    file, line and column on anything malformed."""
    path = Path(path)
    if not path.is_file():
        raise InputError("grid file not found", path=path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the file as UTF-8 text ({exc.__class__.__name__})",
                         path=path) from None
    reader = csv.reader(text.splitlines())
    header = next(reader, None)
    if header is None:
        raise InputError("the file is empty; expected a header row,col,x_mm,y_mm,z_mm",
                         path=path)
    header = [h.strip() for h in header]
    twice = sorted({h for h in header if h and header.count(h) > 1})
    if twice:
        raise InputError(f"column(s) {', '.join(twice)} appear more than once in the header",
                         path=path, line=1)
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise InputError(f"missing column(s) {', '.join(missing)}; expected a header with "
                         "row,col,x_mm,y_mm,z_mm", path=path, line=1)
    at = [header.index(c) for c in REQUIRED_COLUMNS]
    # a drape grid (drapesim drape) marks the points beyond the net's reach
    reach = header.index("on_tool") if "on_tool" in header else None
    rows, cols, xyz, seen = [], [], [], {}
    top_row = top_col = -1
    for number, fields in enumerate(reader, start=2):
        if not fields or all(not f.strip() for f in fields):
            continue
        if reach is not None and len(fields) > reach and fields[reach].strip() == "0":
            try:
                top_row = max(top_row, int(fields[at[0]]))
                top_col = max(top_col, int(fields[at[1]]))
            except ValueError:
                raise InputError("row and col must be whole numbers ≥ 0", path=path,
                                 line=number) from None
            continue
        if len(fields) < len(header):
            raise InputError(f"{len(fields)} fields, expected {len(header)}", path=path,
                             line=number)
        values = []
        for name, k in zip(REQUIRED_COLUMNS, at, strict=True):
            cell = fields[k].strip()
            try:
                value = float(cell)
            except ValueError:
                raise InputError(f"'{cell}' is not a number", path=path, line=number,
                                 field=name) from None
            if not np.isfinite(value):
                raise InputError(f"'{cell}' is not finite", path=path, line=number,
                                 field=name)
            values.append(value)
        r, c = values[0], values[1]
        if r != int(r) or c != int(c) or r < 0 or c < 0:
            raise InputError("row and col must be whole numbers ≥ 0", path=path,
                             line=number, field="row" if r != int(r) or r < 0 else "col")
        key = (int(r), int(c))
        if key in seen:
            raise InputError(f"point row {key[0]}, col {key[1]} appears twice (also line "
                             f"{seen[key]})", path=path, line=number)
        seen[key] = number
        rows.append(key[0])
        cols.append(key[1])
        xyz.append(values[2:])
    if len(rows) < 2:
        raise InputError("fewer than 2 grid points", path=path)
    extent = (max(top_row, max(rows)), max(top_col, max(cols))) if top_row >= 0 else None
    return Grid(np.array(rows), np.array(cols), np.array(xyz, dtype=float), extent)


def average_grids(grids: list[Grid]) -> Grid:
    """Point-wise mean of repeated measurements over the repeats that have the point."""
    sums: dict[tuple[int, int], np.ndarray] = {}
    counts: dict[tuple[int, int], int] = {}
    for g in grids:
        for key, x in zip(g.keys(), g.xyz_mm, strict=True):
            sums[key] = sums.get(key, 0.0) + x
            counts[key] = counts.get(key, 0) + 1
    keys = sorted(sums)
    return Grid(np.array([k[0] for k in keys]), np.array([k[1] for k in keys]),
                np.array([sums[k] / counts[k] for k in keys]))


def rigid_registration(moving: np.ndarray, fixed: np.ndarray) -> np.ndarray:
    """``moving`` [p, 3] rotated and translated onto ``fixed`` [p, 3] (least squares)."""
    cm, cf = moving.mean(axis=0), fixed.mean(axis=0)
    u, _, vt = np.linalg.svd((moving - cm).T @ (fixed - cf))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    rotation = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return (moving - cm) @ rotation.T + cf


def _common(a: Grid, b: Grid) -> tuple[np.ndarray, np.ndarray]:
    """Indices into a and b of the points both have."""
    where_b = {k: i for i, k in enumerate(b.keys())}
    pairs = [(i, where_b[k]) for i, k in enumerate(a.keys()) if k in where_b]
    if not pairs:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    ia, ib = np.array(pairs).T
    return ia, ib


def densities(sim_deg: np.ndarray, meas_deg: np.ndarray):
    """Gaussian kernel densities of both sets of angles on one angle grid:
    (angles [k], simulated [k], measured [k]) in deg and 1/deg."""
    from scipy.stats import gaussian_kde

    both = np.concatenate([sim_deg, meas_deg])
    span = max(float(np.ptp(both)), 1.0)
    grid = np.linspace(both.min() - 0.25 * span, both.max() + 0.25 * span, DENSITY_POINTS)

    def kde(values):
        if np.std(values) < 1e-3:
            # (nearly) one value: Scott's bandwidth would vanish; one narrow kernel
            width = max(0.02 * span, 0.1)
            centre = float(np.mean(values))
            return np.exp(-0.5 * ((grid - centre) / width) ** 2) / (width * np.sqrt(2 * np.pi))
        return gaussian_kde(values)(grid)

    return grid, kde(sim_deg), kde(meas_deg)


@dataclass
class Comparison:
    summary: dict
    sim: Grid
    meas: Grid
    index_sim: np.ndarray
    index_meas: np.ndarray
    distance_mm: np.ndarray
    shear_diff_deg: np.ndarray
    density: tuple


def _check_same_units(sim_mm: np.ndarray, meas_mm: np.ndarray) -> None:
    """The common points must span similar sizes: a measured grid in metres (or inches)
    instead of mm shows up as an extent off by a large factor."""
    def extent(x):
        return float(np.linalg.norm(x.max(axis=0) - x.min(axis=0)))

    a, b = extent(sim_mm), extent(meas_mm)
    if a > 0 and b > 0 and not 0.2 < b / a < 5.0:
        raise InputError(f"the measured points span {b:.4g} mm where the same simulated "
                         f"points span {a:.4g} mm (factor {b / a:.3g}); measured "
                         "coordinates must be in mm (x_mm, y_mm, z_mm)")


def check_within(simulated: Grid, measured: list[Grid],
                 names: list[str] | None = None) -> None:
    """Refuse measured points whose (row, col) lies outside the simulated grid: missing
    points are allowed (spec §8), points beyond the ply would be dropped silently."""
    rows, cols = simulated.extent or (int(simulated.row.max()), int(simulated.col.max()))
    for k, grid in enumerate(measured):
        outside = (grid.row > rows) | (grid.col > cols)
        if outside.any():
            i = int(np.argmax(outside))
            raise InputError(
                f"{int(outside.sum())} measured point(s) lie outside the simulated grid "
                f"(rows 0–{rows}, cols 0–{cols}), e.g. row {int(grid.row[i])}, col "
                f"{int(grid.col[i])}; check the row and col numbering",
                path=names[k] if names else None)


def compare(simulated: Grid, measured: list[Grid], *, register: bool = False,
            measured_names: list[str] | None = None) -> Comparison:
    """The comparison of spec §8 and the compare-grid summary. ``measured_names``: the
    measured files, for the messages."""
    check_within(simulated, measured, measured_names)
    meas = average_grids(measured)
    i_sim, i_meas = _common(simulated, meas)
    if i_sim.size == 0:
        raise InputError("the simulated and measured grids have no (row, col) point in "
                         "common; check that both count rows along G1 and columns along G2 "
                         "from the blank corner")
    xs, xm = simulated.xyz_mm[i_sim], meas.xyz_mm[i_meas]
    _check_same_units(xs, xm)
    if register:
        xm = rigid_registration(xm, xs)
        meas = Grid(meas.row, meas.col, meas.xyz_mm.copy())
        meas.xyz_mm[i_meas] = xm
    distance = np.linalg.norm(xs - xm, axis=1)
    g_sim = simulated.shear_deg()[i_sim]
    g_meas = meas.shear_deg()[i_meas]
    ok = np.isfinite(g_sim) & np.isfinite(g_meas)
    diff = g_sim - g_meas
    angles, p_sim, p_meas = densities(g_sim[ok], g_meas[ok]) if ok.sum() >= 2 else (
        np.zeros(0), np.zeros(0), np.zeros(0))
    pdf_rmse = (float(np.sqrt(np.mean((p_sim - p_meas) ** 2)) / p_meas.max() * 100)
                if p_meas.size else None)
    summary = {
        "points_compared": int(i_sim.size),
        "points_with_shear": int(ok.sum()),
        "registered": register,
        "distance_mm": {"mean": float(distance.mean()), "max": float(distance.max())},
        "shear_diff_deg": {"mean_abs": float(np.abs(diff[ok]).mean()) if ok.any() else None,
                           "max_abs": float(np.abs(diff[ok]).max()) if ok.any() else None,
                           "mean": float(diff[ok].mean()) if ok.any() else None},
        "pdf_rmse_percent": pdf_rmse,
        "repeatability_rmse_percent": repeatability_percent(measured),
        "measured_files": len(measured),
    }
    return Comparison(summary, simulated, meas, i_sim, i_meas, distance,
                      np.where(ok, diff, np.nan), (angles, p_sim, p_meas))


def repeatability_percent(measured: list[Grid]) -> float | None:
    """RMSE between repeated measurements' GSA shear angles (every pair, at the points
    both have), in % of the range of the angles; None with a single measurement."""
    if len(measured) < 2:
        return None
    angles = [g.shear_deg() for g in measured]
    squares, count = 0.0, 0
    for a in range(len(measured)):
        for b in range(a + 1, len(measured)):
            ia, ib = _common(measured[a], measured[b])
            d = angles[a][ia] - angles[b][ib]
            d = d[np.isfinite(d)]
            squares += float(np.sum(d * d))
            count += d.size
    values = np.concatenate([g[np.isfinite(g)] for g in angles])
    span = float(np.ptp(values)) if values.size else 0.0
    if count == 0 or span == 0.0:
        return None
    return float(np.sqrt(squares / count) / span * 100)


def _top_view_axes(ax, title: str) -> None:
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(title, fontsize=10)


def plots(c: Comparison, out_dir: Path) -> None:
    """distance.png (contour over the grid), shear_difference.png, densities.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from drapesim.io.results import save_figure

    xy = c.meas.xyz_mm[c.index_meas, :2]
    fig, ax = plt.subplots(figsize=(6.8, 6))
    if len(xy) >= 3:
        levels = np.linspace(0.0, max(float(c.distance_mm.max()), 1e-6), 12)
        filled = ax.tricontourf(xy[:, 0], xy[:, 1], c.distance_mm, levels=levels,
                                cmap="viridis")
        fig.colorbar(filled, ax=ax, shrink=0.85).set_label("distance simulated–measured [mm]")
    _top_view_axes(ax, "Distance between simulated and measured grid points")
    save_figure(fig, out_dir / "distance.png")

    fig, ax = plt.subplots(figsize=(6.8, 6))
    lim = float(np.nanmax(np.abs(c.shear_diff_deg))) if np.isfinite(
        c.shear_diff_deg).any() else 1.0
    points = ax.scatter(xy[:, 0], xy[:, 1], c=c.shear_diff_deg, cmap="RdBu_r", vmin=-lim,
                        vmax=lim, s=22, marker="s")
    fig.colorbar(points, ax=ax, shrink=0.85).set_label("shear angle simulated − measured "
                                                       "[deg]")
    _top_view_axes(ax, "GSA shear-angle difference")
    save_figure(fig, out_dir / "shear_difference.png")

    fig, ax = plt.subplots(figsize=(7, 4.5))
    angles, p_sim, p_meas = c.density
    ax.plot(angles, p_sim, label="simulated")
    ax.plot(angles, p_meas, label="measured (mean of repeats)")
    ax.set_xlabel("GSA shear angle [deg]")
    ax.set_ylabel("probability density [1/deg]")
    ax.set_title("Shear-angle densities (Gaussian kernels)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend()
    save_figure(fig, out_dir / "densities.png")
