"""What a physics stage sees: the fluid rows of the neighbour pairs at one configuration."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from mpscupy.backends import Backend


@dataclass
class StageContext:
    """Pair data restricted to fluid rows i, at positions x (all particles, fluid last).

    ``i`` are fluid-local row indices (0 .. n_fluid-1), ``j`` global particle
    indices, ``dx = x_j - x_i``, ``r = |dx|``; ``x``/``u`` are all active
    particles (boundary particles have u = 0); ``fluid`` slices them.

    ``dx`` may be passed as None: it is then computed on first use, so that a step
    whose stages all run fused kernels never builds the pair-sized displacements;
    ``i`` likewise (from ``pairs``: the fluid rows' i less the fluid offset).
    ``pairs`` (the whole :class:`~mpscupy.neighbors.Pairs`, CSR over all particles) is what a
    fused kernel walks; ``ops`` (:class:`~mpscupy.backends.pair_ops.Ops`) is where a stage's pair
    sums run: fused where the backend has a kernel, else the reference (a context without
    ``pairs`` gets the reference only).
    """

    backend: Backend
    x: Any
    u: Any
    _i: Any
    j: Any
    _dx: Any
    r: Any
    n_fluid: int
    fluid: slice
    dim: int
    l0: float
    dt: float
    time: float
    pairs: Any = None
    ops: Any = None

    def __post_init__(self) -> None:
        if self.ops is None:
            from mpscupy.backends.pair_ops import Ops

            self.ops = Ops(self.backend, fused=self.pairs is not None)

    @classmethod
    def at_rest(cls, backend: Backend, x: Any, radius: float, l0: float) -> StageContext:
        """The context of particles x (all fluid, at rest) with every pair closer than radius:
        what a stage sees of a particle set outside a run (diagnostics, tests)."""
        from mpscupy.neighbors import find_pairs

        xd = backend.asarray(x)
        pr = find_pairs(xd, radius, backend)
        dx, r = pr.update(xd)
        n, dim = int(xd.shape[0]), int(xd.shape[1])
        zero = backend.xp.zeros_like(xd)
        return cls(backend, xd, zero, pr.i, pr.j, dx, r, n, slice(0, n), dim, l0, 1e-6, 0.0, pairs=pr)

    @property
    def i(self) -> Any:
        """Fluid-local row index of every pair (derived from ``pairs`` once, on first use)."""
        if self._i is None:
            nb = self.fluid.start
            f0 = self.pairs.offset(nb)
            self._i = self.pairs.i[f0:] - nb if nb else self.pairs.i[f0:]
        return self._i

    @property
    def dx(self) -> Any:
        """x_j - x_i of every pair (computed once, on first use)."""
        if self._dx is None:
            self._dx = self.x[self.j] - self.x[self.fluid][self.i]
        return self._dx


class Stage:
    """A named piece of physics. ``enabled`` is False when its parameters switch it off."""

    name = "stage"
    enabled = True
    #: True: an explicit acceleration (u* = u + dt a); False: a correction of u* after the move
    explicit = True
    #: for corrections: the largest pair distance the stage looks at
    reach = 0.0

    def __init__(self, params: dict) -> None:
        self.params = params

    def acceleration(self, ctx: StageContext) -> Any:
        """Acceleration of each fluid particle, shape (n_fluid, d)."""
        raise NotImplementedError

    def correction(self, ctx: StageContext, x_star: Any, u_star: Any, skin: float) -> Any:
        """For a correction (``explicit = False``): the velocity change of each fluid particle
        (n_fluid, d) at the moved positions ``x_star`` and velocities ``u_star``; ``ctx`` holds
        the pairs at r^n, of which those within ``reach`` + ``skin`` can be within reach at r*."""
        raise NotImplementedError

    def time_step_limit(self) -> float | None:
        """Largest stable dt this stage allows (None: no limit)."""
        return None
