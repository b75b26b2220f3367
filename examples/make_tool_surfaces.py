"""Write the triangulated tool surfaces the examples read (binary STL, millimetres).

    python examples/make_tool_surfaces.py [--out examples]

hemisphere_punch.stl: the reference case's punch (spec §5.2) as a closed surface — a
hemisphere of 50 mm radius with its apex at the origin pointing down (−z) on a
cylindrical shank of the same radius, 30 mm long, closed by a flat top. 128 segments
around and 40 rings from apex to equator: edges of at most 2.5 mm, a chord height of
at most 15 µm against the true sphere.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np


def hemisphere_on_shank(radius_mm: float = 50.0, shank_mm: float = 30.0,
                        segments: int = 128, rings: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """Vertices [v, 3] (mm) and outward-oriented triangles [t, 3] of a hemisphere
    (apex at the origin, pointing −z, centre at z = radius) on a shank to
    z = radius + shank_mm, closed by a flat disc."""
    phi = 2.0 * math.pi * np.arange(segments) / segments
    vertices = [np.array([0.0, 0.0, 0.0])]  # the apex
    ring_start = []
    for k in range(1, rings + 1):  # polar angle from the apex to the equator
        theta = 0.5 * math.pi * k / rings
        r = radius_mm * math.sin(theta)
        z = radius_mm * (1.0 - math.cos(theta))
        ring_start.append(len(vertices))
        vertices.extend(np.column_stack([r * np.cos(phi), r * np.sin(phi),
                                         np.full(segments, z)]))
    ring_start.append(len(vertices))  # the shank's top rim
    top = radius_mm + shank_mm
    vertices.extend(np.column_stack([radius_mm * np.cos(phi), radius_mm * np.sin(phi),
                                     np.full(segments, top)]))
    centre_top = len(vertices)
    vertices.append(np.array([0.0, 0.0, top]))
    tris = []
    # seen from below (outside the apex) the fan runs clockwise in x-y: i+1 before i
    first = ring_start[0]
    for i in range(segments):
        tris.append((0, first + (i + 1) % segments, first + i))
    for lower, upper in zip(ring_start[:-1], ring_start[1:], strict=True):
        for i in range(segments):
            a, b = lower + i, lower + (i + 1) % segments
            c, d = upper + i, upper + (i + 1) % segments
            tris.append((a, b, d))
            tris.append((a, d, c))
    rim = ring_start[-1]
    for i in range(segments):  # the top disc faces +z
        tris.append((centre_top, rim + i, rim + (i + 1) % segments))
    return np.array(vertices), np.array(tris, dtype=np.int64)


def write_stl(path: Path, vertices: np.ndarray, triangles: np.ndarray) -> None:
    import meshio

    meshio.write(path, meshio.Mesh(vertices, [("triangle", triangles)]), binary=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).parent)
    args = parser.parse_args()
    v, t = hemisphere_on_shank()
    write_stl(args.out / "hemisphere_punch.stl", v, t)
    print(f"wrote {args.out / 'hemisphere_punch.stl'}: {len(v)} vertices, {len(t)} triangles")


if __name__ == "__main__":
    main()
