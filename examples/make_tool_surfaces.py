"""Write the triangulated tool surfaces the examples read (binary STL, millimetres).

    python examples/make_tool_surfaces.py [--out examples]

hemisphere_punch.stl: the reference case's punch (spec §5.2) as a closed surface — a
hemisphere of 50 mm radius with its apex at the origin pointing down (−z) on a
cylindrical shank of the same radius, 30 mm long, closed by a flat top. 128 segments
around and 40 rings from apex to equator: edges of at most 2.5 mm, a chord height of
at most 15 µm against the true sphere.

die_platen.stl, holder_platen.stl: the reference case's die and blank holder, round
plates 460 mm across (past the blank's corners) and 10 mm thick with the 104 mm hole,
its edge on the fabric side rounded with 5 mm: the hole's profile revolved in 256
segments (chord height 4 µm on the hole, 6 µm on the 16-segment fillet). The die's
face is z = 0 with the plate below it, the holder's face z = 0 with the plate above.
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


def holed_platen(hole_diameter_mm: float = 104.0, edge_radius_mm: float = 5.0,
                 outer_radius_mm: float = 230.0, thickness_mm: float = 10.0,
                 segments: int = 256, fillet_segments: int = 16,
                 facing: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Vertices [v, 3] (mm) and outward triangles [t, 3] of a round plate with a central
    hole whose edge on the face z = 0 is rounded (facing = +1: the plate below the face,
    a die; −1: above it, a blank holder): its cross-section revolved about z."""
    a, f = 0.5 * hole_diameter_mm, edge_radius_mm
    # the cross-section in (r, z) for the plate below the face, counter-clockwise
    # seen with r to the right and z up: bottom, outer rim, face, fillet, hole wall
    arc = [(a + f + f * math.cos(t), -f + f * math.sin(t))
           for t in np.linspace(0.5 * math.pi, math.pi, fillet_segments + 1)]
    profile = [(a, -thickness_mm), (outer_radius_mm, -thickness_mm), (outer_radius_mm, 0.0),
               *arc]
    if facing == -1:  # mirrored: the plate above its face, and the loop turned back
        profile = [(r, -z) for r, z in reversed(profile)]
    phi = 2.0 * math.pi * np.arange(segments) / segments
    vertices = np.array([[r * math.cos(p), r * math.sin(p), z]
                         for r, z in profile for p in phi])
    tris = []
    n = len(profile)
    for k in range(n):
        lo, hi = k * segments, ((k + 1) % n) * segments
        for i in range(segments):
            j = (i + 1) % segments
            # the profile's edge swept from φ_i to φ_j
            tris.append((lo + i, hi + j, hi + i))
            tris.append((lo + i, lo + j, hi + j))
    return vertices, np.array(tris, dtype=np.int64)


def write_stl(path: Path, vertices: np.ndarray, triangles: np.ndarray) -> None:
    import meshio

    meshio.write(path, meshio.Mesh(vertices, [("triangle", triangles)]), binary=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).parent)
    args = parser.parse_args()
    surfaces = {"hemisphere_punch.stl": hemisphere_on_shank(),
                "die_platen.stl": holed_platen(facing=1),
                "holder_platen.stl": holed_platen(facing=-1)}
    for name, (v, t) in surfaces.items():
        write_stl(args.out / name, v, t)
        print(f"wrote {args.out / name}: {len(v)} vertices, {len(t)} triangles")


if __name__ == "__main__":
    main()
