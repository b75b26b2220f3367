"""Benchmark: the all-in cost of a forming step, per part, and the memory it needs.

Builds the reference case (two 300 mm plies, spec §5.2) at each element size, runs a
few hundred steps to get the plies into contact with the tools and each other (the
plies start stacked in contact: every ply–ply slave is active from the first step),
then times each part of the step separately — membrane, each rigid tool, each ply–ply
pass, the nodal update — and the plain solver step. Reports ns per element-cycle (the
forming issue's figure: whole step / elements) and the peak resident memory of the
process after building the model (what a run of that size needs, less the outputs).

    python benchmarks/forming_step.py [--sizes 5,2,1] [--steps 300]
    python benchmarks/forming_step.py --checkpoint RUN_DIR [--steps 300] [--kernels]

``--kernels`` adds a table of every compiled kernel the step calls, timed call by call
(ns per element-cycle); what the kernels leave of the step is Python and the calls.

The full run time of a size follows from ns per element-cycle × elements × steps
(steps = punch time / stable step, printed). The first steps of a run are not the
whole story: under the full blank-holder force and over the formed dome more nodes
touch the tools and each other. ``--checkpoint RUN_DIR`` times the step at the state of
a forming run's checkpoint (``RUN_DIR/checkpoint.npz`` with its config.toml and
material.toml, as `drapesim form` leaves them while running or when interrupted).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib
import resource
import time
from pathlib import Path

import numba
import numpy as np
from _machine import machine_line

from drapesim.checkpoint import read_checkpoint
from drapesim.config import FormConfig, load_form_config, with_overrides
from drapesim.materials import load_material
from drapesim.scenarios import hemisphere


def _timed(totals: dict, name: str, fn, *args) -> None:
    start = time.perf_counter()
    fn(*args)
    totals[name] = totals.get(name, 0.0) + time.perf_counter() - start


KERNEL_CALLERS = ("drapesim.contact.plyply", "drapesim.contact.tool",
                  "drapesim.contact.shapes", "drapesim.forming.stage", "drapesim.solver",
                  "drapesim.massmatrix")
"""The modules whose compiled kernels --kernels times (where the step calls them)."""


@contextlib.contextmanager
def kernel_timers(totals: dict):
    """Every compiled kernel these modules call, wrapped to add its wall time to
    ``totals`` (name: seconds) while the context is open."""
    patched = []
    for module_name in KERNEL_CALLERS:
        module = importlib.import_module(module_name)
        for name, obj in list(vars(module).items()):
            if not isinstance(obj, numba.core.registry.CPUDispatcher):
                continue

            def timed(*args, _fn=obj, _name=name):
                start = time.perf_counter()
                result = _fn(*args)
                totals[_name] = totals.get(_name, 0.0) + time.perf_counter() - start
                return result

            setattr(module, name, timed)
            patched.append((module, name, obj))
    try:
        yield
    finally:
        for module, name, obj in patched:
            setattr(module, name, obj)


def measure(element_size_mm: float, steps: int, checkpoint_dir: Path | None = None,
            geometry_every: int | None = None,
            yarn_modulus_factor: float | None = None,
            implicit_contact_sweeps: int | None = None,
            selective_mass_step_factor: float | None = None,
            kernels: bool = False, bending_rigidity_N_mm: float | None = None,
            plyply_contact_implicit: bool | None = None) -> dict:
    if checkpoint_dir is None:
        config = FormConfig.model_validate({"mesh": {"element_size_mm": element_size_mm}})
        fabric = load_material("fcim359")
    else:
        config, _ = load_form_config(checkpoint_dir / "config.toml")
        fabric = load_material(checkpoint_dir / "material.toml")
    if bending_rigidity_N_mm is not None:
        fabric = dataclasses.replace(fabric, bending_rigidity_N_m=bending_rigidity_N_mm * 1e-3)
    if geometry_every is not None:
        config = with_overrides(config, **{"numerics.contact_geometry_every": geometry_every})
    if yarn_modulus_factor is not None:
        config = with_overrides(config, **{"numerics.yarn_modulus_factor": yarn_modulus_factor})
    if implicit_contact_sweeps is not None:
        config = with_overrides(config, **{"numerics.implicit_contact_sweeps":
                                           implicit_contact_sweeps})
    if plyply_contact_implicit is not None:
        config = with_overrides(config, **{"numerics.plyply_contact_implicit":
                                           plyply_contact_implicit})
    if selective_mass_step_factor is not None:
        # one way to lengthen the step at a time: the yarns' own stiffness with it
        config = with_overrides(config, **{
            "numerics.selective_mass_step_factor": selective_mass_step_factor,
            "numerics.yarn_modulus_factor": (1.0 if yarn_modulus_factor is None
                                             else yarn_modulus_factor)})
    setup = hemisphere.build(config, fabric)
    model, stage = setup.model, setup.stage
    solver = setup.solver(output_every=10**9)
    punch_mm = 0.0
    if checkpoint_dir is not None:
        arrays, meta = read_checkpoint(checkpoint_dir / "checkpoint.npz")
        # another yarn modulus factor than the run's changes the step: the state is
        # stepped on with it (a timing, not a continuation of the run)
        meta["solver"]["dt"] = solver.dt
        hemisphere.restore_state(solver, arrays, meta)
        punch_mm = float(meta["punch_mm"])
    for _ in range(100):  # compile and settle the contacts
        solver.step()
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    parts: dict[str, float] = {}
    s, control, dt = solver.state, solver.control, solver.dt
    for _ in range(steps):
        _timed(parts, "membrane", solver.internal_forces)
        s.node_ext_force[:] = 0.0
        _timed(parts, "tools", stage.apply_tools, model, s, control, dt)
        _timed(parts, "ply-ply", stage.apply_plyply, model, s, dt)
        s.parts["press"].reaction_N = -float(np.sum(s.parts["upper"].force_along))
        _timed(parts, "update", solver.advance)
        # the blank holder's update and, with a step longer than the plain one, the
        # implicit normal contact (with selective mass scaling its impulses' M⁻¹; the
        # matrix's rebuild counts with "membrane", its solve with "update")
        _timed(parts, "after update", stage.after_advance, model, s, control, dt)
    start = time.perf_counter()
    for _ in range(steps):
        solver.step()
    whole = (time.perf_counter() - start) / steps
    elements = model.element_count
    kernel_s: dict[str, float] = {}
    if kernels:  # the same number of steps again, each kernel call timed
        with kernel_timers(kernel_s):
            start = time.perf_counter()
            for _ in range(steps):
                solver.step()
            kernel_s["(all)"] = time.perf_counter() - start
    run_steps = int(np.ceil(setup.motion.duration_s / model.time_step_s))
    return {"element_size_mm": config.mesh.element_size_mm, "elements": elements,
            "punch_mm": punch_mm,
            "ns": {k: v / steps / elements * 1e9 for k, v in parts.items()},
            "step_ns_per_element_cycle": whole / elements * 1e9,
            "run_steps": run_steps, "predicted_run_s": whole * run_steps,
            "peak_memory_mib": peak_mib,
            "kernels_ns": {k: v / steps / elements * 1e9 for k, v in kernel_s.items()}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="10,5,2", help="element sizes in mm")
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--checkpoint", type=Path, default=None,
                        help="a forming run's folder: time the step at its checkpoint")
    parser.add_argument("--contact-geometry-every", type=int, default=None,
                        help="numerics.contact_geometry_every (default: the config's)")
    parser.add_argument("--yarn-modulus-factor", type=float, default=None,
                        help="numerics.yarn_modulus_factor (default: the config's)")
    parser.add_argument("--implicit-contact-sweeps", type=int, default=None,
                        help="numerics.implicit_contact_sweeps (default: the config's)")
    parser.add_argument("--selective-mass-step-factor", type=float, default=None,
                        help="numerics.selective_mass_step_factor (the yarn modulus "
                        "factor then 1 unless given)")
    parser.add_argument("--bending-rigidity-n-mm", type=float, default=None,
                        help="the material's [bending] rigidity_N_mm (default: its own)")
    parser.add_argument("--plyply-contact-implicit", choices=("true", "false"),
                        default=None, help="numerics.plyply_contact_implicit (default: "
                        "the config's)")
    parser.add_argument("--kernels", action="store_true",
                        help="also time each compiled kernel the step calls (one more "
                        "round of --steps steps; ns per element-cycle, the rest is "
                        "Python and the calls' overhead)")
    args = parser.parse_args()
    print(machine_line(), f"numba threads {numba.get_num_threads()}")
    print("| element | punch | elements | membrane | tools | ply–ply | update | after update "
          "| whole step | run steps | predicted run | peak memory |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    runs = ([(None, args.checkpoint)] if args.checkpoint is not None
            else [(float(x), None) for x in args.sizes.split(",")])
    for size, checkpoint_dir in runs:
        r = measure(size, args.steps, checkpoint_dir, args.contact_geometry_every,
                    args.yarn_modulus_factor, args.implicit_contact_sweeps,
                    args.selective_mass_step_factor, args.kernels,
                    args.bending_rigidity_n_mm,
                    None if args.plyply_contact_implicit is None
                    else args.plyply_contact_implicit == "true")
        ns = r["ns"]
        print(f"| {r['element_size_mm']:g} mm | {r['punch_mm']:.1f} mm | {r['elements']:,} "
              f"| {ns['membrane']:.0f} | {ns['tools']:.0f} "
              f"| {ns['ply-ply']:.0f} | {ns['update']:.0f} | {ns['after update']:.0f} "
              f"| {r['step_ns_per_element_cycle']:.0f} | {r['run_steps']:,} "
              f"| {r['predicted_run_s']:.0f} s | {r['peak_memory_mib']:.0f} MiB |",
              flush=True)
        if r["kernels_ns"]:
            timed = dict(r["kernels_ns"])
            total = timed.pop("(all)")
            print(f"  kernels at {r['element_size_mm']:g} mm, ns per element-cycle "
                  f"(these steps {total:.0f} in all):")
            for name, value in sorted(timed.items(), key=lambda kv: -kv[1]):
                print(f"    {name:32s} {value:6.1f}")
            print(f"    {'(Python, calls)':32s} {total - sum(timed.values()):6.1f}")


if __name__ == "__main__":
    main()
