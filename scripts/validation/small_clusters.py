"""What holds a fragment of a few particles together: lines of n particles at spacing l0 whose ends
move apart at +-v (a linear velocity profile, a stretching ligament), run for ``--t`` seconds
with each scheme, in 3D at the jets' spacing. The line's final extent against the ballistic one
(every particle coasting) says how much the surface force pulled it back.

    python scripts/validation/small_clusters.py            # l0 = 50 um, t = 0.2 ms

The capillary stress (``scheme=capillary``) acts through the colour gradient of a resolved
surface band; a fragment thinner than the band has none, so it coasts. Kondo's potential
(``scheme=paper``) is a pair force and holds it, up to a separation speed of about
sqrt(sigma / (rho l0)).
"""

from __future__ import annotations

import argparse

import numpy as np

from mpscupy.backends import get_backend
from mpscupy.scenes import make_case
from mpscupy.simulation import Simulation
from mpscupy.state import ParticleState


def stretched_line(n: int, l0: float, v: float) -> tuple[np.ndarray, np.ndarray]:
    """n particles on the x axis at spacing l0, centred, with u_x = v x / max|x|."""
    pos = np.zeros((n, 3))
    pos[:, 0] = (np.arange(n) - (n - 1) / 2.0) * l0
    vel = np.zeros_like(pos)
    vel[:, 0] = v * pos[:, 0] / np.abs(pos[:, 0]).max()
    return pos, vel


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--l0", type=float, default=5e-5)
    ap.add_argument("--t", type=float, default=2e-4, help="run length [s]")
    ap.add_argument("--sizes", default="3,5,9")
    ap.add_argument("--speeds", default="0.3,1.0", help="end speeds v [m/s]")
    ap.add_argument("--schemes", default="capillary,paper")
    ap.add_argument("--set", action="append", default=[], help="KEY=VALUE for every run")
    args = ap.parse_args()
    extra = dict(kv.split("=", 1) for kv in args.set)
    bk = get_backend("numpy")
    sets = "".join(f" {k}={v}" for k, v in extra.items())
    print(f"| scheme{sets} | n | v (m/s) | extent before (l0) | after | ballistic |")
    print("|---|---:|---:|---:|---:|---:|")
    for scheme in args.schemes.split(","):
        for n in (int(s) for s in args.sizes.split(",")):
            for v in (float(s) for s in args.speeds.split(",")):
                pos, vel = stretched_line(n, args.l0, v)
                # a drop scene only for its physics and water's properties; R sets no particle
                case = make_case("droplet", dim=3, R=4 * args.l0, l0=args.l0, scheme=scheme, **extra)
                sim = Simulation(case, backend=bk, state=ParticleState.from_host(bk, pos, vel))
                sim.run(t_end=args.t, progress=False)
                x = sim.state.to_host()["position"][:, 0]
                before = np.ptp(pos[:, 0]) / args.l0
                ballistic = before + 2.0 * v * args.t / args.l0
                print(
                    f"| {scheme} | {n} | {v:g} | {before:.1f} | {np.ptp(x) / args.l0:.1f} | {ballistic:.1f} |"
                )


if __name__ == "__main__":
    main()
