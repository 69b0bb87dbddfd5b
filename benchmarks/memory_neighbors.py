"""Peak host memory of the chunked xp neighbour search at 2,000,000 particles, 3D, radius 3.1 l0.

    /usr/bin/time -v python benchmarks/memory_neighbors.py [--n 2e6] [--radius 3.1] [--method xp]

Prints the pair count, the time and the peak resident memory (ru_maxrss), which must stay well
inside a 24 GiB machine: candidates are expanded in chunks of DEFAULT_MAX_CANDIDATES.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mpscupy.neighbors import find_pairs  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=float, default=2e6)
    ap.add_argument("--radius", type=float, default=3.1)
    ap.add_argument("--method", default="xp")
    args = ap.parse_args()
    k = int(round(args.n ** (1 / 3)))
    g = np.stack(np.meshgrid(*[np.arange(k, dtype=np.float64)] * 3, indexing="ij"), -1).reshape(-1, 3)
    g += np.random.default_rng(0).uniform(-0.1, 0.1, g.shape)
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    t0 = time.perf_counter()
    p = find_pairs(g, args.radius, "numpy", method=args.method)
    dt = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    out_gib = (p.i.nbytes + p.j.nbytes + p.r.nbytes + p.indptr.nbytes) / 2**30
    print(
        f"n={len(g)} radius={args.radius} method={args.method} pairs={len(p)} seconds={dt:.1f} "
        f"peak_rss_GiB={peak:.2f} (before search {base:.2f}; the pair arrays alone {out_gib:.2f})"
    )


if __name__ == "__main__":
    main()
