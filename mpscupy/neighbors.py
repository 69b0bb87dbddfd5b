"""Sort-based cell-list neighbour search, written once in ``xp``.

Particles are binned into cubic cells of edge ``radius / cell_split``; cells get a
linear key (x fastest), particles are argsorted by key, and for every particle the
(2 s + 1)^(d-1) rows of 2 s + 1 x-adjacent cells (s = ``cell_split``) are located with
two ``searchsorted`` calls each (x-adjacent cells are contiguous in key order, so one
row is one range). Smaller cells hold fewer candidates that are out of reach (27 r^3
of them per particle at s = 1 in 3D against 15.6 r^3 at s = 2, for a sphere of
4.2 r^3), at the price of more, shorter rows. The
candidate pairs those ranges contain are expanded and distance-filtered in
chunks of at most ``max_candidates`` so that memory stays bounded however many
particles share a cell: peak memory is O(N 3^(d-1) + max_candidates + pairs).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mpscupy.backends import Backend, get_backend

#: candidate pairs expanded at once, per backend (about 60 bytes each while alive)
DEFAULT_MAX_CANDIDATES = {"numpy": 1 << 18, "cupy": 1 << 26}


@dataclass
class NearRows:
    """The pairs of a :class:`Pairs` closer than ``radius`` (its own, shorter CSR rows, in
    the parent's order): the walks of the short-radius stages (number density and pressure
    gradient at re_n, eq. 4-5, and the collision model) read these instead of whole rows."""

    indptr: Any
    j: Any
    r: Any
    radius: float


@dataclass
class Pairs:
    """Every ordered pair (i, j), i != j, closer than ``radius``, sorted by i.

    ``i``/``j`` are int32 particle indices, ``r`` the distances; ``indptr`` (N+1)
    makes (indptr, j) the CSR pattern of the neighbour graph. ``n`` particles.
    ``near``: the rows' pairs closer than a smaller radius, where the search was asked for them.
    """

    i: Any
    j: Any
    r: Any
    indptr: Any
    n: int
    radius: float
    backend: Backend
    near: NearRows | None = None
    #: host copies of indptr[row] for the rows asked for so far (:meth:`offset`)
    _offsets: dict[int, int] = field(default_factory=dict, repr=False)

    def offset(self, row: int) -> int:
        """indptr[row], the index of the row's first pair, on the host (cached: a transfer only
        for a row not asked for before, or fetched with :meth:`fetch_offsets`)."""
        if row not in self._offsets:
            self.fetch_offsets((row,))
        return self._offsets[row]

    def fetch_offsets(self, rows: tuple[int, ...]) -> None:
        """Fetch indptr at several rows in one transfer (the block starts the stages slice at)."""
        rows = tuple(sorted({int(r) for r in rows} - set(self._offsets)))
        if rows:
            vals = self.backend.scalars_to_host(*(self.indptr[r] for r in rows))
            self._offsets.update({r: int(v) for r, v in zip(rows, vals)})

    @property
    def indices(self) -> Any:
        """CSR column indices (the j of each pair, rows sorted by i)."""
        return self.j

    @property
    def kernel_rows(self) -> Any:
        """The rows a fused kernel walks: ``near`` where the search kept it, else these rows.

        Both carry ``indptr`` and ``j``; the near rows are the shorter (only pairs within
        re_n + skin), which is what the density and collision kernels need.
        """
        return self.near if self.near is not None else self

    def __len__(self) -> int:
        return int(self.i.shape[0])

    def within(self, radius: float) -> Pairs:
        """The subset of pairs closer than ``radius`` (<= the search radius)."""
        if radius >= self.radius:
            return self
        keep = self.r < radius
        i, j, r = self.i[keep], self.j[keep], self.r[keep]
        return Pairs(i, j, r, _indptr(self.backend, i, self.n), self.n, radius, self.backend)

    def update(self, positions: Any) -> tuple[Any, Any]:
        """Displacements x_j - x_i and distances of the same pairs at new positions."""
        dx = positions[self.j] - positions[self.i]
        return dx, self.backend.xp.sqrt(self.backend.row_dot(dx, dx))


def near_rows(backend: Backend, indptr: Any, j: Any, r: Any, radius: float) -> NearRows:
    """The pairs of the CSR rows (indptr, j, r) with r < ``radius``, in their order."""
    xp = backend.xp
    keep = r < radius
    at = xp.nonzero(keep)[0]
    # kept pairs before each row's start: the near row pointer
    before = xp.zeros(int(keep.shape[0]) + 1, dtype=xp.int64)
    xp.cumsum(keep, dtype=xp.int64, out=before[1:])
    return NearRows(before[indptr], j[at], r[at], float(radius))


def _with_near(p: Pairs, near: float | None) -> Pairs:
    if near is not None:
        p.near = (
            NearRows(p.indptr, p.j, p.r, float(near))
            if near >= p.radius
            else near_rows(p.backend, p.indptr, p.j, p.r, near)
        )
    return p


def _indptr(backend: Backend, i: Any, n: int) -> Any:
    xp = backend.xp
    counts = xp.bincount(i, minlength=n)[:n] if i.shape[0] else xp.zeros(n, dtype=xp.int64)
    indptr = xp.zeros(n + 1, dtype=xp.int64)
    xp.cumsum(counts, out=indptr[1:])
    return indptr


def _cell_table(backend: Backend, sorted_keys: Any, dims: list[int], n: int) -> Any:
    """First sorted slot of every cell key (int32, n_cells + 1), or None for a grid too large to
    tabulate (over 32 cells a particle beyond 4M cells), where the rows' bounds are searched."""
    n_cells = int(np.prod(np.asarray(dims, dtype=np.float64)))
    if n_cells > 32 * n + (1 << 22):
        return None
    # one pass over the keys and one over the cells is the fastest way on a CPU; on the GPU
    # bincount's atomics serialise where many particles share a cell (about 47 in the jets at
    # cell_split 1: 0.97 ms for the 547k-particle jets on an NVIDIA H100)
    build = cell_table_by_count if backend.name == "numpy" else cell_table_by_search
    return build(backend.xp, sorted_keys, n_cells)


def cell_table_by_count(xp: Any, sorted_keys: Any, n_cells: int) -> Any:
    """Each cell's first sorted slot (int32, n_cells + 1) from the keys' counts (bincount + cumsum)."""
    table = xp.zeros(n_cells + 1, dtype=xp.int32)
    table[1:] = xp.cumsum(xp.bincount(sorted_keys, minlength=n_cells))
    return table


def cell_table_by_search(xp: Any, sorted_keys: Any, n_cells: int) -> Any:
    """The same table by a binary search per cell for its first slot: no atomics."""
    cells = xp.arange(n_cells + 1, dtype=sorted_keys.dtype)
    return xp.searchsorted(sorted_keys, cells, side="left").astype(xp.int32)


@dataclass
class CellGrid:
    """The search's cell grid: each particle's integer cell and linear key (x fastest)."""

    key: Any
    cell: Any
    lo: Any
    lo_h: np.ndarray
    dims: list[int]
    strides: list[int]


def cell_keys(backend: Backend, x: Any, radius: float, split: int = 1) -> CellGrid:
    """Cells of edge ``radius / split`` over the bounding box of ``x`` (padded by ``split``
    empty cells on each side) and their linear keys ``cx + dims_x (cy + dims_y cz)``.

    The keys :func:`find_pairs` bins by; :meth:`mpscupy.state.ParticleState.sort_by_cell`
    orders the particles by the same keys, so that a search's rows read nearly contiguous
    memory. One transfer (the bounds).
    """
    bk, xp = backend, backend.xp
    h = float(radius) / split
    dim = int(x.shape[1])
    lo_h, hi_h = bk.bounds(x)
    if not (np.all(np.isfinite(lo_h)) and np.all(np.isfinite(hi_h))):
        raise ValueError("positions contain NaN or inf")
    # split empty cells of padding on each side keep every neighbour key in range
    dims = (np.floor((hi_h - lo_h) / h).astype(np.int64) + 1 + 2 * split).tolist()
    if float(np.prod(np.asarray(dims, dtype=np.float64))) >= 2.0**62:
        raise ValueError("domain too large for the cell grid at this radius")
    lo = bk.asarray(lo_h)
    cell = (xp.floor((x - lo) / h)).astype(xp.int64) + split
    strides = [1]
    for k in range(1, dim):
        strides.append(strides[-1] * dims[k - 1])
    key = cell[:, 0].copy()
    for k in range(1, dim):
        key += cell[:, k] * strides[k]
    return CellGrid(key, cell, lo, lo_h, dims, strides)


def key_order(backend: Backend, key: Any) -> Any:
    """The permutation that sorts ``key`` (cell keys): stable on numpy, so that ties keep their
    order; cupy's sort of integer keys is its radix sort."""
    xp = backend.xp
    return xp.argsort(key, kind="stable") if backend.name == "numpy" else xp.argsort(key)


def _empty(backend: Backend, n: int, radius: float, dtype: Any) -> Pairs:
    xp = backend.xp
    e = xp.zeros(0, dtype=xp.int32)
    return Pairs(e, e.copy(), xp.zeros(0, dtype=dtype), xp.zeros(n + 1, dtype=xp.int64), n, radius, backend)


def find_pairs(
    positions: Any,
    radius: float,
    backend: Backend | str | None = None,
    *,
    max_candidates: int | None = None,
    method: str = "auto",
    cell_split: int | None = None,
    near: float | None = None,
) -> Pairs:
    """Find every ordered pair of particles closer than ``radius``.

    Parameters
    ----------
    positions : (N, d) array on the backend's device, d = 2 or 3.
    radius : search radius (exclusive: pairs with r < radius).
    backend : backend object or name; default numpy.
    max_candidates : most candidate pairs held at once (memory bound).
    method : ``"xp"`` forces the portable cell-list code; ``"auto"`` uses the
        backend's compiled fast path where it has one (tested equal to ``"xp"``).
    cell_split : cells of edge radius / cell_split (default: the backend's
        ``cell_split``, else 1). The pairs are the same for every value; the compiled
        path keeps the xp code's order at the same value.
    near : also give the rows of the pairs closer than ``near`` (``Pairs.near``); the
        compiled path writes them in the same passes.
    """
    bk = get_backend(backend)
    xp = bk.xp
    x = bk.asarray(positions)
    if x.ndim != 2 or x.shape[1] not in (2, 3):
        raise ValueError(f"positions must be (N, 2) or (N, 3), got shape {tuple(x.shape)}")
    if not radius > 0:
        raise ValueError(f"radius must be positive, got {radius}")
    if near is not None and not near > 0:
        raise ValueError(f"near radius must be positive, got {near}")
    n, dim = int(x.shape[0]), int(x.shape[1])
    if n < 2:
        return _with_near(_empty(bk, n, radius, x.dtype), near)
    if method not in ("auto", "xp"):
        raise ValueError(f"unknown neighbour method {method!r}")
    split = int(cell_split if cell_split is not None else getattr(bk, "cell_split", 1))
    if split < 1:
        raise ValueError(f"cell_split must be a positive integer, got {cell_split}")
    h = float(radius) / split
    native = getattr(bk, "native_pairs", None) if method == "auto" else None
    if native is not None:
        if not bool(bk.xp.isfinite(x).all()):
            raise ValueError("positions contain NaN or inf")
        i, j, r = native(x, float(radius))
        return _with_near(Pairs(i, j, r, _indptr(bk, i, n), n, radius, bk), near)
    budget = int(max_candidates or DEFAULT_MAX_CANDIDATES.get(bk.name, 1 << 22))

    grid = cell_keys(bk, x, radius, split)
    key, cell, lo, lo_h, dims, strides = grid.key, grid.cell, grid.lo, grid.lo_h, grid.dims, grid.strides
    order = key_order(bk, key)
    sorted_keys = key[order]
    table = _cell_table(bk, sorted_keys, dims, n)
    cell_pairs = getattr(bk, "cell_pairs", None) if method == "auto" else None
    if cell_pairs is not None and (2 * split + 1) ** (dim - 1) <= 32:
        # compiled expansion (a warp per particle, a lane per row, count then fill); the same
        # pairs in the same order as the chunked xp code below, which the tests check
        rn = float(near) if near is not None and near < radius else None
        i, j, r, indptr, rows = cell_pairs(
            x, order, sorted_keys, strides, float(radius), split, lo_h, table, rn
        )
        p = Pairs(i, j, r, indptr, n, radius, bk)
        if rows is not None:
            p.near = NearRows(*rows, rn)
            return p
        return _with_near(p, near)

    # One row of 2 split + 1 x-adjacent cells per (dy, dz) offset: keys [k - split, k + split].
    rows = list(itertools.product(range(-split, split + 1), repeat=dim - 1))
    n_rows = len(rows)
    starts = xp.empty((n, n_rows), dtype=xp.int64)
    ends = xp.empty((n, n_rows), dtype=xp.int64)
    # each particle's position inside its cell, in cell units (in [0, 1) up to rounding), to
    # skip the rows no point of which can be within radius (the compiled path's same test)
    frac = [(x[:, k] - lo[k]) / h - (cell[:, k] - split) for k in range(1, dim)]
    for c, off in enumerate(rows):
        shift = sum(o * s for o, s in zip(off, strides[1:]))
        if table is not None:
            starts[:, c] = table[key + (shift - split)]
            ends[:, c] = table[key + (shift + split + 1)]
        else:
            starts[:, c] = xp.searchsorted(sorted_keys, key + (shift - split), side="left")
            ends[:, c] = xp.searchsorted(sorted_keys, key + (shift + split), side="right")
        gap2 = None
        for o, u in zip(off, frac):
            if o:
                g = xp.maximum(o - u if o > 0 else u - (o + 1), 0.0)
                gap2 = g * g if gap2 is None else gap2 + g * g
        if gap2 is not None:
            # the margin keeps every row the binning's rounding could bring within reach
            far = gap2 > split * split * (1.0 + 1e-6)
            ends[:, c] = xp.where(far, starts[:, c], ends[:, c])
    counts = ends - starts
    per_particle = counts.sum(axis=1)
    cum = xp.cumsum(per_particle)
    total = int(bk.to_host(cum[-1]))
    if total == 0:
        return _with_near(_empty(bk, n, radius, x.dtype), near)
    n_chunks = -(-total // budget)
    if n_chunks > 1:
        marks = xp.arange(1, n_chunks, dtype=xp.int64) * budget
        cuts = bk.to_host(xp.searchsorted(cum, marks, side="left")).tolist()
    else:
        cuts = []
    bounds = sorted(set([0, *[int(c) for c in cuts], n]))

    cols = [xp.ascontiguousarray(x[:, k]) for k in range(dim)]  # gathers of 1-D columns are cheaper
    order32 = order.astype(xp.int32)
    out_i, out_j, out_r = [], [], []
    for a, b in zip(bounds[:-1], bounds[1:]):
        if b <= a:
            continue
        seg_len = counts[a:b].ravel()
        seg_start = starts[a:b].ravel()
        seg_end = xp.cumsum(seg_len)
        m = int(bk.to_host(seg_end[-1]))
        if m == 0:
            continue
        seg_off = seg_end - seg_len
        # owner[t] = last segment starting at or before t; empty segments share
        # their successor's offset and precede it, so they are never chosen.
        owner = (xp.cumsum(xp.bincount(seg_off, minlength=m + 1)[:m]) - 1).astype(xp.int32)
        cand = order32[seg_start[owner] + (xp.arange(m, dtype=xp.int64) - seg_off[owner])]
        pi = owner // n_rows + a
        r2 = None
        for c in cols:
            dk = c[cand] - c[pi]
            r2 = dk * dk if r2 is None else r2 + dk * dk
        # the contract is sqrt(d.d) < radius, decided on the rounded distance itself so
        # that every backend path and the brute-force reference agree at exact ties
        r = xp.sqrt(r2)
        keep = (r < radius) & (cand != pi)
        out_i.append(pi[keep])
        out_j.append(cand[keep])
        out_r.append(r[keep])
    if not out_i:
        return _with_near(_empty(bk, n, radius, x.dtype), near)
    i = xp.concatenate(out_i) if len(out_i) > 1 else out_i[0]
    j = xp.concatenate(out_j) if len(out_j) > 1 else out_j[0]
    r = xp.concatenate(out_r) if len(out_r) > 1 else out_r[0]
    return _with_near(Pairs(i, j, r, _indptr(bk, i, n), n, radius, bk), near)


def brute_force_pairs(positions: np.ndarray, radius: float) -> set[tuple[int, int]]:
    """Reference: every ordered pair closer than radius, by O(N^2) distances (host)."""
    x = np.asarray(positions, dtype=np.float64)
    n = len(x)
    out: set[tuple[int, int]] = set()
    for a in range(0, n, 512):
        d = x[a : a + 512, None, :] - x[None, :, :]
        r = np.sqrt((d * d).sum(axis=2))
        ii, jj = np.nonzero(r < radius)
        for p, q in zip((ii + a).tolist(), jj.tolist()):
            if p != q:
                out.add((p, q))
    return out
