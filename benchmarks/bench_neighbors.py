"""Neighbour-search time versus N (3D jittered lattice, radius 2.1 l0 and 3.1 l0) per backend.

    python benchmarks/bench_neighbors.py [--backends numpy,cupy] [--sizes 1e4,1e5,6e5,2e6]
        [--numpy-max 3e5] [--out benchmarks/results/neighbors.csv] [--results-md benchmarks/RESULTS.md]

Prints a table and appends rows (date, device, versions) to a CSV and to RESULTS.md.
Each time is the median of several calls after a warm-up (device synchronised).
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import append_csv  # noqa: E402

import mpscupy  # noqa: E402
from mpscupy.backends import BackendUnavailable, get_backend  # noqa: E402
from mpscupy.neighbors import find_pairs  # noqa: E402


def lattice(n_target: int, seed: int = 0) -> np.ndarray:
    k = int(round(n_target ** (1 / 3)))
    g = np.stack(np.meshgrid(*[np.arange(k, dtype=np.float64)] * 3, indexing="ij"), -1).reshape(-1, 3)
    return g + np.random.default_rng(seed).uniform(-0.1, 0.1, g.shape)


def versions(bk) -> str:
    v = f"mpscupy {mpscupy.__version__}, numpy {np.__version__}, python {platform.python_version()}"
    if bk.name == "cupy":
        v += f", cupy {bk.xp.__version__}"
    return v


def time_call(bk, fn, repeats: int) -> float:
    fn()
    bk.synchronize()
    ts = []
    for _ in range(repeats):
        bk.synchronize()
        t0 = time.perf_counter()
        fn()
        bk.synchronize()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--backends", default="numpy,cupy")
    ap.add_argument("--sizes", default="1e4,1e5,6e5,2e6")
    ap.add_argument("--radii", default="2.1,3.1")
    ap.add_argument("--numpy-max", type=float, default=3e5)
    ap.add_argument("--methods", default="auto,xp")
    ap.add_argument("--out", default="benchmarks/results/neighbors.csv")
    ap.add_argument("--results-md", default="benchmarks/RESULTS.md")
    args = ap.parse_args()
    rows = []
    date = dt.date.today().isoformat()
    for name in args.backends.split(","):
        try:
            bk = get_backend(name)
        except BackendUnavailable as exc:
            print(f"skip {name}: {exc}")
            continue
        for n in [int(float(s)) for s in args.sizes.split(",")]:
            if bk.name == "numpy" and n > args.numpy_max:
                continue
            host = lattice(n)
            x = bk.asarray(host)
            for radius in [float(r) for r in args.radii.split(",")]:
                for method in args.methods.split(","):
                    if method == "xp" and bk.name == "numpy" and len(host) > 1e5:
                        continue  # the portable host path is the slow reference
                    reps = 5 if len(host) < 1e6 else 3
                    holder = {}

                    def call(x=x, radius=radius, method=method, holder=holder, bk=bk):
                        holder["p"] = find_pairs(x, radius, bk, method=method)

                    try:
                        t = time_call(bk, call, reps)
                    except Exception as exc:  # record, do not stop the sweep
                        msg = f"{type(exc).__name__}: {exc}"[:200]
                        print(f"{bk.name} n={len(host)} r={radius} {method}: failed: {msg}")
                        continue
                    pairs = len(holder.pop("p"))
                    row = dict(
                        date=date,
                        device=bk.device_name,
                        backend=bk.name,
                        method=method,
                        n=len(host),
                        radius=radius,
                        pairs=pairs,
                        seconds=t,
                        versions=versions(bk),
                    )
                    rows.append(row)
                    print(
                        f"{bk.name:6s} {method:5s} n={len(host):>9d} r={radius:.1f} pairs={pairs:>11d} "
                        f"{t * 1e3:10.2f} ms"
                    )
                    if bk.name == "cupy":
                        bk.xp.get_default_memory_pool().free_all_blocks()
    if not rows:
        return
    append_csv(args.out, rows, list(rows[0]))
    md = Path(args.results_md)
    with md.open("a") as fh:
        fh.write(f"\n### Neighbour search, {date}, {rows[-1]['device']} ({os.uname().nodename})\n\n")
        fh.write(f"{rows[-1]['versions']}. 3D jittered lattice (+-0.1 l0), median of 3-5 calls.\n\n")
        fh.write("| backend | method | N | radius (l0) | pairs | ms |\n|---|---|---:|---:|---:|---:|\n")
        for r in rows:
            fh.write(
                f"| {r['backend']} | {r['method']} | {r['n']} | {r['radius']} | {r['pairs']} | "
                f"{r['seconds'] * 1e3:.2f} |\n"
            )


if __name__ == "__main__":
    main()
