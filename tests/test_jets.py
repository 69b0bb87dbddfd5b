"""Impinging-jets scene: inflow rate, a free single jet, unique ids, resume = uninterrupted."""

import math

import numpy as np
import pytest

from mpscupy import Simulation, make_case
from mpscupy.io import read_snapshot
from mpscupy.scenes.impinging_jets import disk_points


def test_disk_counts_lattice_points_inside_d():
    l0, d = 1.0, 6.0
    pts = disk_points(d, l0)
    brute = sum(1 for a in range(-5, 6) for b in range(-5, 6) if a * a + b * b < 9)
    assert len(pts) == brute == 25
    assert len(np.unique(pts, axis=0)) == len(pts)


def test_geometry_matches_spec():
    case = make_case("impinging-jets", theta=60.0)
    p = case.params
    (n1, e1, _, _), (n2, e2, _, _) = case.scene.axes(p)
    # symmetric about the y axis, full angle theta, moving toward O
    assert math.degrees(math.acos(float(e1 @ e2))) == pytest.approx(60.0)
    assert e1[1] > 0 and e2[1] > 0 and e1[0] == pytest.approx(-e2[0]) and e1[2] == 0
    np.testing.assert_allclose(n1 + p["jet_length"] * e1, 0.0, atol=1e-15)
    assert n1[0] == pytest.approx(-n2[0]) and n1[1] == pytest.approx(n2[1])
    assert p["l0"] == pytest.approx(p["d"] / 6)


def test_injection_rate(backend):
    # two jets each inject a lattice disk every l0 of travel: 2 N_disk V / l0 particles per second
    case = make_case("impinging-jets")
    sim = Simulation(case, backend=backend)
    p = case.params
    n_disk = len(disk_points(p["d"], p["l0"]))
    sim.run(t_end=7e-5, progress=False)
    # every layer that became due was injected: exactly floor(V t / l0) layers per jet
    layers = math.floor(p["velocity"] * sim.time / p["l0"] + 1e-9)
    assert layers >= 3
    assert sim.scene_state["injected"] == 2 * n_disk * layers
    rate = sim.scene_state["injected"] / sim.time
    expected = 2 * n_disk * p["velocity"] / p["l0"]
    assert rate <= expected and rate > expected * (layers / (layers + 1)) * 0.999
    # the exact lattice count stands in for (pi/4)(d/l0)^2 = 28.3 at d/l0 = 6
    assert n_disk == 25


def test_single_jet_travels_straight_and_keeps_its_diameter(backend):
    case = make_case("impinging-jets", jets=1, theta=60.0)
    sim = Simulation(case, backend=backend)
    p = case.params
    sim.run(t_end=1.5e-4, progress=False)
    h = sim.state.to_host()
    x = h["position"]
    ((nozzle, e, a, b),) = case.scene.axes(p)
    rel = x - nozzle
    s = rel @ e
    radial = np.linalg.norm(rel - np.outer(s, e), axis=1)
    body = s < p["jet_length"] - 2 * p["l0"]
    assert body.sum() > 100
    # nothing strays off the axis by more than the radius plus a spacing
    assert radial[body].max() < p["d"] / 2 + 1.0 * p["l0"]
    # the jet's centre line stays on the axis
    assert np.abs(np.mean(rel[body] @ a)) < 0.1 * p["l0"] and np.abs(np.mean(rel[body] @ b)) < 0.1 * p["l0"]
    u = h["velocity"]
    np.testing.assert_allclose(np.mean(u[body] @ e), p["velocity"], rtol=0.02)


def test_deletion_keeps_ids_unique(backend):
    # a small box forces deletions early
    case = make_case("impinging-jets", box_downstream=0.6e-3, box_lateral=0.6e-3)
    sim = Simulation(case, backend=backend)
    for _ in range(60):
        sim.step()
    assert sim.scene_state["deleted"] > 0
    ids = backend.to_host(sim.state.id[: sim.state.n])
    assert len(np.unique(ids)) == len(ids)
    assert ids.max() < sim.state.next_id
    assert (
        sim.state.n == len(case.build().position) + sim.scene_state["injected"] - sim.scene_state["deleted"]
    )


def test_resume_equals_uninterrupted_run(tmp_path, backend):
    case = make_case("impinging-jets")
    t1, t2 = 4e-5, 8e-5
    a = Simulation(case, backend=backend)
    a.run(t_end=t2, snapshot_every=t1, out=tmp_path / "a", progress=False)
    b = Simulation(case, backend=backend)
    b.run(t_end=t1, snapshot_every=t1, out=tmp_path / "b", progress=False)
    c = Simulation.resume(tmp_path / "b", backend=backend)
    assert c.time == b.time and c.step_count == b.step_count
    c.run(t_end=t2, snapshot_every=t1, out=tmp_path / "b", mode="append", progress=False)
    sa, sb = read_snapshot(tmp_path / "a"), read_snapshot(tmp_path / "b")
    assert sa["step"] == sb["step"]
    np.testing.assert_array_equal(sa["id"], sb["id"])
    np.testing.assert_allclose(sb["position"], sa["position"], rtol=0, atol=1e-12 * 1e-3)
    np.testing.assert_allclose(sb["velocity"], sa["velocity"], rtol=1e-9, atol=1e-9)
