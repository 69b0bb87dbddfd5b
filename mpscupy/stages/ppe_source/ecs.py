"""The error-compensating source of Khayyer & Gotoh (2011), on the velocity divergence:

    b_i = -dt (div u*)_i (1 + |delta_i|) + |dt (div u*)_i| delta_i,   delta_i = (n*_i - n0)/n0.

The first term is the incompressibility of u* (Dn/Dt = -n0 div u); the error-compensating terms
weigh the density deviation by the particle's own relative density change in this step,
|dt div u*|, instead of a fixed gamma or relax. So the density term's gain, rho |div u| delta/dt,
grows as 1/dt where eq. 8's relax rho delta/dt^2 grows as 1/dt^2: under the capillary step
(dt^2 ~ rho l0^3/sigma) a uniform offset delta no longer asks for a pressure ~ relax delta
(R/l0)^3 sigma/R, and a particle at rest is not pushed by its density noise at all.
"""

from __future__ import annotations

from typing import Any

from mpscupy.stages.ppe_source.base import PPESource
from mpscupy.stages.step_data import StepData


def ecs_source(n_star: Any, n0: float, div_u: Any, dt: float, xp: Any) -> Any:
    """Dimensionless source b (scaled by -dt^2/rho like :func:`mpscupy.ppe.mixed_source`)."""
    delta = (n_star - n0) / n0
    rate = dt * div_u
    return -rate * (1.0 + xp.abs(delta)) + xp.abs(rate) * delta


class ErrorCompensatingSource(PPESource):
    name = "ecs"
    needs_divergence = True

    def run(self, s: StepData) -> None:
        s.source = ecs_source(s.n_star, self.n0, s.div_u, s.dt, s.backend.xp)
