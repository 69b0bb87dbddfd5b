"""Seconds per time step by stage, for scenes x backends x solvers; throughput and peak memory.

    python benchmarks/bench_backends.py --grid cpu        # numpy, small cases (minutes on 2 cores)
    python benchmarks/bench_backends.py --grid gpu        # cupy: 2D/3D dam breaks, jets up to 547k
    python benchmarks/bench_backends.py --grid jets --backends cupy --solvers pcg-jacobi \
        --steps 8 --warmup 15                             # the jets at the paper's resolution
    python benchmarks/bench_backends.py --case "dam-break:dim=2,l0=0.00365" --backends numpy --solvers cg,amg

A case is ``SCENE:KEY=VALUE,...`` (any scene parameter). Every (case, backend, solver) is built
once, warmed up, then timed over ``--steps`` steps with the time split into the step's stages
(neighbour search, number density + PPE assembly, solve, the rest). On cupy the stages are timed
by CUDA events on the stream (no synchronisation inside the step); ``--sync-stages``
synchronises around each stage instead. Rows are appended to ``RESULTS/step_time.csv`` (the
standard columns) and ``RESULTS/backends.csv`` (with particle-steps per second and peak memory),
a Markdown table is printed, and ``RESULTS/backends.png`` plots ms per step against N per
backend x solver. A backend that cannot be used here (cupy without a GPU) is skipped with a
message. ``direct`` runs only up to ``--direct-max`` particles (a sparse LU of a 3D PPE fills
in), ``amg`` up to ``--amg-max`` (it sets pyamg up on the host every step).

Peak memory is the CuPy memory pool's size after the steps on the GPU (the pool keeps what it
once held, so this is the high-water mark) and, on numpy, tracemalloc's peak of the host
allocations of one step (a separate pass: tracemalloc would distort the timings).

The jets benchmarks warm up for 15 steps or more: a kernel first used when the first inflow
layer is injected (about every 10 steps at the paper's resolution) is compiled then, once,
which inside a short timing window would read as a slow step.
"""

from __future__ import annotations

import argparse
import datetime as dt
import signal
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
from common import append_csv, parse_case

import mpscupy
from mpscupy import Simulation, make_case
from mpscupy.backends import BackendUnavailable, get_backend

#: the columns of results/step_time.csv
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
    "solver_outer",
    "version",
    "params",
]
#: further columns of results/backends.csv
EXTRA = ["particle_steps_per_s", "peak_memory_bytes", "steps"]

GRIDS = {
    # small enough for 2 CPU cores in a few minutes
    "cpu": [
        "dam-break:dim=2,l0=0.0073",
        "dam-break:dim=2,l0=0.00365",
        "dam-break:dim=2,l0=0.001825",
        "dam-break:dim=3,l0=0.0073,width=0.0365",
        "impinging-jets:preset=demo",
        "impinging-jets:preset=demo,jet_length=0.01",
    ],
    # a GPU: 2D/3D dam breaks and the jets at demo and paper resolution up to ~550k
    "gpu": [
        "dam-break:dim=2,l0=0.001825",
        "dam-break:dim=2,l0=0.0009125",
        "dam-break:dim=3,l0=0.00365,width=0.0365",
        "dam-break:dim=3,l0=0.001825,width=0.0365",
        "impinging-jets:preset=demo,jet_length=0.01",
        "impinging-jets:preset=paper,jet_length=0.005",
        "impinging-jets:preset=paper,jet_length=0.015",
        "impinging-jets:preset=paper,jet_length=0.045",
    ],
    # the jets at the paper's resolution (d/l0 = 20): long nozzle columns, so that the first
    # step already holds 547,552 (45 mm) or 182,448 (15 mm) particles; the jets' default scheme
    # (capillary) beside the paper's
    "jets": [
        "impinging-jets:preset=paper,jet_length=0.045",
        "impinging-jets:preset=paper,jet_length=0.045,scheme=paper",
        "impinging-jets:preset=paper,jet_length=0.015",
        "impinging-jets:preset=paper,jet_length=0.015,scheme=paper",
    ],
}


def count(case: str) -> int:
    """Particles of the case's initial state."""
    name, params = parse_case(case)
    return Simulation(make_case(name, params)).state.n


def bench(
    case_text: str, backend: str, solver: str, steps: int, warmup: int, sync_stages: bool = False
) -> dict:
    """One timed row: seconds per step and its split into stages, mean solver iterations."""
    name, params = parse_case(case_text)
    bk = get_backend(backend)
    if hasattr(bk, "sync_timing"):
        # stages timed by device events (default) or by a synchronisation around each
        bk.sync_timing = sync_stages
    sim = Simulation(make_case(name, params), backend=bk, solver=solver, timing=True)
    for _ in range(warmup):
        sim.step()
    acc: dict[str, float] = {}
    its, outer = [], []
    bk.synchronize()
    t0 = time.perf_counter()
    for _ in range(steps):
        rep = sim.step()
        its.append(rep.solver_iterations)
        # the refinement steps of a two-level solver (pcg-mixed; 0 for the others)
        last = sim.method.solve.last_result
        outer.append(last.outer_iterations if last is not None else 0)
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
        solver_outer=float(np.mean(outer)),
        version=mpscupy.__version__,
        params=";".join(f"{k}={v}" for k, v in params.items()),
        # every timed stage (ms per step) and what no timer covers: where "other" goes
        detail=" ".join(f"{k}={v / steps * 1e3:.2f}" for k, v in sorted(acc.items()))
        + f" untimed={(per - sum(acc.values()) / steps) * 1e3:.2f}",
    )


def host_peak(case: str, backend: str, solver: str) -> float:
    """Peak host bytes allocated during one step after a warm-up step (tracemalloc)."""
    name, params = parse_case(case)
    sim = Simulation(make_case(name, params), backend=backend, solver=solver, timing=False)
    sim.step()
    tracemalloc.start()
    try:
        sim.step()
        return float(tracemalloc.get_traced_memory()[1])
    finally:
        tracemalloc.stop()


def outer_note(row: dict) -> str:
    """' in K outer steps' for a two-level solver's row, else ''."""
    return f" in {row['solver_outer']:.1f} outer steps" if row["solver_outer"] else ""


def run_one(case: str, backend: str, solver: str, steps: int, warmup: int, sync_stages: bool) -> dict:
    """One timed row, with the throughput and the peak memory of the run."""
    bk = get_backend(backend)
    if bk.is_gpu:
        bk.xp.get_default_memory_pool().free_all_blocks()
    row = bench(case, backend, solver, steps, warmup, sync_stages)
    if bk.is_gpu:
        peak = bk.memory_info().get("total_bytes", 0.0)
    else:
        peak = host_peak(case, backend, solver)
    row["particle_steps_per_s"] = row["n_particles"] / row["seconds_per_step"]
    row["peak_memory_bytes"] = peak
    row["steps"] = steps
    return row


def plot(rows: list[dict], path: Path) -> None:
    """ms per step against N, one line per scene family x device x backend x solver."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib absent: no plot")
        return

    def family(r: dict) -> str:
        # one line per scene family (dam break 2D / 3D, jets), never across families
        dim = next((kv.split("=")[1] for kv in r["params"].split(";") if kv.startswith("dim=")), "")
        return f"{r['scene']}{' ' + dim + 'D' if dim else ''}"

    fig, ax = plt.subplots(figsize=(7.5, 5))
    keys = sorted({(family(r), r["device"], r["backend"], r["solver"]) for r in rows})
    markers = dict(zip(sorted({k[0] for k in keys}), "osD^v<>"))
    for fam, dev, bk, sol in keys:
        pts = sorted(
            (r["n_particles"], r["seconds_per_step"] * 1e3)
            for r in rows
            if (family(r), r["device"], r["backend"], r["solver"]) == (fam, dev, bk, sol)
        )
        ax.loglog(*zip(*pts), marker=markers[fam], label=f"{fam}: {bk} {sol} ({dev[:20]})")
    ax.set_xlabel("particles")
    ax.set_ylabel("ms per step")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


def markdown_table(rows: list[dict]) -> str:
    """The measured rows as a Markdown table (ms per step by stage)."""
    lines = [
        "| scene | params | device | backend | solver | N | ms/step | neighbours | density+assembly | solve "
        "| rest | CG it | particle-steps/s | peak MiB |",
        "|---|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['scene']} | {r['params']} | {r['device']} | {r['backend']} | {r['solver']} | "
            f"{r['n_particles']} | {r['seconds_per_step'] * 1e3:.2f} | {r['neighbors_s'] * 1e3:.2f} | "
            f"{r['assembly_s'] * 1e3:.2f} | {r['solve_s'] * 1e3:.2f} | {r['other_s'] * 1e3:.2f} | "
            f"{r['solver_iterations']:.0f} | {r['particle_steps_per_s']:.3g} | "
            f"{r['peak_memory_bytes'] / 2**20:.0f} |"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--grid", choices=sorted(GRIDS), default=None, help="a predefined list of cases")
    ap.add_argument("--case", action="append", default=[], help="SCENE:KEY=VALUE,... (repeatable)")
    ap.add_argument("--backends", default=None, help="default: numpy; cupy,numpy for --grid gpu/jets")
    ap.add_argument("--solvers", default="pcg-jacobi,cg,amg,direct")
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--numpy-steps", type=int, default=2, help="timed steps on numpy (after 1)")
    ap.add_argument("--numpy-max", type=int, default=60000, help="largest N numpy runs (all solvers)")
    ap.add_argument("--direct-max", type=int, default=20000)
    ap.add_argument("--amg-max", type=int, default=200000, help="largest N amg runs (host setup every step)")
    ap.add_argument("--results", default="benchmarks/results", help="folder of the CSV files and the plot")
    ap.add_argument("--label", default="", help="appended to the version column (which code ran)")
    ap.add_argument("--sync-stages", action="store_true", help="synchronise around each stage (cupy)")
    ap.add_argument("--no-plot", action="store_true")
    args = ap.parse_args()
    cases = list(args.case) + (GRIDS[args.grid] if args.grid else [])
    if not cases:
        ap.error("give --grid or --case")
    default_backends = "cupy,numpy" if args.grid in ("gpu", "jets") else "numpy"
    backends = []
    for name in (args.backends or default_backends).split(","):
        try:
            get_backend(name)
        except BackendUnavailable as exc:
            print(f"skip backend {name}: {exc}", flush=True)
            continue
        backends.append(name)
    if not backends:
        print("no requested backend is available here: nothing measured")
        return
    out = Path(args.results)
    # stopped by `timeout` (SIGTERM), it still prints the table and draws the plot
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))
    rows: list[dict] = []
    try:
        for case in cases:
            n = count(case)
            for backend in backends:
                if backend == "numpy" and n > args.numpy_max:
                    continue
                steps, warmup = (args.numpy_steps, 1) if backend == "numpy" else (args.steps, args.warmup)
                for solver in args.solvers.split(","):
                    if solver == "direct" and n > args.direct_max:
                        continue
                    if solver == "amg" and n > args.amg_max:
                        continue
                    try:
                        row = run_one(case, backend, solver, steps, warmup, args.sync_stages)
                    except Exception as exc:  # one failing combination must not lose the others
                        print(f"{case} {backend} {solver}: failed: {type(exc).__name__}: {exc}", flush=True)
                        continue
                    tag = ", ".join(t for t in (args.label, "sync-stages" if args.sync_stages else "") if t)
                    if tag:
                        row["version"] = f"{row['version']} ({tag})"
                    rows.append(row)
                    append_csv(out / "step_time.csv", [{k: row[k] for k in FIELDS}], FIELDS)
                    append_csv(out / "backends.csv", [row], FIELDS + EXTRA)
                    ms = row["seconds_per_step"] * 1e3
                    print(
                        f"{case:45s} {backend:5s} {solver:10s} N={row['n_particles']:>7d} {ms:9.2f} ms "
                        f"({row['particle_steps_per_s']:.3g} particle-steps/s, "
                        f"{row['peak_memory_bytes'] / 2**20:.0f} MiB, {row['solver_iterations']:.0f} it"
                        f"{outer_note(row)})\n"
                        f"    stages [ms]: {row['detail']}",
                        flush=True,
                    )
    finally:
        if rows:
            print(
                f"\nmpscupy {mpscupy.__version__}, numpy {np.__version__}; {args.steps} steps after "
                f"{args.warmup} (numpy: {args.numpy_steps} after 1)\n"
            )
            print(markdown_table(rows))
            if not args.no_plot:
                plot(rows, out / "backends.png")


if __name__ == "__main__":
    main()
