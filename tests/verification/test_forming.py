"""Forming: clamping equilibrium and energy, symmetry of a woven ply, NCF asymmetry.

The forming runs here are coarse (10 mm elements, one ply, a short fast stroke) so that
the suite stays short; docs/validation.md records the reference-case studies.
"""

from __future__ import annotations

import dataclasses
import functools

import numba
import numpy as np
import pytest

from drapesim.config import FormConfig
from drapesim.materials import load_material, woven_law
from drapesim.scenarios import hemisphere as hs


def test_clamping_two_plies_balances_force_and_energy():
    cfg = FormConfig.model_validate({
        "mesh": {"element_size_mm": 10.0}, "blank": {"plies": 2},
        "tools": {"fabric_compaction": False},
        "process": {"punch_stroke_mm": 0.001, "frames_mm": [0.001], "punch_time_ms": 5.0}})
    su = hs.build(cfg, load_material("fcim359"))
    solver = su.solver(output_every=500)
    solver.run(progress=False)
    parts = solver.state.parts
    bhf = su.control.blank_holder_force_N(su.motion.duration_s)
    assert bhf == pytest.approx(1200.0, rel=1e-3)
    # the stack carries the blank-holder force from platen to platen through the plies
    assert -np.sum(parts["upper"].force_along) == pytest.approx(bhf, rel=0.02)
    assert np.sum(parts["lower"].force_along) == pytest.approx(bhf, rel=0.02)
    between = sum(float(np.sum(parts[f"plyply{k}"].normal_force))
                  for k in range(len(su.stage.ply_pairs)))
    assert between == pytest.approx(bhf, rel=0.05)
    assert max(e.balance_error_percent for e in solver.stats.energies) < 0.1


def _clamp(compaction: bool, yarn_modulus_factor: float | None = None,
           plyply_implicit: bool | None = None):
    """A clamped two-ply stack (20 mm elements, the punch at rest), run through the
    clamping ramp (5.3 ms) and 8 ms more, about six periods of the platen on the
    compacting stack. Returns the setup, the solver and, per ply-1 node beyond the hole
    edge, the upper platen's force."""
    cfg = FormConfig.model_validate({
        "mesh": {"element_size_mm": 20.0}, "blank": {"plies": 2},
        "tools": {"fabric_compaction": compaction},
        "process": {"punch_stroke_mm": 0.001, "frames_mm": [0.001],
                    "punch_time_ms": 100.0},
        "numerics": {"yarn_modulus_factor": yarn_modulus_factor,
                     **({} if plyply_implicit is None
                        else {"plyply_contact_implicit": plyply_implicit})}})
    su = hs.build(cfg, load_material("fcim359"))
    m = su.model
    r = np.hypot(m.node_X[:, 0], m.node_X[:, 1])
    n0, n1 = su.ply_node_ranges[0]
    ply1 = np.zeros(m.node_count, dtype=bool)
    ply1[n0:n1] = True
    solver = su.solver(su.motion.clamp_s + 8e-3, output_every=500)
    solver.run(progress=False)
    return su, solver, -solver.state.parts["upper"].force_along[ply1 & (r > 0.065)]


@pytest.mark.parametrize(("yarn_modulus_factor", "plyply_implicit"),
                         [(1.0, None), (0.1, None), (0.1, True)],
                         ids=["plain", "yarn-scaling", "yarn-scaling-implicit-plyply"])
def test_compaction_clamps_to_the_laws_thickness(yarn_modulus_factor, plyply_implicit):
    """Under the blank-holder force the platen settles where the two outer half plies
    carry the mean flange pressure by the compaction law: it sinks by h₀ − h(p). In
    the plain scheme and with the yarn stiffness scaling (the default), its ply–ply
    contact explicit (the default) or implicit."""
    su, solver, flange = _clamp(True, yarn_modulus_factor, plyply_implicit)
    law = su.fabric.compaction
    upper = solver.state.parts["upper"]
    bhf = su.control.blank_holder_force_N(solver.state.time_s)
    pressed_area = float(np.sum(su.stage.upper.node_area_m2[upper.normal_force > 0.0]))
    # plus what the plies sink into each other under the ply–ply penalty (on the mean
    # 0.26 µm with the penalty at the plain step, 2.5 µm explicit at the run's step:
    # 2.1 % of the 117 µm sink)
    (a0, a1), (b0, b1) = su.ply_node_ranges
    z = solver.state.node_x[:, 2]
    r = np.hypot(su.model.node_X[a0:a1, 0], su.model.node_X[a0:a1, 1])
    between = 2.0 * su.stage.contact_offset_m - (z[a0:a1] - z[b0:b1])[r > 0.065]
    expected = -(law.free_thickness_m - law.thickness_m(bhf / pressed_area)) - np.mean(between)
    assert upper.offset_m == pytest.approx(expected, rel=0.03)
    # the platen still rings a little (its damping ratio is about 0.04)
    assert -np.sum(upper.force_along) == pytest.approx(bhf, rel=0.05)
    # the whole flange is pressed
    assert np.mean(flange > 0.0) > 0.95
    # the platen drops onto the stack within a period of its ringing: the balance error
    # peaks there (0.16 % at 2.3 ms) and falls to 0.02 % as it settles; scaled, the
    # ply–ply contact's implicit correction damps the ringing unbooked (0.41 % at the
    # peak, 0.14 % at the end, docs/decisions.md)
    assert max(e.balance_error_percent for e in solver.stats.energies) < 0.5
    final = 0.2 if yarn_modulus_factor < 1.0 and plyply_implicit else 0.05
    assert solver.stats.energies[-1].balance_error_percent < final


def test_explicit_plyply_penalty_is_taken_at_the_runs_step():
    """With the yarn stiffness scaling and plyply_contact_implicit = false (the
    defaults), each slot of the clamped stack pushes with k = α·(m/2)/Δt² of the run's
    step Δt (ten times softer than at the plain step, k·Δt²/m = α/2 per slot: stable
    explicitly), and no implicit correction acts between the plies."""
    su, solver, _ = _clamp(True, 0.1)
    model, state = su.model, solver.state
    dt = solver.dt
    # about 1/√0.1 times the plain step (the bending's own bound shortens it a little)
    assert dt > 3.0 * model.reference_time_step_s
    alpha = su.config.numerics.contact_penalty
    offset = 2.0 * su.stage.contact_offset_m
    checked = 0
    for k, pair in enumerate(su.stage.ply_pairs):
        part = state.parts[f"plyply{k}"]
        assert not pair.correct(model, state, part, dt)
        x = state.node_x
        for s, n in enumerate(pair.slave_nodes):
            pushed = 0.0
            for j in range(part.contact_elems.shape[1]):
                c = part.contact_elems[s, j]
                if c < 0:
                    continue
                point = part.contact_weights[s, j] @ x[pair.master_elem_nodes[c]]
                p = offset - part.contact_normal[s, j] @ (x[n] - point)
                pushed += max(p, 0.0)
            if pushed > 0.0:
                kp = alpha * 0.5 * model.node_mass[n] / dt**2
                # the forces were taken at the start of the last step, the positions
                # moved on by one step since (7.5e-7 here; at the plain step's penalty
                # the ratio would be ten)
                assert part.normal_force[s] == pytest.approx(kp * pushed, rel=1e-4)
                checked += 1
    assert checked > 20


@pytest.mark.parametrize("numerics", [{"yarn_modulus_factor": 1.0},
                                      {"yarn_modulus_factor": 0.1},
                                      {"yarn_modulus_factor": 0.1,
                                       "plyply_contact_implicit": True},
                                      {"selective_mass_step_factor": 5.0}],
                         ids=["plain", "yarn-scaling", "yarn-scaling-implicit-plyply",
                              "selective-mass"])
def test_two_ply_forming_identical_with_one_and_two_threads(numerics):
    # the ply–ply reactions of many slaves meet at the same master nodes: summed per node
    # in slave order, the result must not depend on the thread count (with the yarn
    # stiffness scaling the implicit contact's impulses as well, with the selective mass
    # scaling its line solves)
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two threads")
    cfg = FormConfig.model_validate({
        "mesh": {"element_size_mm": 10.0}, "blank": {"plies": 2},
        "process": {"punch_stroke_mm": 10.0, "frames_mm": [10.0], "punch_time_ms": 3.0},
        "numerics": numerics})
    results = []
    for threads in (1, 2):
        numba.set_num_threads(threads)
        su = hs.build(cfg, load_material("fcim359"))
        solver = su.solver(output_every=10**9)
        # (3000 plain steps: the same simulated time, 2.3 ms, with a longer step)
        for _ in range(int(3000 * su.model.reference_time_step_s / solver.dt)):
            solver.step()
        results.append((solver.state.node_x.copy(),
                        [solver.state.parts[f"plyply{k}"].normal_force.copy()
                         for k in range(len(su.stage.ply_pairs))]))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    (x1, fn1), (x2, fn2) = results
    assert all(np.count_nonzero(f) > 50 for f in fn1), "the plies press on each other"
    assert np.array_equal(x1, x2)
    assert all(np.array_equal(a, b) for a, b in zip(fn1, fn2, strict=True))


def _coarse_form(fabric, stroke_mm=30.0):
    cfg = FormConfig.model_validate({
        "mesh": {"element_size_mm": 10.0}, "blank": {"plies": 1},
        "process": {"punch_stroke_mm": stroke_mm, "frames_mm": [stroke_mm],
                    "punch_time_ms": 30.0}})
    su = hs.build(cfg, fabric)
    solver = su.solver(output_every=1000)
    solver.run(progress=False)
    solver.evaluate_fields()
    centres = su.model.node_X[su.model.elem_nodes].mean(axis=1)[:, :2]
    return np.degrees(solver.fields.shear_rad), centres, solver


def _mirror_index(centres, transform):
    """Index of the element whose reference centre is the transformed centre."""
    target = transform(centres)
    key = {tuple(np.round(c * 1e4).astype(int)): i for i, c in enumerate(centres)}
    return np.array([key[tuple(np.round(t * 1e4).astype(int))] for t in target])


@pytest.fixture(scope="module")
def woven_run():
    fcim = load_material("fcim359")
    woven = dataclasses.replace(fcim, name="woven-test",
                                shear=woven_law([112.19, 137.06, 29.56]))
    return _coarse_form(woven)


def test_woven_shear_map_is_four_fold_symmetric(woven_run):
    shear, centres, solver = woven_run
    assert np.abs(shear).max() > 5.0, "the ply was sheared"
    # mirror in x or y flips the sign of γ (one yarn direction reverses); the diagonal
    # mirror swaps the families and keeps it
    for transform, sign in ((lambda c: c * [-1, 1], -1), (lambda c: c * [1, -1], -1),
                            (lambda c: c[:, ::-1], 1)):
        mirror = _mirror_index(centres, transform)
        assert np.abs(shear - sign * shear[mirror]).max() < 1.0
    assert max(e.balance_error_percent for e in solver.stats.energies) < 2.0


def test_ncf_shows_the_stitch_asymmetry(woven_run):
    shear, centres, _ = _coarse_form(load_material("fcim359"))
    woven_shear = woven_run[0]
    inside = np.hypot(centres[:, 0], centres[:, 1]) < 0.052
    # the stitch stiffens positive shear: the positive extreme is smaller than the
    # negative one, while the symmetric woven law gives equal extremes
    assert abs(shear[inside].min()) > 1.3 * shear[inside].max()
    w = woven_shear[inside]
    assert abs(abs(w.min()) - w.max()) < 1.0


@functools.cache  # the plain run serves two tests
def _two_ply_shear(yarn_modulus_factor, stroke_mm=20.0, selective_mass_step_factor=1.0):
    cfg = FormConfig.model_validate({
        "mesh": {"element_size_mm": 20.0}, "blank": {"plies": 2},
        "process": {"punch_stroke_mm": stroke_mm, "frames_mm": [stroke_mm],
                    "punch_time_ms": 60.0},
        "numerics": {"yarn_modulus_factor": yarn_modulus_factor,
                     "selective_mass_step_factor": selective_mass_step_factor}})
    su = hs.build(cfg, load_material("fcim359"))
    solver = su.solver(output_every=500)
    stats = solver.run(progress=False)
    solver.evaluate_fields()
    return (np.degrees(solver.fields.shear_rad), su.stage.punch_force_N(solver.state),
            solver.dt, stats, su.model.reference_time_step_s)


def test_yarn_stiffness_scaling_keeps_the_forming_answer():
    # a tenth of the tensile stiffness, the contact implicit at the plain step's penalty:
    # the step 1/√0.1 times longer, the shear field and the punch force those of the
    # plain explicit scheme (the reference case at 10 mm: 0.46°, 1.8 %, docs/decisions.md)
    plain, force, dt, _, _ = _two_ply_shear(1.0)
    scaled, force_s, dt_s, stats, ref_dt = _two_ply_shear(0.1)
    # (a little less than 1/√0.1: the hourglass stiffness is not scaled)
    assert 3.0 < dt_s / dt <= 1.0 / np.sqrt(0.1)
    assert ref_dt == pytest.approx(dt, rel=1e-12)
    assert np.abs(plain).max() > 10.0, "the plies shear"
    assert np.abs(scaled - plain).max() < 1.0
    assert force_s == pytest.approx(force, rel=0.05)
    # the implicit step's own dissipation is not booked (docs/decisions.md): in this
    # fast punch (60 ms) it shows as up to 1.8 % of balance error mid-run (the plain
    # scheme: 0.03 %), 0.5 % at the end; the 250 ms reference case at 10 mm: 0.06 %
    balance = [e.balance_error_percent for e in stats.energies]
    assert max(balance[20:]) < 2.5 and balance[-1] < 1.0


def test_selective_mass_scaling_keeps_the_forming_answer():
    # mass on the in-plane relative motion along the mesh lines, g = 3: the step 2.76
    # times longer, the shear field and the punch force those of the plain explicit
    # scheme (here 0.7 % in force; g = 5 gives −13 % in this fast, coarse case, where
    # the heavier mesh-scale motions come near the punch's time scale, and −5.5 % at
    # 50 mm in the 10 mm reference case: docs/decisions.md)
    plain, force, dt, _, _ = _two_ply_shear(1.0)
    sms, force_s, dt_s, stats, ref_dt = _two_ply_shear(1.0, selective_mass_step_factor=3.0)
    assert 2.7 < dt_s / dt < 3.0
    assert ref_dt == pytest.approx(dt, rel=1e-12)
    assert np.abs(plain).max() > 10.0, "the plies shear"
    assert np.abs(sms - plain).max() < 1.0
    assert force_s == pytest.approx(force, rel=0.05)
    balance = [e.balance_error_percent for e in stats.energies]
    assert max(balance[20:]) < 2.5 and balance[-1] < 1.0


DOME_MM = (15.0, 35.0)
"""Reference radii of the annulus round the pole whose mean shear tells a pre-shear."""


def _reference_case_at_10_mm(**changes):
    """The reference case (two plies, the full 50 mm stroke, today's defaults) at 10 mm
    elements, the punch twice as fast as its 250 ms (every shear statistic of
    `summary.json` within 0.6° of the 250 ms run's, docs/validation.md). Returns, at
    50 mm, ply 1's mean shear over the DOME_MM annulus and over the pole (degrees), and
    per ply the share of its flange nodes (reference r > 60 mm) that a tool presses."""
    cfg = FormConfig.model_validate({"mesh": {"element_size_mm": 10.0},
                                     "process": {"punch_time_ms": 125.0}, **changes})
    su = hs.build(cfg, load_material("fcim359"))
    solver = su.solver(output_every=10**9)
    solver.run(progress=False)
    solver.evaluate_fields()
    m, parts = su.model, solver.state.parts
    shear = np.degrees(solver.fields.shear_rad)
    centres = m.node_X[m.elem_nodes].mean(axis=1)
    e0, e1 = su.ply_element_ranges[0]
    r_mm = 1e3 * np.hypot(centres[e0:e1, 0], centres[e0:e1, 1])
    dome = (r_mm >= DOME_MM[0]) & (r_mm <= DOME_MM[1])
    pole = shear[e0:e1][r_mm <= 10.0]
    pressed = parts["lower"].normal_force + parts["upper"].normal_force
    r_node_mm = 1e3 * np.hypot(m.node_X[:, 0], m.node_X[:, 1])
    flange_pressed = [float(np.mean(pressed[n0:n1][r_node_mm[n0:n1] > 60.0] > 0.0))
                      for n0, n1 in su.ply_node_ranges]
    return float(np.mean(shear[e0:e1][dome])), float(np.mean(pole)), flange_pressed


def test_the_stack_does_not_pre_shear_over_the_punch():
    # Issue 17: with a rigid platen resting on the stack's highest points the flange
    # was pressed in patches, slipped, and late in the stroke the whole stack sheared
    # negatively: at 50 mm the annulus r = 15–35 mm round the pole averaged −17.4°,
    # the pole −13.6°, and 73 % of ply 1's flange carried a platen (this code with
    # `fabric_compaction = false` and the flange damping of then, 1000 /s;
    # docs/validation.md; this helper gives −17.5°, −13.4° and 27 / 39 % of the plies'
    # flanges pressed by a tool). A pin-jointed net on the punch has zero mean shear
    # over any annulus round the pole (a mirror in a yarn axis maps it onto itself and
    # flips the sign of γ), and so should a ply whose dome follows the punch. With the
    # fabric's compaction law the platens press nearly the whole flange (today: +0.8°,
    # +7.4°, 90 / 94 %).
    dome_deg, pole_deg, flange_pressed = _reference_case_at_10_mm()
    assert abs(dome_deg) < 5.0
    assert pole_deg > -5.0
    assert min(flange_pressed) > 0.8
