"""Benchmark: ns per element-cycle of the membrane step alone.

The step is what every run repeats: internal forces (membrane, hourglass, viscosity,
stitch history) and the nodal update (gather + central difference). Measured on square
plies of 90,000 and 360,000 elements in a sheared, stretched state, with 1 and 2 numba
threads; the median of several repeats is reported.

    python benchmarks/membrane_step.py [--steps 200] [--repeats 5]
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np
from _machine import machine_line

from drapesim.materials import load_material
from drapesim.mesh import square_ply_mesh
from drapesim.model import build_model
from drapesim.solver import ExplicitSolver, HeldNodes


def deformed_solver(element_size_m: float) -> ExplicitSolver:
    model = build_model([square_ply_mesh(0.3, element_size_m)], load_material("fcim359"))
    solver = ExplicitSolver(model, HeldNodes.of(model, [], 1.0))
    x = solver.state.node_x
    # 0.3 rad of shear with 0.1 % stretch: the shear law, yarn tension and hourglass
    # branches all active
    x[:, 0] += np.tan(0.3) * x[:, 1]
    x *= 1.001
    return solver


def time_steps(solver: ExplicitSolver, steps: int, repeats: int) -> float:
    solver.step()  # compile / warm caches
    best = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            solver.step()
        best.append(time.perf_counter() - t0)
    return 1e9 * float(np.median(best)) / (steps * solver.model.element_count)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"machine: {machine_line()}")
    print("| elements | threads | ns per element-cycle |")
    print("|---:|---:|---:|")
    for size in (1e-3, 0.5e-3):
        solver = deformed_solver(size)
        for threads in (1, 2):
            if threads > numba.config.NUMBA_NUM_THREADS:
                continue
            numba.set_num_threads(threads)
            ns = time_steps(solver, args.steps, args.repeats)
            print(f"| {solver.model.element_count:,} | {threads} | {ns:.1f} |", flush=True)


if __name__ == "__main__":
    main()
