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
    """

    backend: Backend
    x: Any
    u: Any
    i: Any
    j: Any
    dx: Any
    r: Any
    n_fluid: int
    fluid: slice
    dim: int
    l0: float
    dt: float
    time: float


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

    def time_step_limit(self) -> float | None:
        """Largest stable dt this stage allows (None: no limit)."""
        return None
