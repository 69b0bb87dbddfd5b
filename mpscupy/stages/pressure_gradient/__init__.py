"""The pressure gradient and the SMAC correction u = u* - (dt/rho) grad p, r = r* + dt (u - u*).

The scheme (``pressure_gradient``) is one module each, chosen here by name; the corrective
matrix (``gradient_correction``) applies to any of them.
"""

from __future__ import annotations

from typing import Any

from mpscupy.stages.pressure_gradient.base import GradientScheme
from mpscupy.stages.pressure_gradient.eq5 import Eq5
from mpscupy.stages.pressure_gradient.minimum import Minimum
from mpscupy.stages.pressure_gradient.symmetric import Symmetric
from mpscupy.stages.step_data import Constants, StepData

SCHEMES: dict[str, type[GradientScheme]] = {"min": Minimum, "eq5": Eq5, "sym": Symmetric}


class PressureGradient:
    """grad p of the fluid at r* (eq. 5) over pressure-carrying neighbours within re_n."""

    def __init__(self, params: dict, c: Constants) -> None:
        self.scheme = SCHEMES[params["pressure_gradient"]]()
        self.corrected = bool(params["gradient_correction"])
        self.c = c

    def run(self, s: StepData) -> None:
        st, xp = s.state, s.backend.xp
        p_all = xp.zeros(st.n, dtype=s.x_star.dtype)
        p_all[st.n_dummy :] = s.pressure
        s.grad, s.closest = self.of(s, p_all)

    def of(self, s: StepData, p_all: Any) -> tuple[Any, tuple[Any, Any]]:
        """grad p of the fluid at r* for the pressures ``p_all`` of every particle (the dummy
        ones' unread), and the guard's candidate closest pairs."""
        st, c = s.state, self.c
        return s.ops.pressure_gradient(
            s.at_star, p_all, self.scheme, self.corrected, st.n_dummy, st.n_boundary, c.re_n, c.n0, c.l0
        )


def correct(s: StepData, rho: float) -> None:
    """u = u* + u', r = r* + dt u' with u' = -(dt/rho) grad p; the new pressures into the state."""
    st = s.state
    fl = st.fluid
    du = -(s.dt / rho) * s.grad
    st.velocity[fl] = s.u_star[fl] + du
    st.position[fl] = s.x_star[fl] + s.dt * du
    st.pressure[st.n_dummy : st.n] = s.pressure
    st.pressure[: st.n_dummy] = 0.0


__all__ = ["SCHEMES", "GradientScheme", "PressureGradient", "correct"]
