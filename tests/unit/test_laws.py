"""Material laws of spec §3: values, stitch activity, energy consistency, damage."""

from __future__ import annotations

import numpy as np
import pytest

from drapesim.errors import InputError
from drapesim.materials import (
    ShearLaw,
    StitchLaw,
    fabric_to_toml,
    load_material,
    ncf_law,
    tabulated_law,
    woven_law,
)
from drapesim.materials import fabric_from_dict as _from_dict

H = 1e-6


def test_fcim359_total_at_half_radian(fcim359):
    # spec §2: the total peaks near 1 N/mm at 0.5 rad; 93.74 (yarn) + 880 (stitch)
    assert float(fcim359.shear.fnorm(0.5)) == pytest.approx(973.74, abs=0.01)
    assert float(fcim359.shear.fnorm(0.5)) == pytest.approx(974, rel=1e-3)


def test_fcim359_source_values(fcim359):
    assert fcim359.young_modulus_Pa == pytest.approx(138e9)
    assert fcim359.thickness_m == pytest.approx(0.4e-3)
    assert fcim359.areal_density_kg_per_m2 == pytest.approx(0.44)
    g = np.array([0.1, 0.3, 0.6, 0.7])
    expected_stitch = np.where(g < 0.5, 2000 * g - 120, -3520 * g + 2640)
    np.testing.assert_allclose(fcim359.shear.stitch_fnorm(g), expected_stitch, rtol=1e-12)
    yarn = 29.56 * g**5 - 65.56 * g**4 + 137.06 * g**3 + 94.73 * g**2 + 112.19 * g
    np.testing.assert_allclose(fcim359.shear.yarn_fnorm(g), yarn, rtol=1e-12)


def test_yarn_rotation_is_odd(fcim359):
    # without its stitch the NCF is mirror-symmetric across a yarn direction, which
    # turns γ into −γ: the polynomial fitted in positive shear continues oddly, so that
    # the shear law's asymmetry is the stitch's alone
    g = np.linspace(0.0, 1.2, 61)
    np.testing.assert_allclose(fcim359.shear.yarn_fnorm(-g), -fcim359.shear.yarn_fnorm(g),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fcim359.shear.fnorm(-g), -fcim359.shear.yarn_fnorm(g),
                               rtol=1e-12, atol=1e-12)
    yarn_only = ShearLaw(kind="ncf", poly_N_per_m=fcim359.shear.poly_N_per_m)
    np.testing.assert_allclose(fcim359.shear.energy(-g), yarn_only.energy(g), rtol=1e-12,
                               atol=1e-14)
    # the locking continuation is the same on both sides
    lock = fcim359.shear.locking
    assert lock[0] == pytest.approx(-lock[3]) and lock[1] == pytest.approx(-lock[4])
    # −0.5 rad: −(112.19·0.5 + 94.73·0.25 + 137.06·0.125 − 65.56·0.0625 + 29.56/32)
    assert float(fcim359.shear.fnorm(-0.5)) == pytest.approx(-93.736, abs=1e-3)


def test_stitch_inactive_outside_its_range(fcim359):
    below = np.linspace(0.0, 0.06, 50)
    above = np.linspace(0.75, 1.4, 50)
    negative = np.linspace(-1.4, -1e-6, 50)
    for g in (below, above, negative):
        assert np.all(fcim359.shear.stitch_fnorm(g) == 0.0)
    # and it is active in between
    assert np.all(fcim359.shear.stitch_fnorm(np.linspace(0.07, 0.74, 50)) > 0.0)


def _laws(fcim359):
    return {
        "ncf": fcim359.shear,
        "woven": woven_law([150.0, 60.0, 40.0]),
        "tabulated": tabulated_law([-1.0, -0.5, -0.1, 0.0, 0.2, 0.6, 1.0],
                                   [-400.0, -80.0, -10.0, 0.0, 30.0, 200.0, 900.0]),
    }


@pytest.mark.parametrize("kind", ["ncf", "woven", "tabulated"])
def test_moment_is_energy_derivative(fcim359, kind):
    law = _laws(fcim359)[kind]
    # the stored energy is a potential of γ wherever the damage does not evolve: on a
    # virgin path outside the damage range, or below a fixed history γ_max
    for history in (0.0, 0.62, 0.9):
        gammas = np.linspace(-1.5, 1.5, 61) + 1e-3  # avoid landing on a kink
        if history == 0.0:
            gammas = gammas[(gammas + H < 0.5) | (gammas - H > 0.75)]
        else:
            gammas = gammas[gammas + H < history]
        fd = (law.energy(gammas + H, history) - law.energy(gammas - H, history)) / (2 * H)
        np.testing.assert_allclose(fd, law.moment(gammas, history), rtol=1e-6, atol=1e-5)
    g = np.array([-0.8, 0.3])
    np.testing.assert_allclose(law.moment(g), law.fnorm(g) * np.cos(g), rtol=1e-14)
    assert law.energy(0.0) == 0.0


@pytest.mark.parametrize("kind", ["ncf", "woven", "tabulated"])
def test_locking_keeps_the_yarn_moment_growing_to_90_degrees(fcim359, kind):
    law = _laws(fcim359)[kind]
    gammas = np.radians(np.linspace(-89.5, 89.5, 3581))
    yarn_moment = law.yarn_fnorm(gammas) * np.cos(gammas)
    assert np.all(np.diff(yarn_moment) > 0.0)
    # below the locking angles the law is the calibrated one, untouched
    lock = law.locking
    inside = gammas[(gammas > lock[0]) & (gammas < lock[3])]
    unlocked = ShearLaw(law.kind, law.poly_N_per_m, law.stitch, law.table_gamma_rad,
                        law.table_fnorm_N_per_m, law.table_slope_N_per_m)
    np.testing.assert_array_equal(law.fnorm(inside), _unlocked_fnorm(unlocked, inside))
    # the moment is continuous through the locking angles
    for angle in (lock[0], lock[3]):
        if abs(angle) < np.pi / 2:
            below, above = law.moment(np.array([angle - 1e-9, angle + 1e-9]))
            assert above == pytest.approx(below, rel=1e-6)


def _unlocked_fnorm(law, gammas):
    from drapesim.kernels import laws

    out = np.empty_like(gammas)
    laws.evaluate_on_array(gammas, np.zeros_like(gammas), 0, *law._unlocked_args(),
                           laws.NO_LOCK, out)
    return out


def test_fcim359_locks_where_its_moment_peaks(fcim359):
    # C = F_yarn·cos γ of the source polynomial peaks at ±61.77° (odd in γ)
    lock = fcim359.shear.locking
    assert np.degrees(lock[0]) == pytest.approx(-61.77, abs=0.01)
    assert np.degrees(lock[3]) == pytest.approx(61.77, abs=0.01)
    assert lock[1] == pytest.approx(-169.00, abs=0.01)
    assert lock[4] == pytest.approx(169.00, abs=0.01)
    assert lock[2] > 0.0 and lock[5] > 0.0


def test_energy_is_integral_of_moment_against_quadrature(fcim359):
    from scipy.integrate import quad

    law = fcim359.shear
    lock = law.locking
    for g in (-1.45, -1.2, -0.3, 0.05, 0.4, 0.7, 1.1, 1.4):
        history = max(g, 0.7)
        ref, _ = quad(lambda x, h=history: float(law.moment(x, h)), 0.0, g,
                      points=[0.06, 0.5, 0.75, lock[3]] if g > 0 else [lock[0]],
                      limit=200)
        assert float(law.energy(g, history)) == pytest.approx(ref, rel=1e-9, abs=1e-12)


def test_damage_is_irreversible_along_load_unload_reload(fcim359):
    law = fcim359.shear
    path = np.concatenate([np.linspace(0, 0.6, 61), np.linspace(0.6, 0.2, 41),
                           np.linspace(0.2, 0.65, 46), np.linspace(0.65, 0.3, 36),
                           np.linspace(0.3, 0.8, 51), np.linspace(0.8, 0.4, 41)])
    history = np.maximum.accumulate(path)
    damage = law.damage(history)
    assert np.all(np.diff(damage) >= 0.0), "damage must never heal"
    stitch = law.stitch_fnorm(path, history)
    # at 0.4 rad on the first reload: the virgin stitch force times the survivors of 0.6
    intact_06 = 1.0 - float(law.damage(0.6))
    assert intact_06 == pytest.approx((-3520 * 0.6 + 2640) / (2000 * 0.6 - 120))
    assert float(law.stitch_fnorm(0.4, 0.6)) == pytest.approx(intact_06 * (2000 * 0.4 - 120))
    assert float(law.stitch_fnorm(0.4, 0.6)) < float(law.stitch_fnorm(0.4)) - 100.0
    # reloading to the old maximum meets the damage envelope again
    assert float(law.stitch_fnorm(0.6, 0.6)) == pytest.approx(-3520 * 0.6 + 2640)
    # after 0.8 rad (past failure) every stitch has gone: zero on the last unloading
    assert np.all(stitch[-41:] == 0.0)
    # yarn rotation is elastic: the non-stitch part depends on γ alone
    np.testing.assert_allclose(law.fnorm(path, history) - stitch, law.yarn_fnorm(path))


def test_woven_is_odd_and_tabulated_interpolates(fcim359):
    laws = _laws(fcim359)
    g = np.linspace(0.0, 1.2, 25)
    np.testing.assert_allclose(laws["woven"].fnorm(-g), -laws["woven"].fnorm(g), rtol=1e-14)
    tab = laws["tabulated"]
    np.testing.assert_allclose(tab.fnorm(tab.table_gamma_rad), tab.table_fnorm_N_per_m,
                               rtol=1e-12, atol=1e-9)
    dense = np.linspace(-1.0, 1.0, 2001)
    assert np.all(np.diff(tab.fnorm(dense)) >= -1e-9), "monotone data stay monotone"


def test_stitch_law_rejects_bad_break_points():
    with pytest.raises(ValueError):
        StitchLaw(0.5, 0.4, 0.7, 800.0)
    with pytest.raises(ValueError):
        StitchLaw(0.05, 0.4, 0.7, -1.0)
    with pytest.raises(ValueError):
        ncf_law([], StitchLaw(0.05, 0.4, 0.7, 800.0))


def test_yarn_tension_and_compression(fcim359):
    eps = np.array([-0.03, 0.0, 0.01])
    et = 138e9 * 0.4e-3
    np.testing.assert_allclose(fcim359.yarn_tension(eps), [0.001 * et * -0.03, 0.0, et * 0.01])
    assert fcim359.wave_speed_m_per_s == pytest.approx(np.sqrt(et / 0.44))


def test_material_toml_round_trip(tmp_path, fcim359):
    import tomllib

    path = tmp_path / "copy.toml"
    path.write_text(fabric_to_toml(fcim359))
    again = load_material(path)
    g = np.linspace(-1, 1, 41)
    np.testing.assert_array_equal(again.shear.fnorm(g), fcim359.shear.fnorm(g))
    for law in (woven_law([100.0, 20.0]), tabulated_law([-1, 0, 1], [-50, 0, 80])):
        data = tomllib.loads(fabric_to_toml(fcim359.__class__(**{**fcim359.__dict__,
                                                                 "shear": law})))
        np.testing.assert_allclose(_from_dict(data).shear.fnorm(g), law.fnorm(g))


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda d: d["tension"].pop("young_modulus_GPa"), "tension.young_modulus_GPa"),
        (lambda d: d["tension"].update(young_modulus_GPa="138"), "tension.young_modulus_GPa"),
        (lambda d: d.update(thickness_mm=-0.4), "thickness_mm"),
        (lambda d: d["shear"]["stitch"].update(failure_rad=0.3), "shear.ncf.stitch"),
        (lambda d: d["shear"].update(law="knitted"), "shear"),
        (lambda d: d.update(thickness_m=0.0004), "thickness_m"),
        # a yarn force falling from γ = 0: no stable law to lock
        (lambda d: d["shear"]["yarn_rotation"].update(coefficients_N_per_m=[-112.0, 94.7]),
         "[shear]"),
    ],
)
def test_bad_material_file_names_the_field(tmp_path, edit, field):
    import tomllib

    import tomli_w

    data = tomllib.loads(fabric_to_toml(load_material("fcim359")))
    edit(data)
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(data))
    with pytest.raises(InputError) as err:
        load_material(path)
    msg = str(err.value)
    assert str(path) in msg and field in msg and "\n" not in msg


def test_unknown_material_name():
    with pytest.raises(InputError, match="unknown material 'fcim999'.*fcim359"):
        load_material("fcim999")


def test_unknown_key_suggests_the_closest(tmp_path):
    text = fabric_to_toml(load_material("fcim359")).replace("thickness_mm", "thicknes_mm")
    path = tmp_path / "typo.toml"
    path.write_text(text)
    with pytest.raises(InputError, match="did you mean 'thickness_mm'"):
        load_material(path)
