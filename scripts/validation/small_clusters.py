"""What holds a fragment of a few particles together: lines of n particles at spacing l0 whose ends
move apart at +-v (a linear velocity profile, a stretching ligament), run for ``--t`` seconds
with each scheme, in 3D at the jets' spacing. The line's final extent against the ballistic one
(every particle coasting) says how much the surface force pulled it back
(:mod:`mpscupy.validation.fragments`).

    python scripts/validation/small_clusters.py            # l0 = 50 um, t = 0.2 ms
    python scripts/validation/small_clusters.py --schemes capillary --set fragment_cohesion=0

The capillary stress alone (``scheme=capillary`` with ``fragment_cohesion=0``) acts through the
colour gradient of a resolved surface band; a fragment thinner than the band has none, so it
coasts. Kondo's potential (``scheme=paper``) is a pair force and holds it, up to a separation
speed of about sqrt(sigma / (rho l0)); the capillary scheme puts that pair force on the
fragments (``fragment_cohesion=0.2``).
"""

from __future__ import annotations

import argparse

from mpscupy.backends import get_backend
from mpscupy.validation.fragments import coasting_extent, ligament_extent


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
                after = ligament_extent(bk, n, v, args.t, args.l0, scheme=scheme, **extra)
                ballistic = coasting_extent(n, v, args.t, args.l0)
                print(f"| {scheme} | {n} | {v:g} | {n - 1:.1f} | {after:.1f} | {ballistic:.1f} |")


if __name__ == "__main__":
    main()
