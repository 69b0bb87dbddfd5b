"""Pluggable solvers for the MPS pressure Poisson equation A p = b (A sparse SPD, backend CSR).

============  ==================================================================
name          method
============  ==================================================================
cg            the library's CG (``scipy`` / ``cupyx.scipy.sparse.linalg.cg``)
pcg-jacobi    our Jacobi-preconditioned CG in ``backend.xp``, few host syncs (GPU)
pcg-mixed     pcg-jacobi on float32 matrix values inside a float64 defect correction
amg           pyamg smoothed aggregation as the preconditioner of CG, on the host
direct        sparse direct ``spsolve`` (the reference)
============  ==================================================================

``get_solver(name, **options).solve(backend, A, b, x0, rtol, maxiter)`` returns a
:class:`SolveResult`; :func:`check_converged` turns non-convergence into
:class:`mpscupy.errors.SolverNotConverged`.
"""

from __future__ import annotations

from mpscupy.solvers.base import (
    Outcome,
    Solver,
    SolveResult,
    available_solvers,
    check_converged,
    default_maxiter,
    get_solver,
    register,
    solver_class,
)

__all__ = [
    "Outcome",
    "SolveResult",
    "Solver",
    "available_solvers",
    "check_converged",
    "default_maxiter",
    "get_solver",
    "register",
    "solver_class",
]
