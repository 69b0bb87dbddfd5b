"""Kondo free-energy surface-tension model (eq. 12-18)."""

import numpy as np
import pytest

from mpscupy.neighbors import find_pairs
from mpscupy.physics.base import StageContext
from mpscupy.physics.surface_tension import (
    SurfaceTension,
    coefficient,
    plane_sum,
    potential,
    potential_derivative,
)
from mpscupy.scenes import make_case


def test_coefficient_matches_spec_values():
    l0, sigma = 2e-5, 0.073
    assert coefficient(3, sigma, l0, 3.1 * l0) == pytest.approx(0.0756 * sigma / l0, rel=5e-3)
    assert coefficient(3, sigma, l0, 2.1 * l0) == pytest.approx(1.872 * sigma / l0, rel=5e-3)
    # 2D: C = 2 sigma l0 / Sigma with Sigma = plane_sum l0^3
    assert coefficient(2, sigma, l0, 3.1 * l0) == pytest.approx(2 * sigma / (plane_sum(2, 3.1) * l0**2))


def test_potential_shape():
    l0, re = 1.0, 3.1
    r = np.linspace(0.05, 3.5, 400)
    de = potential_derivative(r, l0, re)
    # numerical derivative of e(r) matches de/dr
    num = np.gradient(potential(r, l0, re), r)
    inside = r < re - 0.05
    np.testing.assert_allclose(num[inside][2:-2], de[inside][2:-2], atol=5e-3)
    assert potential_derivative(np.array([l0, re]), l0, re).tolist() == [0.0, 0.0]


def pair_accel(bk, x, params):
    st = SurfaceTension(params)
    xd = bk.asarray(x)
    p = find_pairs(xd, st.re, bk)
    dx, r = p.update(xd)
    ctx = StageContext(
        bk,
        xd,
        bk.xp.zeros_like(xd),
        p.i,
        p.j,
        dx,
        r,
        len(x),
        slice(0, len(x)),
        x.shape[1],
        params["l0"],
        1e-6,
        0.0,
    )
    return bk.to_host(st.acceleration(ctx)), st


def droplet_params(dim=2, **kw):
    return make_case("droplet", dim=dim, **kw).params


@pytest.mark.parametrize("r_over_l0,sign", [(0.6, +1), (0.99, +1), (1.5, -1), (2.5, -1), (3.05, -1)])
def test_two_particle_force_sign(backend, r_over_l0, sign):
    p = droplet_params(c_smooth=0.0)
    l0 = p["l0"]
    x = np.array([[0.0, 0.0], [r_over_l0 * l0, 0.0]])
    a, st = pair_accel(backend, x, p)
    # sign +1: particle 0 pushed away from particle 1 (towards -x): repulsive
    assert np.sign(-a[0, 0]) == sign
    np.testing.assert_allclose(a[0], -a[1], rtol=1e-12)
    expected = st.C * (r_over_l0 * l0 - l0) * (r_over_l0 * l0 - st.re) / (p["rho"] * l0**2)
    assert -a[0, 0] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("r_over_l0", [1.0, 3.1, 3.5])
def test_two_particle_force_vanishes_at_l0_and_re(backend, r_over_l0):
    p = droplet_params(c_smooth=0.0)
    x = np.array([[0.0, 0.0], [r_over_l0 * p["l0"], 0.0]])
    a, _ = pair_accel(backend, x, p)
    assert np.abs(a).max() < 1e-9


@pytest.mark.parametrize("dim,smooth", [(2, 0.0), (2, 1.0), (3, 1.0)])
def test_total_force_is_zero(backend, dim, smooth):
    p = droplet_params(dim=dim, c_smooth=smooth)
    rng = np.random.default_rng(dim)
    x = rng.uniform(0, 6 * p["l0"], (150 if dim == 2 else 250, dim))
    a, _ = pair_accel(backend, x, p)
    scale = np.abs(a).max()
    assert scale > 0
    assert np.abs(a.sum(axis=0)).max() < 1e-10 * scale * len(x)


@pytest.mark.parametrize("dim", [2, 3])
def test_flat_surface_has_no_tangential_force(backend, dim):
    p = droplet_params(dim=dim)
    l0 = p["l0"]
    n = (24, 10) if dim == 2 else (12, 12, 7)
    g = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), -1).reshape(-1, dim) * l0
    a, _ = pair_accel(backend, g, p)
    top = np.isclose(g[:, -1], (n[-1] - 1) * l0)
    middle = np.all([(g[:, k] > 4 * l0) & (g[:, k] < (n[k] - 5) * l0) for k in range(dim - 1)], axis=0)
    sel = top & middle
    assert sel.sum() >= 4
    normal = a[sel, -1]
    assert np.all(normal < 0)  # the surface layer is pulled into the liquid
    assert np.abs(a[sel, :-1]).max() < 1e-9 * np.abs(normal).max()
