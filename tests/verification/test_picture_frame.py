"""Picture-frame simulation against its known answer (issue acceptance).

The simulated F_norm(γ) must give back the material law through eq. 1, with a homogeneous
shear field, a closed energy balance and quasi-static kinetic energy. CI runs the reduced
version at 4 mm elements (the coarsest the 17.5 mm arms allow); DRAPESIM_FULL=1 runs the
source's 1 mm (tens of minutes, see docs/validation.md for recorded figures).
"""

from __future__ import annotations

import csv
import json
import math
import os

import numpy as np
import pytest

from drapesim.materials import load_material
from drapesim.scenarios import picture_frame as pf

FULL = os.environ.get("DRAPESIM_FULL") == "1"
ELEMENT_SIZE_MM = 1.0 if FULL else 4.0


@pytest.fixture(scope="module", params=["positive", "negative"])
def frame_run(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(f"pf_{request.param}")
    summary = pf.run(load_material("fcim359"), request.param, out,
                     element_size_mm=ELEMENT_SIZE_MM, progress=False)
    return request.param, summary, out


def test_gives_back_the_law(frame_run):
    direction, s, out = frame_run
    assert s["rmse_percent"] <= 2.0
    assert s["direction"] == direction
    # signed shear: about +1 rad in a positive test, −1 rad in a negative one
    assert s["max_shear_rad"] == pytest.approx(1.0 if direction == "positive" else -1.0,
                                               abs=0.01)
    with (out / "curve.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    g = np.array([float(r["shear_rad"]) for r in rows])
    fn = np.array([float(r["fnorm_N_per_m"]) for r in rows])
    assert np.all(np.sign(g[g != 0]) == (1 if direction == "positive" else -1))
    law = load_material("fcim359").shear.fnorm(g, np.maximum.accumulate(np.maximum(g, 0)))
    # an independent check of the summary's figure from the written curve
    assert 100 * np.sqrt(np.mean((fn - law) ** 2)) / np.abs(law).max() == pytest.approx(
        s["rmse_percent"], rel=1e-3)


def test_homogeneous_quasi_static_and_balanced(frame_run):
    _, s, out = frame_run
    assert s["square_shear_std_deg_max"] < 0.5
    assert s["energy_balance_error_percent"] < 1.0
    assert s["kinetic_to_internal_max_percent"] < 1.0
    assert s["hourglass_to_internal_max_percent"] < 5.0
    assert json.loads((out / "summary.json").read_text()) == s
    for name in ("picture_frame.png", "energies.png", "final.vtu"):
        assert (out / name).stat().st_size > 1000


def test_final_vtu_fields(frame_run):
    import meshio

    direction, s, out = frame_run
    mesh = meshio.read(out / "final.vtu")
    shear = mesh.cell_data["shear_deg"][0]
    assert len(shear) == s["elements"]
    # the central square sits at the frame's shear angle, with its sign
    expected = math.degrees(s["max_shear_rad"])
    assert np.median(shear) == pytest.approx(expected, abs=0.5)
    for name in ("fibre_strain_1", "fibre_strain_2", "stitch_damage", "yarn_direction_1",
                 "yarn_direction_2"):
        assert name in mesh.cell_data
    # the test stays in its plane to the bit, which is why its model leaves out the
    # yarn lines' bending (zero on a flat ply)
    assert np.all(mesh.points[:, 2] == 0.0)
    assert "displacement_mm" in mesh.point_data


def _displacement_for_shear_mm(gamma):
    theta = math.pi / 2 - gamma
    return 2 * pf.FRAME_LENGTH_MM * (math.cos(theta / 2) - 1 / math.sqrt(2))


def test_load_unload_reload_shows_irreversible_stitch_damage(tmp_path):
    fabric = load_material("fcim359")
    gamma_max = 0.65
    s = pf.run(fabric, "positive", tmp_path, element_size_mm=4.0,
               max_displacement_mm_=_displacement_for_shear_mm(gamma_max),
               unload_fraction=0.3, progress=False)
    with (tmp_path / "curve.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    g = np.array([float(r["shear_rad"]) for r in rows])
    fn = np.array([float(r["fnorm_N_per_m"]) for r in rows])
    i_top = int(np.argmax(g))
    i_low = i_top + int(np.argmin(g[i_top:]))
    assert g[i_low] < 0.3, "the frame unloaded"
    probe = 0.4
    first = np.interp(probe, g[:i_top], fn[:i_top])
    reload = np.interp(probe, g[i_low:], fn[i_low:])
    intact = (-3520 * gamma_max + 2640) / (2000 * gamma_max - 120)
    stitch_virgin = 2000 * probe - 120
    # reloading at 0.4 rad meets only the surviving stitches (tolerance: 3 % of the
    # curve's peak, the scale of the dynamic ripple at 4 mm)
    assert reload == pytest.approx(first - (1 - intact) * stitch_virgin,
                                   abs=0.03 * np.abs(fn).max())
    assert reload < first - 400
    assert s["stitch_damage_interior_mean"] == pytest.approx(1 - intact, abs=0.02)
    assert s["rmse_percent"] <= 2.0  # against the law along the path, with its history
    assert s["energy_balance_error_percent"] < 1.0


# one direction is enough (the positive one has the stitch): the module's positive run
@pytest.mark.parametrize("frame_run", ["positive"], indirect=True)
def test_yarn_stiffness_scaling_gives_back_the_law_in_a_third_of_the_steps(frame_run,
                                                                           tmp_path):
    # the frame shears the fabric through the yarns of its arms: a tenth of their
    # tensile stiffness lets the arms stretch a little (RMSE 1.7 % against 0.6 % at
    # 4 mm), within the test's 2 %, in 1/√10 the steps (a little more: the hourglass
    # stiffness is kept)
    _, plain, _ = frame_run
    scaled = pf.run(load_material("fcim359"), "positive", tmp_path / "scaled",
                    element_size_mm=ELEMENT_SIZE_MM, progress=False, yarn_modulus_factor=0.1)
    assert scaled["yarn_modulus_factor"] == 0.1
    assert scaled["rmse_percent"] <= 2.0
    assert abs(scaled["rmse_percent"] - plain["rmse_percent"]) < 1.5
    assert scaled["kinetic_to_internal_max_percent"] < 1.0
    assert scaled["energy_balance_error_percent"] < 1.0
    assert 0.3 < scaled["steps"] / plain["steps"] < 0.36


# one direction is enough (the positive one has the stitch): the module's positive run
@pytest.mark.parametrize("frame_run", ["positive"], indirect=True)
def test_selective_mass_scaling_gives_back_the_law_in_a_quarter_of_the_steps(frame_run,
                                                                              tmp_path):
    # the added mass acts on the relative motion of neighbours only: the frame's
    # motion keeps its inertia (the same ramp rate), the law comes back as in the plain
    # scheme (2.5 mm: RMSE 0.71 % against 0.61 %), the step 4.4 times longer; the
    # heavier mesh-scale motions hold a little more kinetic energy (2.5 mm: 1.25 %
    # against 0.7 % of the internal energy: docs/decisions.md)
    _, plain, _ = frame_run
    sms = pf.run(load_material("fcim359"), "positive", tmp_path / "sms",
                 element_size_mm=ELEMENT_SIZE_MM, progress=False,
                 selective_mass_step_factor=5.0)
    assert sms["selective_mass_step_factor"] == 5.0
    assert sms["ramp_rate_per_s"] == plain["ramp_rate_per_s"]
    assert sms["rmse_percent"] <= 2.0
    assert abs(sms["rmse_percent"] - plain["rmse_percent"]) < 0.5
    assert sms["kinetic_to_internal_max_percent"] < 2.0
    assert sms["energy_balance_error_percent"] < 1.0
    assert 0.2 < sms["steps"] / plain["steps"] < 0.25
