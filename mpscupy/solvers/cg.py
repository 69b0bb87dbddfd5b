"""``cg``: the array library's own conjugate gradient (SciPy on the host, cupyx on the GPU)."""

from __future__ import annotations

import inspect
from functools import cache
from typing import Any

from mpscupy.solvers.base import Outcome, Solver, register


@cache
def _tolerance_names(cg_func: Any) -> tuple[str, bool]:
    """(name of the relative-tolerance keyword, whether ``atol`` is accepted) of ``cg_func``."""
    try:
        params = inspect.signature(cg_func).parameters
    except (TypeError, ValueError):  # a compiled function without a signature
        return "tol", False
    return ("rtol" if "rtol" in params else "tol"), "atol" in params


def tolerance_kwargs(cg_func: Any, rtol: float) -> dict[str, float]:
    """Keyword arguments that make ``cg_func`` stop at ||r|| <= rtol * ||b||.

    SciPy >= 1.12 calls the relative tolerance ``rtol``; older SciPy and CuPy call it
    ``tol``. ``atol=0`` is passed where accepted so that no absolute floor (SciPy's old
    'legacy' default, for one) loosens the purely relative criterion.
    """
    rel_name, has_atol = _tolerance_names(cg_func)
    kwargs = {rel_name: rtol}
    if has_atol:
        kwargs["atol"] = 0.0
    return kwargs


@register
class LibraryCG(Solver):
    """Unpreconditioned CG from ``backend.splinalg.cg``.

    Iterations are counted through the callback, which both libraries call once per
    iteration. On the GPU cupyx compares the residual on the host every iteration, one
    synchronisation each; ``pcg-jacobi`` avoids that.
    """

    name = "cg"

    def _solve(
        self, backend: Any, A: Any, b: Any, x0: Any, rtol: float, maxiter: int, bnorm: float
    ) -> Outcome:
        count = 0

        def callback(_xk: Any) -> None:
            nonlocal count
            count += 1

        cg = backend.splinalg.cg
        # Copy x0: the caller's guess must survive, and not every version copies it.
        x0 = None if x0 is None else x0.copy()
        # SciPy stops before iterating when the start already meets the tolerance, cupyx
        # only after one iteration; checking here gives both backends the same answer
        # (and a warm start that is already converged costs one SpMV, not a CG step).
        if x0 is not None:
            r0 = b - A @ x0
            if float(backend.xp.sqrt(backend.xp.vdot(r0, r0)).real) <= rtol * bnorm:
                return Outcome(x0, 0, True)
        x, info = cg(A, b, x0=x0, maxiter=maxiter, callback=callback, **tolerance_kwargs(cg, rtol))
        return Outcome(x, count, info == 0)
