"""The stress CSF's tension on the droplet scene's lattice drop, against the band's range re_st.

    python benchmarks/csf_lattice_tension.py [--dim 2] [--resolution 10,20,40] [--re-st 2.5,2.8,3.1,3.4]

For each R/l0 and re_st: the drop's tension gamma and the interior pressure p_mech that mechanical
balance of its surface stress asks for (``mpscupy.validation.csf_stress_balance``, the virial of
the stage's own pairs), per sigma and per the Laplace value (d - 1) sigma/R_e, on the initial
lattice drop (no step is run). The normalisation B (``tension_normalisation``) makes the tension
exactly sigma on a flat surface along a lattice axis; a disk or ball presents its lattice at every
orientation, so gamma/sigma here is what B gives averaged over the orientations, and its departure
from 1 a discretisation error of the band that does not shrink with R/l0.
Results: docs/results/validation_schemes.md, "The band's range".
"""

from __future__ import annotations

import argparse

import numpy as np

from mpscupy.scenes import make_case
from mpscupy.validation import csf_stress_balance
from mpscupy.validation.droplet import equimolar_radius


def floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",") if v]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=2, choices=(2, 3))
    ap.add_argument("--resolution", type=floats, default=[10.0, 20.0, 40.0], help="R / l0, comma-separated")
    ap.add_argument("--re-st", type=floats, default=[2.5, 2.8, 3.1, 3.4], help="in l0, comma-separated")
    args = ap.parse_args()
    R = 1e-3
    print(f"{'R/l0':>5} {'re_st':>6} {'N':>7} {'gamma/sigma':>12} {'p_mech/Laplace':>15}")
    for res in args.resolution:
        for re_st in args.re_st:
            case = make_case("droplet", dim=args.dim, R=R, l0=R / res, re_st=re_st, scheme="capillary")
            p = case.params
            x = case.build().position
            gamma, p_mech = csf_stress_balance(x, p)
            laplace = (args.dim - 1) * p["sigma"] / equimolar_radius(len(x), p["l0"], args.dim)
            ratios = f"{gamma / p['sigma']:12.3f} {p_mech / laplace:15.3f}"
            print(f"{res:5g} {re_st:6g} {len(x):7d} {ratios}", flush=True)


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
