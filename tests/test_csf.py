"""Continuum surface force (surface_tension_model=csf), a diagnostic beside the Kondo potential."""

import numpy as np
import pytest

from mpscupy.physics import build_stages
from mpscupy.physics.base import StageContext
from mpscupy.physics.csf import ContinuumSurfaceForce, band_tensions
from mpscupy.physics.surface_tension import SurfaceTension
from mpscupy.scenes import make_case


def csf(bk, x, dim=2, R=1e-3, l0=1e-4, **kw):
    p = make_case("droplet", dim=dim, R=R, l0=l0, scheme="paper", surface_tension_model="csf", **kw).params
    st = ContinuumSurfaceForce(p)
    ctx = StageContext.at_rest(bk, x, st.re, p["l0"])
    kappa, g, has = (bk.to_host(v) for v in st.curvature(ctx))
    return kappa, g, has, bk.to_host(st.acceleration(ctx)), p


def test_model_is_chosen_by_parameter():
    p = make_case("droplet", dim=2, scheme="paper").params
    assert p["surface_tension_model"] == "potential"
    assert isinstance(build_stages(("surface_tension",), p)[0], SurfaceTension)
    q = make_case("droplet", dim=2, surface_tension_model="csf").params
    assert isinstance(build_stages(("surface_tension",), q)[0], ContinuumSurfaceForce)


def test_capillary_step_is_halved_for_the_stress_form_unless_given():
    """The stress CSF gets capillary_safety 0.25 by default (its drop drifts and goes unstable at
    0.5), every other model 0.5; a given value wins. The step's capillary limit follows."""
    from mpscupy.simulation import Simulation

    def limit(**kw):
        case = make_case("droplet", dim=2, R=5e-4, l0=1e-4, scheme="paper", **kw)
        return case.params["capillary_safety"], Simulation(case, backend="numpy").method.static_limits()

    (s_pot, lim_pot), (s_st, lim_st) = limit(), limit(surface_tension_model="csf", csf_form="stress")
    assert (s_pot, s_st) == (0.5, 0.25)
    assert lim_st["capillary"] == pytest.approx(0.5 * lim_pot["capillary"], rel=1e-12)
    assert limit(surface_tension_model="csf", csf_form="stress", capillary_safety=0.4)[0] == 0.4
    assert make_case("dam-break").params["capillary_safety"] == 0.5


@pytest.mark.parametrize("jitter", [0.0, 0.05])
def test_lattice_disk_curvature_and_laplace_force(backend, jitter):
    # R = 10 l0: mean curvature of the surface particles within 20% of that of their own layer
    # (1/r_i: the band of normals is two layers deep, 1/R - 1/(R - l0) is 11%); the inward force
    # per unit length of outline is the Laplace jump sigma/R within 20%; the interior feels none
    R, l0 = 1e-3, 1e-4
    x = make_case("droplet", dim=2, R=R, l0=l0).build().position
    x = x + np.random.default_rng(0).normal(0, jitter * l0, x.shape)
    kappa, g, has, a, p = csf(backend, x)
    rr = np.linalg.norm(x, axis=1)
    assert (kappa * rr)[has].mean() == pytest.approx(1.0, abs=0.2)
    inward = -(a * x / np.maximum(rr, l0)[:, None]).sum(axis=1) * p["rho"] * l0**2
    assert inward.sum() / (2 * np.pi * R) == pytest.approx(p["sigma"] / R, rel=0.2)
    inner = rr < R - 4 * l0
    assert not has[inner].any() and np.abs(a[inner]).max() == 0.0
    # |grad c| is the surface delta: its integral is the perimeter
    assert np.linalg.norm(g, axis=1)[has].sum() * l0**2 == pytest.approx(2 * np.pi * R, rel=0.1)


def disk(R_l0, jitter, dim=2):
    R = 1e-3
    l0 = R / R_l0
    x = make_case("droplet", dim=dim, R=R, l0=l0).build().position
    x = x + np.random.default_rng(0).normal(0, jitter * l0, x.shape)
    return x - x.mean(axis=0), R, l0


@pytest.mark.parametrize("R_l0", [10, 20])
@pytest.mark.parametrize("jitter", [0.0, 0.05])
def test_stress_form_laplace_force_and_momentum(backend, R_l0, jitter):
    # csf_form=stress: inward force per length of outline within 6% of tau_t sigma/R, tau_t the
    # tangential band stress, tau_t/(tau_t - tau_n) = 1.34 sigma (the pressure inside balances
    # tau_t - tau_n = sigma: the band's normal stress tau_n is held by the band's own pressure);
    # the total force is round-off (antisymmetric pairs; the curvature form leaves 1-4% of
    # 2 pi sigma with jitter); nothing deeper than 6 l0
    x, R, l0 = disk(R_l0, jitter)
    _, _, _, a, p = csf(backend, x, R=R, l0=l0, csf_form="stress")
    tau_t, tau_n = band_tensions(2, p["re_st"], 0.15)
    ts = p["sigma"] * tau_t / (tau_t - tau_n)
    rr = np.linalg.norm(x, axis=1)
    f = a * p["rho"] * l0**2  # force per particle (per unit depth)
    inward = -(f * x / rr[:, None]).sum(axis=1).sum() / (2 * np.pi * R)
    assert inward == pytest.approx(ts / R, rel=0.06)
    assert np.abs(f.sum(axis=0)).max() < 1e-12 * 2 * np.pi * p["sigma"]
    assert np.abs(a[rr < R - 6 * l0]).max() == 0.0
    # the upper half is pulled down by the tension at its two ends: 2 tau_t, whatever the curvature
    assert -f[x[:, 1] > 0, 1].sum() == pytest.approx(2 * ts, rel=0.06)


def test_stress_form_sphere_tension():
    # 3D, R = 8 l0: the upper hemisphere is pulled down by the tension along the equator, 2 pi r sigma,
    # with the tension line about one spacing inside the nominal R (0.85, 0.89, 0.91 of 2 pi R sigma
    # at R/l0 = 6, 8, 10)
    x, R, l0 = disk(8, 0.0, dim=3)
    from mpscupy.backends import get_backend

    _, _, _, a, p = csf(get_backend("numpy"), x, dim=3, R=R, l0=l0, csf_form="stress")
    tau_t, tau_n = band_tensions(3, p["re_st"], 0.15)
    ts = p["sigma"] * tau_t / (tau_t - tau_n)  # tangential band stress, 1.57 sigma in 3D
    f = a * p["rho"] * l0**3
    assert -f[x[:, 2] > 0, 2].sum() == pytest.approx(2 * np.pi * (R - l0) * ts, rel=0.05)
    assert np.abs(f.sum(axis=0)).max() < 1e-12 * 2 * np.pi * R * p["sigma"]


def test_tension_normalisation_flat_slab(backend):
    # the pairs across a cut normal to a flat surface carry the tangential band stress tau_t, the
    # pairs across cuts parallel to it tau_n, and tau_t - tau_n = sigma (Kirkwood-Buff): the left
    # half of a slab, both of whose faces are free, is pulled right by 2 tau_t (one per face); B is a
    # flat-lattice constant (1/B = 0.422 in 2D at re_st = 3.1, tau_n/tau_t = 0.25)
    from mpscupy.physics.csf import tension_normalisation

    assert 1 / tension_normalisation(2, 3.1, 0.15) == pytest.approx(0.422, abs=0.001)
    tau_t, tau_n = band_tensions(2, 3.1, 0.15)
    assert tau_n / tau_t == pytest.approx(0.251, abs=0.001)
    l0 = 1e-4
    g = np.stack(np.meshgrid(np.arange(40), np.arange(14), indexing="ij"), -1).reshape(-1, 2) * l0
    _, _, _, a, p = csf(backend, g, csf_form="stress")
    f = a * p["rho"] * l0**2
    # the slab's ends (x = 0 and 39 l0) are free too, but their tension is along y
    left = g[:, 0] < 19.5 * l0
    assert f[left, 0].sum() == pytest.approx(2 * p["sigma"] * tau_t / (tau_t - tau_n), rel=1e-6)


def test_flat_surface_has_no_force(backend):
    l0 = 1e-4
    g = np.stack(np.meshgrid(np.arange(30), np.arange(12), indexing="ij"), -1).reshape(-1, 2) * l0
    _, grad, has, a, p = csf(backend, g)
    mid = (g[:, 0] > 6 * l0) & (g[:, 0] < 23 * l0)
    assert has[mid].sum() >= 2 * 17  # the two outer layers have a normal
    # capillary scale sigma/(rho R l0) at R = 10 l0 is 730 m/s^2
    assert np.abs(a[mid]).max() < 1e-5 * p["sigma"] / (p["rho"] * 1e-3 * l0)
    top = mid & np.isclose(g[:, 1], 11 * l0)
    # the colour gradient points into the liquid, and its integral through the surface is 1
    assert np.all(grad[top, 1] < 0)
    col = np.isclose(g[:, 0], 15 * l0) & (g[:, 1] > 5 * l0)  # the upper surface only
    assert -grad[col, 1].sum() * l0 == pytest.approx(1.0, abs=1e-9)


def test_stress_form_pulls_a_lifted_particle_back(backend):
    # a particle lifted 0.1 l0 out of a flat surface is pulled back like a bead on a string under
    # the band's tangential stress tau_t, 2 tau_t delta / l0 (0.96 of it): the stress pairs are
    # central. With (T_i + T_j) . dx, a pull along the surface whatever the pair's direction, it was
    # pushed out (+0.01 of 2 sigma delta / l0), and
    # the surface band of a drop at R/l0 = 20 roughened and broke up (docs/results/validation.md)
    l0, d = 1e-4, 0.1
    g = np.stack(np.meshgrid(np.arange(40), np.arange(14), indexing="ij"), -1).reshape(-1, 2) * l0
    k = int(np.flatnonzero(np.isclose(g[:, 0], 20 * l0) & np.isclose(g[:, 1], 13 * l0))[0])
    x = g.astype(float)
    x[k, 1] += d * l0
    _, _, _, a, p = csf(backend, x, csf_form="stress")
    f = a * p["rho"] * l0**2
    tau_t, tau_n = band_tensions(2, p["re_st"], 0.15)
    ts = p["sigma"] * tau_t / (tau_t - tau_n)
    assert -f[k, 1] / (2 * ts * d) == pytest.approx(1.0, abs=0.1)
    assert np.abs(f.sum(axis=0)).max() < 1e-12 * p["sigma"]


@pytest.mark.parametrize("cohesion", [0.0, 0.2, None])
def test_fragment_cohesion_holds_a_stretching_ligament(backend, cohesion):
    """Five particles in a line, ends moving apart at 0.3 m/s (3D, l0 = 50 um, 0.2 ms): the
    capillary stress alone lets them coast (extent 4 -> 6.4 l0, the ballistic figure); with the
    pair potential on fragments they stay together (4.2 l0 measured; Kondo's potential alone,
    scheme=paper: 3.9)."""
    from mpscupy.validation.fragments import coasting_extent, ligament_extent

    # None: the capillary scheme's own value
    extra = {} if cohesion is None else {"fragment_cohesion": cohesion}
    extent = ligament_extent(backend, 5, 0.3, 2e-4, scheme="capillary", **extra)
    if cohesion == 0.0:
        assert extent == pytest.approx(coasting_extent(5, 0.3, 2e-4), abs=0.05)
    else:
        assert 3.5 < extent < 4.6


@pytest.mark.parametrize("dim,shape", [(2, "circle"), (2, "square"), (3, "circle"), (3, "square")])
def test_fragment_cohesion_leaves_a_resolved_drop_alone(backend, dim, shape):
    """The lattice drops' fewest liquid neighbours within re_st are 0.43 / 0.36 / 0.43 / 0.23 of a
    full neighbourhood (disk, square's corner, sphere, cube's corner): at 0.2 no particle is a
    fragment, and the force is exactly the stress's."""
    l0 = 1e-4
    case = make_case(
        "droplet", dim=dim, R=1e-3 if dim == 2 else 5e-4, l0=l0, shape=shape, fragment_cohesion=0.2
    )
    stage = ContinuumSurfaceForce(case.params)
    ctx = StageContext.at_rest(backend, case.build().position, stage.re * 1.01, l0)
    np.testing.assert_array_equal(backend.to_host(stage.fragment_cohesion(ctx)), 0.0)
    plain = ContinuumSurfaceForce(
        make_case("droplet", dim=dim, R=1e-3 if dim == 2 else 5e-4, l0=l0, shape=shape).params
    )
    np.testing.assert_array_equal(
        backend.to_host(stage.acceleration(ctx)), backend.to_host(plain.acceleration(ctx))
    )


def test_fragment_cohesion_is_antisymmetric_between_a_fragment_and_a_sheet(backend):
    """A three-particle fragment 2.8 l0 off a flat slab (few neighbours: the slab's are mostly
    beyond re_st): the fragment's pairs with the slab carry
    the potential too (w_ij = max(w_i, w_j)), so the slab is pulled as hard as the fragment is and
    the total force is zero; the fragment is pulled towards the slab."""
    l0 = 1e-4
    g = np.stack(np.meshgrid(np.arange(-6, 7), np.arange(-6, 7), np.arange(-3, 1), indexing="ij"), -1)
    slab = g.reshape(-1, 3).astype(float) * l0
    frag = np.array([[0.0, 0.0, 2.8], [1.0, 0.0, 2.8], [0.5, 0.8, 2.9]]) * l0
    x = np.concatenate([slab, frag])
    case = make_case("droplet", dim=3, R=1e-3, l0=l0, fragment_cohesion=0.2)
    stage = ContinuumSurfaceForce(case.params)
    ctx = StageContext.at_rest(backend, x, stage.re * 1.01, l0)
    a = backend.to_host(stage.fragment_cohesion(ctx))
    top = a[: len(slab)]
    assert np.abs(a[len(slab) :]).max() > 0 and np.abs(top).max() > 0  # both sides feel it
    np.testing.assert_allclose(a.sum(axis=0), 0.0, atol=1e-9 * np.abs(a).max())
    assert a[len(slab) :, 2].mean() < 0  # the fragment is pulled down onto the slab


def test_band_depth_on_the_flat_lattice():
    """delta, the depth of the stress band's mechanical tension below the equimolar surface: about
    three quarters of a spacing (the outer row carries 0.8 of |grad c| and lies l0/2 inside), deeper
    with a longer range, less deep in 3D (its band's normal stress tau_n is larger)."""
    from mpscupy.physics.csf import band_depth

    d2, d3 = band_depth(2, 3.1, 0.15), band_depth(3, 3.1, 0.15)
    assert d2 == pytest.approx(0.768, abs=1e-3) and d3 == pytest.approx(0.650, abs=1e-3)
    assert band_depth(2, 2.5, 0.15) < d2 < band_depth(2, 3.4, 0.15)


@pytest.mark.parametrize("dim,R_l0", [(2, 10), (2, 20), (3, 10)])
def test_depth_correction_scales_the_drop_force_by_the_band_depth(backend, dim, R_l0):
    """On a lattice drop the depth correction scales the total inward force by 1 - delta/R (the
    band's radius over the drop's; measured 0.912, 0.959, 0.926 against 0.923, 0.962, 0.935): the
    pressure it asks for is sigma over the drop's radius, not the band's. Off, nothing changes."""
    from mpscupy.physics.csf import band_depth

    R = 1e-3
    l0 = R / R_l0
    case = make_case("droplet", dim=dim, R=R, l0=l0, surface_tension_model="csf", csf_form="stress")
    x = case.build().position
    rr = np.linalg.norm(x, axis=1)
    inward = []
    for on in (False, True):
        st = ContinuumSurfaceForce({**case.params, "csf_depth_correction": on})
        assert (st.delta > 0) == on
        a = backend.to_host(st.acceleration(StageContext.at_rest(backend, x, st.re * 1.05, l0)))
        inward.append(-(a * x / np.maximum(rr, l0)[:, None]).sum())
    assert inward[1] / inward[0] == pytest.approx(1.0 - band_depth(dim, 3.1, 0.15) / R_l0, abs=0.015)


@pytest.mark.parametrize("dim", [2, 3])
def test_pressure_tension_raises_the_band_by_the_pressures_own_deficit(backend, dim):
    """csf_pressure_tension raises the stress's force on a lattice drop by 1/(1 + c), c the
    pressure's band tension per the stress's (-0.072 in 2D, -0.105 in 3D): the drops' scheme has
    it, the still-water one and an explicit false do not."""
    from mpscupy.physics.csf import PRESSURE_BAND_TENSION

    R, l0 = 1e-3, 1e-4
    case = make_case("droplet", dim=dim, R=R, l0=l0)
    assert case.params["scheme"] == "capillary" and case.params["csf_pressure_tension"] is True
    x = case.build().position
    rr = np.linalg.norm(x, axis=1)
    inward = []
    for on in (False, True):
        st = ContinuumSurfaceForce({**case.params, "csf_pressure_tension": on})
        a = backend.to_host(st.acceleration(StageContext.at_rest(backend, x, st.re * 1.05, l0)))
        inward.append(-(a * x / np.maximum(rr, l0)[:, None]).sum())
    assert inward[0] > 0
    assert inward[1] / inward[0] == pytest.approx(1.0 / (1.0 + PRESSURE_BAND_TENSION[dim]), rel=1e-9)
    validated = make_case("droplet", dim=dim, R=R, l0=l0, scheme="validated").params
    assert validated["csf_pressure_tension"] is False and validated["csf_depth_correction"] is False
