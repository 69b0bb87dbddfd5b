"""Particle state as plain arrays (structure of arrays) with a capacity and an active count.

Layout of the active block ``[0, n)``: dummy wall particles ``[0, n_dummy)``,
wall particles ``[n_dummy, n_boundary)``, fluid ``[n_boundary, n)``. Boundary
particles never move, so "which particles are fluid" is a slice, not a mask,
and a scene without walls has ``n_boundary == 0`` and pays nothing for them.
Fluid particles can be appended (inflow) and removed (outflow) without
reallocating every step: capacity grows geometrically when it runs out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mpscupy.backends import Backend

FLUID, WALL, DUMMY = 0, 1, 2
GROWTH = 1.5
#: the per-particle arrays: whatever reorders, appends or removes particles moves all of them
ARRAYS = ("position", "velocity", "pressure", "kind", "id")


@dataclass
class ParticleState:
    """Positions, velocities, pressures, kinds and stable ids of the particles."""

    backend: Backend
    dim: int
    position: Any
    velocity: Any
    pressure: Any
    kind: Any
    id: Any
    n: int
    n_dummy: int
    n_boundary: int
    next_id: int
    #: the boundary blocks have been put in cell order (they never move: once is enough)
    boundary_sorted: bool = False

    @classmethod
    def from_host(
        cls,
        backend: Backend,
        position: np.ndarray,
        velocity: np.ndarray | None = None,
        kind: np.ndarray | None = None,
        capacity: int | None = None,
        ids: np.ndarray | None = None,
        pressure: np.ndarray | None = None,
    ) -> ParticleState:
        """Build the state from host arrays, reordering to dummy, wall, fluid.

        Ids are assigned in that order (0..n-1) and stay with each particle, unless
        ``ids`` are given (a resumed run keeps its ids).
        """
        pos = np.asarray(position, dtype=np.float64)
        n, dim = pos.shape
        vel = np.zeros_like(pos) if velocity is None else np.asarray(velocity, dtype=np.float64)
        knd = np.zeros(n, dtype=np.int8) if kind is None else np.asarray(kind, dtype=np.int8)
        order = np.argsort(-knd.astype(np.int64), kind="stable")  # dummy (2), wall (1), fluid (0)
        pos, vel, knd = pos[order], vel[order], knd[order]
        ident = np.arange(n, dtype=np.int64) if ids is None else np.asarray(ids, dtype=np.int64)[order]
        pres = np.zeros(n) if pressure is None else np.asarray(pressure, dtype=np.float64)[order]
        n_dummy = int((knd == DUMMY).sum())
        n_boundary = n_dummy + int((knd == WALL).sum())
        cap = max(int(capacity or n), n, 1)
        xp = backend.xp

        def alloc(host: np.ndarray, shape: tuple[int, ...]) -> Any:
            out = xp.zeros(shape, dtype=host.dtype)
            out[:n] = backend.asarray(host)
            return out

        return cls(
            backend=backend,
            dim=dim,
            position=alloc(pos, (cap, dim)),
            velocity=alloc(vel, (cap, dim)),
            pressure=alloc(pres, (cap,)),
            kind=alloc(knd, (cap,)),
            id=alloc(ident, (cap,)),
            n=n,
            n_dummy=n_dummy,
            n_boundary=n_boundary,
            next_id=int(ident.max()) + 1 if n else 0,
        )

    @property
    def capacity(self) -> int:
        return int(self.position.shape[0])

    @property
    def n_fluid(self) -> int:
        return self.n - self.n_boundary

    @property
    def fluid(self) -> slice:
        """Slice of the fluid particles in the active block."""
        return slice(self.n_boundary, self.n)

    def reserve(self, capacity: int) -> None:
        """Make room for ``capacity`` particles (geometric growth; copies only on growth)."""
        if capacity <= self.capacity:
            return
        new_cap = max(capacity, int(self.capacity * GROWTH) + 1)
        xp = self.backend.xp
        for name in ARRAYS:
            old = getattr(self, name)
            new = xp.zeros((new_cap, *old.shape[1:]), dtype=old.dtype)
            new[: self.n] = old[: self.n]
            setattr(self, name, new)

    def append_fluid(self, position: Any, velocity: Any) -> None:
        """Add fluid particles at the end with fresh ids (inflow)."""
        xp = self.backend.xp
        m = int(position.shape[0])
        if m == 0:
            return
        self.reserve(self.n + m)
        s = slice(self.n, self.n + m)
        self.position[s] = position
        self.velocity[s] = velocity
        self.pressure[s] = 0.0
        self.kind[s] = FLUID
        self.id[s] = xp.arange(self.next_id, self.next_id + m, dtype=xp.int64)
        self.n += m
        self.next_id += m

    def remove_fluid(self, remove: Any) -> int:
        """Delete the fluid particles where ``remove`` (a mask over the fluid slice) is true.

        The fluid block is compacted in place, keeping order; returns how many were removed.
        """
        xp = self.backend.xp
        keep = xp.nonzero(~remove)[0] + self.n_boundary
        m_keep = int(keep.shape[0])
        removed = self.n_fluid - m_keep
        if removed == 0:
            return 0
        s = slice(self.n_boundary, self.n_boundary + m_keep)
        for name in ARRAYS:
            arr = getattr(self, name)
            arr[s] = arr[keep]
        self.n = self.n_boundary + m_keep
        return removed

    def permute(self, start: int, perm: Any) -> None:
        """Reorder the particles of the block ``[start, start + len(perm))``: the particle at
        ``start + perm[k]`` moves to ``start + k``, every per-particle array alike."""
        m = int(perm.shape[0])
        if m < 2:
            return
        s = slice(start, start + m)
        src = perm + start
        for name in ARRAYS:
            arr = getattr(self, name)
            arr[s] = arr[src]  # the gather copies first, so the block may be overwritten

    def sort_by_cell(self, radius: float, split: int = 1) -> None:
        """Put the fluid block in the order of the neighbour search's cell keys (x fastest;
        :func:`mpscupy.neighbors.cell_keys` at the search radius ``radius`` and ``split``),
        and the dummy and wall blocks too, each within itself, the first time.

        Only the order in memory changes (ids stay with their particles, the layout dummy |
        wall | fluid holds): pair walks then gather x[j], u[j] and p[j] from nearly contiguous
        addresses. Ties keep their previous order on numpy (a stable sort).
        """
        from mpscupy.neighbors import cell_keys, key_order

        if self.n < 2:
            return
        bk = self.backend
        key = cell_keys(bk, self.position[: self.n], radius, split).key
        blocks = [(self.n_boundary, self.n)]
        if not self.boundary_sorted:
            blocks += [(0, self.n_dummy), (self.n_dummy, self.n_boundary)]
            self.boundary_sorted = True
        for a, b in blocks:
            if b - a > 1:
                self.permute(a, key_order(bk, key[a:b]))

    def active(self, name: str) -> Any:
        """View of the active part of one array."""
        return getattr(self, name)[: self.n]

    def to_host(self) -> dict[str, np.ndarray]:
        """Host copies of the active arrays in id order (the snapshot content).

        The order in memory is the solver's business (cell order, see :meth:`sort_by_cell`);
        what leaves it is sorted by id, so that files and the callers that compare particles
        by position in the arrays see each particle at the same place whatever the internal
        order. Ids ascend through dummy, wall, fluid (from_host numbers them in that order,
        inflow appends higher ones), so this is the layout of an unsorted state. Copies on
        every backend: a caller that keeps snapshots (time averages) must not see them change.
        """
        bk = self.backend
        host = {k: np.asarray(bk.to_host(self.active(k))) for k in ARRAYS}
        by_id = np.argsort(host["id"], kind="stable")
        # the gather copies (numpy's to_host is the identity: the copy matters there)
        return {k: v[by_id] for k, v in host.items()}
