"""Parameter studies: many cases of one scene as tasks on a Dask cluster, then one combined dataset.

>>> from mpscupy.sweep import run_sweep
>>> ds = run_sweep("impinging-jets", {"preset": "demo"}, {"theta": [50, 60, 75, 90]},
...                "runs/sweep", t_end=1.2e-3, backend="auto")          # doctest: +SKIP

Each case is one run folder ``OUT/<case>`` (named after its varied values, e.g.
``theta-60_velocity-12.75``) written by :func:`run_case` inside a Dask worker process:
a case already complete to the requested end time is skipped, an interrupted one
(run.json not "completed" but snapshots present) is resumed from its last snapshot
and appended to, anything else is started over. Each finished run is analysed with
:func:`mpscupy.analysis.analyze_run`. A case that fails is reported with its status
and error and does not stop the others. The results are combined into
``OUT/sweep.nc`` (dimension ``case``; see :func:`run_sweep`).

The cluster is a local one by default -- one worker per GPU (through dask-cuda where it
is installed) when the backend resolves to cupy, else a few single-threaded CPU worker
processes -- or an existing one given by its scheduler address. The workers of an
existing cluster must import the same mpscupy and see the output folder at the same
path (a shared file system), and should run one thread each: every task is a whole
simulation that owns its device.

This module never imports cupy (only :mod:`mpscupy.backends` does) nor, at import
time, dask: ``pip install "mpscupy[sweep]"`` is needed only to run a sweep.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import datetime as _dt
import importlib.resources
import itertools
import json
import logging
import math
import os
import re
import shutil
import subprocess
import sys
import time as _time
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mpscupy.errors import Diverged, InputError, MpsError
from mpscupy.params import positive_number

if TYPE_CHECKING:  # xarray and distributed are imported lazily (slow imports, optional dependency)
    import xarray

__all__ = [
    "PAPER_CASES",
    "SWEEP_NC",
    "add_sweep_parser",
    "case_name",
    "format_table",
    "paper_cases",
    "parse_vary",
    "read_sweep",
    "reference_values",
    "run_case",
    "run_sweep",
    "sweep_cases",
    "sweep_main",
]

SWEEP_NC = "sweep.nc"
CASE_MODES = ("product", "paper")
#: the paper's cases (Gou, Zhang & Zheng 2019; SPEC 5): theta [deg] at V = 12.75 m/s, V [m/s] at 60 deg
PAPER_THETAS = (50.0, 60.0, 75.0, 90.0)
PAPER_VELOCITIES = (6.38, 9.37, 12.75)
PAPER_CASES: tuple[tuple[float, float], ...] = (
    *((t, 12.75) for t in PAPER_THETAS),
    *((60.0, v) for v in PAPER_VELOCITIES if v != 12.75),  # 60 / 12.75 is already in the theta series
)
#: matching tolerance of a case's (theta, velocity) against the reference table
REFERENCE_TOL = 1e-6
_REFERENCE_CSV = "paper_results_gou2019.csv"
#: units of the reference table -> (factor to the dataset's unit, the dataset's unit)
_UNIT_FACTORS = {"mm": (1e-3, "m"), "um": (1e-6, "m"), "m": (1.0, "m"), "deg": (1.0, "deg")}
#: the reference variables every jets sweep has, NaN where the table has no value
_REFERENCE_QUANTITIES = ("breakup_length", "spray_angle")
#: analysis results carried from a task to the client: (name in spray.nc, name in sweep.nc)
_METRICS = (
    ("breakup_length_mean", "breakup_length"),
    ("breakup_length_sem", "breakup_length_sem"),
    ("spray_angle_mean", "spray_angle"),
    ("spray_angle_sem", "spray_angle_sem"),
    ("smd_mean", "smd"),
    ("smd_sem", "smd_sem"),
    ("breakup_length_sem_eff", "breakup_length_sem_eff"),
    ("spray_angle_sem_eff", "spray_angle_sem_eff"),
    ("smd_sem_eff", "smd_sem_eff"),
)
_DEFAULT_STATIONS = (0.010, 0.020)  # analysis.spray_metrics' default stations [m]


# --------------------------------------------------------------------------- cases


def _literal(text: str) -> Any:
    """A --vary item as int, float or (otherwise) the string itself; make_case parses strings anyway."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        v = float(text)
    except ValueError:
        return text
    return v if math.isfinite(v) else text


def parse_vary(items: Sequence[str]) -> dict[str, list[Any]]:
    """``["theta=50,60", "velocity=12.75"]`` -> ``{"theta": [50, 60], "velocity": [12.75]}``.

    Numbers become int or float, anything else stays a string (the scene parses it).
    A missing ``=``, an empty key or value, a key given twice or a value listed twice
    is an :class:`~mpscupy.errors.InputError`.
    """
    out: dict[str, list[Any]] = {}
    for item in items:
        key, sep, rest = str(item).partition("=")
        key = key.strip()
        if not sep or not key:
            raise InputError(f"--vary takes KEY=V1,V2,..., got {item!r}")
        if key in out:
            raise InputError(f"--vary {key} is given twice; list all its values in one --vary")
        raw = [v.strip() for v in rest.split(",")]
        if not rest.strip() or any(not v for v in raw):
            raise InputError(f"--vary {key} needs comma-separated values without gaps, got {item!r}")
        values = [_literal(v) for v in raw]
        # duplicates would map two cases onto one folder
        if len({_value_text(v) for v in values}) != len(values):
            raise InputError(f"--vary {key} lists a value twice: {rest!r}")
        out[key] = values
    return out


def paper_cases() -> list[dict[str, float]]:
    """The paper's six distinct cases as ``{"theta": deg, "velocity": m/s}`` dicts.

    theta = 50, 60, 75, 90 deg at V = 12.75 m/s, then V = 6.38 and 9.37 m/s at 60 deg
    (the case 60 deg / 12.75 m/s belongs to both series and appears once).
    """
    return [{"theta": t, "velocity": v} for t, v in PAPER_CASES]


def _value_text(v: Any) -> str:
    """A parameter value as it appears in a case name: 60.0 -> "60", 12.75 -> "12.75", True -> "true"."""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if f.is_integer() and abs(f) < 1e15:
            return str(int(f))
        return repr(f)  # the shortest text that reads back as the same float: no two values collide
    # strings: keep what is safe in a folder name on every file system
    return re.sub(r"[^A-Za-z0-9.+-]", "", str(v)) or "x"


def case_name(values: Mapping[str, Any]) -> str:
    """The folder name of a case from its varied values: ``theta-60_velocity-12.75`` ("base" if none)."""
    if not values:
        return "base"
    return "_".join(f"{k}-{_value_text(v)}" for k, v in values.items())


def sweep_cases(
    vary: Mapping[str, Sequence[Any]] | None, cases: str = "product"
) -> list[tuple[str, dict[str, Any]]]:
    """``(case name, varied values)`` of every case, in order.

    ``cases="product"``: the full grid of the lists in ``vary`` (the first key varies
    slowest). ``cases="paper"``: the paper's six cases (:func:`paper_cases`), each
    crossed with the grid of ``vary`` (which then must not hold theta or velocity).
    """
    if cases not in CASE_MODES:
        raise InputError(f"cases must be one of {', '.join(CASE_MODES)}, got {cases!r}")
    vary = dict(vary or {})
    for key, values in vary.items():
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence):
            raise InputError(f"vary[{key!r}] must be a list of values, got {values!r}")
        if not values:
            raise InputError(f"vary[{key!r}] is empty")
    keys = list(vary)
    grid = [dict(zip(keys, combo)) for combo in itertools.product(*(vary[k] for k in keys))]
    if cases == "paper":
        both = sorted({"theta", "velocity"} & set(vary))
        if both:
            raise InputError(f"the paper cases set theta and velocity; do not also vary {', '.join(both)}")
        combos = [{**pc, **g} for pc in paper_cases() for g in grid]
    else:
        combos = grid
    out = [(case_name(c), c) for c in combos]
    seen: dict[str, dict[str, Any]] = {}
    for name, c in out:
        if name in seen:
            raise InputError(f"cases {seen[name]} and {c} would share the folder {name!r}")
        seen[name] = c
    return out


# --------------------------------------------------------------------------- one case (in a worker)


def _as_float(value: Any) -> float:
    """A number from run.json, NaN where it is missing or not a number (NaN compares False)."""
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _scene_default_t_end(case: Any) -> float:
    return float(case.scene.t_end(case.params))


def _run_info(case_dir: Path) -> dict[str, Any] | None:
    from mpscupy.io import read_run_info

    if not (case_dir / "run.json").exists():
        return None
    try:
        return read_run_info(case_dir)
    except MpsError:
        return None  # a damaged run.json: the case starts over


def _snapshot_count(case_dir: Path) -> int:
    from mpscupy.io import list_snapshots

    if not (case_dir / "particles.h5").exists():
        return 0
    try:
        return len(list_snapshots(case_dir))
    except (MpsError, OSError):
        return 0  # unreadable particles.h5: nothing to resume from


def _parameter_mismatch(case_params: Mapping[str, Any], stored: Any) -> str | None:
    """The first parameter whose stored value differs from the requested one, as text, or None."""
    from mpscupy.io import _to_builtin

    if not isinstance(stored, dict):
        return None
    asked = _to_builtin(dict(case_params))
    for key, value in asked.items():
        # keys a different version did not store are not evidence of another case
        if key in stored and stored[key] != value:
            return f"{key} = {stored[key]!r} there, {value!r} asked"
    return None


def _info_summary(info: Mapping[str, Any] | None) -> dict[str, Any]:
    """What the combined dataset takes from a case's run.json."""
    if not info:
        return {}
    p = info.get("parameters") or {}
    return {
        "device": info.get("device"),
        "version": info.get("version"),
        "backend": info.get("backend"),
        "solver": info.get("solver"),
        "preset": p.get("preset"),
        "l0": p.get("l0"),
        "time": info.get("time"),
        "t_end": info.get("t_end"),
        "run_wall_time": info.get("wall_time"),
        "n_particles": info.get("n_particles"),
    }


def _default_metric_options(attrs: Mapping[str, Any]) -> bool:
    """Whether a spray.nc's recorded metric options (attrs named as ``spray_metrics`` keywords)
    are that function's defaults, which the sweep analyses with."""
    import inspect

    from mpscupy.analysis import spray_metrics

    for name, par in inspect.signature(spray_metrics).parameters.items():
        if name not in attrs or par.default is inspect.Parameter.empty or par.default is None:
            continue
        got, want = attrs[name], par.default
        if isinstance(want, str):
            if str(got) != want:
                return False
        elif np.shape(got) != np.shape(want) or not np.allclose(got, want, rtol=1e-12, atol=0):
            return False
    return True


def _spray_reusable(case_dir: Path, from_time: float | None) -> bool:
    """spray.nc exists, was made with the same snapshot choice, and is that of the run as it
    stands: newer than the run's files, or (file times do not always survive a copy between
    machines) its last snapshot is the run's final time in run.json."""
    import xarray as xr

    spray = case_dir / "spray.nc"
    if not spray.exists():
        return False
    newest = max(
        ((case_dir / f).stat().st_mtime for f in ("run.json", "particles.h5") if (case_dir / f).exists()),
        default=math.inf,
    )
    try:
        with xr.open_dataset(spray, engine="h5netcdf") as ds:
            attrs = dict(ds.attrs)
            last = float(ds["time"].values.max()) if ds.sizes.get("time") else math.nan
    except (OSError, ValueError, RuntimeError, KeyError):
        return False
    rule, first = attrs.get("from_time_rule"), attrs.get("from_time")
    if not _default_metric_options(attrs):
        return False  # e.g. re-analysed with another --angle-window: the sweep's metrics are the defaults
    if spray.stat().st_mtime < newest:
        info = _run_info(case_dir) or {}
        run_time = _as_float(info.get("time"))
        same_end = abs(last - run_time) <= 1e-9 * max(run_time, 1e-30)
        if math.isnan(last) or math.isnan(run_time) or not same_end:
            return False
    if from_time is None:
        return rule == "later half of the snapshots in time"
    return rule == "given" and first is not None and float(first) == float(from_time)


def _analyze(case_dir: Path, backend: str | None, from_time: float | None) -> dict[str, Any]:
    """The spray metrics of a finished case as plain lists (they travel back to the client)."""
    import xarray as xr

    from mpscupy.analysis import analyze_run, resummarize

    if _spray_reusable(case_dir, from_time):
        with xr.open_dataset(case_dir / "spray.nc", engine="h5netcdf") as f:
            ds = f.load()
        if any(old not in ds.variables for old, _ in _METRICS):
            ds = resummarize(ds)  # written before a summary variable existed
    else:
        ds = analyze_run(case_dir, from_time=from_time, backend=backend)
    out: dict[str, Any] = {
        new: np.asarray(ds[old].values, dtype=np.float64).tolist() for old, new in _METRICS
    }
    out["station"] = np.asarray(ds["station"].values, dtype=np.float64).tolist()
    out["n_snapshots"] = int(ds.attrs.get("n_snapshots", 0))
    out["from_time"] = float(ds.attrs.get("from_time", math.nan))
    return out


def _failed_result(case_dir: Path, error: str | None) -> dict[str, Any]:
    """The result of a case that has not (yet) completed: what run_case starts from and what
    the client records when a task itself died."""
    return {
        "case": case_dir.name,
        "dir": str(case_dir),
        "status": "failed",
        "error": error,
        "action": "none",
        "wall_time": math.nan,
        "steps": -1,
        "new_steps": 0,
        "info": {},
        "metrics": None,
    }


def run_case(
    scene: str,
    params: Mapping[str, Any],
    case_dir: str | os.PathLike[str],
    t_end: float | None,
    snapshot_every: float | None,
    backend: str = "auto",
    solver: str = "pcg-jacobi",
    *,
    analyze: bool = True,
    from_time: float | None = None,
) -> dict[str, Any]:
    """Bring one case folder to ``t_end`` and analyse it; never raises for a failing case.

    - run.json says "completed" and the run reached ``t_end`` (default: the scene's):
      nothing is run (``action`` "skipped"); also without its snapshots, when the folder
      keeps the run's spray.nc (a case carried between machines as results only);
    - otherwise, with snapshots in the folder: ``Simulation.resume`` from the last one and
      run on, appending to the same files (``action`` "resumed");
    - otherwise (no run.json, or no snapshot): a new run, replacing the folder's run files
      (``action`` "started").

    A folder holding a run with other parameters is left untouched and reported as
    failed. Then (``analyze``) :func:`~mpscupy.analysis.analyze_run` over the snapshots
    from ``from_time`` (default: the later half); an existing spray.nc newer than the run
    is reused. Returns a dict of plain values: ``case``, ``status`` ("completed",
    "failed", "diverged", ...), ``error`` (None or one line), ``wall_time`` (this task's
    seconds), ``steps`` (the run's total steps, -1 if unknown), ``new_steps``,
    ``action``, ``dir``, ``info`` (device, version, preset, l0, ... from run.json) and
    ``metrics`` (means and standard errors, or None). A top-level function, so that Dask
    pickles it by reference.
    """
    from mpscupy.scenes import make_case
    from mpscupy.simulation import Simulation

    t0 = _time.perf_counter()
    path = Path(case_dir)
    result = _failed_result(path, None)
    sim = None
    steps_before = 0
    try:
        case = make_case(scene, dict(params))
        target = _scene_default_t_end(case) if t_end is None else float(t_end)
        info = _run_info(path)
        n_snaps = _snapshot_count(path) if info is not None else 0
        # a completed case carried without its snapshots (particles.h5 is too large to travel
        # between machines) still counts as done while its spray.nc is the one of that run
        results_only = info is not None and not n_snaps and analyze and _spray_reusable(path, from_time)
        # only a folder with snapshots or results has something to lose; an empty one is
        # simply started over
        guard = info and (n_snaps or results_only)
        mismatch = _parameter_mismatch(case.params, info.get("parameters")) if guard else None
        if mismatch:
            raise InputError(
                f"{path} holds a run with other parameters ({mismatch}); "
                "remove it or choose another output folder"
            )
        done = (
            info is not None
            and info.get("status") == "completed"
            and (n_snaps > 0 or results_only)
            and _as_float(info.get("time")) >= target * (1 - 1e-9)
        )
        if done:
            result["action"] = "skipped"
            result["steps"] = int(info.get("steps", -1))
        elif info is not None and n_snaps > 0:
            # interrupted, failed, still "running" after a killed worker, or completed to an
            # earlier end time: continue from the last snapshot in the same files
            result["action"] = "resumed"
            sim = Simulation.resume(path, backend=backend, solver=solver)
            steps_before = sim.step_count
            every = snapshot_every if snapshot_every is not None else info.get("snapshot_every")
            sim.run(t_end=target, snapshot_every=every, out=path, mode="append", progress=False)
        else:
            result["action"] = "started"
            sim = Simulation(case, backend=backend, solver=solver)
            sim.run(t_end=target, snapshot_every=snapshot_every, out=path, mode="overwrite", progress=False)
        result["status"] = "completed"
    except Diverged as exc:
        result["status"], result["error"] = "diverged", str(exc)
    except Exception as exc:  # one failing case must not lose the others
        result["status"], result["error"] = "failed", f"{type(exc).__name__}: {exc}"
    if sim is not None:
        result["steps"] = int(sim.step_count)
        result["new_steps"] = int(sim.step_count - steps_before)
    info = _run_info(path) if path.is_dir() else None
    result["info"] = _info_summary(info)
    if result["steps"] < 0 and info is not None and result["action"] != "none":
        result["steps"] = int(info.get("steps", -1))
    if analyze and result["status"] == "completed":
        try:
            result["metrics"] = _analyze(path, backend, from_time)
        except Exception as exc:
            # the run itself is fine; say why its numbers are missing
            result["error"] = f"analysis: {type(exc).__name__}: {exc}"
    result["wall_time"] = _time.perf_counter() - t0
    return result


# --------------------------------------------------------------------------- cluster


def _visible_gpus() -> list[str]:
    """Ids of the GPUs this process may use, without importing cupy (CUDA_VISIBLE_DEVICES or nvidia-smi)."""
    env = os.environ.get("CUDA_VISIBLE_DEVICES")
    if env is not None:
        ids = [s.strip() for s in env.split(",") if s.strip()]
        # CUDA stops at the first invalid entry (e.g. -1): that hides every later one
        valid = list(itertools.takewhile(lambda s: not s.startswith("-"), ids))
        return valid or ["0"]  # cupy answered, so there is at least one
    exe = shutil.which("nvidia-smi")
    if exe:
        try:
            out = subprocess.run([exe, "-L"], capture_output=True, text=True, timeout=30, check=False).stdout
        except (OSError, subprocess.SubprocessError):
            out = ""
        n = sum(1 for line in out.splitlines() if line.startswith("GPU "))
        if n:
            return [str(i) for i in range(n)]
    return ["0"]  # cupy answered, so there is at least one


def _uses_gpu(backend: str) -> bool:
    """Whether ``backend`` resolves to cupy on this machine (the probe lives in mpscupy.backends)."""
    from mpscupy.backends import cupy_available

    b = str(backend).lower()
    if b == "cupy":
        if not cupy_available():
            raise InputError("backend 'cupy' needs CuPy and a usable CUDA GPU, and none was found here")
        return True
    return b == "auto" and cupy_available()


def _gpu_spec_cluster(gpu_ids: Sequence[str], silence_logs: int) -> Any:
    """One single-threaded worker process per GPU, each seeing its own GPU as device 0.

    What dask_cuda.LocalCUDACluster does, for machines without dask-cuda: without the
    per-worker CUDA_VISIBLE_DEVICES every worker would compute on the first GPU.
    """
    from distributed import Nanny, Scheduler, SpecCluster

    workers = {}
    for i in range(len(gpu_ids)):
        # own GPU first, as dask-cuda orders them; each id once (workers may share a GPU)
        order = list(dict.fromkeys([*gpu_ids[i:], *gpu_ids[:i]]))
        # unique names: workers that share a GPU (more workers than GPUs) must all start
        workers[f"gpu-{gpu_ids[i]}-{i}"] = {
            "cls": Nanny,
            "options": {
                "nthreads": 1,
                "host": "127.0.0.1",
                "env": {"CUDA_VISIBLE_DEVICES": ",".join(order)},
                "silence_logs": silence_logs,
            },
        }
    scheduler = {"cls": Scheduler, "options": {"host": "127.0.0.1", "dashboard_address": None}}
    return SpecCluster(workers=workers, scheduler=scheduler, silence_logs=silence_logs, name="mpscupy-sweep")


@contextlib.contextmanager
def _client(
    scheduler: str | None, backend: str, n_workers: int | None, n_cases: int, silence_logs: int
) -> Iterator[Any]:
    """A distributed.Client on the given scheduler or on a new local cluster, closed on exit."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout="30s")
        except (OSError, TimeoutError) as exc:
            raise InputError(f"cannot connect to the Dask scheduler at {scheduler}: {exc}") from None
        with client:
            yield client
        return
    if n_workers is not None and int(n_workers) < 1:
        raise InputError(f"the number of workers must be at least 1, got {n_workers}")
    if _uses_gpu(backend):
        gpus = _visible_gpus()
        try:
            from dask_cuda import LocalCUDACluster
        except ImportError:
            LocalCUDACluster = None  # noqa: N806
        # dask-cuda pins one worker to each GPU; more workers than GPUs (cases that leave a GPU
        # partly idle, run side by side) share them round-robin through the spec cluster below
        share = n_workers is not None and int(n_workers) > len(gpus)
        if LocalCUDACluster is not None and not share:
            cluster = LocalCUDACluster(
                n_workers=n_workers,
                threads_per_worker=1,
                dashboard_address=None,
                silence_logs=silence_logs,
            )
        else:
            if n_workers is not None:
                # more workers than GPUs share them round-robin; fewer use the first ones
                gpus = [gpus[i % len(gpus)] for i in range(int(n_workers))]
            cluster = _gpu_spec_cluster(gpus, silence_logs)
    else:
        # one simulation per single-threaded process; more workers than cases would only idle
        n = int(n_workers) if n_workers is not None else max(1, min(4, os.cpu_count() or 1, n_cases))
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=silence_logs,
        )
    with cluster, Client(cluster) as client:
        from mpscupy._dask_plugins import QuietInterrupt

        client.register_plugin(QuietInterrupt())
        yield client


# --------------------------------------------------------------------------- the sweep


def reference_values() -> list[dict[str, Any]]:
    """Rows of mpscupy/data/paper_results_gou2019.csv: theta, velocity, quantity, experiment, paper_mps.

    Each row's values are converted to the sweep dataset's units: the quantity
    ``breakup_length_mm`` becomes ``breakup_length`` in m, ``spray_angle_deg`` stays in deg.
    """
    text = importlib.resources.files("mpscupy").joinpath("data", _REFERENCE_CSV).read_text(encoding="utf-8")
    rows = csv.DictReader(line for line in text.splitlines() if line.strip() and not line.startswith("#"))
    out = []
    for r in rows:
        name, _, unit = r["quantity"].rpartition("_")
        factor, new_unit = _UNIT_FACTORS.get(unit, (1.0, unit))
        if not name:
            name, factor, new_unit = r["quantity"], 1.0, ""
        out.append(
            {
                "theta": float(r["theta_deg"]),
                "velocity": float(r["velocity_m_s"]),
                "quantity": name,
                "units": new_unit,
                "experiment": float(r["experiment"]) * factor if r["experiment"] else math.nan,
                "paper": float(r["paper_mps"]) * factor if r["paper_mps"] else math.nan,
            }
        )
    return out


def _coord(values: Sequence[Any]) -> np.ndarray:
    """Numbers (bools included) as float64 with NaN for missing ones; anything else as strings."""
    if all(
        v is None or (isinstance(v, (int, float, np.number, bool)) and not isinstance(v, str)) for v in values
    ):
        return np.array([math.nan if v is None else float(v) for v in values], dtype=np.float64)
    return np.array(["" if v is None else str(v) for v in values], dtype=object)


def _case_values(scene: Any, base: Mapping[str, Any], varied: Mapping[str, Any], keys: Sequence[str]) -> dict:
    """The case's values of ``keys``, resolved by the scene where it accepts them (numbers, defaults)."""
    merged = {**base, **varied}
    try:
        resolved = scene.resolve(merged)
    except MpsError:
        # the task reports why; the coordinates fall back to the values as given, and a numeric
        # parameter stays numeric (NaN if its value is not a number) so the coordinate keeps its type
        table = scene.parameters()
        resolved = {}
        for k in keys:
            raw = merged.get(k, table[k].default)
            if table[k].type in (int, float):
                resolved[k] = _as_float(raw) if raw is not None else None
            else:
                resolved[k] = None if raw is None else str(raw)
    return {k: resolved.get(k) for k in keys}


def _common(values: Sequence[Any]) -> Any:
    """One attr value for all cases: the shared value, or the distinct ones joined by ", "."""
    distinct = []
    for v in values:
        if v is not None and v not in distinct:
            distinct.append(v)
    if not distinct:
        return ""
    if len(distinct) == 1:
        v = distinct[0]
        return v if isinstance(v, (int, float, str)) and not isinstance(v, bool) else str(v)
    return ", ".join(str(v) for v in distinct)


def _combine(
    scene_name: str,
    base: Mapping[str, Any],
    cases: Sequence[tuple[str, dict[str, Any]]],
    results: Mapping[str, dict[str, Any]],
    attrs: Mapping[str, Any],
) -> xarray.Dataset:
    """One dataset over dimension ``case`` from the tasks' result dicts (see :func:`run_sweep`)."""
    import xarray as xr

    from mpscupy import __version__
    from mpscupy.scenes import get_scene

    scene = get_scene(scene_name)
    table = scene.parameters()
    names = [n for n, _ in cases]
    res = [results[n] for n in names]
    n = len(names)
    varied_keys = list(dict.fromkeys(k for _, c in cases for k in c))
    coord_keys = [k for k in ("theta", "velocity") if k in table]
    coord_keys += [k for k in varied_keys if k not in coord_keys]
    per_case = [_case_values(scene, base, c, coord_keys) for _, c in cases]

    stations = next(
        (r["metrics"]["station"] for r in res if r.get("metrics") and r["metrics"].get("station")),
        list(_DEFAULT_STATIONS),
    )
    n_st = len(stations)

    def metric(r: dict[str, Any], key: str, per_station: bool) -> Any:
        m = r.get("metrics") or {}
        v = m.get(key)
        if per_station:
            a = np.full(n_st, np.nan)
            if v is not None and len(v) == n_st and m.get("station") == stations:
                a[:] = v
            return a
        return math.nan if v is None else float(v)

    coords: dict[str, Any] = {"case": ("case", np.array(names, dtype=object))}
    for k in coord_keys:
        p = table.get(k)
        a = {"long_name": p.doc if p else k}
        if p is not None and p.unit:
            a["units"] = p.unit
        coords[k] = ("case", _coord([pc[k] for pc in per_case]), a)
    coords["station"] = (
        "station",
        np.asarray(stations, dtype=np.float64),
        {"units": "m", "long_name": "SMD slab centre: distance downstream of O"},
    )

    def v(dims: Any, data: Any, units: str, long_name: str) -> tuple[Any, Any, dict[str, str]]:
        return (dims, data, {"units": units, "long_name": long_name})

    def per_case(key: str, units: str, long_name: str) -> tuple[Any, Any, dict[str, str]]:
        return v("case", [metric(r, key, False) for r in res], units, long_name)

    def per_station(key: str, units: str, long_name: str) -> tuple[Any, Any, dict[str, str]]:
        data = np.stack([metric(r, key, True) for r in res]) if n else np.zeros((0, n_st))
        return v(("case", "station"), data, units, long_name)

    # *_sem_eff: the same allowing for the correlation of neighbouring snapshots (analysis.
    # effective_standard_error), the honest error bars where the sheet breaks up slowly
    autocorr = "with the snapshots' autocorrelation"
    data_vars: dict[str, Any] = {
        "breakup_length": per_case(
            "breakup_length", "m", "sheet breakup length, mean over the steady snapshots"
        ),
        "breakup_length_sem": per_case("breakup_length_sem", "m", "standard error of breakup_length"),
        "spray_angle": per_case("spray_angle", "deg", "spray angle AOB, mean over snapshots"),
        "spray_angle_sem": per_case("spray_angle_sem", "deg", "standard error of spray_angle"),
        "smd": per_station("smd", "m", "Sauter mean diameter at the station, mean over snapshots"),
        "smd_sem": per_station("smd_sem", "m", "standard error of smd"),
        "breakup_length_sem_eff": per_case(
            "breakup_length_sem_eff", "m", f"standard error of breakup_length {autocorr}"
        ),
        "spray_angle_sem_eff": per_case(
            "spray_angle_sem_eff", "deg", f"standard error of spray_angle {autocorr}"
        ),
        "smd_sem_eff": per_station("smd_sem_eff", "m", f"standard error of smd {autocorr}"),
        "n_snapshots": v(
            "case",
            np.array([int((r.get("metrics") or {}).get("n_snapshots", 0)) for r in res], dtype=np.int64),
            "1",
            "snapshots the means are taken over (0: not analysed)",
        ),
        "status": v(
            "case",
            np.array([str(r["status"]) for r in res], dtype=object),
            "",
            "run status: completed, failed, diverged, interrupted",
        ),
        "error": v(
            "case",
            np.array([r.get("error") or "" for r in res], dtype=object),
            "",
            "error message ('' if none)",
        ),
        "action": v(
            "case",
            np.array([str(r.get("action", "")) for r in res], dtype=object),
            "",
            "what this sweep did: started, resumed, skipped (already complete), none (failed first)",
        ),
        "wall_time": v(
            "case", np.array([float(r["wall_time"]) for r in res]), "s", "wall-clock time of the case's task"
        ),
        # a skipped case's task takes a second; what the simulation itself took is in run.json
        "run_wall_time": v(
            "case",
            _coord([(r.get("info") or {}).get("run_wall_time") for r in res]),
            "s",
            "wall-clock time of the simulation as its run.json records it (a resumed run: its last part)",
        ),
        "steps": v(
            "case",
            np.array([int(r["steps"]) for r in res], dtype=np.int64),
            "1",
            "time steps of the run (-1: none)",
        ),
        "new_steps": v(
            "case",
            np.array([int(r.get("new_steps", 0)) for r in res], dtype=np.int64),
            "1",
            "steps this sweep ran",
        ),
        "time": v(
            "case",
            _coord([(r.get("info") or {}).get("time") for r in res]),
            "s",
            "simulated time the run reached",
        ),
    }

    # reference values of the paper (section 3.2), on the case they belong to
    if "theta" in coords and "velocity" in coords and coords["theta"][1].dtype.kind == "f":
        th, vel = (
            coords["theta"][1],
            coords["velocity"][1] if coords["velocity"][1].dtype.kind == "f" else None,
        )
        ref_units = {"breakup_length": "m", "spray_angle": "deg"}
        ref = {f"{q}_{s}": np.full(n, np.nan) for q in _REFERENCE_QUANTITIES for s in ("experiment", "paper")}
        for row in reference_values():
            ref_units.setdefault(row["quantity"], row["units"])
            for s in ("experiment", "paper"):
                ref.setdefault(f"{row['quantity']}_{s}", np.full(n, np.nan))
            if vel is None:
                continue
            hit = (np.abs(th - row["theta"]) <= REFERENCE_TOL) & (
                np.abs(vel - row["velocity"]) <= REFERENCE_TOL
            )
            ref[f"{row['quantity']}_experiment"][hit] = row["experiment"]
            ref[f"{row['quantity']}_paper"][hit] = row["paper"]
        for key, arr in ref.items():
            q, _, src = key.rpartition("_")
            who = "experiment (the paper's ref. [10])" if src == "experiment" else "the paper's MPS result"
            data_vars[key] = v("case", arr, ref_units.get(q, ""), f"{q} of {who}; NaN where none")

    infos = [r.get("info") or {} for r in res]
    ds_attrs = {
        "description": (
            f"parameter sweep of scene {scene_name}: one entry per case (dim case), spray metrics as "
            "means and standard errors over each run's statistically steady snapshots"
        ),
        "units_note": (
            "lengths in m (breakup_length and smd; the paper's 14.0 mm is 0.014 m), angles in deg, times in s"
        ),
        "scene": scene_name,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "device": _common([i.get("device") for i in infos]),
        "version": _common([i.get("version") for i in infos]) or __version__,
        "sweep_version": __version__,
        "preset": _common([i.get("preset") for i in infos]),
        "l0": _common([i.get("l0") for i in infos]),
        "run_backend": _common([i.get("backend") for i in infos]),
        "reference": (
            "experiment and MPS values: Gou, Zhang & Zheng (2019), J. Propulsion Technology 40(11), "
            f"section 3.2 (mpscupy/data/{_REFERENCE_CSV})"
        ),
        **attrs,
    }
    if ds_attrs["l0"] == "":
        ds_attrs["l0"] = math.nan
    return xr.Dataset(data_vars, coords=coords, attrs=ds_attrs)


def _case_times(
    scene: Any,
    base: Mapping[str, Any],
    values: Mapping[str, Any],
    t_end: float | None,
    snapshot_every: float | None,
    from_time: float | None,
    scale_time: float | None,
) -> tuple[float | None, float | None, float | None]:
    """One case's (t_end, snapshot_every, from_time): as given, or scaled by V_ref / V (``scale_time``).

    With scaling, a missing t_end or snapshot interval is the scene's default for the case; a
    case whose parameters do not resolve keeps the given times (its task reports the error).
    """
    if scale_time is None:
        return t_end, snapshot_every, from_time
    try:
        p = scene.resolve({**base, **values})
    except MpsError:
        return t_end, snapshot_every, from_time
    factor = scale_time / float(p["velocity"])
    te = float(scene.t_end(p)) if t_end is None else t_end
    se = float(scene.snapshot_every(p)) if snapshot_every is None else snapshot_every
    return te * factor, se * factor, None if from_time is None else from_time * factor


def _check_positive(label: str, value: float | None) -> float | None:
    return None if value is None else positive_number(label, value)


def run_sweep(
    scene: str,
    base: Mapping[str, Any] | None,
    vary: Mapping[str, Sequence[Any]] | None,
    out: str | os.PathLike[str],
    *,
    t_end: float | None = None,
    snapshot_every: float | None = None,
    backend: str = "auto",
    solver: str = "pcg-jacobi",
    scheduler: str | None = None,
    n_workers: int | None = None,
    cases: str = "product",
    from_time: float | None = None,
    scale_time: float | None = None,
    on_result: Callable[[dict[str, Any]], None] | None = None,
    silence_logs: int = logging.ERROR,
) -> xarray.Dataset:
    """Run every case of a parameter study on Dask and return (and write) the combined dataset.

    ``scene`` with parameters ``base`` (as for :func:`~mpscupy.scenes.make_case`), and per
    case the values of ``vary`` (``cases="product"``: the full grid; ``"paper"``: the
    paper's six (theta, V) cases crossed with the grid of ``vary``). Each case runs as a
    :func:`run_case` task in ``OUT/<case name>``; complete cases are skipped, interrupted
    ones resumed (so rerunning a sweep finishes what is missing). The cluster: the one at
    ``scheduler`` (an address such as ``tcp://host:8786``), else a local one -- a
    dask_cuda.LocalCUDACluster where ``backend`` resolves to cupy and dask-cuda is
    installed, one pinned worker process per GPU without it, else ``n_workers`` (default
    min(4, CPUs, cases)) single-threaded processes. ``on_result`` is called with each
    task's result dict as it finishes.

    ``scale_time`` (a speed V_ref in m/s, for scenes with a ``velocity`` parameter): ``t_end``,
    ``snapshot_every`` and ``from_time`` (or the scene's defaults) are those of jets at V_ref,
    and each case's are multiplied by V_ref / V, so that slower jets run as many flow-through
    times d / V (and, with a Courant-limited step, about as many steps) as faster ones; without
    it a slow case would be cut off before its spray reaches the far station.

    Interrupted (KeyboardInterrupt: Ctrl-C or SIGINT), it still writes ``OUT/sweep.nc`` with the
    cases that finished and the others as status "interrupted", then raises the interrupt again.

    Returns, and writes atomically to ``OUT/sweep.nc`` (h5netcdf), a Dataset with
    dimension ``case`` (coordinate: the case names) and coordinates ``theta``,
    ``velocity`` and every varied parameter along it; variables ``breakup_length`` and
    ``spray_angle`` (case) and ``smd`` (case, station), each with ``*_sem``; ``status``,
    ``error``, ``action``, ``wall_time``, ``steps``, ``new_steps``, ``time``,
    ``n_snapshots``; and the paper's values ``breakup_length_experiment``,
    ``breakup_length_paper``, ``spray_angle_experiment``, ``spray_angle_paper`` (NaN
    except on the case theta = 60 deg, V = 12.75 m/s). Lengths are in m, angles in deg.
    attrs: ``scene``, ``created``, ``device``, ``version``, ``preset``, ``l0`` (from the
    cases' run.json; distinct values joined by ", "), the options and ``base``/``vary``
    as JSON. Bad input (unknown scene, parameter, solver or backend, an unwritable
    folder) is an InputError raised before any case starts.
    """
    from mpscupy.io import _to_builtin, write_netcdf
    from mpscupy.scenes import get_scene
    from mpscupy.solvers import available_solvers

    try:
        import distributed  # noqa: F401
    except ImportError:
        raise InputError('mpscupy sweep needs dask.distributed: pip install "mpscupy[sweep]"') from None

    sc = get_scene(scene)
    base = dict(base or {})
    vary = dict(vary or {})
    table = sc.parameters()
    case_list = sweep_cases(vary, cases)
    varied = {k for _, c in case_list for k in c}
    unknown = sorted(k for k in (*base, *varied) if k not in table)
    if unknown:
        raise InputError(
            f"unknown parameter(s) {', '.join(map(repr, unknown))} for scene {scene!r}; "
            f"see `mpscupy scenes` for the parameters it takes"
        )
    both = sorted(varied & set(base))
    if both:
        raise InputError(f"parameter(s) {', '.join(both)} are both set and varied; give each one way only")
    t_end = _check_positive("t_end", t_end)
    snapshot_every = _check_positive("snapshot_every", snapshot_every)
    scale_time = _check_positive("scale_time", scale_time)
    if scale_time is not None and "velocity" not in table:
        raise InputError(f"scale_time needs a scene with a velocity parameter; {scene!r} has none")
    if from_time is not None:
        if not (math.isfinite(_as_float(from_time)) and _as_float(from_time) >= 0):
            raise InputError(f"from_time must be a time >= 0, got {from_time!r}")
        from_time = _as_float(from_time)
    if str(backend).lower() not in ("numpy", "cupy", "auto"):
        raise InputError(f"unknown backend {backend!r}; choose numpy, cupy or auto")
    if str(solver).lower() not in available_solvers():
        raise InputError(f"unknown solver {solver!r}; choose one of {', '.join(available_solvers())}")

    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-test-{uuid.uuid4().hex[:8]}"
        probe.touch()
        probe.unlink()
    except OSError as exc:
        raise InputError(f"cannot write the sweep folder {out}: {exc.strerror or exc}") from None

    results: dict[str, dict[str, Any]] = {}
    interrupted = False
    try:
        with _client(scheduler, backend, n_workers, len(case_list), silence_logs) as client:
            from distributed import as_completed

            futures = []
            name_of: dict[str, str] = {}
            for name, values in case_list:
                times = _case_times(sc, base, values, t_end, snapshot_every, from_time, scale_time)
                fut = client.submit(
                    run_case,
                    scene,
                    {**base, **values},
                    # absolute: a worker's working directory need not be the client's
                    str((out / name).resolve()),
                    times[0],
                    times[1],
                    backend,
                    solver,
                    from_time=times[2],
                    key=f"mpscupy-case-{name}-{uuid.uuid4().hex[:8]}",
                    pure=False,
                )
                futures.append(fut)
                name_of[fut.key] = name
            for fut in as_completed(futures):
                name = name_of[fut.key]
                try:
                    res = fut.result()
                except Exception as exc:  # the worker died (KilledWorker), the task was cancelled, ...
                    res = _failed_result(out / name, f"{type(exc).__name__}: {exc}")
                results[name] = res
                if on_result is not None:
                    on_result(res)
    except KeyboardInterrupt:
        # Ctrl-C (or SIGINT from a batch system): the cases that finished keep their results in
        # sweep.nc, the others are recorded as interrupted (a rerun resumes them), then the
        # interrupt goes on to the caller
        interrupted = True
    for name, _ in case_list:
        if name not in results:
            res = _failed_result(
                out / name, "interrupted before the case finished; run the sweep again to resume it"
            )
            res["status"] = "interrupted"
            info = _run_info(out / name)
            res["info"] = _info_summary(info)
            # the steps the run had written when it stopped, beside the time it reached
            if info is not None:
                res["steps"] = int(info.get("steps", -1))
            results[name] = res

    options = {
        "backend": str(backend),
        "solver": str(solver),
        "cases": cases,
        "t_end": math.nan if t_end is None else t_end,
        "snapshot_every": math.nan if snapshot_every is None else snapshot_every,
        "from_time": math.nan if from_time is None else float(from_time),
        "scale_time": math.nan if scale_time is None else float(scale_time),
        "scheduler": scheduler or "local",
        "base": json.dumps(_to_builtin(base), sort_keys=True),
        "vary": json.dumps(_to_builtin(vary)),
    }
    ds = _combine(scene, base, case_list, results, options)
    write_netcdf(ds, out / SWEEP_NC)
    if interrupted:
        raise KeyboardInterrupt
    return ds


def read_sweep(path: str | os.PathLike[str]) -> xarray.Dataset:
    """``sweep.nc`` of a sweep folder (or the file itself), loaded into memory with the file closed."""
    import xarray as xr

    p = Path(path)
    if p.is_dir():
        p = p / SWEEP_NC
    if not p.exists():
        raise InputError(f"cannot read {p}: no such file")
    try:
        with xr.open_dataset(p, engine="h5netcdf") as ds:
            return ds.load()
    except (OSError, ValueError, RuntimeError) as exc:
        raise InputError(f"cannot read {p}: not a readable sweep dataset ({exc})") from exc


# --------------------------------------------------------------------------- printing and CLI


def _f(value: Any, scale: float = 1.0, digits: int = 4) -> str:
    try:
        x = float(value)
    except (TypeError, ValueError):
        return "-"
    return f"{x * scale:.{digits}g}" if math.isfinite(x) else "-"


def format_table(ds: xarray.Dataset) -> str:
    """A short printable table of a sweep dataset: one row per case with status and the metrics."""
    stations = [float(s) for s in ds["station"].values]
    smd_heads = [f"SMD y={s * 1e3:g}mm [um]" for s in stations]
    head = ["case", "status", "action", "steps", "wall [s]", "breakup [mm]", "angle [deg]", *smd_heads]
    rows = []
    for i, name in enumerate(ds["case"].values):
        c = ds.isel(case=i)
        row = [
            str(name),
            str(c["status"].item()),
            str(c["action"].item()),
            str(int(c["steps"].item())),
            _f(c["wall_time"].item(), digits=3),
            _f(c["breakup_length"].item(), 1e3),
            _f(c["spray_angle"].item()),
            *(_f(c["smd"].isel(station=s).item(), 1e6) for s in range(len(stations))),
        ]
        rows.append(row)
    widths = [max(len(h), *(len(r[k]) for r in rows)) if rows else len(h) for k, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths))]
    lines += ["  ".join(x.ljust(w) for x, w in zip(r, widths)) for r in rows]
    errors = [(str(n), str(e)) for n, e in zip(ds["case"].values, ds["error"].values) if str(e)]
    lines += [f"{n}: {e}" for n, e in errors]
    return "\n".join(lines)


def sweep_main(args: argparse.Namespace) -> int:
    """Handler of ``mpscupy sweep``: run the sweep, print the table; 0 if every case completed, else 1."""
    from mpscupy.params import parse_assignments

    base = parse_assignments(args.set or [])
    vary = parse_vary(args.vary or [])
    cases = "paper" if args.paper_cases else "product"
    if cases == "product" and not vary:
        raise InputError("mpscupy sweep needs --vary KEY=V1,V2,... or --paper-cases")
    out = args.out or f"runs/sweep-{args.scene}"

    def report(res: dict[str, Any]) -> None:
        tail = f": {res['error']}" if res.get("error") else ""
        print(
            f"mpscupy: case {res['case']} {res['status']} ({res.get('action')}, "
            f"{res.get('steps')} steps, {_f(res.get('wall_time'), digits=3)} s){tail}",
            file=sys.stderr,
        )

    ds = run_sweep(
        args.scene,
        base,
        vary,
        out,
        t_end=args.t_end,
        snapshot_every=args.snapshot_every,
        backend=args.backend,
        solver=args.solver,
        scheduler=args.scheduler,
        n_workers=args.workers,
        cases=cases,
        from_time=args.from_time,
        scale_time=args.scale_time,
        on_result=report,
    )
    print(format_table(ds))
    print(f"mpscupy: wrote {Path(out) / SWEEP_NC}", file=sys.stderr)
    ok = all(str(s) == "completed" for s in ds["status"].values) and not any(
        str(e) for e in ds["error"].values
    )
    return 0 if ok else 1


def add_sweep_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register the ``sweep`` sub-command on an ``add_subparsers()`` object and return its parser.

    The parsed namespace's ``func`` is :func:`sweep_main`, so ``args.func(args)`` runs it.
    """

    def positive_int(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"must be at least 1, got {v}")
        return v

    sw = subparsers.add_parser(
        "sweep",
        help="run a parameter study on Dask (local cluster or --scheduler) -> OUT/sweep.nc",
        description=(
            "Run every case of a parameter study as a task on dask.distributed, skip cases already "
            "complete in OUT, resume interrupted ones, analyse each and write OUT/sweep.nc."
        ),
    )
    sw.add_argument("scene")
    sw.add_argument(
        "--vary",
        action="append",
        metavar="KEY=V1,V2",
        help="a parameter and its values (repeatable; the cases are the full grid)",
    )
    sw.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="a parameter of every case (repeatable)"
    )
    sw.add_argument(
        "--paper-cases",
        action="store_true",
        help="the paper's six cases: theta 50/60/75/90 deg at 12.75 m/s, V 6.38/9.37 m/s at 60 deg",
    )
    sw.add_argument("--t-end", type=float, default=None, help="physical end time of every case [s]")
    sw.add_argument("--snapshot-every", type=float, default=None, help="snapshot interval [s]")
    sw.add_argument("--backend", choices=["numpy", "cupy", "auto"], default="auto")
    sw.add_argument("--solver", default="pcg-jacobi", help="pressure solver: cg, pcg-jacobi, amg, direct")
    sw.add_argument("--scheduler", metavar="ADDRESS", default=None, help="an existing Dask scheduler")
    sw.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        metavar="N",
        help="local workers (default: one per GPU, or min(4, CPUs, cases) on the CPU)",
    )
    sw.add_argument(
        "--from",
        dest="from_time",
        type=float,
        default=None,
        help="first snapshot time the analysis includes (default: the later half of the snapshots)",
    )
    sw.add_argument(
        "--scale-time",
        type=float,
        default=None,
        metavar="V_REF",
        help="times are for jets at V_REF m/s; each case's are scaled by V_REF / velocity",
    )
    sw.add_argument("--out", default=None, help="sweep folder (default runs/sweep-SCENE)")
    sw.set_defaults(func=sweep_main)
    return sw
