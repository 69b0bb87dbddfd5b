"""The band tensions of ``csf_form=stress`` measured on flat slabs of several packings.

    python benchmarks/csf_band_tensions.py

tau_t: the pair forces across a cut normal to the surface (through the middle of the slab, per
unit length of surface, for each of the two free faces); tau_n: the pair forces across cuts
parallel to the top face, integrated through its band. Both per sigma with the stage's B, so on the
perfect lattice tau_t - tau_n = 1 (Kirkwood-Buff; ``mpscupy.physics.csf.band_tensions``). The
pair forces are the stage's own (``ContinuumSurfaceForce.stress_pairs``). Results:
docs/results/validation.md, "Droplet".
"""

from __future__ import annotations

import numpy as np

from mpscupy.backends import get_backend
from mpscupy.physics.base import StageContext
from mpscupy.physics.csf import ContinuumSurfaceForce, band_tensions
from mpscupy.scenes import make_case

L0 = 1e-4
BK = get_backend("numpy")


def pair_forces(x: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(i, j, F): the stress pairs' force on i from j per unit volume of i, sigma = rho = 1
    (``ContinuumSurfaceForce.stress_pairs``, the terms the stage sums)."""
    # the stress's own normalisation B, without the capillary scheme's corrections of the band
    p = make_case(
        "droplet", dim=dim, R=1e-3, l0=L0, surface_tension_model="csf", csf_form="stress",
        csf_depth_correction=False, csf_pressure_tension=False,
    ).params  # fmt: skip
    st = ContinuumSurfaceForce({**p, "sigma": 1.0, "rho": 1.0})
    ctx = StageContext.at_rest(BK, x, st.re, L0)
    pair, coef = st.stress_pairs(ctx)
    return ctx.i, ctx.j, coef * pair


def measure(x: np.ndarray, dim: int) -> tuple[float, float]:
    """(tau_t, tau_n) per sigma of the slab x, whose free faces are normal to the last axis."""
    i, j, F = pair_forces(x, dim)
    vol = L0**dim
    c, ext, top = x.mean(axis=0), x.max(0) - x.min(0), x[:, -1].max()
    strip, width = np.ones(len(x), bool), 1.0
    if dim == 3:  # a central strip of the other tangential axis, away from the slab's side faces
        strip, width = np.abs(x[:, 1] - c[1]) < ext[1] / 4, ext[1] / 2
    cross = (x[i, 0] < c[0]) & (x[j, 0] >= c[0]) & strip[i]
    tau_t = (F[cross, 0] * vol).sum() / width / 2.0  # two faces
    patch, area = np.abs(x[:, 0] - c[0]) < ext[0] / 4, ext[0] / 2
    if dim == 3:
        patch &= np.abs(x[:, 1] - c[1]) < ext[1] / 4
        area *= ext[1] / 2
    cuts = np.linspace(top - 6 * L0, top + 0.5 * L0, 261)
    fz = [(F[(x[i, -1] < z) & (x[j, -1] >= z) & patch[i], -1] * vol).sum() / area for z in cuts]
    return float(tau_t), float(np.sum(fz) * (cuts[1] - cuts[0]))


def lattice(dim: int, shape: tuple[int, ...], jitter: float = 0.0, seed: int = 0) -> np.ndarray:
    g = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1).reshape(-1, dim) * L0
    return g + np.random.default_rng(seed).normal(0, jitter * L0, g.shape)


def hexagonal(nx: int, nz: int) -> np.ndarray:
    a = np.sqrt(2 / np.sqrt(3)) * L0  # the square lattice's number density
    rows = [((ix + 0.5 * (iz % 2)) * a, iz * a * np.sqrt(3) / 2) for iz in range(nz) for ix in range(nx)]
    return np.array(rows)


def fcc(nx: int, ny: int, nz: int) -> np.ndarray:
    a = 4 ** (1 / 3) * L0  # the cubic lattice's number density
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    axes = (np.arange(nx), np.arange(ny), np.arange(nz))
    cells = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    return (cells[:, None, :] + base[None]).reshape(-1, 3) * a


def main() -> None:
    cases = [
        (2, "square", lattice(2, (40, 16))),
        (2, "square, jitter 0.1 l0", lattice(2, (40, 16), 0.1)),
        (2, "square, jitter 0.2 l0", lattice(2, (40, 16), 0.2)),
        (2, "hexagonal", hexagonal(40, 18)),
        (3, "cubic", lattice(3, (24, 24, 14))),
        (3, "cubic, jitter 0.1 l0", lattice(3, (24, 24, 14), 0.1)),
        (3, "cubic, jitter 0.2 l0", lattice(3, (24, 24, 14), 0.2)),
        (3, "fcc (001)", fcc(15, 15, 9)),
    ]
    print("| slab | N | tau_t | tau_n | tau_t - tau_n | lattice formula tau_t, tau_n |")
    print("|---|---:|---:|---:|---:|---|")
    for dim, name, x in cases:
        tt, tn = measure(x, dim)
        ref_t, ref_n = band_tensions(dim, 3.1, 0.15)
        b = 1.0 / (ref_t - ref_n)
        cells = f"{tt:.4f} | {tn:.4f} | {tt - tn:.4f} | {ref_t * b:.4f}, {ref_n * b:.4f}"
        print(f"| {dim}D {name} | {len(x)} | {cells} |")


if __name__ == "__main__":
    main()
