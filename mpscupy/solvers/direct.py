"""``direct``: sparse direct solve, the reference the iterative solvers are checked against."""

from __future__ import annotations

from typing import Any

from mpscupy.solvers.base import Outcome, Solver, register


@register
class DirectSolver(Solver):
    """``spsolve``: SuperLU on the host (from CSC), cupyx's cuSOLVER solve for CSR on the GPU.

    ``iterations`` is 1; ``x0`` and ``maxiter`` are ignored. Exact up to rounding, so it
    is called converged when the true residual is at most max(rtol, 1e-8): a larger one
    means a singular or badly conditioned matrix rather than a loose tolerance.
    """

    name = "direct"

    def acceptable_residual(self, rtol: float) -> float:
        return max(rtol, 1e-8)

    def _solve(
        self, backend: Any, A: Any, b: Any, x0: Any, rtol: float, maxiter: int, bnorm: float
    ) -> Outcome:
        # SuperLU factorises column-compressed storage; cupyx's spsolve wants CSR.
        M = A if backend.is_gpu else A.tocsc()
        x = backend.splinalg.spsolve(M, b)
        return Outcome(x, 1, True)
