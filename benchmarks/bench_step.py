"""Seconds per time step, split by stage, for scenes x backends x solvers.

    python benchmarks/bench_step.py --case "dam-break:dim=2,l0=0.00365" --case "dam-break:dim=3,l0=0.0073" \
        [--backends numpy,cupy] [--solvers pcg-jacobi,cg,amg] [--steps 10] [--warmup 3]

Each case is built once per backend/solver, warmed up, then timed over --steps steps with the
device synchronised at every stage boundary. Rows are appended to benchmarks/results/step_time.csv
(date, device, backend, solver, scene, n_particles, seconds_per_step, neighbors_s, assembly_s,
solve_s, other_s, solver_iterations, version) and a table to RESULTS.md.
"""

from __future__ import annotations

import argparse
import datetime as dt
import signal
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import append_csv  # noqa: E402

import mpscupy  # noqa: E402
from mpscupy import Simulation, make_case  # noqa: E402
from mpscupy.backends import BackendUnavailable, get_backend  # noqa: E402

FIELDS = [
    "date",
    "device",
    "backend",
    "solver",
    "scene",
    "n_particles",
    "seconds_per_step",
    "neighbors_s",
    "assembly_s",
    "solve_s",
    "other_s",
    "solver_iterations",
    "version",
    "params",
]


def parse_case(text: str) -> tuple[str, dict[str, str]]:
    name, _, rest = text.partition(":")
    params = dict(kv.split("=", 1) for kv in rest.split(",") if kv)
    return name, params


def bench(
    case_text: str, backend: str, solver: str, steps: int, warmup: int, sync_stages: bool = False
) -> dict:
    name, params = parse_case(case_text)
    bk = get_backend(backend)
    if hasattr(bk, "sync_timing"):
        # stages timed by synchronising around each (as before session 6) or by device events
        bk.sync_timing = sync_stages
    sim = Simulation(make_case(name, params), backend=bk, solver=solver, timing=True)
    for _ in range(warmup):
        sim.step()
    acc: dict[str, float] = {}
    its = []
    bk.synchronize()
    t0 = time.perf_counter()
    for _ in range(steps):
        rep = sim.step()
        its.append(rep.solver_iterations)
        for k, v in rep.timings.items():
            acc[k] = acc.get(k, 0.0) + v
    bk.synchronize()
    per = (time.perf_counter() - t0) / steps
    nb = acc.get("neighbors", 0.0) / steps
    asm = (acc.get("assembly", 0.0) + acc.get("density", 0.0)) / steps
    sol = acc.get("solve", 0.0) / steps
    return dict(
        date=dt.date.today().isoformat(),
        device=bk.device_name,
        backend=bk.name,
        solver=solver,
        scene=name,
        n_particles=sim.state.n,
        seconds_per_step=per,
        neighbors_s=nb,
        assembly_s=asm,
        solve_s=sol,
        other_s=per - nb - asm - sol,
        solver_iterations=float(np.mean(its)),
        version=mpscupy.__version__,
        params=";".join(f"{k}={v}" for k, v in params.items()),
        # every timed stage (ms per step) and what no timer covers: where "other" goes
        detail=" ".join(f"{k}={v / steps * 1e3:.2f}" for k, v in sorted(acc.items()))
        + f" untimed={(per - sum(acc.values()) / steps) * 1e3:.2f}",
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--case", action="append", required=True)
    ap.add_argument("--backends", default="numpy,cupy")
    ap.add_argument("--solvers", default="pcg-jacobi")
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--numpy-steps", type=int, default=None, help="steps for numpy (default: --steps)")
    ap.add_argument("--numpy-max", type=int, default=10**9, help="skip numpy for cases with more particles")
    ap.add_argument("--out", default="benchmarks/results/step_time.csv")
    ap.add_argument("--results-md", default="benchmarks/RESULTS.md")
    ap.add_argument("--title", default="Seconds per step by stage")
    ap.add_argument("--label", default="", help="appended to the version column (which code ran)")
    ap.add_argument(
        "--sync-stages",
        action="store_true",
        help="time stages by synchronising around each (the backend default on cupy: device events)",
    )
    args = ap.parse_args()
    # a device command stopped by `timeout` (SIGTERM) still writes the table of what it measured
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))
    rows: list[dict] = []
    try:
        measure(args, rows)
    finally:
        write_table(args, rows)


def measure(args: argparse.Namespace, rows: list[dict]) -> None:
    """Bench every case x backend x solver; each row goes to the CSV as soon as it exists."""
    for case in args.case:
        for backend in args.backends.split(","):
            try:
                get_backend(backend)
            except BackendUnavailable as exc:
                print(f"skip {backend}: {exc}")
                continue
            for solver in args.solvers.split(","):
                if backend == "numpy":
                    name, params = parse_case(case)
                    n = Simulation(make_case(name, params)).state.n
                    if n > args.numpy_max:
                        continue
                steps, warmup = args.steps, args.warmup
                if backend == "numpy" and args.numpy_steps:
                    steps, warmup = args.numpy_steps, 1
                try:
                    row = bench(case, backend, solver, steps, warmup, args.sync_stages)
                except Exception as exc:
                    print(f"{case} {backend} {solver}: failed: {type(exc).__name__}: {exc}")
                    continue
                if args.label or args.sync_stages:
                    tag = ", ".join(t for t in (args.label, "sync-stages" if args.sync_stages else "") if t)
                    row["version"] = f"{row['version']} ({tag})"
                rows.append(row)
                append_csv(args.out, [row], FIELDS)
                print(
                    f"{row['scene']:10s} {row['params']:22s} {backend:6s} {solver:10s} "
                    f"N={row['n_particles']:>8d} "
                    f"{row['seconds_per_step'] * 1e3:9.2f} ms/step (nb {row['neighbors_s'] * 1e3:.2f}, "
                    f"asm {row['assembly_s'] * 1e3:.2f}, solve {row['solve_s'] * 1e3:.2f}, "
                    f"other {row['other_s'] * 1e3:.2f}; {row['solver_iterations']:.0f} it)\n"
                    f"    stages [ms]: {row['detail']}",
                    flush=True,
                )


def write_table(args: argparse.Namespace, rows: list[dict]) -> None:
    """Append the measured rows as a Markdown table to RESULTS.md."""
    if not rows:
        return
    with Path(args.results_md).open("a") as fh:
        devices = sorted({r["device"] for r in rows})
        fh.write(f"\n### {args.title}, {rows[0]['date']}, {' / '.join(devices)}\n\n")
        fh.write(
            f"mpscupy {mpscupy.__version__}, numpy {np.__version__}. {args.steps} steps after "
            f"{args.warmup} warm-up steps (numpy: {args.numpy_steps or args.steps} after 1); "
            + (
                "stages synchronised.\n\n"
                if args.sync_stages
                else "stages timed by device events on cupy (synchronised on numpy).\n\n"
            )
        )
        fh.write(
            "| scene | params | backend | solver | N | ms/step | neighbours | density+assembly | solve | "
            "rest | CG it |\n|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|\n"
        )
        for r in rows:
            fh.write(
                f"| {r['scene']} | {r['params']} | {r['backend']} | {r['solver']} | {r['n_particles']} | "
                f"{r['seconds_per_step'] * 1e3:.2f} | {r['neighbors_s'] * 1e3:.2f} | "
                f"{r['assembly_s'] * 1e3:.2f} | {r['solve_s'] * 1e3:.2f} | {r['other_s'] * 1e3:.2f} | "
                f"{r['solver_iterations']:.0f} |\n"
            )


if __name__ == "__main__":
    main()
