"""The stress-CSF drop's own surface tension, from the virial stress of its pairs (issue 4).

    mpscupy run droplet --set dim=3 --set surface_tension_model=csf --set csf_form=stress \\
        --t-end 4.1e-3 --snapshot-every 2.05e-3 --out runs/drop3d
    python benchmarks/csf_drop_stress.py runs/drop3d [--lattice]

For each of the last two snapshots: the per-particle virial stress of the surface-stress pairs,
S_i = 1/2 sum_j F_ij (x_j - x_i), F_ij the pair forces of ``csf_band_tensions.pair_forces``
(sigma = rho = 1), averaged in 1 l0 shells about the centre of mass into a field. Its tangential
less radial part gives the drop's effective tension gamma = int (S_tt - S_rr) dr (per sigma) and
the interior pressure that mechanical balance asks for, p_in = (d - 1) int (S_tt - S_rr) / r dr
(per the Laplace value (d - 1) sigma/R), beside the PPE pressure per shell from the snapshot.
``--lattice``: the same for the scene's initial lattice drop. Results: benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import csf_band_tensions as cbt  # noqa: E402

from mpscupy.io import list_snapshots, read_run_info, read_snapshot  # noqa: E402
from mpscupy.scenes import make_case  # noqa: E402


def shells(x: np.ndarray, dim: int, R: float, l0: float, p_ppe: np.ndarray | None, sigma: float) -> dict:
    cbt.L0 = l0
    i, j, F = cbt.pair_forces(x, dim)
    S = np.zeros((len(x), dim, dim))
    np.add.at(S, i, 0.5 * F[:, :, None] * (x[j] - x[i])[:, None, :])
    rv = x - x.mean(axis=0)
    rad = np.linalg.norm(rv, axis=1)
    nr = rv / np.maximum(rad, 1e-30)[:, None]
    srr = np.einsum("ni,nij,nj->n", nr, S, nr)
    stt = (np.trace(S, axis1=1, axis2=2) - srr) / (dim - 1)
    edges = np.arange(0, R / l0 + 4) * l0
    k = np.clip(np.searchsorted(edges, rad, side="right") - 1, 0, len(edges) - 2)
    ring = edges[1:] ** dim - edges[:-1] ** dim
    shell_vol = np.pi * ring if dim == 2 else 4 / 3 * np.pi * ring
    aniso = np.bincount(k, stt - srr, minlength=len(edges) - 1) * l0**dim / shell_vol  # a field
    rc = 0.5 * (edges[1:] + edges[:-1])
    out = {
        "gamma_eff_per_sigma": float((aniso * l0).sum()),
        "p_in_mechanical_per_laplace": float((dim - 1) * (aniso / rc * l0).sum() / ((dim - 1) / R)),
    }
    if p_ppe is not None:
        cnt = np.maximum(np.bincount(k, minlength=len(edges) - 1), 1)
        pp = np.bincount(k, p_ppe, minlength=len(edges) - 1) / cnt / (sigma * (dim - 1) / R)
        out["ppe_per_laplace_by_shell"] = [round(float(v), 3) for v in pp[: int(R / l0) + 1]]
        inner = rad < R - 3 * l0
        out["ppe_inner_per_laplace"] = float(p_ppe[inner].mean() / (sigma * (dim - 1) / R))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("--lattice", action="store_true", help="also the scene's initial lattice drop")
    args = ap.parse_args()
    info = read_run_info(args.run)
    p = info["parameters"]
    dim, R, l0, sigma = int(p["dim"]), float(p["R"]), float(p["l0"]), float(p["sigma"])
    res = {}
    if args.lattice:
        keys = ("dim", "R", "l0", "surface_tension_model", "csf_form")
        case = make_case("droplet", **{k: p[k] for k in keys})
        res["lattice"] = shells(case.build().position, dim, R, l0, None, sigma)
    for name, t, step in list_snapshots(args.run)[-2:]:
        h = read_snapshot(args.run, name)
        fl = h["kind"] == 0
        res[f"t = {t:.4g} s (step {step})"] = shells(h["position"][fl], dim, R, l0, h["pressure"][fl], sigma)
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
