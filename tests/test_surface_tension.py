"""Kondo free-energy surface-tension model (eq. 12-18)."""

import numpy as np
import pytest

from mpscupy.neighbors import find_pairs
from mpscupy.operators import lattice_constants, weight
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
    return make_case("droplet", dim=dim, scheme="paper", **kw).params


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


def _step_once(backend, case):
    from mpscupy import Simulation

    sim = Simulation(case, backend=backend, solver="pcg-jacobi", timing=False)
    sim.step()
    return sim


def test_symmetric_pressure_gradient_conserves_momentum(backend):
    # a jittered drop (no symmetry to hide a net force): the explicit stages and the
    # (p_i + p_j) pressure gradient are sums of antisymmetric pair forces
    case = make_case(
        "droplet", dim=2, R=6e-4, l0=1e-4, scheme="paper", pressure_gradient="sym", collision=False
    )
    init = case.build()
    rng = np.random.default_rng(3)
    init.position[:] += rng.uniform(-0.15, 0.15, init.position.shape) * 1e-4
    case.build = lambda: init
    sim = _step_once(backend, case)
    u = backend.to_host(sim.state.velocity[sim.state.fluid])
    p = backend.to_host(sim.state.pressure)
    assert p.max() > 0  # the pressure did act
    assert np.abs(u.sum(axis=0)).max() < 1e-12 * np.abs(u).sum()


def test_ghost_free_surface_gives_surface_particles_pressure(backend):
    # a disk squeezed by 2%: with Dirichlet p = 0 the surface particles keep p = 0; with the
    # ghost free surface they are unknowns and carry part of the interior pressure
    out = {}
    for mode in ("dirichlet", "ghost"):
        case = make_case("droplet", dim=2, R=8e-4, l0=1e-4, scheme="paper", free_surface_pressure=mode)
        init = case.build()
        init.position[:] *= 0.98
        case.build = lambda init=init: init
        sim = _step_once(backend, case)
        x = backend.to_host(sim.state.position[sim.state.fluid])
        p = backend.to_host(sim.state.pressure[sim.state.fluid])
        pp = case.params
        pr = find_pairs(x, pp["re_n"] * pp["l0"])
        nd = np.bincount(pr.i, weight(pr.r, pp["re_n"] * pp["l0"], pp["l0"]), minlength=len(x))
        n0, _ = lattice_constants(2, pp["re_n"] * pp["l0"], pp["l0"])
        outer = nd < pp["beta"] * n0  # the free surface at r^{n+1} (close to that at r*)
        out[mode] = (p[outer], p[~outer])
    assert np.median(out["dirichlet"][0]) == 0.0
    assert out["ghost"][0].mean() > 0.1 * out["ghost"][1].mean() > 0


def test_resting_drop_stays_calm(backend):
    # R = 8 l0 circle at rest, ~100 steps: the Kondo potential with the sym gradient and the
    # ghost free surface keeps the kinetic energy below 1% of the surface energy and the speed
    # below the capillary velocity (the paper's p_hat = min / Dirichlet surface gave 6% and 2.6
    # times it) and the momentum at zero
    from mpscupy import Simulation

    R, l0 = 1e-3, 1.25e-4
    case = make_case(
        "droplet", dim=2, R=R, l0=l0, scheme="paper", pressure_gradient="sym", free_surface_pressure="ghost"
    )
    sim = Simulation(case, backend=backend, solver="pcg-jacobi", timing=False)
    sim.run(t_end=3.5e-3, progress=False)
    p = case.params
    ke = np.mean([r["kinetic_energy"] for r in sim.history[-50:]])
    vmax = max(r["max_speed"] for r in sim.history[-50:])
    assert sim.step_count > 100
    assert ke < 1e-2 * p["sigma"] * 2 * np.pi * R
    assert vmax < np.sqrt(p["sigma"] / (p["rho"] * R))
    u = backend.to_host(sim.state.velocity[sim.state.fluid])
    assert np.abs(u.sum(axis=0)).max() < 1e-9 * np.abs(u).sum()


def test_ghost_free_surface_matrix_is_symmetric_positive_definite(backend):
    # every particle of a lattice disk is an unknown; rows of surface particles gain the
    # ghost deficit on the diagonal, so A stays symmetric and strictly diagonally dominant there
    from mpscupy.ppe import free_surface, ppe_system

    l0 = 1.0
    g = np.stack(np.meshgrid(np.arange(-6, 7), np.arange(-6, 7), indexing="ij"), -1).reshape(-1, 2) * l0
    x = g[(g**2).sum(axis=1) < 5.5**2]
    xd = backend.asarray(x)
    pr = find_pairs(xd, 3.1, backend)
    n0, _ = lattice_constants(2, 2.1)
    n0_lap, lam = lattice_constants(2, 3.1)
    n_star = backend.segment_sum(pr.i, weight(pr.r, 2.1, l0, backend.xp), len(x))
    surface = free_surface(n_star, n0, 0.97)
    div = backend.xp.zeros(len(x))
    kw = dict(n0_lap=n0_lap, lam=lam, n0=n0, dim=2, dt=1.0, rho=1.0, alpha=0.0, relax=0.2)
    w = weight(pr.r, 3.1, l0, backend.xp)
    sysg = ppe_system(backend, pr.i, pr.j, w, n_star, surface, surface_divergence=div, **kw)
    sysd = ppe_system(backend, pr.i, pr.j, w, n_star, surface, **kw)
    assert sysg.n_unknown == len(x) > sysd.n_unknown
    A = np.asarray(backend.to_host(sysg.A.toarray() if hasattr(sysg.A, "toarray") else sysg.A))
    np.testing.assert_allclose(A, A.T, rtol=1e-12, atol=0)
    assert np.linalg.eigvalsh(A).min() > 0
    s = backend.to_host(surface)
    assert np.all(np.diag(A)[s] > np.abs(A[s]).sum(axis=1) - np.diag(A)[s])


@pytest.mark.parametrize("dim,cohesive", [(2, 2.056), (3, 2.350)])
def test_lattice_interior_is_force_free_but_cohesive(backend, dim, cohesive):
    # an interior particle of a perfect lattice feels no potential force, yet the pair virial
    # (1/(2 d l0^d)) sum_j C e'(r) r is a cohesive pressure of about 2 sigma/l0 that the PPE
    # must carry (docs/results/validation.md, Droplet)
    p = droplet_params(dim=dim)
    l0, sigma = p["l0"], p["sigma"]
    k = 4
    g = np.stack(np.meshgrid(*[np.arange(-k, k + 1)] * dim, indexing="ij"), -1).reshape(-1, dim) * l0
    a, st = pair_accel(backend, g, p)
    centre = int(np.argmin((g**2).sum(axis=1)))
    assert np.abs(a[centre]).max() < 1e-9 * np.abs(a).max()
    r = np.linalg.norm(g - g[centre], axis=1)
    r = r[(r > 0) & (r < st.re)]
    virial = st.C / (2 * dim * l0**dim) * (potential_derivative(r, l0, st.re) * r).sum()
    assert -virial == pytest.approx(cohesive * sigma / l0, rel=1e-3)


def test_lattice_shear_modulus_of_the_drop_crystal():
    """The droplet validation's Born-modulus diagnostic: the square lattice's cohesive pressure is the
    potential's lattice virial 2.056 sigma/l0 (RESULTS, "Droplet: diagnosis", item 3), a square
    lattice is unstable in shear (it recrystallises), the hexagonal one is stiff, and most of that
    stiffness is the sym pressure pair force at the cohesive pressure."""
    from mpscupy.validation import droplet as mod

    sq = mod.lattice_shear_modulus(3.1, 2.1, "square")
    assert sq["cohesive_K"] == pytest.approx(2.056, abs=1e-3)
    assert sq["G"] < 0
    hx = mod.lattice_shear_modulus(3.1, 2.1, "hex")
    assert hx["spacing"] == pytest.approx(1.072, abs=1e-3)  # same number density n0 over re_n
    assert 0.3 < hx["G"] < 0.5 and hx["G_pressure"] > hx["G"]


def test_droplet_validation_pressure_shells():
    """The droplet validation's radial pressure profile: each value lands in the shell of its radius."""
    from mpscupy.validation import droplet as mod

    rad = np.array([0.2, 0.9, 1.0, 1.5, 2.7, 9.0])
    total, count = mod.shell_sums(rad, 10 * rad, np.arange(4.0))
    np.testing.assert_array_equal(count, [2, 2, 2])  # 9.0 beyond the last edge joins the last shell
    np.testing.assert_allclose(total, [11.0, 25.0, 117.0])


def test_droplet_validation_stress_balance_of_the_csf_disk():
    """The droplet validation's mechanical balance of the stress CSF: on the lattice disk (R = 10 l0)
    the pairs' virial stress gives a tension of 0.94 sigma and asks for 1.04 sigma/R inside
    (measured); a wrong factor of the virial (1/2) or of the curvature (d - 1) would show."""
    from mpscupy.validation import droplet as mod

    # the stress's own normalisation (the scheme's corrections of the band's tension off)
    case = make_case(
        "droplet", dim=2, R=1e-3, l0=1e-4, surface_tension_model="csf", csf_form="stress",
        csf_depth_correction=False, csf_pressure_tension=False,
    )  # fmt: skip
    p = case.params
    gamma, p_mech = mod.csf_stress_balance(case.build().position, p)
    assert gamma / p["sigma"] == pytest.approx(0.940, abs=0.005)
    assert p_mech / (p["sigma"] / p["R"]) == pytest.approx(1.042, abs=0.005)


@pytest.mark.parametrize("dim", [2, 3])
def test_pressure_pair_stress_is_isotropic_inside_and_a_negative_tension_at_the_surface(dim):
    """The sym gradient's pair stress, -1/2 (d/n0) sum_j (p_i + p_j) w dx dx/r^2: a uniform
    pressure P on the lattice drop (R = 10 l0) is isotropic at every particle with a full
    neighbourhood, and in the surface layers, which miss more pairs across the surface than along
    it, S_tt - S_rr < 0: the pressure's own tension, a fraction of -P l0 (measured -0.229 P l0 in
    2D, -0.218 P l0 in 3D). A wrong factor (1/2, d/n0) would scale that; a wrong sign of the
    radial projection would make the surface's anisotropy positive."""
    from mpscupy.operators import lattice_constants
    from mpscupy.validation import droplet as mod

    case = make_case("droplet", dim=dim, R=1e-3, l0=1e-4, scheme="capillary")
    p = case.params
    x = case.build().position
    n0, _ = lattice_constants(dim, p["re_n"] * p["l0"], p["l0"])
    P = 70.0
    aniso = mod.pressure_anisotropy(x, np.full(len(x), P), p, n0)
    rad = np.linalg.norm(x - x.mean(axis=0), axis=1)
    inside = rad < p["R"] - 3 * p["l0"]
    np.testing.assert_allclose(aniso[inside], 0.0, atol=1e-9 * P)
    outer = rad > p["R"] - 1.5 * p["l0"]
    # the outer layer's mean (-0.16 P in 2D, -0.15 P in 3D; a few staircase corners are positive)
    assert aniso[outer].mean() < -0.1 * P
    gamma, _ = mod.stress_balance(x, aniso, p)
    assert gamma / (P * p["l0"]) == pytest.approx(-0.229 if dim == 2 else -0.218, abs=0.005)
