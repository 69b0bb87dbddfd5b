"""Particles sorted in memory by cell (``reorder_every``): the same physics, files in id order."""

from __future__ import annotations

import numpy as np
import pytest

from mpscupy import Simulation, make_case
from mpscupy.io import read_snapshot
from mpscupy.neighbors import cell_keys
from mpscupy.state import DUMMY, FLUID, WALL, ParticleState

CASES = [
    ("dam-break", {"dim": 2, "l0": 0.146 / 10, "scheme": "validated"}),
    ("droplet", {"dim": 2, "R": 0.0005, "l0": 0.0001, "scheme": "capillary"}),
    ("impinging-jets", {"preset": "demo", "jet_length": 0.0015, "scheme": "paper"}),
]


def _shuffled_state(backend, rng):
    n_d, n_w, n_f = 40, 60, 300
    kind = np.r_[np.full(n_d, DUMMY), np.full(n_w, WALL), np.full(n_f, FLUID)].astype(np.int8)
    x = rng.uniform(0.0, 1.0, (len(kind), 3))
    u = rng.normal(size=x.shape)
    p = rng.uniform(size=len(kind))
    st = ParticleState.from_host(backend, x, u, kind, pressure=p)
    return st, x, u, p


def test_sort_by_cell_orders_every_block_and_keeps_each_particle_whole(backend):
    rng = np.random.default_rng(3)
    st, x, u, p = _shuffled_state(backend, rng)
    radius = 0.13
    before = st.to_host()
    k0 = backend.to_host(cell_keys(backend, st.position[: st.n], radius, 2).key)
    assert not np.all(np.diff(k0[st.fluid]) >= 0)  # random positions: not sorted to begin with
    st.sort_by_cell(radius, 2)
    key = backend.to_host(cell_keys(backend, st.position[: st.n], radius, 2).key)
    for blk in (slice(0, st.n_dummy), slice(st.n_dummy, st.n_boundary), st.fluid):
        assert np.all(np.diff(key[blk]) >= 0)
    kind = backend.to_host(st.kind[: st.n])
    assert (kind[: st.n_dummy] == DUMMY).all() and (kind[st.n_dummy : st.n_boundary] == WALL).all()
    assert (kind[st.fluid] == FLUID).all()
    # the internal order changed, each id kept its own position, velocity, pressure and kind
    ids = backend.to_host(st.id[: st.n])
    assert not np.array_equal(ids, np.arange(st.n))
    pos = backend.to_host(st.position[: st.n])
    np.testing.assert_array_equal(pos, x[ids])
    np.testing.assert_array_equal(backend.to_host(st.velocity[: st.n]), u[ids])
    np.testing.assert_array_equal(backend.to_host(st.pressure[: st.n]), p[ids])
    after = st.to_host()  # id order: as before the sort
    for name in before:
        np.testing.assert_array_equal(after[name], before[name])
    # the boundary is sorted once: a second sort leaves it alone, however the keys fall
    assert st.boundary_sorted
    st.position[: st.n_boundary] = st.position[: st.n_boundary][::-1].copy()
    bnd = backend.to_host(st.id[: st.n_boundary]).copy()
    st.sort_by_cell(radius, 2)
    np.testing.assert_array_equal(backend.to_host(st.id[: st.n_boundary]), bnd)


def _run(backend, scene, params, every, steps=6, fail_at=None, out=None):
    sim = Simulation(make_case(scene, {**params, "reorder_every": every}), backend=backend, timing=False)
    if fail_at is not None:
        # a step that fails once (at a step that sorts) is undone and retried with dt halved
        real, calls = sim._failure, []

        def failure(report):
            calls.append(sim.step_count)
            if sim.step_count == fail_at and calls.count(fail_at) == 1:
                return "forced"
            return real(report)

        sim._failure = failure
    its = []
    if out is not None:
        sim.run(t_end=1.0, out=out, progress=False, max_steps=steps, snapshot_every=1e9)
        its = [r["solver_iterations"] for r in sim.history]
    else:
        for _ in range(steps):
            its.append(sim.step().solver_iterations)
    return sim, its


@pytest.mark.parametrize("scene,params", CASES)
def test_sorted_run_equals_unsorted_run_in_id_order(backend, scene, params):
    ref, its_ref = _run(backend, scene, params, 0)
    srt, its = _run(backend, scene, params, 2)
    assert its == its_ref
    assert srt.time == ref.time
    st = srt.state
    # the sort did act: the fluid is not in id order in memory
    ids = backend.to_host(st.id[st.fluid])
    assert not np.all(np.diff(ids) > 0)
    a, b = ref.state.to_host(), st.to_host()
    np.testing.assert_array_equal(a["id"], b["id"])
    np.testing.assert_array_equal(a["kind"], b["kind"])
    for name in ("position", "velocity", "pressure"):
        scale = np.abs(a[name]).max()
        np.testing.assert_allclose(b[name], a[name], rtol=1e-9, atol=1e-9 * scale)


def test_a_retried_step_restores_the_sorted_state(backend):
    scene, params = CASES[0]
    ref, its_ref = _run(backend, scene, params, 0, fail_at=2)
    srt, its = _run(backend, scene, params, 2, fail_at=2)
    assert its == its_ref
    assert [r["dt_limit"] for r in srt.history] == [r["dt_limit"] for r in ref.history]
    assert srt.history[2]["dt_limit"].endswith("/2")  # the forced retry happened
    a, b = ref.state.to_host(), srt.state.to_host()
    for name in ("position", "velocity", "pressure"):
        np.testing.assert_allclose(b[name], a[name], rtol=1e-9, atol=1e-9 * np.abs(a[name]).max())


def test_snapshots_are_written_in_id_order(backend, tmp_path):
    scene, params = CASES[2]
    sim, _ = _run(backend, scene, params, 1, steps=4, out=tmp_path / "run")
    snap = read_snapshot(tmp_path / "run", -1)
    assert snap["step"] == 4
    assert np.all(np.diff(snap["id"]) > 0)
    assert not np.all(np.diff(backend.to_host(sim.state.id[sim.state.fluid])) > 0)
    host = sim.state.to_host()
    for name in ("position", "velocity", "pressure", "kind", "id"):
        np.testing.assert_array_equal(snap[name], host[name])
