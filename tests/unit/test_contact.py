"""Contact kernels: penalty, Coulomb friction with return mapping, ply–ply gradient."""

from __future__ import annotations

import numpy as np
import pytest

from drapesim.kernels.contact import rigid_contact
from drapesim.kernels.plyply import element_neighbours, plyply_contact
from drapesim.tools import HoledPlaten

DT = 1e-7
MASS = 1e-6


def _contact(x, v, mu, friction_force=None, alpha=0.1, damping=0.0, offset=0.2e-3):
    platen = HoledPlaten(hole_radius_m=0.05, fillet_radius_m=0.005, face_z_m=0.0, facing=1)
    n = len(x)
    d = np.zeros(n)
    nrm = np.zeros((n, 3))
    platen.distance(np.asarray(x, float), 0.0, d, nrm)
    arrays = dict(ff=np.zeros((n, 3)) if friction_force is None else friction_force,
                  fn=np.zeros(n), ext=np.zeros((n, 3)), fz=np.zeros(n), work=np.zeros(n),
                  loss=np.zeros(n), damp=np.zeros(n), pen=np.zeros(n))
    rigid_contact(d, nrm, np.asarray(v, float), np.full(n, MASS), np.ones(n, np.uint8),
                  offset, alpha, damping, mu, 0.0, DT, arrays["ff"], arrays["fn"],
                  arrays["ext"], arrays["fz"], arrays["work"], arrays["loss"],
                  arrays["damp"], arrays["pen"])
    return arrays


def test_penalty_normal_force_and_energy():
    k = 0.1 * MASS / DT**2
    pen = 1e-7
    a = _contact([[0.1, 0.0, 0.2e-3 - pen], [0.1, 0.0, 0.3e-3]], np.zeros((2, 3)), 0.3)
    assert a["fn"][0] == pytest.approx(k * pen, rel=1e-9)
    np.testing.assert_allclose(a["ext"][0], [0, 0, k * pen], rtol=1e-9)
    assert a["pen"][0] == pytest.approx(0.5 * k * pen**2, rel=1e-9)
    # a node clear of the tool feels nothing
    assert a["fn"][1] == 0 and np.all(a["ext"][1] == 0)


def test_friction_sticks_then_slips_on_the_coulomb_cone():
    k = 0.1 * MASS / DT**2
    pen = 1e-7
    mu = 0.3
    x = [[0.1, 0.0, 0.2e-3 - pen]]
    # slow tangential motion: elastic stick, force −k·Δu, no dissipation
    slow = 0.1 * mu * pen / DT
    a = _contact(x, [[slow, 0, 0]], mu)
    assert a["ext"][0, 0] == pytest.approx(-k * slow * DT, rel=1e-9)
    assert a["loss"][0] == 0.0
    # fast: the trial force leaves the cone, is returned to μ·f_n and dissipates
    fast = 10 * mu * pen / DT
    a = _contact(x, [[fast, 0, 0]], mu)
    fn = k * pen
    assert a["ext"][0, 0] == pytest.approx(-mu * fn, rel=1e-9)
    slip = fast * DT - mu * fn / k
    assert a["loss"][0] == pytest.approx(mu * fn * slip, rel=1e-9)


def test_contact_damping_never_pulls():
    a = _contact([[0.1, 0.0, 0.2e-3 - 1e-9]], [[0, 0, 50.0]], 0.0, damping=1.0)
    assert a["ext"][0, 2] >= 0.0


def _pair(x, side=1.0, mu=0.0, v=None):
    elem = np.array([[0, 1, 2, 3]])
    nb = element_neighbours(elem)
    n = len(x)
    out = dict(pair=np.array([0]), ff=np.zeros((1, 3)), fn=np.zeros(1), sf=np.zeros((1, 3)),
               mf=np.zeros((1, 4, 3)), loss=np.zeros(1), damp=np.zeros(1), pen=np.zeros(1))
    plyply_contact(np.array([4]), out["pair"], elem, nb, np.asarray(x, float),
                   np.zeros((n, 3)) if v is None else v, np.full(n, MASS), side, 0.4e-3,
                   0.1, 0.0, mu, DT, out["ff"], out["fn"], out["sf"], out["mf"],
                   out["loss"], out["damp"], out["pen"])
    f = np.zeros((n, 3))
    f[4] = out["sf"][0]
    f[:4] = out["mf"][0]
    return out["pen"][0], f


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_plyply_force_is_gradient_of_penalty_energy(side):
    # a warped, non-square master element and a slave penetrating its offset surface
    x = np.array([[0, 0, 0], [1, 0, 0.05], [1.1, 1, 0.1], [0, 0.9, -0.05],
                  [0.7, 0.3, 0.0]], float) * 1e-3
    x[4, 2] = side * 0.25e-3
    energy, force = _pair(x, side)
    assert energy > 0
    h = 1e-10
    grad = np.zeros_like(x)
    for a in range(5):
        for k in range(3):
            xp = x.copy()
            xm = x.copy()
            xp[a, k] += h
            xm[a, k] -= h
            grad[a, k] = (_pair(xp, side)[0] - _pair(xm, side)[0]) / (2 * h)
    np.testing.assert_allclose(force, -grad, rtol=1e-6, atol=1e-6 * np.abs(grad).max())
    # action = reaction
    np.testing.assert_allclose(force.sum(axis=0), 0.0, atol=1e-9 * np.abs(force).max())


def test_element_neighbours_of_a_grid():
    # 2×2 grid of elements, nodes numbered row by row (x fastest)
    nid = lambda i, j: j * 3 + i  # noqa: E731
    elems = np.array([[nid(i, j), nid(i + 1, j), nid(i + 1, j + 1), nid(i, j + 1)]
                      for j in range(2) for i in range(2)])
    nb = element_neighbours(elems)
    # element 0 (lower left): ξ+ → 1, ξ− none, η+ → 2, η− none
    np.testing.assert_array_equal(nb[0], [1, -1, 2, -1])
    np.testing.assert_array_equal(nb[3], [-1, 2, -1, 1])
