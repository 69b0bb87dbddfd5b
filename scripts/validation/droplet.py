"""Droplet validation (issue 4): square-to-circle relaxation, Laplace pressure, n = 2 period.

    python scripts/validation/droplet.py [--backend numpy] [--dim 2] [--resolution 10] [--set KEY=VALUE]

Three runs, each to three theoretical n = 2 periods:
  square  : largest/smallest radius of free-surface particles after the transient, ejected
            particles (farther than 2 l0 from every other), centre-of-mass drift;
  circle  : mean pressure of particles more than 3 l0 inside the surface over the second half,
            against sigma/R (2D) or 2 sigma/R (3D); also that pressure plus the virial of the
            surface-tension pair forces (the mechanical pressure of a pair-potential fluid);
  ellipse : period of the extent along x (aspect 1.2) from its successive maxima.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from mpscupy import Simulation, make_case  # noqa: E402
from mpscupy.neighbors import find_pairs  # noqa: E402
from mpscupy.operators import lattice_constants, weight  # noqa: E402
from mpscupy.physics.surface_tension import coefficient, potential_derivative  # noqa: E402
from mpscupy.scenes.droplet import n2_period  # noqa: E402


def run(shape: str, args, extra) -> tuple[Simulation, list, float]:
    R = 1e-3
    case = make_case("droplet", dim=args.dim, R=R, l0=R / args.resolution, shape=shape, **extra)
    p = case.params
    T = n2_period(p["dim"], p["sigma"], p["rho"], R)
    sim = Simulation(case, backend=args.backend, solver=args.solver, timing=False)
    samples = []

    def cb(s):
        if s.step_count % 5 == 0 and s.time > 1.5 * T:
            samples.append(s.state.to_host())

    t0 = time.perf_counter()
    sim.run(t_end=3 * T, progress=False, callback=cb)
    return sim, samples, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--backend", default="numpy")
    ap.add_argument("--solver", default="pcg-jacobi")
    ap.add_argument("--dim", type=int, default=2)
    ap.add_argument("--resolution", type=int, default=10, help="R / l0")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", default="scripts/validation/results")
    args = ap.parse_args()
    extra = dict(s.split("=", 1) for s in args.set)
    res: dict = dict(dim=args.dim, resolution=args.resolution, params=extra)

    sim, samples, wall = run("square", args, extra)
    p = sim.params
    l0, R, d = p["l0"], p["R"], p["dim"]
    n0, _ = lattice_constants(d, p["re_n"] * l0, l0)
    ratios, drift, ejected = [], [], 0
    com0 = 0.0
    for h in samples:
        x = h["position"]
        pr = find_pairs(x, p["re_n"] * l0)
        nd = np.bincount(pr.i, weight(pr.r, p["re_n"] * l0, l0), minlength=len(x))
        c = x.mean(axis=0)
        rr = np.linalg.norm(x - c, axis=1)[nd < p["beta"] * n0]
        ratios.append(rr.max() / rr.min())
        drift.append(np.linalg.norm(c - com0) / l0)
        near = find_pairs(x, 2 * l0)
        ejected = max(ejected, int((np.bincount(near.i, minlength=len(x)) == 0).sum()))
    res["square"] = dict(
        radius_ratio_mean=float(np.mean(ratios)),
        radius_ratio_max=float(np.max(ratios)),
        ejected=ejected,
        com_drift_l0_max=float(np.max(drift)),
        wall_seconds=wall,
        n=sim.state.n,
        steps=sim.step_count,
        backend=sim.backend.name,
        device=sim.backend.device_name,
    )

    sim, samples, wall = run("circle", args, extra)
    re_st = p["re_st"] * l0
    C = coefficient(d, p["sigma"], l0, re_st)
    ppe, total = [], []
    for h in samples:
        x = h["position"]
        c = x.mean(axis=0)
        inner = np.linalg.norm(x - c, axis=1) < R - 3 * l0
        pr = find_pairs(x, re_st)
        vir = (
            C
            / (2 * d * l0**d)
            * np.bincount(pr.i, potential_derivative(pr.r, l0, re_st) * pr.r, minlength=len(x))
        )
        ppe.append(h["pressure"][inner].mean())
        total.append((h["pressure"] + vir)[inner].mean())
    laplace = p["sigma"] / R * (1 if d == 2 else 2)
    res["laplace"] = dict(
        theory=laplace,
        ppe_pressure=float(np.mean(ppe)),
        ppe_ratio=float(np.mean(ppe) / laplace),
        ppe_plus_virial=float(np.mean(total)),
        total_ratio=float(np.mean(total) / laplace),
        wall_seconds=wall,
        n=sim.state.n,
    )

    sim, _, wall = run("ellipse", args, extra)
    T = n2_period(d, p["sigma"], p["rho"], R)
    t = np.array([r["time"] for r in sim.history])
    ex = np.array([r["extent_x"] for r in sim.history])
    k = max(1, len(ex) // 60)
    es = np.convolve(ex, np.ones(k) / k, mode="same")
    peaks = [i for i in range(k, len(es) - k) if es[i] == es[i - k : i + k + 1].max()]
    per = float(np.mean(np.diff(t[peaks]))) if len(peaks) >= 3 else float("nan")
    res["oscillation"] = dict(
        theory_period=T,
        measured_period=per,
        ratio=per / T,
        peaks_at_T=(t[peaks] / T).tolist(),
        wall_seconds=wall,
        n=sim.state.n,
        steps=sim.step_count,
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tag = f"droplet_{d}d_R{args.resolution}_{sim.backend.name}"
    (out / f"{tag}.json").write_text(json.dumps(res, indent=1))
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
