"""Droplet validation: square-to-circle relaxation, Laplace pressure, n = 2 period.

    python scripts/validation/droplet.py [--backend numpy] [--dim 2] [--resolution 10] [--set KEY=VALUE]

Three runs, each to three theoretical n = 2 periods (square, circle, ellipse; what each measures:
:mod:`mpscupy.validation.droplet`). Writes a JSON summary.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from mpscupy.validation.droplet import RUNS, DropConfig, backend_for, csf_stress_balance, measure

# what benchmarks read from this script before the package held it
__all__ = ["backend_for", "csf_stress_balance", "main"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--backend", default="numpy", help="numpy, cupy, or numpy-fused (see backend_for)")
    ap.add_argument("--solver", default="pcg-jacobi")
    ap.add_argument("--dim", type=int, default=2)
    ap.add_argument("--resolution", type=float, default=10, help="R / l0")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", default="scripts/validation/results")
    ap.add_argument("--periods", type=float, default=3.0, help="run length in n = 2 periods")
    ap.add_argument(
        "--sample-from", type=float, default=None, help="samples' start, in periods (default: half the run)"
    )
    ap.add_argument("--jitter", type=float, default=0.0, help="move the fluid's start by N(0, X l0)")
    ap.add_argument("--seed", type=int, default=0, help="the jitter's generator seed")
    ap.add_argument("--only", default=",".join(RUNS), help="comma-separated runs to do")
    args = ap.parse_args()
    extra = dict(s.split("=", 1) for s in args.set)
    only = tuple(args.only.split(","))
    cfg = DropConfig(args.dim, args.resolution, args.periods, args.backend, args.solver)
    cfg = replace(cfg, sample_from=args.sample_from, jitter=args.jitter, seed=args.seed)
    res = measure(cfg, extra, only)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = "" if len(only) == len(RUNS) else "_" + "-".join(only)
    if args.sample_from is not None:
        runs += f"_{args.periods:g}T_from-{args.sample_from:g}T"
    if args.jitter > 0:
        runs += f"_jitter-{args.jitter:g}_seed-{args.seed}"
    tag = f"droplet_{args.dim}d_R{args.resolution:g}_{args.backend}_{res['scheme']}{runs}" + "".join(
        f"_{k}-{v}" for k, v in extra.items() if k != "scheme"
    )
    (out / f"{tag}.json").write_text(json.dumps(res, indent=1))
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
