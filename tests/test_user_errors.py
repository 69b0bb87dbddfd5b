"""Mistakes as a user meets them: each ends in one line ``mpscupy: error: ...`` naming the
value and what is allowed, exit status 2, and nothing written, changed or deleted."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mpscupy.cli import main

SMALL = ["--set", "l0=0.0146", "--set", "dim=2", "--backend", "numpy", "--quiet"]


def run_cli(*args, cwd=None, timeout=120):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[1]) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run(
        [sys.executable, "-m", "mpscupy", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        env=env,
    )


def one_error_line(r, *needles, code=2):
    assert r.returncode == code, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("mpscupy: error: "), lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def tree(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` with the hash of its bytes."""
    if not folder.exists():
        return {}
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """A finished 2D dam break with three snapshots (in-process: fast)."""
    out = tmp_path_factory.mktemp("runs") / "dam"
    args = ["run", "dam-break", *SMALL, "--t-end", "0.01", "--snapshot-every", "0.005", "--out", str(out)]
    assert main(args) == 0
    return out


# --------------------------------------------------------------------------- run: refused up front


def test_cupy_backend_without_cupy_says_how_to_install(tmp_path):
    pytest.importorskip("numpy")
    try:
        import cupy  # noqa: F401

        pytest.skip("CuPy is installed here")
    except ImportError:
        pass
    out = tmp_path / "o"
    r = run_cli("run", "dam-break", "--backend", "cupy", "--out", out)
    one_error_line(r, "backend 'cupy'", 'pip install "mpscupy[gpu]"', "cupy-cuda13x", "--backend numpy")
    assert not out.exists()


@pytest.mark.parametrize(
    "toml,needles",
    [
        ('[run]\nbackend = "gpu"\n', ["[run] backend must be one of numpy, cupy, auto", "'gpu'"]),
        ('[run]\nt_end = "abc"\n', ["[run] t_end must be a positive finite number", "'abc'"]),
        ("[run]\nt_end = -1.0\n", ["[run] t_end must be a positive finite number", "-1.0"]),
        ("[run]\nfoo = 1\n", ["unknown [run] option 'foo'", "backend, solver, t_end"]),
        ("[run]\noverwrite = 1\n", ["[run] overwrite must be true or false"]),
        ("l0 = 0\n", ["'l0' must be positive"]),
    ],
)
def test_bad_config_is_one_line(tmp_path, toml, needles):
    cfg = tmp_path / "case.toml"
    cfg.write_text(toml)
    out = tmp_path / "o"
    one_error_line(run_cli("run", "dam-break", "--config", cfg, "--out", out), *needles)
    assert not out.exists()


@pytest.mark.parametrize(
    "scene,setting,needles",
    [
        # a typo for 1e-4: refused with the estimate, in a second, before a particle is built
        ("impinging-jets", "l0=1e-6", ["needs about 2.87e+10 particles", "of memory", "--force"]),
        ("dam-break", "l0=1e-6", ["needs about 4.26e+10 particles", "of memory", "--force"]),
        ("impinging-jets", "velocity=inf", ["'velocity' must be a finite number", "'inf'"]),
        ("impinging-jets", "theta=nan", ["'theta' must be a finite number", "'nan'"]),
        ("impinging-jets", "velocity=1e30", ["time steps", "set by the cfl limit", "--force"]),
    ],
)
def test_impossible_case_is_refused_before_it_starts(tmp_path, scene, setting, needles):
    out = tmp_path / "o"
    t0 = time.perf_counter()
    r = run_cli("run", scene, "--set", setting, "--out", out)
    assert time.perf_counter() - t0 < 30  # before: 23 s and 5.7 GB, then a MemoryError traceback
    one_error_line(r, *needles)
    assert not out.exists()


@pytest.mark.parametrize(
    "args,needles",
    [
        (["--t-end", "nan"], ["--t-end: must be a positive finite number", "'nan'"]),
        (["--t-end", "inf"], ["--t-end: must be a positive finite number", "'inf'"]),
        (["--snapshot-every", "0"], ["--snapshot-every: must be a positive finite number"]),
        (["--progress-every", "-1"], ["--progress-every: must be a positive finite number"]),
    ],
)
def test_bad_run_options_are_one_line(tmp_path, args, needles):
    out = tmp_path / "o"
    one_error_line(run_cli("run", "dam-break", *args, "--out", out), *needles)
    assert not out.exists()


def test_refused_overwrite_keeps_the_old_run(small_run, tmp_path):
    """--overwrite of a case that is then refused must not have deleted the earlier run."""
    copy = tmp_path / "dam"
    shutil.copytree(small_run, copy)
    before = tree(copy)
    r = run_cli("run", "dam-break", "--set", "l0=1e-6", "--out", copy, "--overwrite")
    one_error_line(r, "particles")
    assert tree(copy) == before


# --------------------------------------------------------------------------- resume, render, analyze


def test_resume_with_nan_end_time_changes_nothing(small_run):
    before = tree(small_run)
    one_error_line(run_cli("resume", small_run, "--t-end", "nan"), "--t-end", "'nan'")
    one_error_line(run_cli("resume", small_run, "--snapshot-every", "-1"), "--snapshot-every")
    assert tree(small_run) == before


@pytest.mark.parametrize(
    "args,needles",
    [
        (["--time", "nan"], ["--time: must be a finite number", "'nan'"]),
        (["--every", "0"], ["--every: must be at least 1"]),
        (["--field", "colour"], ["unknown field 'colour'", "speed, pressure"]),
        (["--range", "5,2"], ["--range must be two finite numbers with LO < HI"]),
        (["--percentiles", "2,120"], ["--percentiles must satisfy 0 <= LO < HI <= 100"]),
        (["--all", "--every", "2"], ["not allowed with argument"]),
    ],
)
def test_bad_render_options_are_one_line(small_run, args, needles):
    before = tree(small_run)
    one_error_line(run_cli("render", small_run, *args), *needles)
    assert tree(small_run) == before


def test_bad_analyze_options_are_one_line(small_run):
    before = tree(small_run)
    one_error_line(run_cli("analyze", small_run, "--from", "nan"), "--from: must be a finite number")
    assert tree(small_run) == before


def _damaged_copies(src: Path, dst: Path, chunk: int = 1024):
    """Copies of ``src`` with ``chunk`` random bytes written at each multiple of ``chunk``."""
    size = src.stat().st_size
    for off in range(0, size - chunk, chunk):
        shutil.copy(src, dst)
        with open(dst, "r+b") as fh:
            fh.seek(off)
            fh.write(np.random.default_rng(off).bytes(chunk))
        yield off


def test_random_bytes_in_particles_h5_never_raise_anything_but_input_error(small_run, tmp_path):
    """Wherever the damage lands, the readers either read (data) or say the file is corrupt."""
    from mpscupy.errors import InputError
    from mpscupy.io import list_snapshots, read_snapshot

    h5 = tmp_path / "particles.h5"
    refused = 0
    for _off in _damaged_copies(small_run / "particles.h5", h5):
        try:
            for k in range(len(list_snapshots(h5))):
                read_snapshot(h5, k)
        except InputError as exc:
            assert "particles.h5" in str(exc)
            refused += 1
    assert refused > 0


def test_damaged_particles_h5_is_one_line_for_every_command(small_run, tmp_path):
    """Bytes overwritten inside an object header (h5py raised KeyError 'message not aligned'):
    analyze, render and resume say the file is corrupt, exit 2 and change nothing."""
    from mpscupy.errors import InputError
    from mpscupy.io import list_snapshots, read_snapshot

    out = tmp_path / "dam"
    shutil.copytree(small_run, out)
    h5 = out / "particles.h5"
    for _off in _damaged_copies(small_run / "particles.h5", h5):
        try:
            list_snapshots(h5)
            read_snapshot(h5, -1)
        except InputError:
            break
    else:
        pytest.fail("no damage made the last snapshot unreadable")
    before = tree(out)
    for command in ("analyze", "render", "resume"):
        one_error_line(run_cli(command, out), "particles.h5", "corrupt")
    assert tree(out) == before


# --------------------------------------------------------------------------- --overwrite


def test_overwrite_clears_old_renders_but_nothing_else(small_run, tmp_path):
    out = tmp_path / "dam"
    shutil.copytree(small_run, out)
    for name in ("render_000017.png", "render.gif", "render.mp4"):
        (out / name).write_bytes(b"old picture")
    keep = ["notes.txt", "render_mine.png", "render_12.png", "my_render.gif"]
    for name in keep:
        (out / name).write_text("the user's")
    # a new run into the folder is refused while old renders are there
    assert main(["run", "dam-break", *SMALL, "--t-end", "0.005", "--out", str(out)]) == 2
    assert main(["run", "dam-break", *SMALL, "--t-end", "0.005", "--out", str(out), "--overwrite"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert not {"render_000017.png", "render.gif", "render.mp4"} & set(names)
    for name in keep:
        assert (out / name).read_text() == "the user's"
    assert json.loads((out / "run.json").read_text())["t_end"] == pytest.approx(0.005)


# --------------------------------------------------------------------------- SIGTERM


def _wait_for_snapshots(out: Path, count: int, proc, timeout: float = 120.0) -> None:
    from mpscupy.io import list_snapshots

    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        try:
            if len(list_snapshots(out)) >= count:
                return
        except Exception:  # the file may not exist yet
            pass
        time.sleep(0.05)
    pytest.fail("the run did not write its snapshots in time")


def test_sigterm_keeps_the_files_marks_interrupted_and_resumes(tmp_path):
    """What a batch system does at the end of a job's time: SIGTERM. The run stops between two
    steps, writes a snapshot of where it got to and its diagnostics, says so in run.json,
    exits 143, and resume continues from there."""
    from mpscupy.io import list_snapshots, read_diagnostics

    out = tmp_path / "run"
    env = dict(os.environ)
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[1]) + os.pathsep + env.get("PYTHONPATH", "")
    args = ["run", "dam-break", *SMALL, "--t-end", "5", "--snapshot-every", "0.01", "--out", str(out)]
    proc = subprocess.Popen(
        [sys.executable, "-m", "mpscupy", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env
    )
    try:
        _wait_for_snapshots(out, 2, proc)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, err
    assert b"Traceback" not in err and b"interrupted" in err
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "interrupted" and "SIGTERM" in info["error"]
    assert info["steps"] > 0 and 0 < info["time"] < 5
    snaps = list_snapshots(out)
    # the state reached was flushed: the last snapshot is the step run.json names
    assert snaps[-1][2] == info["steps"] and snaps[-1][1] == pytest.approx(info["time"])
    diag = read_diagnostics(out)
    assert int(diag["step"][-1]) == info["steps"]
    r = run_cli("resume", out, "--t-end", info["time"] + 0.01, "--quiet")
    assert r.returncode == 0, r.stderr
    info2 = json.loads((out / "run.json").read_text())
    assert info2["status"] == "completed" and info2["time"] >= info["time"] + 0.01 - 1e-9
    assert info2["steps"] > info["steps"] and info2["snapshot_every"] == pytest.approx(0.01)


def test_sigint_in_the_python_api_stops_between_steps(tmp_path, terminal_sigint):
    """Ctrl-C (here sent by a callback) stops after the step: snapshot, status, Interrupted."""
    from mpscupy import Simulation, make_case
    from mpscupy.errors import Interrupted
    from mpscupy.io import list_snapshots, read_run_info

    sim = Simulation(make_case("dam-break", dim=2, l0=0.0146), backend="numpy")

    def ctrl_c(s):
        if s.step_count == 3:
            os.kill(os.getpid(), signal.SIGINT)

    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(Interrupted) as exc:
        sim.run(t_end=1.0, snapshot_every=0.5, out=tmp_path / "r", progress=False, callback=ctrl_c)
    assert exc.value.exit_status == 130
    assert signal.getsignal(signal.SIGINT) is before  # the caller's handler is back
    info = read_run_info(tmp_path / "r")
    assert info["status"] == "interrupted" and info["steps"] == 3 == sim.step_count
    assert list_snapshots(tmp_path / "r")[-1][2] == 3


# --------------------------------------------------------------------------- the Python API


def test_resume_keeps_the_users_snapshot_interval(tmp_path):
    from mpscupy import Simulation, make_case
    from mpscupy.io import list_snapshots, read_run_info

    out = tmp_path / "r"
    case = make_case("dam-break", dim=2, l0=0.0146)
    every = 0.004  # the scene's default is t_end / 30 = 8.6 ms
    assert abs(case.scene.snapshot_every(case.params) - every) > 1e-3
    Simulation(case, backend="numpy").run(t_end=0.008, snapshot_every=every, out=out, progress=False)
    sim = Simulation.resume(out)
    sim.run(t_end=0.02, progress=False)  # into the same folder, with the same interval
    times = [t for _, t, _ in list_snapshots(out)]
    assert times[-1] == pytest.approx(0.02, abs=2e-3)
    gaps = np.diff(times[:-1])
    assert np.all(np.abs(gaps - every) < 0.6 * every), times
    assert read_run_info(out)["snapshot_every"] == pytest.approx(every)


def test_api_run_refuses_an_impossible_case_before_building_it():
    from mpscupy import Simulation, make_case
    from mpscupy.errors import InputError

    t0 = time.perf_counter()
    with pytest.raises(InputError, match=r"particles .* force=True"):
        Simulation(make_case("impinging-jets", l0=1e-6), backend="numpy")
    assert time.perf_counter() - t0 < 5
    sim = Simulation(make_case("impinging-jets"), backend="numpy")
    with pytest.raises(InputError, match="time steps"):
        sim.run(t_end=1e3, progress=False)
    with pytest.raises(InputError, match="t_end must be a positive finite number"):
        sim.run(t_end=float("nan"), progress=False)


def test_api_progress_lines_when_stderr_is_not_a_terminal(capsys):
    """The README's example in a script whose output goes to a log: periodic lines."""
    from mpscupy import Simulation, make_case

    sim = Simulation(make_case("dam-break", dim=2, l0=0.0146), backend="numpy")
    sim.run(t_end=0.01, progress_every=1e-3)
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("mpscupy: t = ")]
    assert len(lines) >= 2, err
    assert "particles" in lines[0] and "steps/s" in lines[0] and "ETA" in lines[0]
    assert "mpscupy: starting at t = 0 s" in err and "mpscupy: reached t = " in err
    sim.run(t_end=0.02, progress=False)
    assert capsys.readouterr().err == ""
