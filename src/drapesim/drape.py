"""Kinematic draping (spec §9): a pin-jointed net laid on the tool, in about a second.

The net has square cells of side ``spacing`` (m) in the blank: node (row, col) counts
rows along G1 and columns along G2 from 0 at the blank corner, like the GSA grids
(spec §8). It is laid on the tool the ply touches first (the punch) from the first contact
point (the apex, under the blank centre):

1. the two generator yarns through the start node follow geodesics of the surface,
   leaving it along the ply's yarn directions, turned towards each other by half the
   pre-shear each (so that the stitch bisector keeps its direction and the yarn angle at
   the start is 90° − pre-shear);
2. every other node follows from its two placed neighbours towards the start (the
   pin-jointed rule): it lies on the surface at exactly ``spacing`` from both, on the far
   side from the cell's fourth node;
3. the net stops where the surface does (past the hemisphere's equator, where the
   shank's vertical wall begins) or where no such point exists; those nodes are marked
   off the tool.

The shear at each node is the GSA angle of spec §8 (post.grid.gsa_shear_deg) from the
node positions, the same reading as for the forming grids.

The energy-based variant chooses the pre-shear that minimises the ply's shear energy
Σ Ψ_s(γ)·spacing² over the net under the fabric's own law (stitch asymmetry included,
loading from an undamaged stitch).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from drapesim.errors import InputError
from drapesim.post.grid import gsa_shear_deg

NEWTON_TOLERANCE_M = 1e-13
"""Residual of the placement equations (m) at which a node counts as placed."""
NEWTON_ITERATIONS = 40


class Surface(Protocol):
    """A tool surface for the net: closest point, outward unit normal, reach."""

    def distance(self, p: np.ndarray) -> tuple[float, np.ndarray]:
        """Signed distance of p (m, 3) from the surface and the outward unit normal there."""

    def reaches(self, p: np.ndarray) -> bool:
        """Whether the surface point p (m) lies on the part the net may cover."""


@dataclass(frozen=True)
class SphereCap:
    """The hemisphere of a punch: the half of the sphere on the side of ``pole`` (a unit
    vector from the centre to the apex); beyond its equator the shank's wall begins."""

    centre: np.ndarray
    radius_m: float
    pole: np.ndarray

    def distance(self, p):
        r = p - self.centre
        length = math.sqrt(float(r @ r))
        return length - self.radius_m, r / length

    def reaches(self, p):
        return float((p - self.centre) @ self.pole) >= -1e-12 * self.radius_m

    @property
    def apex(self) -> np.ndarray:
        return self.centre + self.radius_m * self.pole


@dataclass(frozen=True)
class CylinderCap:
    """Half a circular cylinder (a developable surface): axis through ``centre`` along
    ``axis``, the half on the side of ``pole`` (unit, normal to the axis)."""

    centre: np.ndarray
    radius_m: float
    axis: np.ndarray
    pole: np.ndarray

    def distance(self, p):
        r = p - self.centre
        r = r - float(r @ self.axis) * self.axis
        length = math.sqrt(float(r @ r))
        return length - self.radius_m, r / length

    def reaches(self, p):
        r = p - self.centre
        return float(r @ self.pole) >= -1e-12 * self.radius_m

    @property
    def apex(self) -> np.ndarray:
        return self.centre + self.radius_m * self.pole


@dataclass(frozen=True)
class ToolSurface:
    """Any rigid tool (drapesim.contact.shapes.Tool) as a surface for the net: its signed
    distance and normal at zero offset; the net may cover the part that faces the
    blank, where the outward normal has a component along ``pole`` (the unit direction
    from the tool towards the blank it meets: −z for a punch coming down). Past a
    vertical wall or an equator it stops. ``apex`` is the first contact point: the
    tool's lowest point on its axis, put onto the surface."""

    tool: object
    pole: np.ndarray
    axis_xy: tuple[float, float] = (0.0, 0.0)
    FACING = 1e-6
    """Smallest normal component along the pole of a surface the net may cover."""

    def distance(self, p):
        return self.tool.point_distance(p)

    def reaches(self, p):
        _, normal = self.tool.point_distance(p)
        return float(normal @ self.pole) > self.FACING

    @property
    def apex(self) -> np.ndarray:
        pole = np.asarray(self.pole, dtype=float)
        low = self.tool.support(pole)
        # the axis through (x, y) at the support's height along the pole
        p = np.array([self.axis_xy[0], self.axis_xy[1], 0.0])
        p = p + (low - float(p @ pole)) * pole
        return _onto(self, p)


@dataclass
class Net:
    """A draped net: indices [p], positions [p, 3] (m; NaN off the tool), on_tool [p]
    (bool), GSA shear [p] (deg; NaN off the tool or without neighbours)."""

    row: np.ndarray
    col: np.ndarray
    xyz_m: np.ndarray
    on_tool: np.ndarray
    shear_deg: np.ndarray
    spacing_m: float
    pre_shear_deg: float
    start: tuple[int, int]

    def quads(self) -> np.ndarray:
        """Cells [c, 4] (point indices, counter-clockwise in (row, col)) whose four nodes
        lie on the tool."""
        n_rows, n_cols = int(self.row.max()) + 1, int(self.col.max()) + 1
        index = np.full((n_rows, n_cols), -1)
        index[self.row, self.col] = np.arange(self.row.size)
        on = np.zeros((n_rows, n_cols), dtype=bool)
        on[self.row, self.col] = self.on_tool
        cells = []
        for r in range(n_rows - 1):
            for c in range(n_cols - 1):
                if on[r, c] and on[r + 1, c] and on[r + 1, c + 1] and on[r, c + 1]:
                    cells.append([index[r, c], index[r + 1, c], index[r + 1, c + 1],
                                  index[r, c + 1]])
        return np.array(cells, dtype=np.int64).reshape(-1, 4)


def _place(surface: Surface, a: np.ndarray, b: np.ndarray, guess: np.ndarray,
           d: float) -> np.ndarray | None:
    """The surface point at distance d from a and from b nearest ``guess`` (Newton on
    |p−a|² = d², |p−b|² = d², φ(p) = 0); None where it does not converge."""
    p = guess.copy()
    for _ in range(NEWTON_ITERATIONS):
        phi, normal = surface.distance(p)
        ra, rb = p - a, p - b
        res = np.array([ra @ ra - d * d, rb @ rb - d * d, phi])
        if abs(res[0]) / (2 * d) < NEWTON_TOLERANCE_M and abs(
                res[1]) / (2 * d) < NEWTON_TOLERANCE_M and abs(phi) < NEWTON_TOLERANCE_M:
            return p
        jac = np.array([2 * ra, 2 * rb, normal])
        try:
            step = np.linalg.solve(jac, -res)
        except np.linalg.LinAlgError:
            return None
        # limit the step: far from the root the linearisation may throw the point away
        size = math.sqrt(float(step @ step))
        if size > 0.5 * d:
            step *= 0.5 * d / size
        p = p + step
    return None


GEODESIC_SUBSTEPS = 64
"""Fine steps per net spacing with which a generator's geodesic is traced."""


def _onto(surface: Surface, q: np.ndarray) -> np.ndarray:
    """q moved along the surface normal onto the surface (closest point, Newton)."""
    for _ in range(NEWTON_ITERATIONS):
        phi, normal = surface.distance(q)
        if abs(phi) < NEWTON_TOLERANCE_M:
            break
        q = q - phi * normal
    return q


def _geodesic(surface: Surface, start: np.ndarray, tangent: np.ndarray, d: float,
              nodes: int) -> list[np.ndarray]:
    """Up to ``nodes`` points after ``start`` along the geodesic leaving it along the
    unit ``tangent``, each at chord distance d from the one before, all on the surface
    part the net may cover.

    The geodesic is traced with GEODESIC_SUBSTEPS steps h per spacing by the symmetric
    rule q₊ = 2q − q₋ + λ·n(q), λ putting q₊ on the surface (the second difference of a
    geodesic is normal to the surface), second-order accurate; each node is the point of
    that fine polyline at chord d from the last node, put back on the surface."""
    h = d / GEODESIC_SUBSTEPS
    q_prev = start
    q = _onto(surface, start + h * tangent)
    out: list[np.ndarray] = []
    last = start
    while len(out) < nodes:
        if not surface.reaches(q):
            return out
        gap = float(np.linalg.norm(q - last))
        if gap >= d:
            # the chord d falls between q_prev and q: interpolate, then restore exactness
            a, b = q_prev - last, q - q_prev
            qa, qb, qc = float(b @ b), 2.0 * float(a @ b), float(a @ a) - d * d
            t = (-qb + math.sqrt(max(qb * qb - 4.0 * qa * qc, 0.0))) / (2.0 * qa)
            node = _onto(surface, q_prev + t * b)
            direction = b / math.sqrt(qa)
            for _ in range(3):  # back to chord d along the curve (second-order small)
                node = _onto(surface, node + (d - float(np.linalg.norm(node - last)))
                             * direction)
            if not surface.reaches(node):
                return out
            out.append(node)
            last = node
            continue
        _, normal = surface.distance(q)
        guess = 2.0 * q - q_prev
        phi, _ = surface.distance(guess)
        # λ along n(q) with φ(guess + λ n) = 0 (Newton on the scalar λ)
        lam = -phi
        for _ in range(NEWTON_ITERATIONS):
            phi, n_new = surface.distance(guess + lam * normal)
            if abs(phi) < NEWTON_TOLERANCE_M:
                break
            lam -= phi / float(n_new @ normal)
        q_prev, q = q, guess + lam * normal
    return out


def _tangent(surface: Surface, p: np.ndarray, direction: np.ndarray) -> np.ndarray:
    _, normal = surface.distance(p)
    t = direction - float(direction @ normal) * normal
    return t / np.linalg.norm(t)


def drape_net(surface: Surface, start: np.ndarray, g1: np.ndarray, g2: np.ndarray, *,
              spacing_m: float, rows: int, cols: int, start_index: tuple[int, int],
              pre_shear_deg: float = 0.0) -> Net:
    """Lay a rows × cols net of ``spacing_m`` on ``surface`` from the surface point
    ``start`` (node ``start_index``), its generators leaving along the unit yarn
    directions g1 (rows) and g2 (columns) turned towards each other by half the
    pre-shear each."""
    if not spacing_m > 0:
        raise InputError(f"net spacing must be positive (got {spacing_m})")
    if abs(pre_shear_deg) >= 80.0:
        raise InputError(f"pre-shear must lie within ±80° (got {pre_shear_deg:g}°)")
    half = 0.5 * math.radians(pre_shear_deg)
    t1 = math.cos(half) * g1 + math.sin(half) * g2
    t2 = math.sin(half) * g1 + math.cos(half) * g2
    d = spacing_m
    pos = np.full((rows, cols, 3), np.nan)
    placed = np.zeros((rows, cols), dtype=bool)
    i0, j0 = start_index
    pos[i0, j0] = start
    placed[i0, j0] = True

    def generator(direction, di, dj):
        room = (rows - 1 - i0 if di > 0 else i0) if di else (cols - 1 - j0 if dj > 0
                                                               else j0)
        for k, q in enumerate(_geodesic(surface, start, _tangent(surface, start, direction),
                                        d, room), start=1):
            pos[i0 + k * di, j0 + k * dj] = q
            placed[i0 + k * di, j0 + k * dj] = True

    for sign in (1, -1):
        generator(sign * t1, sign, 0)
        generator(sign * t2, 0, sign)

    for si in (1, -1):
        for sj in (1, -1):
            a_max = (rows - 1 - i0) if si > 0 else i0
            b_max = (cols - 1 - j0) if sj > 0 else j0
            for a in range(1, a_max + 1):
                for b in range(1, b_max + 1):
                    i, j = i0 + si * a, j0 + sj * b
                    ia, ja = i - si, j          # neighbour towards the start along rows
                    ib, jb = i, j - sj          # along columns
                    ic, jc = i - si, j - sj     # the cell's fourth node
                    if not (placed[ia, ja] and placed[ib, jb] and placed[ic, jc]):
                        continue
                    guess = pos[ia, ja] + pos[ib, jb] - pos[ic, jc]
                    phi, normal = surface.distance(guess)
                    guess = guess - phi * normal
                    p = _place(surface, pos[ia, ja], pos[ib, jb], guess, d)
                    # the other root is the cell folded back onto its fourth node
                    if (p is None or not surface.reaches(p)
                            or np.linalg.norm(p - pos[ic, jc]) < 0.5 * d):
                        continue
                    pos[i, j] = p
                    placed[i, j] = True

    row, col = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    row, col = row.ravel(), col.ravel()
    xyz = pos.reshape(-1, 3)
    on = placed.ravel()
    shear = np.full(row.size, np.nan)
    if on.sum() >= 2:
        shear[on] = gsa_shear_deg(row[on], col[on], xyz[on])
    return Net(row, col, xyz, on, shear, spacing_m, float(pre_shear_deg), (i0, j0))


def net_shear_energy_J(net: Net, law) -> float:
    """Σ Ψ_s(γ)·spacing² over the nodes with a shear angle: the net's shear energy (J)
    under ``law`` (a ShearLaw), the stitch loaded from undamaged."""
    g = np.radians(net.shear_deg[np.isfinite(net.shear_deg)])
    return float(np.sum(law.energy(g, np.maximum(g, 0.0)))) * net.spacing_m ** 2


def min_energy_pre_shear_deg(lay, law, bound_deg: float = 30.0) -> tuple[float, Net]:
    """The pre-shear (deg, within ±bound) whose net ``lay(pre_shear_deg)`` has the least
    shear energy under ``law``, and that net."""
    from scipy.optimize import minimize_scalar

    cache: dict[float, Net] = {}

    def energy(x):
        net = lay(float(x))
        cache[float(x)] = net
        return net_shear_energy_J(net, law)

    best = minimize_scalar(energy, bounds=(-bound_deg, bound_deg), method="bounded",
                           options={"xatol": 0.01})
    x = float(best.x)
    return x, cache.get(x) or lay(x)
