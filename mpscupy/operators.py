"""MPS particle-interaction operators (paper eq. 3-7), as pair sums and sparse matrices.

Every function takes arrays and returns arrays on the same backend; pairs come
from :func:`mpscupy.neighbors.find_pairs` (both directions, sorted by i).
"""

from __future__ import annotations

import itertools
from functools import cache
from typing import Any

import numpy as np

from mpscupy.backends import Backend

#: w is capped at r = R_MIN * l0 so coincident particles give a large finite weight
R_MIN = 0.01


def weight(r: Any, re: float, l0: float, xp: Any = np) -> Any:
    """Kernel w(r) = re/r - 1 for r < re, else 0 (paper eq. 3).

    Distances below ``R_MIN * l0`` are raised to it: coincident particles get a
    large but finite weight, never inf or NaN.
    """
    rs = xp.maximum(r, R_MIN * l0)
    return xp.where(r < re, re / rs - 1.0, 0.0)


def lattice_offsets(dim: int, reach: float, l0: float = 1.0) -> np.ndarray:
    """Offsets (M, dim) from one particle to every other point of a perfect square (2D) or cubic
    (3D) lattice of spacing ``l0`` within a cube of half-width ceil(reach / l0) + 1 spacings
    (every point closer than ``reach``, and some beyond it), in lexicographic order."""
    k = int(np.ceil(reach / l0)) + 1
    offs = np.array(list(itertools.product(range(-k, k + 1), repeat=dim)), dtype=np.float64) * l0
    return offs[(offs != 0).any(axis=1)]


def lattice_distances(dim: int, reach: float, l0: float = 1.0) -> np.ndarray:
    """The lengths of :func:`lattice_offsets`, in the same order."""
    offs = lattice_offsets(dim, reach, l0)
    return np.sqrt((offs * offs).sum(axis=1))


@cache
def lattice_constants(dim: int, re: float, l0: float = 1.0) -> tuple[float, float]:
    """Reference number density n0 (eq. 4) and Laplacian constant lambda (eq. 7).

    Computed on a perfect square (2D) or cubic (3D) lattice of spacing ``l0``
    around one particle: n0 = sum_j w(r_j), lambda = sum_j w r_j^2 / sum_j w.
    """
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim}")
    r = lattice_distances(dim, re, l0)
    r = r[r < re]
    w = re / r - 1.0
    n0 = float(w.sum())
    lam = float((w * r * r).sum() / n0)
    return n0, lam


def number_density(backend: Backend, pairs_i: Any, w: Any, n: int) -> Any:
    """n_i = sum_{j != i} w(r_ij) (eq. 4)."""
    return backend.segment_sum(pairs_i, w, n)


def gradient(
    backend: Backend,
    phi: Any,
    pairs_i: Any,
    pairs_j: Any,
    dx: Any,
    r: Any,
    w: Any,
    n0: float,
    dim: int,
    phi_ref: Any = None,
    l0: float = 1.0,
) -> Any:
    """Gradient model (eq. 5): (d/n0) sum_j (phi_j - phi_ref_i) dx_ij w_ij / r_ij^2.

    ``phi_ref`` defaults to phi itself (eq. 5 as written); the pressure gradient
    passes p_hat_i = min(p_i, min_j p_j) (Koshizuka & Oka 1996), which keeps every
    pair repulsive and suppresses tensile instability.
    """
    xp = backend.xp
    ref = phi if phi_ref is None else phi_ref
    n = phi.shape[0]
    # r is capped as in w, so coincident particles (dx = 0) contribute nothing finite or not
    coef = (phi[pairs_j] - ref[pairs_i]) * w / xp.maximum(r * r, (R_MIN * l0) ** 2)
    return (dim / n0) * backend.segment_sum(pairs_i, dx * coef[:, None], n)


def divergence(
    backend: Backend,
    u: Any,
    pairs_i: Any,
    pairs_j: Any,
    dx: Any,
    r: Any,
    w: Any,
    n0: float,
    dim: int,
    n: int,
    l0: float = 1.0,
) -> Any:
    """Divergence model: (d/n0) sum_j (u_j - u_i) . dx_ij w_ij / r_ij^2 (the eq. 5 form).

    ``u`` is indexed by the pair indices, which must lie in [0, n); ``dx`` is x_j - x_i.
    Used by the velocity-divergence PPE source (Tanaka & Masunaga 2010).
    """
    xp = backend.xp
    du = ((u[pairs_j] - u[pairs_i]) * dx).sum(axis=1)
    coef = du * w / xp.maximum(r * r, (R_MIN * l0) ** 2)
    return (dim / n0) * backend.segment_sum(pairs_i, coef, n)


def laplacian(
    backend: Backend, phi: Any, pairs_i: Any, pairs_j: Any, w: Any, n0: float, lam: float, dim: int
) -> Any:
    """Laplacian model (eq. 6): (2d/(lambda n0)) sum_j (phi_j - phi_i) w_ij.

    ``phi`` may be (N,) or (N, c) (a vector field, e.g. velocity for viscosity).
    """
    n = phi.shape[0]
    diff = phi[pairs_j] - phi[pairs_i]
    vals = diff * (w if diff.ndim == 1 else w[:, None])
    return (2.0 * dim / (lam * n0)) * backend.segment_sum(pairs_i, vals, n)


def laplacian_matrix(
    backend: Backend, pairs_i: Any, pairs_j: Any, w: Any, n: int, n0: float, lam: float, dim: int
) -> Any:
    """Sparse matrix L with (L phi)_i equal to :func:`laplacian` of phi (eq. 6).

    Off-diagonal L_ij = c w_ij, diagonal L_ii = -c sum_j w_ij, c = 2d/(lambda n0).
    """
    xp = backend.xp
    c = 2.0 * dim / (lam * n0)
    diag = backend.segment_sum(pairs_i, w, n)
    idx = xp.arange(n, dtype=pairs_i.dtype)
    rows = xp.concatenate([pairs_i, idx])
    cols = xp.concatenate([pairs_j, idx])
    data = xp.concatenate([c * w, -c * diag])
    return backend.coo_to_csr(data, rows, cols, (n, n))
