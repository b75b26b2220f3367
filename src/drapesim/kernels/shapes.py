"""Signed distance and outward normal of rigid tool shapes, per node (numba kernels).

Every kernel writes, for each node x, the signed distance to the shape's surface
(positive outside the solid, m) and the outward unit normal, the distance's gradient
where it has one. A shape sits at a pose: ``anchor`` [3] (m, the world position of the
shape's reference point) and ``rotation`` [3, 3] (local to world: its columns are the
shape's local axes in world coordinates). The node is taken into the shape's frame,
p = Rᵀ·(x − anchor), evaluated there, and the normal turned back, n = R·n_local. With
``aligned`` true the rotation is the identity and is skipped, so that an axis-aligned
tool gives the same floating-point result as a kernel written for that position.

Local definitions (all solids; distances exact unless stated):

- hemisphere on a shank: sphere of ``radius`` at the anchor, the solid hemisphere on
  the side of its pole (local ``axis`` ·z, axis = ±1) and a cylinder of the same
  radius behind it, without end;
- holed platen: the half-space behind the face z = 0 (``facing`` +1: below it) with a
  central hole of ``hole_radius`` whose edge on the face is rounded by ``fillet``;
- plane: the half-space z ≤ 0;
- cylinder: radius and half-length along local z, capped;
- box: half-extents along the local axes;
- signed-distance grid (a triangulated surface): trilinear interpolation of a grid
  of distances (exact in a narrow band around the surface, clamped beyond it; see
  drapesim.contact.surface_mesh); its normal is the interpolant's normalised gradient.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange


@njit(cache=True, inline="always")
def _to_local(node_x, n, anchor, rotation, aligned):
    """Node n relative to the anchor, in the shape's frame."""
    dx = node_x[n, 0] - anchor[0]
    dy = node_x[n, 1] - anchor[1]
    dz = node_x[n, 2] - anchor[2]
    if aligned:
        return dx, dy, dz
    return (rotation[0, 0] * dx + rotation[1, 0] * dy + rotation[2, 0] * dz,
            rotation[0, 1] * dx + rotation[1, 1] * dy + rotation[2, 1] * dz,
            rotation[0, 2] * dx + rotation[1, 2] * dy + rotation[2, 2] * dz)


@njit(cache=True, inline="always")
def _store(out_distance, out_normal, n, d, nx, ny, nz, rotation, aligned):
    out_distance[n] = d
    if aligned:
        out_normal[n, 0] = nx
        out_normal[n, 1] = ny
        out_normal[n, 2] = nz
        return
    out_normal[n, 0] = rotation[0, 0] * nx + rotation[0, 1] * ny + rotation[0, 2] * nz
    out_normal[n, 1] = rotation[1, 0] * nx + rotation[1, 1] * ny + rotation[1, 2] * nz
    out_normal[n, 2] = rotation[2, 0] * nx + rotation[2, 1] * ny + rotation[2, 2] * nz


@njit(cache=True, inline="always")
def _hemisphere_local(x, y, z, radius, axis):
    h = axis * z
    if h >= 0.0:
        r = math.sqrt(x * x + y * y + h * h)
        if r > 0.0:
            return r - radius, x / r, y / r, axis * h / r
        return r - radius, 0.0, 0.0, axis
    r = math.sqrt(x * x + y * y)
    if r > 0.0:
        return r - radius, x / r, y / r, 0.0
    return r - radius, 1.0, 0.0, 0.0


@njit(cache=True, inline="always")
def _holed_platen_local(x, y, z, hole_radius, fillet_radius, facing):
    # in the meridian plane (s = r − hole_radius, w = facing·(−z) ≥ 0 inside the plate)
    # the solid is the quarter plane s ≥ 0, w ≥ 0 with its corner rounded: the exact
    # distance is that of the quarter plane shrunk by the fillet radius, minus it
    r = math.sqrt(x * x + y * y)
    s = r - hole_radius
    w = facing * (-z)
    qs = fillet_radius - s
    qw = fillet_radius - w
    if qs > 0.0 and qw > 0.0:
        length = math.sqrt(qs * qs + qw * qw)
        d = length
        gs = -qs / length
        gw = -qw / length
    elif qs > qw:
        d = qs
        gs = -1.0
        gw = 0.0
    else:
        d = qw
        gs = 0.0
        gw = -1.0
    # ∂/∂x = gs·x/r, ∂/∂z = gw·∂w/∂z = −facing·gw
    if r > 0.0:
        return d - fillet_radius, gs * x / r, gs * y / r, -facing * gw
    return d - fillet_radius, 0.0, 0.0, -facing * gw


@njit(cache=True, inline="always")
def _cylinder_local(x, y, z, radius, half_length):
    r = math.sqrt(x * x + y * y)
    if r > 0.0:
        ex = x / r
        ey = y / r
    else:
        ex = 1.0
        ey = 0.0
    q = r - radius
    az = abs(z)
    sz = 1.0 if z >= 0.0 else -1.0
    a = az - half_length
    if q > 0.0 and a > 0.0:  # beyond the rim: the distance to the circle
        length = math.sqrt(q * q + a * a)
        return length, q / length * ex, q / length * ey, a / length * sz
    if q >= a:  # nearest the mantle
        return q, ex, ey, 0.0
    return a, 0.0, 0.0, sz


@njit(cache=True, inline="always")
def _box_local(x, y, z, hx, hy, hz):
    qx = abs(x) - hx
    qy = abs(y) - hy
    qz = abs(z) - hz
    sx = 1.0 if x >= 0.0 else -1.0
    sy = 1.0 if y >= 0.0 else -1.0
    sz = 1.0 if z >= 0.0 else -1.0
    ox = max(qx, 0.0)
    oy = max(qy, 0.0)
    oz = max(qz, 0.0)
    outside = math.sqrt(ox * ox + oy * oy + oz * oz)
    if outside > 0.0:
        return outside, ox / outside * sx, oy / outside * sy, oz / outside * sz
    # inside (or on the surface): the nearest face
    if qx >= qy and qx >= qz:
        return qx, sx, 0.0, 0.0
    if qy >= qz:
        return qy, 0.0, sy, 0.0
    return qz, 0.0, 0.0, sz


SHAPE_HEMISPHERE = 0
"""params: radius, axis (±1): the hemisphere centred on the anchor, its pole towards
local axis·z, on a cylindrical shank of the same radius behind it."""
SHAPE_HOLED_PLATEN = 1
"""params: hole radius, edge (fillet) radius, facing (+1: the solid below the local
plane z = 0 through the anchor, −1: above), with the hole about the local z axis."""
SHAPE_PLANE = 2
"""No params: the half-space below the local plane z = 0 through the anchor."""
SHAPE_CYLINDER = 3
"""params: radius, half-length: a solid capped cylinder about the local z axis."""
SHAPE_BOX = 4
"""params: half-extents along the local x, y, z."""


@njit(cache=True, inline="always")
def _analytic_local(kind, params, x, y, z):
    if kind == SHAPE_HEMISPHERE:
        return _hemisphere_local(x, y, z, params[0], params[1])
    if kind == SHAPE_HOLED_PLATEN:
        return _holed_platen_local(x, y, z, params[0], params[1], params[2])
    if kind == SHAPE_PLANE:
        return z, 0.0, 0.0, 1.0
    if kind == SHAPE_CYLINDER:
        return _cylinder_local(x, y, z, params[0], params[1])
    return _box_local(x, y, z, params[0], params[1], params[2])


@njit(parallel=True, cache=True)
def analytic_distance(node_x, anchor, rotation, aligned, kind, params, out_distance,
                      out_normal):
    """Signed distance and outward normal of every node for the analytic shape ``kind``
    (one of SHAPE_*) with its ``params`` [4] (m, or ±1 for an orientation)."""
    for n in prange(node_x.shape[0]):
        x, y, z = _to_local(node_x, n, anchor, rotation, aligned)
        d, nx, ny, nz = _analytic_local(kind, params, x, y, z)
        _store(out_distance, out_normal, n, d, nx, ny, nz, rotation, aligned)


@njit(cache=True, inline="always")
def _grid_local(x, y, z, grid_origin, spacing, values, boundary_value):
    """Trilinear interpolant of ``values`` [i, j, k] at local (x, y, z) and its
    gradient. A point outside the grid's box takes the value on the box's faces,
    ``boundary_value`` (every face point lies beyond the band: the band's clamped
    distance), plus its distance to the box: continuous across the faces, a positive
    distance (the grid extends beyond the solid), and no grid read for the many nodes
    far from the tool."""
    ni = values.shape[0]
    nj = values.shape[1]
    nk = values.shape[2]
    u = (x - grid_origin[0]) / spacing
    v = (y - grid_origin[1]) / spacing
    w = (z - grid_origin[2]) / spacing
    cu = min(max(u, 0.0), ni - 1.0)
    cv = min(max(v, 0.0), nj - 1.0)
    cw = min(max(w, 0.0), nk - 1.0)
    ox = (u - cu) * spacing
    oy = (v - cv) * spacing
    oz = (w - cw) * spacing
    off = math.sqrt(ox * ox + oy * oy + oz * oz)
    if off > 0.0:
        return boundary_value + off, ox / off, oy / off, oz / off
    i = min(int(cu), ni - 2)
    j = min(int(cv), nj - 2)
    k = min(int(cw), nk - 2)
    a = cu - i
    b = cv - j
    c = cw - k
    v000 = values[i, j, k]
    v100 = values[i + 1, j, k]
    v010 = values[i, j + 1, k]
    v110 = values[i + 1, j + 1, k]
    v001 = values[i, j, k + 1]
    v101 = values[i + 1, j, k + 1]
    v011 = values[i, j + 1, k + 1]
    v111 = values[i + 1, j + 1, k + 1]
    # along u first, then v, then w
    e00 = v000 + a * (v100 - v000)
    e10 = v010 + a * (v110 - v010)
    e01 = v001 + a * (v101 - v001)
    e11 = v011 + a * (v111 - v011)
    f0 = e00 + b * (e10 - e00)
    f1 = e01 + b * (e11 - e01)
    d = f0 + c * (f1 - f0)
    du0 = (v100 - v000) + b * ((v110 - v010) - (v100 - v000))
    du1 = (v101 - v001) + b * ((v111 - v011) - (v101 - v001))
    gx = (du0 + c * (du1 - du0)) / spacing
    gy = ((e10 - e00) + c * ((e11 - e01) - (e10 - e00))) / spacing
    gz = (f1 - f0) / spacing
    g = math.sqrt(gx * gx + gy * gy + gz * gz)
    if g > 0.0:
        return d, gx / g, gy / g, gz / g
    return d, 0.0, 0.0, 1.0


@njit(parallel=True, cache=True)
def grid_distance(node_x, anchor, rotation, aligned, grid_origin, spacing, values,
                  boundary_value, out_distance, out_normal):
    """Signed-distance grid: ``values`` [i, j, k] (m) at the local points
    grid_origin + spacing·(i, j, k), ``boundary_value`` (m) on all its faces."""
    for n in prange(node_x.shape[0]):
        x, y, z = _to_local(node_x, n, anchor, rotation, aligned)
        d, nx, ny, nz = _grid_local(x, y, z, grid_origin, spacing, values, boundary_value)
        _store(out_distance, out_normal, n, d, nx, ny, nz, rotation, aligned)


# -- building a signed-distance grid from a closed triangulated surface ------------------

@njit(cache=True, inline="always")
def _point_triangle_distance_sq(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Squared distance from p to the triangle abc (closest-feature regions, after
    Ericson, Real-Time Collision Detection, §5.1.5)."""
    abx = bx - ax
    aby = by - ay
    abz = bz - az
    acx = cx - ax
    acy = cy - ay
    acz = cz - az
    apx = px - ax
    apy = py - ay
    apz = pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        qx, qy, qz = ax, ay, az
    else:
        bpx = px - bx
        bpy = py - by
        bpz = pz - bz
        d3 = abx * bpx + aby * bpy + abz * bpz
        d4 = acx * bpx + acy * bpy + acz * bpz
        cpx = px - cx
        cpy = py - cy
        cpz = pz - cz
        d5 = abx * cpx + aby * cpy + abz * cpz
        d6 = acx * cpx + acy * cpy + acz * cpz
        vc = d1 * d4 - d3 * d2
        vb = d5 * d2 - d1 * d6
        va = d3 * d6 - d5 * d4
        if d3 >= 0.0 and d4 <= d3:
            qx, qy, qz = bx, by, bz
        elif d6 >= 0.0 and d5 <= d6:
            qx, qy, qz = cx, cy, cz
        elif vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
            t = d1 / (d1 - d3)
            qx, qy, qz = ax + t * abx, ay + t * aby, az + t * abz
        elif vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
            t = d2 / (d2 - d6)
            qx, qy, qz = ax + t * acx, ay + t * acy, az + t * acz
        elif va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
            t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
            qx = bx + t * (cx - bx)
            qy = by + t * (cy - by)
            qz = bz + t * (cz - bz)
        else:
            denom = 1.0 / (va + vb + vc)
            v = vb * denom
            w = vc * denom
            qx = ax + abx * v + acx * w
            qy = ay + aby * v + acy * w
            qz = az + abz * v + acz * w
    ex = px - qx
    ey = py - qy
    ez = pz - qz
    return ex * ex + ey * ey + ez * ez


@njit(cache=True)
def band_distances(vertices, triangles, grid_origin, spacing, band, out_distance):
    """Unsigned distance [m] from every grid point within ``band`` of a triangle to the
    nearest triangle; ``out_distance`` [i, j, k] holds ``band`` elsewhere (fill it with
    ``band`` before). Serial: each triangle visits the grid points of its bounding box
    grown by the band and keeps the smaller distance."""
    ni, nj, nk = out_distance.shape
    dims = (ni, nj, nk)
    band_sq = band * band
    lo = np.empty(3, dtype=np.int64)
    hi = np.empty(3, dtype=np.int64)
    for t in range(triangles.shape[0]):
        a = triangles[t, 0]
        b = triangles[t, 1]
        c = triangles[t, 2]
        for k in range(3):
            vmin = min(vertices[a, k], vertices[b, k], vertices[c, k]) - band
            vmax = max(vertices[a, k], vertices[b, k], vertices[c, k]) + band
            lo[k] = max(0, int(math.ceil((vmin - grid_origin[k]) / spacing)))
            hi[k] = min(dims[k] - 1, int(math.floor((vmax - grid_origin[k]) / spacing)))
        for i in range(lo[0], hi[0] + 1):
            px = grid_origin[0] + i * spacing
            for j in range(lo[1], hi[1] + 1):
                py = grid_origin[1] + j * spacing
                for k in range(lo[2], hi[2] + 1):
                    pz = grid_origin[2] + k * spacing
                    d2 = _point_triangle_distance_sq(
                        px, py, pz, vertices[a, 0], vertices[a, 1], vertices[a, 2],
                        vertices[b, 0], vertices[b, 1], vertices[b, 2],
                        vertices[c, 0], vertices[c, 1], vertices[c, 2])
                    if d2 < band_sq:
                        d = math.sqrt(d2)
                        if d < out_distance[i, j, k]:
                            out_distance[i, j, k] = d


@njit(cache=True)
def column_triangles(vertices, triangles, grid_origin, spacing, ni, nj, column_start,
                     jitter):
    """For each grid column (i, j), the triangles whose x-y bounding box contains the
    column's ray (x_i + jitter[0], y_j + jitter[1]), as a compressed list: column
    c = i·nj + j owns entries column_start[c] to column_start[c + 1] − 1 of the
    returned array. column_start [ni·nj + 1] int64. Serial (a counting sort)."""
    column_start[:] = 0
    for phase in range(2):
        if phase == 1:
            for c in range(ni * nj):
                column_start[c + 1] += column_start[c]
            entries = np.empty(column_start[ni * nj], dtype=np.int64)
            fill = column_start[:ni * nj].copy()
        for t in range(triangles.shape[0]):
            xmin = min(vertices[triangles[t, 0], 0], vertices[triangles[t, 1], 0],
                       vertices[triangles[t, 2], 0])
            xmax = max(vertices[triangles[t, 0], 0], vertices[triangles[t, 1], 0],
                       vertices[triangles[t, 2], 0])
            ymin = min(vertices[triangles[t, 0], 1], vertices[triangles[t, 1], 1],
                       vertices[triangles[t, 2], 1])
            ymax = max(vertices[triangles[t, 0], 1], vertices[triangles[t, 1], 1],
                       vertices[triangles[t, 2], 1])
            i0 = max(0, int(math.ceil((xmin - jitter[0] - grid_origin[0]) / spacing)))
            i1 = min(ni - 1, int(math.floor((xmax - jitter[0] - grid_origin[0]) / spacing)))
            j0 = max(0, int(math.ceil((ymin - jitter[1] - grid_origin[1]) / spacing)))
            j1 = min(nj - 1, int(math.floor((ymax - jitter[1] - grid_origin[1]) / spacing)))
            for i in range(i0, i1 + 1):
                for j in range(j0, j1 + 1):
                    c = i * nj + j
                    if phase == 0:
                        column_start[c + 1] += 1
                    else:
                        entries[fill[c]] = t
                        fill[c] += 1
    return entries


@njit(parallel=True, cache=True)
def inside_by_columns(vertices, triangles, grid_origin, spacing, nk, column_start,
                      column_entries, jitter, out_inside):
    """Whether each grid point lies inside the closed surface, by the parity of the
    crossings of a ray along +z through each grid column (at x + jitter[0],
    y + jitter[1], off the grid lines so that it misses edges and vertices), testing
    the column's triangles (column_triangles). Triangles seen edge-on (vertical walls)
    cross no vertical ray and are skipped. out_inside [i, j, k] uint8."""
    ni = out_inside.shape[0]
    nj = out_inside.shape[1]
    for col in prange(ni * nj):
        i = col // nj
        j = col % nj
        px = grid_origin[0] + i * spacing + jitter[0]
        py = grid_origin[1] + j * spacing + jitter[1]
        lo = column_start[col]
        hi = column_start[col + 1]
        crossings = np.empty(max(hi - lo, 1), dtype=np.float64)
        count = 0
        for e in range(lo, hi):
            t = column_entries[e]
            a = triangles[t, 0]
            b = triangles[t, 1]
            c = triangles[t, 2]
            ax = vertices[a, 0]
            ay = vertices[a, 1]
            bx = vertices[b, 0]
            by = vertices[b, 1]
            cx = vertices[c, 0]
            cy = vertices[c, 1]
            # barycentric coordinates of (px, py) in the projected triangle
            det = (bx - ax) * (cy - ay) - (cx - ax) * (by - ay)
            if det == 0.0:
                continue
            l1 = ((px - ax) * (cy - ay) - (cx - ax) * (py - ay)) / det
            l2 = ((bx - ax) * (py - ay) - (px - ax) * (by - ay)) / det
            l0 = 1.0 - l1 - l2
            if l0 < 0.0 or l1 < 0.0 or l2 < 0.0:
                continue
            crossings[count] = l0 * vertices[a, 2] + l1 * vertices[b, 2] + l2 * vertices[c, 2]
            count += 1
        zs = np.sort(crossings[:count])
        m = 0
        for k in range(nk):
            pz = grid_origin[2] + k * spacing
            while m < count and zs[m] < pz:
                m += 1
            out_inside[i, j, k] = 1 if m % 2 == 1 else 0
