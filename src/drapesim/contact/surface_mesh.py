"""Tools as closed triangulated surfaces (STL or OBJ, read with meshio), checked and
turned once into a signed-distance grid that the contact kernel interpolates.

The grid covers the surface's bounding box grown by a margin. Within a narrow band
around the surface its values are exact distances to the nearest triangle
(kernels.shapes.band_distances); beyond the band they are clamped to ± the band (the
contact only reads distances of a ply's thickness). The sign comes from the parity of
crossings of vertical rays through the grid columns (kernels.shapes.inside_by_columns).
Trilinear interpolation errs by about h²·κ/8 for a surface of curvature κ and grid
spacing h (at the default 0.5 mm: 6 µm on a 5 mm radius, 0.6 µm on a 50 mm punch),
the triangulation itself by its chord height ℓ²/(8R) for edges ℓ on a radius R.

Checks, each refused with one line naming the file: cells other than triangles,
degenerate triangles, a surface that is not closed (an edge not shared by exactly two
triangles), inconsistent orientation (an edge run the same way by both its triangles),
inward normals (negative enclosed volume), and coordinates that look like metres when
millimetres were declared (or the other way round).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drapesim.contact.shapes import Shape
from drapesim.errors import InputError
from drapesim.kernels import shapes as kernels

UNITS = {"mm": 1e-3, "m": 1.0}
DEFAULT_GRID_SPACING_M = 0.5e-3
GRID_POINT_LIMIT = 40_000_000
"""More grid points than this (320 MB of float64) is refused: a coarser spacing."""


def read_triangles(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices [v, 3] (file units) and triangles [t, 3] (int64) of an STL or OBJ file,
    duplicate vertices merged (STL stores each facet's corners separately)."""
    import meshio

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file (expected a tool surface, STL or OBJ)")
    try:
        mesh = meshio.read(path)
    except Exception as exc:  # meshio raises many kinds on a bad file
        raise InputError(f"{path}: could not be read as a surface mesh ({exc})") from None
    blocks = [c for c in mesh.cells if len(c.data)]
    kinds = sorted({c.type for c in blocks})
    if kinds != ["triangle"]:
        raise InputError(f"{path}: a tool surface must consist of triangles only "
                         f"(found {', '.join(kinds) or 'no cells'})")
    points = np.asarray(mesh.points, dtype=float)
    if points.shape[1] == 2:
        raise InputError(f"{path}: the points are two-dimensional; a tool surface needs "
                         "x, y and z")
    tris = np.concatenate([c.data for c in blocks]).astype(np.int64)
    # merge coincident vertices so that neighbouring facets share their edges
    unique, inverse = np.unique(points[:, :3], axis=0, return_inverse=True)
    return np.ascontiguousarray(unique), np.ascontiguousarray(inverse.reshape(-1)[tris])


def check_closed_surface(vertices: np.ndarray, triangles: np.ndarray, where: str) -> float:
    """Refuse a surface that cannot bound a solid; returns its enclosed volume (file
    units cubed, positive for outward normals)."""
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    scale = float(np.ptp(vertices, axis=0).max()) if len(vertices) else 0.0
    if scale <= 0.0:
        raise InputError(f"{where}: the surface has no extent")
    degenerate = np.flatnonzero(area2 <= 1e-12 * scale * scale)
    if degenerate.size:
        raise InputError(f"{where}: {degenerate.size} degenerate triangle(s) of no area "
                         f"(first: triangle {int(degenerate[0])}); clean the mesh")
    directed = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]],
                               triangles[:, [2, 0]]])
    undirected = np.sort(directed, axis=1)
    _, counts = np.unique(undirected, axis=0, return_counts=True)
    if np.any(counts != 2):
        open_edges = int(np.sum(counts == 1))
        shared = int(np.sum(counts > 2))
        raise InputError(f"{where}: the surface is not closed ({open_edges} edge(s) on one "
                         f"triangle only, {shared} on more than two); a tool must be a "
                         "watertight solid")
    _, dcounts = np.unique(directed, axis=0, return_counts=True)
    if np.any(dcounts > 1):
        raise InputError(f"{where}: inconsistent triangle orientation ({int(np.sum(dcounts > 1))} "
                         "edge(s) run the same way by both their triangles); orient all "
                         "normals the same way")
    volume = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)
    if volume < 0.0:
        raise InputError(f"{where}: the triangle normals point into the solid (enclosed "
                         "volume negative); flip the triangles' orientation")
    return volume


@dataclass(frozen=True)
class TriangulatedSurface(Shape):
    """A closed triangulated surface as a signed-distance grid (in its own frame: the
    file's coordinates in metres)."""

    vertices_m: np.ndarray
    """Vertices [v, 3] (m)."""
    triangles: np.ndarray
    """Vertex indices [t, 3], counter-clockwise seen from outside."""
    grid_origin_m: np.ndarray
    """Local position [3] of grid point (0, 0, 0) (m)."""
    grid_spacing_m: float
    grid_values_m: np.ndarray
    """Signed distances [i, j, k] (m) at grid_origin + spacing·(i, j, k)."""
    band_m: float
    """Half-width of the band of exact distances (m); the grid's faces hold +band."""
    source: str = ""

    @classmethod
    def from_file(cls, path, *, units: str = "mm",
                  grid_spacing_m: float = DEFAULT_GRID_SPACING_M,
                  band_m: float | None = None) -> TriangulatedSurface:
        """Read, check and grid a closed surface; ``units`` of the file's coordinates."""
        path = Path(path)
        if units not in UNITS:
            raise InputError(f"{path}: units must be one of {', '.join(UNITS)} (got {units!r})")
        vertices, triangles = read_triangles(path)
        check_closed_surface(vertices, triangles, str(path))
        extent = float(np.ptp(vertices, axis=0).max())
        if units == "mm" and extent < 1.0:
            raise InputError(f"{path}: the surface spans {extent:.4g} units, which as "
                             "millimetres is under 1 mm; it looks like metres (set "
                             "units = \"m\")")
        if units == "m" and extent > 20.0:
            raise InputError(f"{path}: the surface spans {extent:.4g} units, which as "
                             "metres is over 20 m; it looks like millimetres (set "
                             "units = \"mm\")")
        return cls.from_triangles(vertices * UNITS[units], triangles,
                                  grid_spacing_m=grid_spacing_m, band_m=band_m,
                                  source=str(path))

    @classmethod
    def from_triangles(cls, vertices_m, triangles, *,
                       grid_spacing_m: float = DEFAULT_GRID_SPACING_M,
                       band_m: float | None = None, source: str = "") -> TriangulatedSurface:
        """Grid a closed surface given in metres (checked first)."""
        vertices_m = np.ascontiguousarray(vertices_m, dtype=float)
        triangles = np.ascontiguousarray(triangles, dtype=np.int64)
        where = source or "tool surface"
        check_closed_surface(vertices_m, triangles, where)
        if not grid_spacing_m > 0.0:
            raise InputError(f"{where}: the grid spacing must be positive")
        h = float(grid_spacing_m)
        band = float(band_m) if band_m is not None else max(4.0 * h, 2e-3)
        margin = band + 2.0 * h
        lo = vertices_m.min(axis=0) - margin
        hi = vertices_m.max(axis=0) + margin
        shape = np.ceil((hi - lo) / h).astype(np.int64) + 1
        if int(np.prod(shape)) > GRID_POINT_LIMIT:
            raise InputError(f"{where}: a {h * 1e3:g} mm grid over the surface needs "
                             f"{int(np.prod(shape)):,} points (limit {GRID_POINT_LIMIT:,}); "
                             "choose a coarser grid spacing")
        distance = np.full(tuple(int(s) for s in shape), band)
        kernels.band_distances(vertices_m, triangles, lo, h, band, distance)
        inside = np.zeros(distance.shape, dtype=np.uint8)
        # rays off the grid lines by irrational fractions of a cell: they miss the
        # vertices and edges a regular mesh puts on grid lines
        jitter = np.array([0.5 ** 0.5 * 1e-4 * h, 0.3 ** 0.5 * 1e-4 * h])
        column_start = np.zeros(int(shape[0] * shape[1]) + 1, dtype=np.int64)
        entries = kernels.column_triangles(vertices_m, triangles, lo, h, int(shape[0]),
                                           int(shape[1]), column_start, jitter)
        kernels.inside_by_columns(vertices_m, triangles, lo, h, int(shape[2]), column_start,
                                  entries, jitter, inside)
        values = np.where(inside.astype(bool), -distance, distance)
        faces = np.concatenate([values[[0, -1]].ravel(), values[:, [0, -1]].ravel(),
                                values[:, :, [0, -1]].ravel()])
        if not np.all(faces == band):  # (the margin puts every face beyond the band)
            raise RuntimeError("signed-distance grid: a face point lies within the band")
        return cls(vertices_m, triangles, np.ascontiguousarray(lo), h,
                   np.ascontiguousarray(values), band, source)

    def evaluate(self, node_x, anchor, rotation, aligned, out_distance, out_normal):
        kernels.grid_distance(node_x, anchor, rotation, aligned, self.grid_origin_m,
                              self.grid_spacing_m, self.grid_values_m, self.band_m,
                              out_distance, out_normal)

    def support_local(self, direction_local):
        return float((self.vertices_m @ np.asarray(direction_local, dtype=float)).max())

    @property
    def description(self):
        return f"surface of {len(self.triangles):,} triangles ({Path(self.source).name})"
