"""Stability guard: stiff and extreme cases finish with finite results or stop with one clear message."""

import json

import numpy as np
import pytest

from mpscupy import Simulation, get_backend, make_case
from mpscupy.errors import Diverged
from mpscupy.io import read_snapshot
from mpscupy.state import ParticleState


def drop_state(backend, case, positions):
    return ParticleState.from_host(backend, positions)


def test_coincident_particles_stop_with_a_clear_message(tmp_path, backend):
    case = make_case("droplet", R=1e-3, l0=1e-4)
    init = case.build()
    pos = np.concatenate([init.position, init.position[:5]])  # five exact duplicates
    sim = Simulation(case, backend=backend, state=drop_state(backend, case, pos))
    with pytest.raises(Diverged) as err:
        sim.run(t_end=1e-3, out=tmp_path, progress=False)
    msg = str(err.value)
    assert "step 1" in msg and "piling up" in msg and "particle id" in msg and "\n" not in msg
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["status"] == "diverged" and "piling up" in info["error"]
    snap = read_snapshot(tmp_path)  # the initial snapshot survives, finite
    assert snap["step"] == 0 and np.isfinite(snap["position"]).all()


def test_far_too_large_time_step_is_caught(tmp_path, backend):
    case = make_case("dam-break", l0=0.146 / 10, cfl=5.0)
    sim = Simulation(case, backend=backend)
    # which bound trips first, and when, depends on the path's round-off: numpy's array
    # expressions exceed the energy bound (t = 0.085 s), the emulated fused kernels the speed
    # bound (0.148 s); on a GPU the speed alone, held under its bound by the halved retries,
    # let the run reach t = 0.2 s before the energy bound existed
    with pytest.raises(Diverged, match=r"(speed|kinetic energy) .* exceeds the bound"):
        sim.run(t_end=0.2, snapshot_every=0.01, out=tmp_path, progress=False)
    assert json.loads((tmp_path / "run.json").read_text())["status"] == "diverged"
    last = read_snapshot(tmp_path)
    assert np.isfinite(last["velocity"]).all() and np.isfinite(last["pressure"]).all()


def test_energy_bound_is_the_columns_potential_energy():
    """The dam break's bound against the particles' own potential energy above the floor."""
    case = make_case("dam-break", l0=0.146 / 20)
    init = case.build()
    f = init.kind == 0
    p = case.params
    # the floor's wall face is y = 0, the fluid's first row one l0 above it
    pe = p["rho"] * p["l0"] ** 2 * abs(p["g"]) * init.position[f, 1].sum()
    # the lattice's rows reach from l0 to 2a, so its centre is l0 / 2 above the column's
    assert case.scene.energy_bound(p) * (1 + p["l0"] / (2 * p["a"])) == pytest.approx(pe, rel=1e-9)
    still = make_case("dam-break", g=0.0)
    assert still.scene.energy_bound(still.params) is None


def test_motion_beyond_the_energy_the_column_holds_is_caught(backend):
    """Still water set moving upward at 1.5 sqrt(g H): the speed is far under its bound (10
    sqrt(2 g H)), but the kinetic energy is above the column's potential energy, so the first
    step is refused, retried and the run stops, state restored."""
    case = make_case("hydrostatic", dim=2, l0=0.01, H=0.1, width=0.05, max_retries=1)
    init = case.build()
    vel = np.zeros_like(init.position)
    vel[init.kind == 0, 1] = 1.5 * np.sqrt(9.81 * 0.1)
    state = ParticleState.from_host(backend, init.position, vel, init.kind)
    sim = Simulation(case, backend=backend, state=state)
    before = sim.state.to_host()["velocity"].copy()
    with pytest.raises(Diverged, match=r"step 1 .* kinetic energy .* exceeds the bound .* 1 retries"):
        sim.step()
    np.testing.assert_array_equal(sim.state.to_host()["velocity"], before)


@pytest.mark.parametrize("n", [1, 2, 3, 7])
def test_tiny_drops_stay_finite(backend, n):
    case = make_case("droplet", R=1e-3, l0=1e-4)
    pos = np.array([[k * 1e-4, 0.0] for k in range(n)])
    sim = Simulation(case, backend=backend, state=drop_state(backend, case, pos))
    sim.run(t_end=2e-4, progress=False)
    h = sim.state.to_host()
    assert np.isfinite(h["position"]).all() and np.isfinite(h["velocity"]).all()
    # a line of particles at spacing l0 is held by the potential: nothing flies off
    assert np.abs(h["position"]).max() < (n + 2) * 1e-4
    if n == 1:
        assert np.abs(h["velocity"]).max() == 0.0


def test_failed_step_is_retried_then_stops_with_the_state_restored(backend):
    # an unreachable speed bound fails every attempt: after max_retries retries with dt
    # halved the run stops, and the state is the one before the step
    case = make_case("dam-break", l0=0.146 / 10, speed_limit=1e-9, max_retries=2)
    sim = Simulation(case, backend=backend)
    with pytest.raises(Diverged, match="after 2 retries"):
        sim.step()
    assert sim.step_count == 0 and sim.time == 0.0
    # the state was restored: the column is still at rest where it started
    init = case.build()
    fluid = init.kind == 0
    np.testing.assert_allclose(
        np.sort(backend.to_host(sim.state.position[sim.state.fluid])[:, 1]), np.sort(init.position[fluid, 1])
    )
    assert get_backend(backend).to_host(sim.state.velocity[: sim.state.n]).max() == 0.0


def test_dt_max_above_a_stability_limit_is_clamped_with_a_warning(backend):
    case = make_case("droplet", R=1e-3, l0=1e-4, dt_max=1e-3)
    with pytest.warns(UserWarning, match="exceeds the capillary limit"):
        sim = Simulation(case, backend=backend)
    rep = sim.step()
    assert rep.dt_limit == "capillary" and rep.dt < 1e-4
