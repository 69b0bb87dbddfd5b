"""Number density n* at r* (eq. 4) and the free surface n* < beta n0; div u* where asked for."""

from __future__ import annotations

from mpscupy.ppe import free_surface
from mpscupy.stages.step_data import Constants, StepData


class NumberDensity:
    """n* and the free surface of the pressure-carrying particles [n_dummy, n)."""

    def __init__(self, c: Constants, beta: float) -> None:
        self.c, self.beta = c, beta

    def run(self, s: StepData) -> None:
        nd = s.state.n_dummy
        s.n_star = s.ops.density(s.at_star, nd, self.c.re_n, self.c.l0)
        s.surface = free_surface(s.n_star, self.c.n0, self.beta)


class VelocityDivergence:
    """div u* at r* over every neighbour (walls and dummies at rest take part); u* carries this
    step's explicit forces. Run only where the PPE source or the free surface reads it.

    With ``increment`` the divergence is that of u* - u^n, the explicit forces' change alone: the
    divergence that the previous step's pressure correction left in u^n is then not fed back
    into this step's source. With the sym gradient, whose divergence is not the PPE's
    Laplacian, that feedback is a pressure that alternates from step to step (a resting 2D drop
    at R/l0 = 10: its interior between 0 and 3.5 sigma/R, growing where negative pressures are not
    clamped); the density term alone then restores the number density."""

    def __init__(self, c: Constants, increment: bool = False) -> None:
        self.c = c
        self.increment = increment

    def run(self, s: StepData) -> None:
        nd = s.state.n_dummy
        u = s.u_star - s.u if self.increment else s.u_star
        s.div_u = s.ops.divergence(s.at_star, u, nd, self.c.re_n, self.c.n0, self.c.l0)
