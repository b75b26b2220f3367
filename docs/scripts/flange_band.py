"""The friction-held shear band of the flange (docs/validation.md, issue 17): reads the
rows of a forming run's frame VTU of ply 1 and compares each row's positive peak with
the one-dimensional band model τ' = μ·p, Δu = (1/μp)·∫₀^τpeak γ dτ.

    python docs/scripts/flange_band.py RUN_DIR PUNCH_MM [--friction 0.23]

RUN_DIR is a `drapesim form` output at 10 mm elements (rows of element centres at
y = 65, 75, … mm); the blank-holder force is the reference case's linear 1,200 → 600 N
and each ply is held by one tool face (the two plies slide as one).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import meshio
import numpy as np

from drapesim.materials import load_material


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("punch_mm", type=float)
    parser.add_argument("--friction", type=float, default=0.23)
    parser.add_argument("--element-mm", type=float, default=10.0)
    args = parser.parse_args()
    law = load_material(args.run / "material.toml").shear
    gamma = np.linspace(0.0, 0.4999, 20001)
    tau = law.moment(gamma, gamma)  # F_norm·cos γ on first loading (γ_max = γ), N/m
    force_N = 1200.0 - 600.0 * args.punch_mm / 50.0
    mu_p = args.friction * force_N / (0.3**2 - np.pi * 0.052**2)
    slip_m = np.concatenate([[0.0], np.cumsum(0.5 * (gamma[1:] + gamma[:-1])
                                              * np.diff(tau))]) / mu_p
    mesh = meshio.read(args.run / f"ply1_{args.punch_mm:g}mm.vtu")
    X = (mesh.points - mesh.point_data["displacement_mm"])
    centre = X[mesh.cells_dict["quad"]].mean(axis=1)
    shear = mesh.cell_data_dict["shear_deg"]["quad"]
    h = args.element_mm
    print(f"punch {args.punch_mm:g} mm: blank-holder force {force_N:.0f} N, "
          f"μ·p per ply {mu_p:.0f} Pa")
    print("| y (mm) | slip ∫γ dx (mm) | measured peak (°) | model peak (°) | τ/μp (mm) |")
    print("|---:|---:|---:|---:|---:|")
    for y in np.arange(65.0, 140.0, h):
        row = (np.abs(centre[:, 1] - y) < h / 2) & (centre[:, 0] > 0)
        positive = np.clip(shear[row], 0.0, None)
        slip = np.sum(np.radians(positive)) * h * 1e-3
        k = min(int(np.searchsorted(slip_m, slip)), gamma.size - 1)
        print(f"| {y:.0f} | {slip * 1e3:.1f} | {positive.max():.1f} | "
              f"{np.degrees(gamma[k]):.1f} | {tau[k] / mu_p * 1e3:.0f} |")


if __name__ == "__main__":
    main()
