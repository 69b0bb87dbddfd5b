"""Explicit forces and the collision model: u* = u + dt (nu lap u + g + f_st), r* = r + dt u*,
then the corrections of u* (collision) after the move."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from mpscupy.physics import Stage, StageContext
from mpscupy.stages.step_data import StepData


class ExplicitForces:
    """The scene's explicit physics stages, summed into one acceleration of the fluid."""

    def __init__(self, stages: list[Stage], l0: float) -> None:
        self.stages, self.l0 = stages, l0
        #: called as ``record(step_data, stage_name, acceleration)`` for every stage of every
        #: step when set (diagnostics that need each force apart; the sum alone reaches u*)
        self.record: Callable[[StepData, str, Any], None] | None = None

    def run(self, s: StepData) -> None:
        st = s.state
        fl = st.fluid
        p = s.pairs
        # i and dx are built on first use: a step whose stages all run fused never builds them
        s.context = StageContext(
            s.backend, s.x, s.u, None, s.at_n.j(st.n_boundary), None, s.at_n.r(st.n_boundary),
            st.n_fluid, fl, st.dim, self.l0, s.dt, s.time, pairs=p, ops=s.ops,
        )  # fmt: skip
        s.u_star = s.u.copy()
        acc = None
        for stage in self.stages:
            a = stage.acceleration(s.context)
            if self.record is not None:
                self.record(s, stage.name, a)
            acc = a if acc is None else acc + a
        if acc is not None:
            s.u_star[fl] += s.dt * acc
        s.x_star = s.x.copy()
        s.x_star[fl] += s.dt * s.u_star[fl]


class Corrections:
    """Stages that correct u* after the move (the collision model), each moving r* along."""

    def __init__(self, stages: list[Stage], skin: float) -> None:
        self.stages, self.skin = stages, skin

    def run(self, s: StepData) -> None:
        fl = s.state.fluid
        for stage in self.stages:
            du = stage.correction(s.context, s.x_star, s.u_star, self.skin)
            s.u_star[fl] += du
            s.x_star[fl] += s.dt * du
