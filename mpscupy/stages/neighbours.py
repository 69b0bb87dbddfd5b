"""Neighbours: one search at r^n with a Verlet skin serves both configurations of the step."""

from __future__ import annotations

import math

from mpscupy.backends.pair_ops import PairView
from mpscupy.neighbors import find_pairs
from mpscupy.stages.step_data import StepData


class Neighbours:
    """Pairs within the largest radius (+ skin) at r^n; at r* the same pairs unless some
    particle moved more than half the skin, then a new search.

    Where operations run fused, the search also keeps each row's pairs within the short radius
    ``re_near`` (number density, divergence and gradient at re_n, the collision distance) plus
    the skin: the rows those kernels walk (at re_n = 2.1 l0 and a 3.6 l0 search, 38% of a row).
    """

    def __init__(self, re_max: float, re_near: float, skin: float, near_rows: bool) -> None:
        self.re_max, self.re_near, self.skin, self.near_rows = re_max, re_near, skin, near_rows

    def _near(self, s: StepData) -> float | None:
        return self.re_near if self.near_rows and s.ops.any_fused else None

    def at_start(self, s: StepData) -> None:
        near = self._near(s)
        s.pairs = find_pairs(
            s.x, self.re_max + self.skin, s.backend, near=None if near is None else near + self.skin
        )
        # the rows where the stages' slices start (walls, fluid), in one transfer for all of them
        s.pairs.fetch_offsets((s.state.n_dummy, s.state.n_boundary))
        s.at_n = PairView(s.backend, s.pairs, s.x, s.state.n_boundary, measured=True)

    def at_moved(self, s: StepData) -> None:
        st, bk = s.state, s.backend
        fl = st.fluid
        disp = s.x_star[fl] - s.x[fl]
        moved = math.sqrt(float(bk.to_host((disp * disp).sum(axis=1).max()))) if st.n_fluid else 0.0
        if 2.0 * moved > self.skin:
            s.pairs = find_pairs(s.x_star, self.re_max, bk, near=self._near(s))
            s.rebuilds = 2
            s.pairs.fetch_offsets((st.n_dummy, st.n_boundary))
        # the rows of the pressure-carrying particles (fluid and wall) are read from here on
        s.at_star = PairView(bk, s.pairs, s.x_star, st.n_dummy, measured=False)
