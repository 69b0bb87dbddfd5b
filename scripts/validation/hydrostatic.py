"""Hydrostatic validation (issue 3): time-averaged pressure against rho g (H - y).

    python scripts/validation/hydrostatic.py [--backend numpy] [--dim 2] [--layers 40] [--t-end 2.0]

Averages the pressure of every fluid particle over t in [t_end/2, t_end] per layer and
compares with rho g (H - y) below the top three layers. Writes a JSON summary and a PNG.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from mpscupy import Simulation, make_case  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--backend", default="numpy")
    ap.add_argument("--solver", default="pcg-jacobi")
    ap.add_argument("--dim", type=int, default=2)
    ap.add_argument("--layers", type=int, default=40)
    ap.add_argument("--l0", type=float, default=0.01)
    ap.add_argument("--t-end", type=float, default=2.0)
    ap.add_argument("--out", default="scripts/validation/results")
    args = ap.parse_args()
    l0 = args.l0
    H = args.layers * l0
    width = (20 if args.dim == 2 else 10) * l0
    case = make_case("hydrostatic", dim=args.dim, l0=l0, H=H, width=width)
    sim = Simulation(case, backend=args.backend, solver=args.solver, timing=False)
    bk = sim.backend
    st = sim.state
    y0 = bk.to_host(st.position[st.fluid][:, -1]).copy()
    layer = np.rint(y0 / l0).astype(int)  # 1 .. layers, fixed per particle id order
    ids0 = bk.to_host(st.id[st.fluid]).copy()
    acc_p = np.zeros(args.layers + 1)
    acc_y = np.zeros(args.layers + 1)
    cnt = 0

    def collect(s: Simulation) -> None:
        nonlocal cnt
        if s.time < args.t_end / 2:
            return
        ids = bk.to_host(s.state.id[s.state.fluid])
        if not np.array_equal(ids, ids0):
            raise RuntimeError("fluid particles were reordered")
        p = bk.to_host(s.state.pressure[s.state.fluid])
        y = bk.to_host(s.state.position[s.state.fluid][:, -1])
        acc_p[:] += np.bincount(layer, p, minlength=args.layers + 1)
        acc_y[:] += np.bincount(layer, y, minlength=args.layers + 1)
        cnt += 1

    sim.run(t_end=args.t_end, progress=False, callback=collect)
    per_layer = np.bincount(layer, minlength=args.layers + 1)
    ks = np.arange(1, args.layers + 1)
    p_mean = acc_p[ks] / (per_layer[ks] * cnt)
    y_mean = acc_y[ks] / (per_layer[ks] * cnt)
    rho, g = case.params["rho"], case.params["g"]
    exact = rho * g * (H - y_mean)
    below = ks <= args.layers - 3
    err = np.abs(p_mean[below] - exact[below]) / exact[below]
    fl = sim.state.to_host()
    f = fl["kind"] == 0
    inside = bool(
        np.all((fl["position"][f, 0] > 0) & (fl["position"][f, 0] < width) & (fl["position"][f, -1] > 0))
    )
    summary = dict(
        backend=bk.name,
        device=bk.device_name,
        dim=args.dim,
        layers=args.layers,
        l0=l0,
        t_end=args.t_end,
        samples=cnt,
        steps=sim.step_count,
        max_rel_error_below_top3=float(err.max()),
        mean_rel_error_below_top3=float(err.mean()),
        bottom_layer_ratio=float(p_mean[0] / exact[0]),
        all_particles_inside_tank=inside,
        layer_y=y_mean.tolist(),
        layer_p=p_mean.tolist(),
        layer_exact=exact.tolist(),
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tag = f"hydrostatic_{args.dim}d_{args.layers}_{bk.name}"
    (out / f"{tag}.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps({k: v for k, v in summary.items() if not k.startswith("layer_")}, indent=1))
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(4, 5))
        ax.plot(exact / 1e3, y_mean, "k-", label=r"$\rho g (H - y)$")
        ax.plot(p_mean / 1e3, y_mean, "o", ms=3, label=f"MPS ({bk.name}), time average")
        ax.set_xlabel("pressure [kPa]")
        ax.set_ylabel("y [m]")
        ax.legend()
        ax.set_title(f"hydrostatic {args.dim}D, {args.layers} layers")
        fig.tight_layout()
        fig.savefig(out / f"{tag}.png", dpi=120)
    except ImportError:
        pass


if __name__ == "__main__":
    main()
