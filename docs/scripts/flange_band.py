"""The friction-held shear band of the flange (docs/validation.md, issue 17): reads the
rows of a forming run's frame VTU of ply 1 and compares each row's positive peak with
the one-dimensional band model τ' = μ·p, Δu = (1/μp)·∫₀^τpeak γ dτ.

    python docs/scripts/flange_band.py RUN_DIR PUNCH_MM

RUN_DIR is a `drapesim form` output of a square blank (rows of element centres at
y = 65 mm and every element size on). The blank-holder force at PUNCH_MM, the platens'
friction coefficient, the hole and the blank come from its config.toml, the law from
its material.toml; each ply is held by one tool face (the two plies slide as one).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import meshio
import numpy as np

from drapesim.config import load_form_config
from drapesim.materials import load_material


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("punch_mm", type=float)
    args = parser.parse_args()
    config, _ = load_form_config(args.run / "config.toml")
    law = load_material(args.run / "material.toml").shear
    gamma = np.linspace(0.0, 0.4999, 20001)
    tau = law.moment(gamma, gamma)  # F_norm·cos γ on first loading (γ_max = γ), N/m
    table = np.array(config.process.blank_holder_force)
    force_N = float(np.interp(args.punch_mm, table[:, 0], table[:, 1]))
    hole_m = 0.5e-3 * config.hole_mm()[0]
    flange_m2 = (1e-3 * config.blank.size_mm) ** 2 - np.pi * hole_m**2
    mu_p = config.process.friction_tool_fabric * force_N / flange_m2
    slip_m = np.concatenate([[0.0], np.cumsum(0.5 * (gamma[1:] + gamma[:-1])
                                              * np.diff(tau))]) / mu_p
    mesh = meshio.read(args.run / f"ply1_{args.punch_mm:g}mm.vtu")
    X = (mesh.points - mesh.point_data["displacement_mm"])
    centre = X[mesh.cells_dict["quad"]].mean(axis=1)
    shear = mesh.cell_data_dict["shear_deg"]["quad"]
    h = config.mesh.element_size_mm
    print(f"punch {args.punch_mm:g} mm: blank-holder force {force_N:.0f} N, "
          f"μ·p per ply {mu_p:.0f} Pa")
    print("| y (mm) | slip ∫γ dx (mm) | measured peak (°) | model peak (°) | τ/μp (mm) |")
    print("|---:|---:|---:|---:|---:|")
    for y in np.arange(65.0, 0.5 * config.blank.size_mm - 0.5 * h, h):
        row = (np.abs(centre[:, 1] - y) < h / 2) & (centre[:, 0] > 0)
        positive = np.clip(shear[row], 0.0, None)
        slip = np.sum(np.radians(positive)) * h * 1e-3
        k = min(int(np.searchsorted(slip_m, slip)), gamma.size - 1)
        print(f"| {y:.0f} | {slip * 1e3:.1f} | {positive.max():.1f} | "
              f"{np.degrees(gamma[k]):.1f} | {tau[k] / mu_p * 1e3:.0f} |")


if __name__ == "__main__":
    main()
