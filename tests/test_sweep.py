"""Parameter sweeps on dask.distributed (mpscupy.sweep), on the CPU with real local clusters.

The runs are the impinging-jets demo preset to t = 3e-5 s (about 15 steps of ~40 ms): far too
short for droplets, so the spray metrics are mostly NaN; what is checked is the bookkeeping
(coordinates, statuses, reference values, skip / resume / failure isolation).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import logging
import math
import os
from pathlib import Path

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")
import dask  # noqa: E402  (installed with distributed)

from mpscupy import make_case  # noqa: E402
from mpscupy.errors import InputError  # noqa: E402
from mpscupy.io import list_snapshots, read_run_info  # noqa: E402
from mpscupy.sweep import (  # noqa: E402
    SWEEP_NC,
    _case_times,
    _gpu_spec_cluster,
    add_sweep_parser,
    case_name,
    paper_cases,
    parse_vary,
    read_sweep,
    run_case,
    run_sweep,
    sweep_cases,
)

T_END, EVERY = 3e-5, 1e-5
BASE = {"preset": "demo"}
QUIET = logging.ERROR
ROOT = Path(__file__).resolve().parents[1]


def local_cluster(n: int) -> distributed.LocalCluster:
    """A small process cluster like the one run_sweep makes, for the tests that bring their own."""
    return distributed.LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=QUIET
    )


def two_cases(out: Path, **options):
    """run_sweep of the tests' two cases (theta 60 and 90 deg, demo preset, to T_END) into ``out``."""
    return run_sweep(
        "impinging-jets",
        BASE,
        {"theta": [60, 90]},
        out,
        t_end=T_END,
        snapshot_every=EVERY,
        backend="numpy",
        **options,
    )


# --------------------------------------------------------------------------- no cluster


def test_parse_vary():
    assert parse_vary(["theta=50,60", "velocity=12.75"]) == {"theta": [50, 60], "velocity": [12.75]}
    assert parse_vary([" preset = demo,paper "]) == {"preset": ["demo", "paper"]}
    assert parse_vary([]) == {}
    for bad in (["theta"], ["=1,2"], ["theta="], ["theta=1,,2"], ["theta=60,60.0"], ["theta=1", "theta=2"]):
        with pytest.raises(InputError):
            parse_vary(bad)


def test_paper_cases_are_the_six_distinct_ones():
    pairs = [(c["theta"], c["velocity"]) for c in paper_cases()]
    assert len(pairs) == 6 and len(set(pairs)) == 6
    assert {t for t, v in pairs if v == 12.75} == {50, 60, 75, 90}
    assert {v for t, v in pairs if t == 60} == {6.38, 9.37, 12.75}
    names = [n for n, _ in sweep_cases({}, "paper")]
    assert names[1] == "theta-60_velocity-12.75" and len(set(names)) == 6
    # the paper cases cross with other varied parameters, but theta and velocity are theirs
    assert len(sweep_cases({"d": [1e-3, 2e-3]}, "paper")) == 12
    with pytest.raises(InputError):
        sweep_cases({"theta": [60]}, "paper")


def test_case_names_and_grid():
    assert case_name({"theta": 60.0, "velocity": 12.75}) == "theta-60_velocity-12.75"
    assert case_name({}) == "base"
    grid = sweep_cases({"theta": [50, 60], "velocity": [6.38, 12.75]})
    assert [n for n, _ in grid] == [
        "theta-50_velocity-6.38",
        "theta-50_velocity-12.75",
        "theta-60_velocity-6.38",
        "theta-60_velocity-12.75",
    ]
    with pytest.raises(InputError):
        sweep_cases({"theta": []})


def test_scale_time_gives_slow_jets_the_same_flow_through_times():
    from mpscupy.scenes import get_scene, make_case

    sc = get_scene("impinging-jets")
    assert _case_times(sc, BASE, {"velocity": 6.375}, 3e-3, 1e-4, 1e-3, None) == (3e-3, 1e-4, 1e-3)
    te, se, ft = _case_times(sc, BASE, {"velocity": 6.375}, 3e-3, 1e-4, 1e-3, 12.75)
    assert (te, se, ft) == pytest.approx((6e-3, 2e-4, 2e-3), rel=1e-12)
    # without given times: the scene's defaults for the case, scaled the same way
    case = make_case("impinging-jets", {**BASE, "velocity": 25.5})
    te, se, ft = _case_times(sc, BASE, {"velocity": 25.5}, None, None, None, 12.75)
    assert te == pytest.approx(0.5 * case.scene.t_end(case.params))
    assert se == pytest.approx(0.5 * case.scene.snapshot_every(case.params)) and ft is None


def test_bad_input_fails_before_any_case(tmp_path):
    with pytest.raises(InputError, match="unknown scene"):
        run_sweep("no-such-scene", {}, {"theta": [60]}, tmp_path)
    with pytest.raises(InputError, match="unknown parameter"):
        run_sweep("impinging-jets", {}, {"bogus": [1]}, tmp_path)
    with pytest.raises(InputError, match="both set and varied"):
        run_sweep("impinging-jets", {"theta": 60}, {"theta": [60, 90]}, tmp_path)
    with pytest.raises(InputError, match="unknown solver"):
        run_sweep("impinging-jets", {}, {"theta": [60]}, tmp_path, solver="magic")
    with pytest.raises(InputError, match="t_end"):
        run_sweep("impinging-jets", {}, {"theta": [60]}, tmp_path, t_end=-1.0)


# --------------------------------------------------------------------------- real clusters


def test_two_case_sweep_then_rerun_skips(tmp_path):
    out = tmp_path / "sweep"
    # run_sweep's own LocalCluster of two processes, closed when it returns
    ds = two_cases(out, n_workers=2)
    assert dict(ds.sizes) == {"case": 2, "station": 2}
    assert list(ds["case"].values) == ["theta-60", "theta-90"]
    np.testing.assert_array_equal(ds["theta"].values, [60.0, 90.0])
    np.testing.assert_array_equal(ds["velocity"].values, [12.75, 12.75])
    assert ds["theta"].dims == ("case",) and "theta" not in ds.dims
    assert list(ds["status"].values) == ["completed", "completed"]
    assert list(ds["action"].values) == ["started", "started"]
    assert all(str(e) == "" for e in ds["error"].values)
    assert np.all(np.isfinite(ds["wall_time"].values)) and np.all(ds["wall_time"].values > 0)
    assert np.all(ds["steps"].values > 0) and np.all(ds["time"].values >= T_END * (1 - 1e-9))
    for var in ("breakup_length", "spray_angle"):
        assert ds[var].dims == ("case",) and ds[f"{var}_sem"].dims == ("case",)
    assert ds["smd"].dims == ("case", "station") and ds["smd_sem"].dims == ("case", "station")
    assert ds["smd_sem_eff"].dims == ("case", "station") and ds["spray_angle_sem_eff"].dims == ("case",)
    import xarray as xr

    for c in range(2):  # each case's own spray.nc, carried
        with xr.open_dataset(out / str(ds["case"].values[c]) / "spray.nc", engine="h5netcdf") as sp:
            # (NaN here: too few snapshots to estimate a correlation; the values: test_analysis)
            np.testing.assert_array_equal(ds["breakup_length_sem_eff"][c], sp["breakup_length_sem_eff"])
            np.testing.assert_array_equal(ds["smd_sem_eff"].values[c], sp["smd_sem_eff"].values)
    # the paper's values sit on theta 60 / V 12.75 only; lengths in m (14.0 mm = 0.014 m)
    np.testing.assert_allclose(ds["spray_angle_experiment"].values[0], 100.5)
    np.testing.assert_allclose(ds["spray_angle_paper"].values[0], 99.98)
    np.testing.assert_allclose(ds["breakup_length_experiment"].values[0], 0.014)
    np.testing.assert_allclose(ds["breakup_length_paper"].values[0], 0.01235)
    for var in ("spray_angle_experiment", "spray_angle_paper", "breakup_length_experiment"):
        assert math.isnan(ds[var].values[1])
    assert ds["breakup_length"].attrs["units"] == "m" and "0.014 m" in ds.attrs["units_note"]
    for key in ("device", "version", "scene", "created"):
        assert ds.attrs[key], key
    assert ds.attrs["preset"] == "demo" and ds.attrs["l0"] == pytest.approx(1e-3 / 6)
    on_disk = read_sweep(out)
    assert list(on_disk["status"].values) == ["completed", "completed"]
    np.testing.assert_array_equal(on_disk["theta"].values, [60.0, 90.0])
    assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")]

    steps = {n: read_run_info(out / n)["steps"] for n in ("theta-60", "theta-90")}
    first_wall = ds["wall_time"].values.copy()
    with local_cluster(2) as cluster:  # the same sweep on an existing cluster: nothing to do
        again = two_cases(out, scheduler=cluster.scheduler_address)
    assert list(again["action"].values) == ["skipped", "skipped"]
    assert list(again["status"].values) == ["completed", "completed"]
    np.testing.assert_array_equal(again["new_steps"].values, [0, 0])
    assert {n: read_run_info(out / n)["steps"] for n in steps} == steps
    np.testing.assert_array_equal(again["steps"].values, [steps["theta-60"], steps["theta-90"]])
    assert np.all(again["wall_time"].values < first_wall)
    # the simulations' own seconds survive the skip: those of run.json, within the first tasks'
    runs = [read_run_info(out / n)["wall_time"] for n in ("theta-60", "theta-90")]
    np.testing.assert_array_equal(again["run_wall_time"].values, runs)
    np.testing.assert_array_equal(ds["run_wall_time"].values, runs)
    assert np.all((again["run_wall_time"].values > 0) & (again["run_wall_time"].values < first_wall))
    np.testing.assert_array_equal(again["breakup_length"].values, ds["breakup_length"].values)

    # the paper's figure script reads the same file (NaN metrics are simply not drawn)
    pytest.importorskip("matplotlib")
    spec = importlib.util.spec_from_file_location(
        "make_figures", ROOT / "scripts" / "paper" / "make_figures.py"
    )
    make_figures = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_figures)
    pngs = make_figures.make_figures(out / SWEEP_NC)
    assert [p.name[:5] for p in pngs] == ["fig07", "fig08", "fig09", "fig11", "fig12", "fig13"]
    assert all(p.parent == out and p.stat().st_size > 0 for p in pngs)
    # two sweeps (two resolutions) draw side by side, each series named by its d/l0
    both = make_figures.make_figures([out / SWEEP_NC, out], out / "both")
    assert [p.name for p in both] == [p.name for p in pngs] and all(p.stat().st_size > 0 for p in both)
    d = make_case("impinging-jets", **BASE).params["d"]
    assert make_figures.resolution_label(ds) == f"d/l0 = {d / float(ds.attrs['l0']):.3g}"
    # and its summary table gives each case's own run seconds, not the skip's
    spec = importlib.util.spec_from_file_location("run_study", ROOT / "scripts" / "paper" / "run_study.py")
    run_study = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run_study)
    rows = [line.split("|")[1:-1] for line in run_study.summary_markdown(again).splitlines()]
    rows = [r for r in rows if r and r[0].strip() in ("60", "90")]
    assert [float(r[4]) for r in rows] == pytest.approx(runs, rel=1e-3)


def test_spray_nc_of_other_metric_options_is_analysed_again(tmp_path):
    """A case re-analysed by hand with another angle window (`mpscupy analyze --angle-window`)
    keeps its run, but the sweep analyses it again with the defaults instead of reusing that
    spray.nc, so one sweep.nc never mixes definitions."""
    import xarray as xr

    from mpscupy.cli import main

    case = tmp_path / "theta-60"
    args = ("impinging-jets", {**BASE, "theta": 60}, case, T_END, EVERY, "numpy")
    first = run_case(*args)
    assert first["status"] == "completed"

    def window():
        with xr.open_dataset(case / "spray.nc", engine="h5netcdf") as ds:
            return ds.attrs["angle_window"].tolist()

    assert window() == [0.3, 0.8]
    assert main(["analyze", str(case), "--angle-window", "0.1,0.4"]) == 0
    assert window() == [0.1, 0.4]
    again = run_case(*args)
    assert again["action"] == "skipped" and again["new_steps"] == 0 and window() == [0.3, 0.8]
    for key, value in first["metrics"].items():
        np.testing.assert_array_equal(np.asarray(again["metrics"][key]), np.asarray(value))


def test_completed_case_carried_without_snapshots_is_skipped(tmp_path):
    """A finished case whose particles.h5 stayed on another machine (run.json + spray.nc
    carried) is skipped with its recorded metrics; without spray.nc it is run again."""
    case = tmp_path / "theta-60"
    args = ("impinging-jets", {**BASE, "theta": 60}, case, T_END, EVERY, "numpy")
    first = run_case(*args)
    assert first["status"] == "completed" and first["action"] == "started"
    for name in ("particles.h5", "particles.xdmf"):
        (case / name).unlink()
    # a copy between machines may leave run.json newer than spray.nc: the content decides
    later = (case / "spray.nc").stat().st_mtime + 100
    os.utime(case / "run.json", (later, later))
    again = run_case(*args)
    assert again["action"] == "skipped" and again["status"] == "completed" and again["new_steps"] == 0
    assert again["steps"] == first["steps"] and again["error"] is None
    for key, value in first["metrics"].items():
        np.testing.assert_array_equal(np.asarray(again["metrics"][key]), np.asarray(value))
    (case / "spray.nc").unlink()  # nothing left to show the case's results: run it again
    third = run_case(*args)
    assert third["action"] == "started" and third["status"] == "completed"


def test_interrupted_case_is_resumed(tmp_path):
    from mpscupy import Simulation, make_case

    out = tmp_path / "sweep"
    case_dir = out / "theta-60"
    # a run that stopped part way, as a killed worker or Ctrl-C leaves it
    sim = Simulation(make_case("impinging-jets", {**BASE, "theta": 60}), backend="numpy")
    sim.run(t_end=T_END, snapshot_every=EVERY, out=case_dir, max_steps=6, progress=False)
    info = read_run_info(case_dir)
    info["status"] = "interrupted"
    (case_dir / "run.json").write_text(json.dumps(info))
    before = list_snapshots(case_dir)
    assert info["steps"] == 6 and info["time"] < T_END and len(before) >= 2
    # a run killed before its first snapshot: nothing to resume from, so it starts over
    empty = out / "theta-90"
    empty.mkdir()
    (empty / "run.json").write_text(json.dumps({**info, "status": "running", "parameters": {"theta": 1.0}}))

    with local_cluster(2) as cluster:
        ds = two_cases(out, scheduler=cluster.scheduler_address)
    assert list(ds["action"].values) == ["resumed", "started"]
    assert list(ds["status"].values) == ["completed", "completed"]
    after = read_run_info(case_dir)
    assert after["status"] == "completed" and after["time"] >= T_END * (1 - 1e-9)
    assert after["steps"] > 6 and ds["new_steps"].values[0] == after["steps"] - 6
    snaps = list_snapshots(case_dir)
    assert snaps[: len(before)] == before and len(snaps) > len(before)  # appended, not restarted
    restarted = read_run_info(empty)
    assert restarted["parameters"]["theta"] == 90.0 and restarted["status"] == "completed"
    assert list_snapshots(empty)[0][2] == 0  # from step 0


def test_an_interrupted_sweep_still_writes_what_finished(tmp_path):
    """Ctrl-C after the first case finished (raised from on_result, where the client is when
    it arrives): sweep.nc holds that case's results and the other as "interrupted", the
    interrupt reaches the caller, and a rerun finishes the sweep without redoing the first."""
    from mpscupy import Simulation

    out = tmp_path / "sweep"
    seen = []
    # both cases begun (two steps each), so the one left unfinished has a run.json to report
    for theta in (60, 90):
        sim = Simulation(make_case("impinging-jets", {**BASE, "theta": theta}), backend="numpy")
        case_dir = out / case_name({"theta": theta})
        sim.run(t_end=T_END, snapshot_every=EVERY, out=case_dir, max_steps=2, progress=False)

    def stop_after_first(res):
        seen.append(res["case"])
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        two_cases(out, n_workers=1, on_result=stop_after_first)
    ds = read_sweep(out)
    assert list(ds["case"].values) == ["theta-60", "theta-90"]
    done = list(ds["case"].values).index(seen[0])
    other = 1 - done
    assert [str(s) for s in ds["status"].values[[done, other]]] == ["completed", "interrupted"]
    assert ds["steps"].values[done] > 0 and ds["time"].values[done] >= T_END * (1 - 1e-9)
    assert str(ds["error"].values[done]) == "" and "interrupted" in str(ds["error"].values[other])
    assert str(ds["action"].values[other]) == "none"
    # the interrupted case reports the steps and time of the two-step start its run.json holds
    info = read_run_info(out / str(ds["case"].values[other]))
    assert ds["steps"].values[other] == info["steps"] == 2
    assert ds["time"].values[other] == pytest.approx(info["time"]) and 0 < info["time"] < T_END
    assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")]

    again = two_cases(out, n_workers=2)
    assert list(again["status"].values) == ["completed", "completed"]
    assert str(again["action"].values[done]) == "skipped"
    assert str(again["action"].values[other]) in ("started", "resumed", "skipped")


def test_a_folder_with_another_run_is_left_alone(tmp_path):
    from mpscupy import Simulation, make_case
    from mpscupy.sweep import run_case

    case_dir = tmp_path / "theta-90"
    sim = Simulation(make_case("impinging-jets", {**BASE, "theta": 60}), backend="numpy")
    sim.run(t_end=T_END, snapshot_every=EVERY, out=case_dir, max_steps=2, progress=False)
    before = (case_dir / "particles.h5").read_bytes()
    # run_case is a plain function: called here, in-process, without a cluster
    res = run_case("impinging-jets", {**BASE, "theta": 90}, case_dir, T_END, EVERY, "numpy", "pcg-jacobi")
    assert res["status"] == "failed" and "other parameters" in res["error"] and "theta" in res["error"]
    assert (case_dir / "particles.h5").read_bytes() == before
    json.dumps(res)  # plain values only: it travels from the worker to the client


def test_failing_case_is_reported_and_the_other_completes(tmp_path, capsys):
    out = tmp_path / "sweep"
    ap = argparse.ArgumentParser(prog="mpscupy")
    add_sweep_parser(ap.add_subparsers(dest="command"))
    args = ap.parse_args(
        [
            "sweep",
            "impinging-jets",
            "--vary",
            "theta=60,200",  # theta must lie in (0, 180]: make_case raises InputError in the task
            "--set",
            "preset=demo",
            "--t-end",
            str(T_END),
            "--snapshot-every",
            str(EVERY),
            "--backend",
            "numpy",
            "--workers",
            "2",
            "--out",
            str(out),
        ]
    )
    assert args.func(args) == 1  # one case failed
    ds = read_sweep(out / SWEEP_NC)
    assert list(ds["case"].values) == ["theta-60", "theta-200"]
    assert list(ds["status"].values) == ["completed", "failed"]
    assert "InputError" in str(ds["error"].values[1]) and "theta" in str(ds["error"].values[1])
    np.testing.assert_array_equal(ds["theta"].values, [60.0, 200.0])
    assert ds["steps"].values[0] > 0 and ds["steps"].values[1] == -1
    assert read_run_info(out / "theta-60")["status"] == "completed"
    printed = capsys.readouterr().out
    assert "theta-200" in printed and "failed" in printed


def test_gpu_cluster_without_dask_cuda_pins_one_device_per_worker():
    # the fallback for GPU machines without dask-cuda: each worker sees its own GPU first.
    # Two GPU ids are named whatever the machine has, so the workers' NVML monitor (which
    # fails on an id that a one-GPU machine lacks) is off; the nanny forwards this config.
    with dask.config.set({"distributed.diagnostics.nvml": False}):
        with _gpu_spec_cluster(["0", "1"], QUIET) as cluster, distributed.Client(cluster) as client:
            # a lambda, not os.environ.get: that bound method would carry the client's environ along
            seen = client.run(lambda: os.environ.get("CUDA_VISIBLE_DEVICES"))
            threads = client.nthreads()
        assert sorted(seen.values()) == ["0,1", "1,0"]
        assert set(threads.values()) == {1}
        # more workers than GPUs: each one starts, and they share the GPU
        with _gpu_spec_cluster(["0", "0", "0"], QUIET) as cluster, distributed.Client(cluster) as client:
            seen = client.run(lambda: os.environ.get("CUDA_VISIBLE_DEVICES"))
        assert sorted(seen.values()) == ["0"] * 3


def test_results_do_not_depend_on_the_number_of_workers(tmp_path):
    """A sweep is identical to the single-worker study: two cases on one worker and on two
    give the same particles bit for bit (each case is a whole, deterministic simulation)."""
    from mpscupy.io import read_snapshot

    snaps = {}
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        two_cases(out, n_workers=workers)
        snaps[workers] = {n: read_snapshot(out / n) for n in ("theta-60", "theta-90")}
    for name in ("theta-60", "theta-90"):
        a, b = snaps[1][name], snaps[2][name]
        assert a["step"] == b["step"] and len(a["position"]) > 100
        for key in ("position", "velocity", "pressure", "id"):
            np.testing.assert_array_equal(a[key], b[key])
    # and the two cases differ, so the comparison can fail
    assert len(snaps[1]["theta-60"]["position"]) != len(
        snaps[1]["theta-90"]["position"]
    ) or not np.array_equal(snaps[1]["theta-60"]["position"], snaps[1]["theta-90"]["position"])


def _sigint_ignored() -> bool:
    import signal

    return signal.getsignal(signal.SIGINT) == signal.SIG_IGN


def test_local_workers_leave_ctrl_c_to_the_client(terminal_sigint):
    """Ctrl-C signals the whole process group: the local cluster's worker processes ignore it
    (else each prints a KeyboardInterrupt traceback), the client reports it in one line."""
    from mpscupy.sweep import _client

    with _client(None, "numpy", 2, 2, logging.ERROR) as client:
        assert list(client.run(_sigint_ignored).values()) == [True, True]
    assert not _sigint_ignored()  # the client process itself still takes the interrupt


def _spawned_children(pid: int) -> list[int]:
    """Ids of the multiprocessing-spawned child processes of ``pid`` (Linux /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            cmdline = (stat.parent / "cmdline").read_bytes()
        except OSError:
            continue
        if int(fields[1]) == pid and b"spawn_main" in cmdline:
            out.append(int(stat.parent.name))
    return out


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="finds the worker processes in /proc")
def test_ctrl_c_while_the_cluster_starts_is_one_line(tmp_path):
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it) while the local cluster
    starts: no worker process prints a traceback; the client waits for the cluster, closes it,
    records every case as interrupted in sweep.nc and reports the interrupt in one line."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "sweep"
    path = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    env = {**os.environ, "PYTHONPATH": path}
    args = ["sweep", "impinging-jets", "--vary", "theta=60,90", "--set", "preset=demo", "--t-end", str(T_END)]
    args += ["--backend", "numpy", "--workers", "2", "--out", str(out)]
    proc = subprocess.Popen(
        [sys.executable, "-m", "mpscupy", *args],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, signalled as a whole like a terminal's
        # and SIGINT not ignored, as in a terminal (a test run in the background passes SIG_IGN on)
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 120
        # the worker processes have begun (and are still importing): the client is in the cluster's start
        while len(_spawned_children(proc.pid)) < 2 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert proc.poll() is None and not out.joinpath(SWEEP_NC).exists(), proc.communicate()
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "Error" not in err, err
    assert err.splitlines()[-1].startswith("mpscupy: interrupted")
    ds = read_sweep(out)
    assert list(ds["status"].values) == ["interrupted", "interrupted"]
