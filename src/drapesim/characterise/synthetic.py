"""Synthetic picture-frame campaigns generated from a shear law (for examples and tests).

A synthetic test runs the frame kinematics backwards: on a displacement ramp it evaluates
the law at the fabric's shear, scales it by the test's scatter factor, converts to a
cross-head force with eq. 1 and adds load-cell noise. Misalignment is modelled as a small
shear offset (the specimen starts slightly rotated in the frame). Planted outliers are
either "stiff" (a badly clamped specimen whose yarns carry load: markedly higher force)
or "shifted" (a grossly misaligned specimen: large angle offset, lower force).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tomli_w

from drapesim.frame_kinematics import force_for_normalised_N, frame_shear_rad
from drapesim.io.results import write_text
from drapesim.materials import ShearLaw

FRAME_LENGTH_MM = 145.0
FABRIC_LENGTH_MM = 110.0


@dataclass(frozen=True)
class SyntheticTest:
    file: str
    direction: str
    stitched: bool
    scale: float
    """Force scatter factor of this specimen (1 = the law)."""
    offset_rad: float
    """Misalignment: shear the specimen is ahead (+) or behind (−) the frame."""
    outlier: str = ""
    """"", "stiff" or "shifted"."""


def synthetic_record(law: ShearLaw, test: SyntheticTest, rng: np.random.Generator, *,
                     noise_N: float = 0.3, max_displacement_mm: float = 75.0,
                     step_mm: float = 0.2, frame_length_mm: float = FRAME_LENGTH_MM,
                     fabric_length_mm: float = FABRIC_LENGTH_MM):
    """Displacement (mm) and force (N) arrays, shape [n], of one synthetic test."""
    d = np.arange(0.0, max_displacement_mm + 0.5 * step_mm, step_mm)
    frame_shear = frame_shear_rad(d, frame_length_mm)
    fabric_shear = np.maximum(frame_shear + test.offset_rad, 0.0)
    sign = 1.0 if test.direction == "positive" else -1.0
    # the load cell reads a positive force in both test directions: work with |F_norm|
    if test.stitched:
        magnitude = sign * law.fnorm(sign * fabric_shear)
    else:
        magnitude = sign * law.yarn_fnorm(sign * fabric_shear)
    magnitude = test.scale * magnitude
    if test.outlier == "stiff":
        # yarns under tension from a badly clamped arm: force grows with the frame stroke
        magnitude = magnitude + 400.0 * frame_shear**2
    force = force_for_normalised_N(magnitude, d, frame_length_mm, fabric_length_mm)
    force = force + rng.normal(0.0, noise_N, size=d.shape)
    return d, force


def campaign_plan(rng: np.random.Generator, *, stitched_per_direction: int = 12,
                  unstitched_per_direction: int = 2, outliers_per_direction: int = 1,
                  scale_scatter: float = 0.03, offset_scatter_rad: float = 0.008,
                  ) -> list[SyntheticTest]:
    """The list of specimens of a campaign: scatter drawn from ``rng``.

    Outliers replace the last stitched tests of each direction, alternating "stiff" and
    "shifted".
    """
    tests = []
    for direction in ("positive", "negative"):
        for kind, count in (("stitched", stitched_per_direction),
                            ("unstitched", unstitched_per_direction)):
            for i in range(count):
                outlier = ""
                if kind == "stitched" and i >= count - outliers_per_direction:
                    outlier = ("stiff", "shifted")[(count - 1 - i) % 2]
                scale = 1.0 + rng.normal(0.0, scale_scatter)
                offset = rng.normal(0.0, offset_scatter_rad)
                if outlier == "shifted":
                    scale, offset = 0.8, -0.12
                name = f"{direction[:3]}_{kind}_{i + 1:02d}.csv"
                tests.append(SyntheticTest(name, direction, kind == "stitched", scale,
                                           offset, outlier))
    return tests


def write_campaign(out_dir: Path, law: ShearLaw, tests: list[SyntheticTest],
                   rng: np.random.Generator, *, noise_N: float = 0.3,
                   max_displacement_mm: float = 75.0) -> Path:
    """Write the raw CSV files and ``manifest.toml`` of a campaign; returns the manifest."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    entries = []
    for t in tests:
        d, f = synthetic_record(law, t, rng, noise_N=noise_N,
                                max_displacement_mm=max_displacement_mm)
        lines = ["displacement_mm,force_N"] + [f"{a:.3f},{b:.4f}" for a, b in
                                               zip(d, f, strict=True)]
        write_text(out_dir / t.file, "\n".join(lines) + "\n")
        entries.append({"file": t.file, "direction": t.direction, "stitched": t.stitched})
    manifest = {"frame": {"frame_length_mm": FRAME_LENGTH_MM,
                          "fabric_length_mm": FABRIC_LENGTH_MM},
                "fabric": {"name": "fcim359-synthetic", "base_material": "fcim359"},
                "test": entries}
    path = out_dir / "manifest.toml"
    return write_text(path, "# SYNTHETIC picture-frame campaign generated by drapesim from "
                      "the FCIM359 law\n" + tomli_w.dumps(manifest))
