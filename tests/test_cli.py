"""Command line: runs end to end, and bad input is one clear line with a non-zero exit."""

import json
import subprocess
import sys

import h5py
import numpy as np
import pytest
import xarray as xr

from mpscupy.cli import main


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "mpscupy", *args], capture_output=True, text=True, timeout=300
    )


@pytest.mark.parametrize(
    "args,needle",
    [
        (["run", "no-such-scene"], "unknown scene 'no-such-scene'"),
        (["run", "dam-break", "--set", "bogus=1"], "unknown parameter 'bogus'"),
        (["run", "dam-break", "--set", "l0=-0.01"], "'l0' must be positive"),
        (["run", "dam-break", "--set", "l0=0"], "'l0' must be positive"),
        (["run", "dam-break", "--set", "dim=4"], "'dim' must be one of 2, 3"),
        (["run", "dam-break", "--set", "l0=abc"], "'l0' must be float"),
        (["run", "dam-break", "--set", "l0"], "KEY=VALUE"),
        (["run", "dam-break", "--solver", "magic"], "unknown solver 'magic'"),
        (["run", "dam-break", "--t-end", "-1"], "--t-end: must be a positive finite number"),
        (["run", "dam-break", "--config", "/nonexistent/x.toml"], "cannot read config"),
        (["frobnicate"], "invalid choice"),
        (["run", "impinging-jets", "--set", "theta=0"], "'theta' must lie in (0, 180]"),
        (["run", "impinging-jets", "--set", "theta=190"], "'theta' must lie in (0, 180]"),
        (["run", "impinging-jets", "--set", "d=-1e-3"], "'d' must be positive"),
        (["run", "impinging-jets", "--set", "dim=2"], "dim must be 3"),
        (["run", "droplet", "--set", "shape=triangle"], "'shape' must be one of"),
        (["analyze", "runs/x", "--min-droplet-particles", "0"], "--min-droplet-particles must be at least 1"),
        (["analyze", "runs/x", "--angle-window", "0.8,0.3"], "--angle-window must satisfy 0 <= LO < HI"),
        (["analyze", "runs/x", "--angle-window", "wide"], "--angle-window must be two fractions"),
    ],
)
def test_bad_input_is_one_line(args, needle, tmp_path):
    r = run_cli(*args, *(["--out", str(tmp_path / "o")] if args[0] == "run" else []))
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("mpscupy: error:") and needle in lines[0], lines[0]
    assert "Traceback" not in r.stderr


def test_unwritable_output_folder(tmp_path):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    r = run_cli("run", "dam-break", "--set", "l0=0.0146", "--t-end", "0.001", "--out", str(blocker / "out"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_run_writes_the_run_files(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(
        [
            "run",
            "dam-break",
            "--set",
            "l0=0.0146",
            "--set",
            "dim=2",
            "--t-end",
            "0.02",
            "--snapshot-every",
            "0.01",
            "--out",
            str(out),
            "--backend",
            "numpy",
            "--no-progress",
        ]
    )
    assert code == 0
    info = json.loads((out / "run.json").read_text())
    assert info["scene"] == "dam-break" and info["status"] == "completed"
    assert (
        info["parameters"]["l0"] == 0.0146 and info["backend"] == "numpy" and info["solver"] == "pcg-jacobi"
    )
    for key in ("device", "version", "wall_time"):
        assert key in info
    with h5py.File(out / "particles.h5", "r") as f:
        names = sorted(f["snapshots"])
        assert len(names) >= 3  # t = 0, 0.01, 0.02
        g = f["snapshots"][names[-1]]
        assert g.attrs["time"] == pytest.approx(0.02, rel=0.05)
        n = g["position"].shape[0]
        assert g["position"].shape == (n, 2) and g["kind"].dtype == np.int8 and g["id"].dtype == np.int64
        assert sorted(np.asarray(g["id"]).tolist()) == list(range(n))
    ds = xr.open_dataset(out / "diagnostics.nc", engine="h5netcdf")
    for var in (
        "time",
        "dt",
        "dt_limit",
        "n_particles",
        "n_surface",
        "solver_iterations",
        "solver_residual",
        "kinetic_energy",
        "max_speed",
        "wall_time",
        "t_neighbors",
        "t_solve",
    ):
        assert var in ds, var
    assert float(ds["time"][-1]) == pytest.approx(0.02, rel=0.05)
    # every solve met the run's tolerance (the solvers accept 10 rtol on the true residual)
    rtol = info["parameters"]["rtol"]
    assert (ds["solver_residual"] <= 10 * rtol).all() and (ds["solver_residual"] > 0).all()
    ds.close()
    assert (out / "particles.xdmf").exists()
    # a second run into the same folder is refused unless --overwrite
    code = main(
        ["run", "dam-break", "--set", "l0=0.0146", "--t-end", "0.01", "--out", str(out), "--no-progress"]
    )
    assert code == 2
    assert "already" in capsys.readouterr().err


def test_scenes_lists_parameters(capsys):
    assert main(["scenes"]) == 0
    text = capsys.readouterr().out
    for needle in ("hydrostatic", "dam-break", "droplet", "l0", "re_lap", "beta"):
        assert needle in text


def test_version_is_the_package_version():
    import mpscupy

    r = run_cli("--version")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"mpscupy {mpscupy.__version__}"
    # and the installed distribution's, which pyproject reads from the same attribute; a source
    # tree on PYTHONPATH (the GPU machines run the suite so) has no distribution to compare
    from importlib.metadata import PackageNotFoundError, version

    try:
        installed = version("mpscupy")
    except PackageNotFoundError:
        pytest.skip("mpscupy is not installed (run from a source tree): no distribution version")
    assert installed == mpscupy.__version__


def test_killed_run_keeps_its_snapshots_and_resumes(tmp_path):
    """kill -9 a real run after its second snapshot: every finished snapshot stays readable and
    `mpscupy resume` continues from the last one."""
    import os
    import signal
    import time

    from mpscupy.io import list_snapshots

    out = tmp_path / "run"
    args = [
        sys.executable,
        "-m",
        "mpscupy",
        "run",
        "dam-break",
        "--set",
        "l0=0.0146",
        "--t-end",
        "5",
        "--snapshot-every",
        "0.005",
        "--out",
        str(out),
        "--backend",
        "numpy",
        "--no-progress",
    ]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while time.time() < deadline:
            try:
                if len(list_snapshots(out)) >= 3:
                    break
            except Exception:
                pass
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    snaps = list_snapshots(out)
    assert len(snaps) >= 3
    from mpscupy.io import read_snapshot

    for name, _, _ in snaps:
        s = read_snapshot(out, name.split("/")[1])
        assert np.isfinite(s["position"]).all()
    last_t = snaps[-1][1]
    r = run_cli("resume", str(out), "--t-end", f"{last_t + 0.006}", "--no-progress", "--backend", "numpy")
    assert r.returncode == 0, r.stderr
    after = list_snapshots(out)
    assert after[-1][1] >= last_t + 0.006 - 1e-9 and len(after) > len(snaps)
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "completed"


@pytest.mark.parametrize("command", ["resume", "analyze", "render"])
def test_corrupt_or_missing_run_is_one_line(tmp_path, command):
    out = tmp_path / "run"
    assert (
        main(
            [
                "run",
                "dam-break",
                "--set",
                "l0=0.0146",
                "--t-end",
                "0.01",
                "--snapshot-every",
                "0.005",
                "--out",
                str(out),
                "--backend",
                "numpy",
                "--no-progress",
            ]
        )
        == 0
    )
    h5 = out / "particles.h5"
    size = h5.stat().st_size
    with open(h5, "r+b") as fh:
        fh.truncate(size // 2)
    for target in (out, tmp_path / "missing"):
        r = run_cli(command, str(target))
        assert r.returncode == 2, r.stderr
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("mpscupy: error:") and "Traceback" not in r.stderr
    # the damaged run's other files are untouched
    assert json.loads((out / "run.json").read_text())["status"] == "completed"
