"""Named schemes (``scheme``): the presets set the scheme options, an explicit option wins."""

import subprocess
import sys

import numpy as np
import pytest

from mpscupy.errors import InputError
from mpscupy.params import SCHEME_PARAMS, SCHEMES
from mpscupy.scenes import SCENES, make_case

PAPER = {
    "ppe_source": "density",
    "gradient_correction": False,
    "pressure_gradient": "min",
    "free_surface_pressure": "dirichlet",
    "clamp_negative_pressure": True,
    "surface_tension_model": "potential",
    "c_smooth": 1.0,
}


def test_every_preset_sets_every_scheme_option():
    # a preset that left one out would let the scene's or the previous default decide it
    for name, preset in SCHEMES.items():
        assert set(preset) == set(SCHEME_PARAMS), name


def test_paper_scheme_is_koshizuka_oka_with_the_kondo_potential():
    p = make_case("droplet", scheme="paper").params
    for k, v in PAPER.items():
        assert p[k] == v, k
    assert p["capillary_safety"] == 0.5


def test_each_scene_runs_its_validated_scheme_by_default():
    # still water and the dam break: mixed source and corrected gradient; drops and jets: the
    # capillary stress, the sym gradient, the ghost free surface and the mixed source
    expect = {"hydrostatic": "validated", "dam-break": "validated", "droplet": "capillary"}
    expect["impinging-jets"] = "capillary"
    for name, scene in SCENES.items():
        p = make_case(name).params
        assert p["scheme"] == scene.scheme == expect[name], name
        for k in SCHEME_PARAMS:
            if k in p:
                assert p[k] == SCHEMES[scene.scheme][k], (name, k)
    p = make_case("hydrostatic").params
    assert (p["ppe_source"], p["gradient_correction"]) == ("mixed", True)
    assert p["free_surface_pressure"] == "dirichlet"
    p = make_case("droplet").params
    assert (p["surface_tension_model"], p["csf_form"], p["pressure_gradient"]) == ("csf", "stress", "sym")
    # the drops' source: the velocity divergence with a density term of weight 0.1 (eq. 8's rings
    # the 3D drop 5.5% fast)
    assert (p["ppe_source"], p["source_gamma"]) == ("mixed", 0.1)
    # the stress form's capillary step follows the scheme, and the paper's potential keeps its own
    assert p["capillary_safety"] == 0.25
    assert make_case("droplet", scheme="paper").params["capillary_safety"] == 0.5
    # fragments below the stress's band get Kondo's pair force in the capillary scheme alone
    assert make_case("impinging-jets").params["fragment_cohesion"] == 0.2
    assert make_case("impinging-jets", scheme="paper").params["fragment_cohesion"] == 0.0


@pytest.mark.parametrize("scheme", sorted(SCHEMES))
def test_an_explicit_option_overrides_the_preset(scheme):
    base = make_case("droplet", scheme=scheme).params
    flip = {
        "gradient_correction": not base["gradient_correction"],
        "pressure_gradient": "sym" if base["pressure_gradient"] != "sym" else "eq5",
        "ppe_source": "density" if base["ppe_source"] == "mixed" else "mixed",
        "surface_tension_model": "potential" if base["surface_tension_model"] == "csf" else "csf",
    }
    for k, v in flip.items():
        p = make_case("droplet", scheme=scheme, **{k: v}).params
        assert p[k] == v, k
        # and nothing else of the scheme moved
        for other in SCHEME_PARAMS:
            if other != k:
                assert p[other] == base[other], (k, other)
    # strings from --set are parsed as the declared type, before or after the scheme
    p = make_case("hydrostatic", {"gradient_correction": "false", "scheme": scheme}).params
    assert p["gradient_correction"] is False


def test_unknown_scheme_is_an_input_error():
    with pytest.raises(InputError, match="scheme"):
        make_case("hydrostatic", scheme="best")


def test_scenes_listing_names_each_scenes_scheme():
    out = subprocess.run(
        [sys.executable, "-m", "mpscupy", "scenes"], capture_output=True, text=True, check=True
    ).stdout
    blocks = out.split("\n\n")
    for name in SCENES:
        block = next(b for b in blocks if b.startswith(f"{name}:"))
        scheme = SCENES[name].scheme
        assert f"  scheme: {scheme}" in block
        # the listed defaults are the scheme's
        assert f"ppe_source               = {SCHEMES[scheme]['ppe_source']!r}" in block


@pytest.mark.slow
@pytest.mark.parametrize(
    "column,paper_error,paper_growth",
    [
        # 2D, 15 layers, 10 l0 wide: default 0.7% (growth 0.78); paper 10%, heating (growth 2.8)
        ({"layers": 15, "width_l0": 10}, 0.07, 2.0),
        # 3D, 10 layers, 6 l0 wide: default 1.5% (growth 0.84); paper 7.5%, heating (growth 1.78)
        ({"layers": 10, "dim": 3, "width_l0": 6}, 0.05, 1.4),
    ],
    ids=["2d", "3d"],
)
def test_still_water_holds_rho_g_depth_with_the_default_scheme_and_heats_with_the_papers(
    column, paper_error, paper_growth
):
    """Columns to 0.6 s: the default scheme (mixed source, corrected gradient) holds rho g (H - y)
    within 5% below the top three layers and its kinetic energy does not grow over the window's
    last two quarters; the paper's scheme misses and heats up."""
    from mpscupy.validation.hydrostatic import measure

    ok = measure(t_end=0.6, **column)
    paper = measure(t_end=0.6, extra={"scheme": "paper"}, **column)
    assert ok["scheme"] == "validated" and paper["scheme"] == "paper"
    assert ok["all_particles_inside_tank"] and paper["all_particles_inside_tank"]
    assert ok["max_rel_error_below_top3"] < 0.05
    assert ok["kinetic_energy_growth"] < 1.2
    assert paper["max_rel_error_below_top3"] > paper_error
    assert paper["kinetic_energy_growth"] > paper_growth


@pytest.mark.slow
def test_dam_break_default_scheme_meets_the_experiment_and_the_inviscid_code():
    """2D dam break at a/20 to T = 3.75 (600 steps): with the default scheme the water height at
    the wall is Martin & Moyce's within 5% RMS (measured 1.6%) and the front the independent
    inviscid code's within 3% (1.9%; the criterion's 2.3% is judged on ensembles at a/40, whose
    single runs scatter by 0.6 points with round-off); the paper's scheme misses the height by
    6.6%."""
    from mpscupy.validation.dam_break import measure

    ok = measure(resolution=20)
    paper = measure(resolution=20, extra={"scheme": "paper"})
    assert ok["scheme"] == "validated" and paper["scheme"] == "paper"
    assert ok["height_rms_rel_vs_martin_moyce"] < 0.05
    assert ok["front_rms_rel_vs_pysph"] < 0.03
    assert paper["height_rms_rel_vs_martin_moyce"] > 0.05


@pytest.mark.slow
def test_drop_default_scheme_holds_laplace_and_rayleigh_the_papers_does_not():
    """2D drop, R/l0 = 10, 2.5 periods: with the drops' default scheme (capillary stress with its
    band's depth and the pressure's own tension corrected, sym gradient, ghost surface with the
    NPCD test, mixed source) the resting drop holds sigma/R_e within 20% (measured 1.015 over the
    second half: over so short a window one run's pressure scatters by that much, and another
    NumPy's round-off takes another path; the 5% criterion is judged on ensembles of longer runs,
    1.025 +- 0.014 over six) and stays cold, and the n = 2 period is Rayleigh's within 10% by the
    criterion's fit of D (1.054; single runs of three periods 1.005-1.075, 1.025 +- 0.011 over
    six), within 15% by the maxima of the x-extent and of D (1.050, 1.022: two crests, each
    timed to the signal's jitter), and a square relaxes to a circle without losing a particle;
    the paper's Kondo potential holds the surface with a cohesive pressure of order sigma/l0,
    many times sigma/R."""
    from mpscupy.validation.droplet import DropConfig, measure

    res = measure(DropConfig(dim=2, resolution=10, periods=2.5), runs=("circle", "ellipse", "square"))
    assert res["scheme"] == "capillary"
    # the square relaxes to a circle and keeps every particle (measured 1.037 over 2.5 periods)
    assert res["square"]["outline_ratio_mean"] < 1.1
    assert res["square"]["ejected"] == 0
    assert res["laplace"]["ppe_ratio"] == pytest.approx(1.0, abs=0.2)
    # the balance of the band's stresses, steadier than the PPE's mean (measured 1.032)
    assert res["laplace"]["total_mechanical_ratio"] == pytest.approx(1.0, abs=0.05)
    assert res["laplace"]["kinetic_energy_per_surface_energy"] < 1e-3
    osc = res["oscillation"]
    assert osc["fit_ratio"] == pytest.approx(1.0, abs=0.1)
    assert osc["ratio"] == pytest.approx(1.0, abs=0.15)
    assert osc["moment_ratio"] == pytest.approx(1.0, abs=0.15)
    paper = measure(DropConfig(dim=2, resolution=10, periods=1.5), {"scheme": "paper"}, runs=("circle",))
    assert paper["laplace"]["ppe_ratio"] > 3.0


def test_drop_scheme_does_not_take_a_jittered_interior_for_free_surface(backend):
    """The drops' scheme flags the free surface with the NPCD test: a 2D drop at R/l0 = 20 whose
    particles are moved by 0.1 l0 has its first step's surface as the lattice's, within 10%
    (measured 156 against 152), where by n* alone a third of the disorder's deep particles fall
    below beta n0 and the flags more than double (measured 395)."""
    from mpscupy.simulation import Simulation
    from mpscupy.validation.ensemble import jittered_start

    def surface(jitter: float, **options) -> int:
        case = make_case("droplet", dim=2, R=1e-3, l0=5e-5, shape="circle", **options)
        start = jittered_start(case, backend, jitter, seed=0)
        return Simulation(case, backend=backend, state=start, timing=False).step().n_surface

    lattice = surface(0.0)
    assert lattice == surface(0.0, surface_centroid=0)
    assert abs(surface(0.1) - lattice) < 0.1 * lattice
    assert surface(0.1, surface_centroid=0) > 2 * lattice


@pytest.mark.parametrize(
    "values,scheme", [({}, "validated"), ({"scheme": "paper", "ppe_source": "mixed"}, "paper")]
)
def test_run_json_records_the_scheme_and_its_options(tmp_path, values, scheme):
    import json

    from mpscupy import Simulation

    case = make_case("hydrostatic", dim=2, l0=0.02, H=0.1, width=0.1, **values)
    Simulation(case, backend="numpy").run(max_steps=2, out=tmp_path / "run", progress=False)
    info = json.loads((tmp_path / "run" / "run.json").read_text())["parameters"]
    assert info["scheme"] == scheme
    for k in SCHEME_PARAMS:
        if k in info:
            assert info[k] == values.get(k, SCHEMES[scheme][k]), k


def _resting_drop_pressures(backend, **options) -> np.ndarray:
    """The interior pressure (more than 3 l0 inside) of a resting 2D drop at R/l0 = 10, in
    sigma/R, at each of the last 60 steps of a quarter period with the capillary scheme."""
    from mpscupy.scenes.droplet import n2_period
    from mpscupy.simulation import Simulation

    R, l0 = 1e-3, 1e-4
    case = make_case("droplet", dim=2, R=R, l0=l0, shape="circle", **options)
    p = case.params
    sim = Simulation(case, backend=backend, solver="pcg-jacobi", timing=False)
    out = []

    def cb(s):
        x = s.state.to_host()
        inner = np.linalg.norm(x["position"] - x["position"].mean(axis=0), axis=1) < R - 3 * l0
        out.append(x["pressure"][inner].mean())

    sim.run(t_end=0.25 * n2_period(2, p["sigma"], p["rho"], R), progress=False, callback=cb)
    return np.asarray(out[-60:]) / (p["sigma"] / R)


def test_increment_divergence_stills_the_resting_drops_step_to_step_pressure(backend):
    """The mixed source with div u* feeds the divergence that the sym gradient's correction
    leaves in u^n back into the next step: the resting drop's pressure alternates (measured: a
    mean step-to-step change of 1.8 sigma/R clamped, 34 and growing unclamped). With the
    divergence of this step's change alone it changes by 0.15-0.18 sigma/R a step, about
    Laplace's mean, and needs no clamp to stay there."""
    rings = _resting_drop_pressures(backend)
    rings_free = _resting_drop_pressures(backend, clamp_negative_pressure=False)
    still = _resting_drop_pressures(backend, source_divergence="increment")
    still_free = _resting_drop_pressures(
        backend, source_divergence="increment", clamp_negative_pressure=False
    )
    assert np.abs(np.diff(rings)).mean() > 1.0
    assert np.abs(np.diff(rings_free)).mean() > 10.0
    for p in (still, still_free):
        assert np.abs(np.diff(p)).mean() < 0.3
        assert p.mean() == pytest.approx(1.0, abs=0.05)
