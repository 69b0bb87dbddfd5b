"""The stress CSF's tension on the droplet scene's lattice drop, against the band's range re_st.

    python benchmarks/csf_lattice_tension.py [--dim 2] [--resolution 10,20,40] [--re-st 2.5,2.8,3.1,3.4]

For each R/l0 and re_st: the drop's tension gamma and the interior pressure p_mech that mechanical
balance of its surface stress asks for (``mpscupy.validation.csf_stress_balance``, the virial of
the stage's own pairs), per sigma and per the Laplace value (d - 1) sigma/R_e, on the initial
lattice drop (no step is run). The normalisation B (``tension_normalisation``) makes the tension
exactly sigma on a flat surface along a lattice axis; a disk or ball presents its lattice at every
orientation, so gamma/sigma here is what B gives averaged over the orientations, and its departure
from 1 a discretisation error of the band that does not shrink with R/l0.
With ``--by-orientation`` (2D) the tension is also given by the surface's orientation against the
lattice, in the sectors of ``SECTORS``: the integral of S_tt - S_rr through the band there.
Results: docs/results/validation_schemes.md, "The band's range".
"""

from __future__ import annotations

import argparse

import numpy as np

from mpscupy.scenes import make_case
from mpscupy.validation import csf_stress_balance
from mpscupy.validation.droplet import csf_anisotropy, equimolar_radius

#: surface orientations (degrees from a lattice axis, folded into 0-45) of ``--by-orientation``
SECTORS = ((0.0, 5.0), (5.0, 15.0), (15.0, 25.0), (25.0, 35.0), (35.0, 45.0))


def floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",") if v]


def tension_by_orientation(x: np.ndarray, p: dict) -> list[float]:
    """Per sigma, the 2D lattice drop's tension in each sector of ``SECTORS``: the sum over its
    particles of (S_tt - S_rr) l0^2 / r (so int ... dr through the band) per radian of the sector,
    the eight mirror images of 0-45 degrees folded onto it."""
    rv = x - x.mean(axis=0)
    r = np.linalg.norm(rv, axis=1)
    phi = np.degrees(np.arctan2(np.abs(rv[:, 1]), np.abs(rv[:, 0])))
    phi = np.minimum(phi, 90.0 - phi)
    per = csf_anisotropy(x, p) * p["l0"] ** 2 / np.maximum(r, 1e-30)
    out = []
    for a, b in SECTORS:
        sel = (phi >= a) & ((phi < b) if b < 45.0 else (phi <= b))
        out.append(float(per[sel].sum()) / (8.0 * np.radians(b - a)) / p["sigma"])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=2, choices=(2, 3))
    ap.add_argument("--resolution", type=floats, default=[10.0, 20.0, 40.0], help="R / l0, comma-separated")
    ap.add_argument("--re-st", type=floats, default=[2.5, 2.8, 3.1, 3.4], help="in l0, comma-separated")
    ap.add_argument("--by-orientation", action="store_true", help="2D: the tension by surface orientation")
    args = ap.parse_args()
    if args.by_orientation and args.dim != 2:
        ap.error("--by-orientation is for --dim 2")
    R = 1e-3
    head = f"{'R/l0':>5} {'re_st':>6} {'N':>7} {'gamma/sigma':>12} {'p_mech/Laplace':>15}"
    if args.by_orientation:
        head += "  gamma/sigma at " + ", ".join(f"{a:g}-{b:g}" for a, b in SECTORS) + " deg"
    print(head)
    for res in args.resolution:
        for re_st in args.re_st:
            # the surface stress with its own normalisation (the scheme's corrections of the
            # band's tension off), as the lattice constants B and delta are defined
            case = make_case(
                "droplet", dim=args.dim, R=R, l0=R / res, re_st=re_st, scheme="capillary",
                csf_depth_correction=False, csf_pressure_tension=False,
            )  # fmt: skip
            p = case.params
            x = case.build().position
            gamma, p_mech = csf_stress_balance(x, p)
            laplace = (args.dim - 1) * p["sigma"] / equimolar_radius(len(x), p["l0"], args.dim)
            ratios = f"{gamma / p['sigma']:12.3f} {p_mech / laplace:15.3f}"
            if args.by_orientation:
                ratios += "  " + " ".join(f"{v:.3f}" for v in tension_by_orientation(x, p))
            print(f"{res:5g} {re_st:6g} {len(x):7d} {ratios}", flush=True)


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
