"""The pressure solve: the assembled PPE by the chosen solver, warm-started from the last pressure."""

from __future__ import annotations

from mpscupy.errors import SolverNotConverged
from mpscupy.solvers import check_converged, get_solver, solver_class
from mpscupy.stages.step_data import StepData


class PressureSolve:
    """Writes ``s.pressure`` (per pressure-carrying particle; 0 where not an unknown), clamped
    at 0 unless ``clamp_negative_pressure`` is off; raises SolverNotConverged rather than go on."""

    def __init__(self, params: dict, solver: str, solver_options: dict | None) -> None:
        options = dict(solver_options or {})
        # a solver's options that are run parameters (pcg-mixed's inner tolerance): from params
        # unless given explicitly, so that --set reaches them
        for option, key in getattr(solver_class(solver), "param_options", {}).items():
            if key in params:
                options.setdefault(option, params[key])
        self.solver = get_solver(solver, **options)
        self.rtol = float(params["rtol"])
        self.maxiter = params["maxiter"]
        self.clamp = bool(params["clamp_negative_pressure"])
        #: the last solve's :class:`~mpscupy.solvers.SolveResult` (None before the first)
        self.last_result = None

    def run(self, s: StepData, timings: dict) -> None:
        st, bk, xp, system = s.state, s.backend, s.backend.xp, s.system
        m = st.n - st.n_dummy
        previous = st.pressure[st.n_dummy : st.n]
        # an operator (fused assembly) has a row for every particle, unit rows at the surface;
        # a matrix (reference assembly) has the unknowns only
        full = int(system.b.shape[0]) == m
        s.iterations, s.residual = 0, 0.0
        if not system.n_unknown:
            s.pressure = xp.zeros(m, dtype=s.x_star.dtype)
        else:
            x0 = xp.where(system.unknown, previous, 0.0) if full else previous[system.unknown]
            res = self.solver.solve(bk, system.A, system.b, x0=x0, rtol=self.rtol, maxiter=self.maxiter)
            self.last_result = res
            try:
                check_converged(res, self.rtol)
            except SolverNotConverged as exc:
                raise SolverNotConverged(
                    f"{exc} (t = {s.time:.6g} s, {system.n_unknown} unknowns)", res
                ) from None
            timings["solve_transfer"] = res.transfer_seconds
            s.iterations, s.residual = res.iterations, res.residual
            if full:
                s.pressure = res.x
            else:
                s.pressure = xp.zeros(m, dtype=s.x_star.dtype)
                s.pressure[system.unknown] = res.x
        if self.clamp:
            s.pressure = xp.maximum(s.pressure, 0.0)
