"""The error-compensating source of Khayyer & Gotoh (2011), on the divergence source:

    b_i = -dt (div u*)_i (1 + |delta_i|) + (|dt (div u*)_i| + gamma) delta_i,
    delta_i = (n*_i - n0)/n0.

The first term is the incompressibility of u* (Dn/Dt = -n0 div u); the error-compensating terms
weigh the density deviation by the particle's own relative density change in this step,
|dt div u*|. gamma (``source_gamma``) is the mixed source's fixed weight (Tanaka & Masunaga 2010),
so ``source_gamma=0`` gives Khayyer & Gotoh's terms alone: a particle that does not compress is
then not pushed by its density error at all, and the density term's gain, rho |div u| delta/dt,
grows as 1/dt where eq. 8's relax rho delta/dt^2 grows as 1/dt^2. With the default gamma it is
the mixed source plus the compensation, which acts where the flow compresses.
"""

from __future__ import annotations

from typing import Any

from mpscupy.stages.ppe_source.base import PPESource
from mpscupy.stages.step_data import StepData


def ecs_source(n_star: Any, n0: float, div_u: Any, dt: float, gamma: float, xp: Any) -> Any:
    """Dimensionless source b (scaled by -dt^2/rho like :func:`mpscupy.ppe.mixed_source`)."""
    delta = (n_star - n0) / n0
    rate = dt * div_u
    return -rate * (1.0 + xp.abs(delta)) + (xp.abs(rate) + gamma) * delta


class ErrorCompensatingSource(PPESource):
    name = "ecs"
    needs_divergence = True

    def run(self, s: StepData) -> None:
        gamma = float(self.params["source_gamma"])
        s.source = ecs_source(s.n_star, self.n0, s.div_u, s.dt, gamma, s.backend.xp)
