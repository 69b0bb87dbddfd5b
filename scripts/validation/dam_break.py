"""Dam-break validation: surge front and residual height against the references.

    python scripts/validation/dam_break.py [--backend numpy] [--dim 2] [--resolution 40]

The front x/a against t sqrt(2g/a) is compared with the experiment (Martin & Moyce 1952), the
independent inviscid code (PySPH EDAC) and Koshizuka & Oka (1996, MPS); the water height at the
left wall eta/(2a) against t sqrt(g/a) with Martin & Moyce (1952)
(:func:`mpscupy.validation.dam_break.measure`). Writes JSON and PNG.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from mpscupy.validation.dam_break import measure, reference


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--backend", default="numpy")
    ap.add_argument("--solver", default="pcg-jacobi")
    ap.add_argument("--dim", type=int, default=2)
    ap.add_argument("--resolution", type=int, default=40, help="a / l0")
    ap.add_argument("--every", type=int, default=5, help="probe every N steps")
    ap.add_argument("--set", action="append", default=[], help="extra KEY=VALUE parameters")
    ap.add_argument("--out", default="scripts/validation/results")
    ap.add_argument("--jitter", type=float, default=0.0, help="move the fluid's start by N(0, X l0)")
    ap.add_argument("--seed", type=int, default=0, help="the jitter's generator seed")
    args = ap.parse_args()
    extra = dict(s.split("=", 1) for s in args.set)
    full = measure(
        args.resolution, args.dim, args.backend, args.solver, args.every, extra, args.jitter, args.seed
    )
    summary = {k: v for k, v in full.items() if not k.startswith("series_")}
    T, Z = np.array(full["series_T"]), np.array(full["series_Z"])
    tau, Hh = np.array(full["series_tau"]), np.array(full["series_H"])
    ko = reference("dam_break_koshizuka_oka_1996.csv")
    mm = reference("dam_break_height_martin_moyce_1952.csv")
    fe = reference("dam_break_front_martin_moyce_1952.csv")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tag = f"dam_break_{args.dim}d_a{args.resolution}_{summary['backend']}_{summary['scheme']}" + "".join(
        f"_{k}-{v}" for k, v in extra.items() if k != "scheme"
    )
    if args.jitter > 0:
        tag += f"_jitter-{args.jitter:g}_seed-{args.seed}"
    (out / f"{tag}.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps({k: v for k, v in summary.items() if not isinstance(v, list)}, indent=1))
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axs = plt.subplots(1, 2, figsize=(8, 3.4))
        axs[0].plot(T, Z, "-", label=f"mpscupy a/l0={args.resolution}")
        axs[0].plot(ko[:, 0], ko[:, 1], "ks", ms=4, label="Koshizuka & Oka 1996")
        axs[0].plot(fe[:, 0], fe[:, 1], "ko", mfc="none", ms=4, label="Martin & Moyce 1952")
        axs[0].set_xlabel(r"$t\sqrt{2g/a}$")
        axs[0].set_ylabel("front x/a")
        axs[0].set_xlim(0, 3.5)
        axs[0].legend()
        axs[1].plot(tau, Hh, "-", label="mpscupy")
        axs[1].plot(mm[:, 0], mm[:, 1], "ko", ms=4, label="Martin & Moyce 1952")
        axs[1].set_xlabel(r"$t\sqrt{g/a}$")
        axs[1].set_ylabel(r"height $\eta/2a$")
        axs[1].set_xlim(0, tau[-1])
        axs[1].legend()
        fig.tight_layout()
        fig.savefig(out / f"{tag}.png", dpi=120)
    except ImportError:
        pass


if __name__ == "__main__":
    main()
