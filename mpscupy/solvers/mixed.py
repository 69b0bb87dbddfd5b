"""``pcg-mixed``: the float64 solution of the PPE (eq. 8-9) from float32-valued CG solves.

Defect correction (iterative refinement). With A the float64 pressure matrix and A32 the same
matrix with its off-diagonal values rounded to float32 (what ``ppe_values=float32`` assembles):

    r_k = b - A x_k                       (float64 matrix, float64 vectors: the true residual)
    stop when ||r_k|| <= rtol ||b||      (the criterion of every solver; no recursive drift)
    A32 e_k = r_k  to  ||r_k - A32 e_k|| <= max(inner_rtol ||r_k||, rtol ||b|| / 2)
    x_{k+1} = x_k + e_k

The inner solves are :class:`~mpscupy.solvers.pcg.JacobiPCG`'s loop (the fused kernels
``matvec_dot``, ``cg_update`` and ``cg_direction`` where the backend has them, else the plain
array expressions), with the preconditioner 1 / diag(A), which A32 shares. Every vector and sum
stays float64; only the matrix values streamed by the inner SpMVs are float32, 8 bytes an
off-diagonal entry (4-byte column, 4-byte value) instead of 12. Each step contracts the true
residual by about max(inner_rtol, f), where the floor f = ||(A - A32) e|| / ||r|| is bounded by about
the values' rounding (6e-8) times the condition of the preconditioned matrix; measured f = 7e-9
and 2e-8 on a 2D dam-break and a 3D drop system, so the refinement reaches the float64 solution
(to rtol) in two steps. Restarting CG loses its Krylov space, so the inner iterations add up to
more than one float64 CG takes; a tight inner tolerance (default 1e-6, well above f) keeps the
second step short, and no inner solve goes further than half the final tolerance, which is all
the outer test asks. Measured on the CPU (docs/results/performance.md, "Mixed-precision pressure
solve"): 7% more iterations than pcg-jacobi on the 3D jets, 16% and 29% on the 2D and 3D dam
breaks at rtol 1e-8.

Memory: the solver keeps the operator it is given and makes a float32 copy of its values for
the solve (4 more bytes an entry while it runs; the copy shares the columns and the diagonal).
That is the default because the outer products are then the stored float64 SpMV, the fastest
exact product (the recomputing one took twice as long on a GPU), and the copy, one pass over the
values (about one SpMV's traffic), is freed after the solve.
With ``ppe_values=free`` the outer residuals use the recomputed float64 values and the copy is the
only stored set of values, 8 bytes an entry in all against 12 for ``float64``; its values are
computed by the array expressions of :meth:`~mpscupy.ppe.PPEFreeOperator.values`, which on a GPU
cost more than the copy of stored values. A library CSR matrix (scipy, cupyx) is copied with its
off-diagonal values rounded to float32 and kept in float64, the same matrix as the operator's
A32 (the kernels widen float32 values exactly), so every backend and matrix type computes the
same iterates; there the copy saves no bytes, it only makes the method the same everywhere.

Options (defaults in :mod:`mpscupy.params`, ``mixed_inner_rtol`` and ``mixed_max_outer``, so a
run sets them with ``--set``): ``inner_rtol`` in (0, 1), ``max_outer`` the refinement steps
before the solve is reported not converged, ``check_every`` and ``fused`` as for ``pcg-jacobi``.
``SolveResult.iterations`` is the sum of the inner iterations (each one SpMV with A32) and
``SolveResult.outer_iterations`` the refinement steps (each followed by one SpMV with A; one
more, the warm start's residual, comes first, as in ``pcg-jacobi``); the residual reported is
the last outer one, so :meth:`Solver.solve` computes no other. It is a solver of its own, not an
option of ``pcg-jacobi``, so that ``--solver pcg-mixed`` (and a config's ``[run] solver``, and
``bench_backends.py --solvers``) select it as they select the others. The solve fails (not converged) when a
step does not reduce the true residual, on a non-finite residual, after ``max_outer`` steps or
once the inner iterations reach ``maxiter``.
"""

from __future__ import annotations

import math
from typing import Any

from mpscupy.errors import InputError
from mpscupy.params import NUMERICS
from mpscupy.solvers.base import Outcome, Solver, register
from mpscupy.solvers.pcg import JacobiPCG, _Diagonal


@register
class MixedPCG(Solver):
    """Jacobi-PCG on float32 matrix values inside a float64 defect correction (module docstring)."""

    name = "pcg-mixed"
    accepts_operator = True
    #: constructor options whose defaults are run parameters (PressureSolve passes them)
    param_options = {"inner_rtol": "mixed_inner_rtol", "max_outer": "mixed_max_outer"}

    def __init__(
        self,
        inner_rtol: float | None = None,
        max_outer: int | None = None,
        check_every: int | None = None,
        fused: bool = True,
    ) -> None:
        inner_rtol = NUMERICS["mixed_inner_rtol"].default if inner_rtol is None else inner_rtol
        max_outer = NUMERICS["mixed_max_outer"].default if max_outer is None else max_outer
        try:
            inner_rtol = float(inner_rtol)
        except (TypeError, ValueError):
            inner_rtol = math.nan
        if not (0.0 < inner_rtol < 1.0):
            raise InputError(f"pcg-mixed: inner_rtol must be in (0, 1), got {inner_rtol!r}")
        if isinstance(max_outer, bool) or not isinstance(max_outer, int) or max_outer < 1:
            raise InputError(f"pcg-mixed: max_outer must be a positive integer, got {max_outer!r}")
        self.inner_rtol, self.max_outer = inner_rtol, max_outer
        try:
            self._pcg = JacobiPCG(check_every=check_every, fused=fused)
        except InputError as exc:
            raise InputError(str(exc).replace("pcg-jacobi", "pcg-mixed")) from None

    def _solve(
        self, backend: Any, A: Any, b: Any, x0: Any, rtol: float, maxiter: int, bnorm: float
    ) -> Outcome:
        xp = backend.xp
        every = self._pcg.check_interval(backend)
        dtype = xp.result_type(A.dtype, b.dtype, xp.float32)
        A32 = float32_valued(backend, A)
        diag = _Diagonal(backend, A, self.name)
        x = xp.zeros(b.shape[0], dtype=dtype) if x0 is None else x0.astype(dtype, copy=True)
        r = b.astype(dtype, copy=True) if x0 is None else b - A @ x
        # the diagonal's check rides on the first residual's transfer
        rnorm, n_bad = backend.scalars_to_host(xp.linalg.norm(r), diag.n_bad)
        dinv = diag.inverse(n_bad)
        target = rtol * bnorm
        total = outer = 0
        last = math.inf
        while True:
            if rnorm <= target:
                return Outcome(x, total, True, residual=rnorm / bnorm, outer=outer)
            if outer == self.max_outer or total >= maxiter or not math.isfinite(rnorm) or rnorm >= last:
                return Outcome(x, total, False, residual=rnorm / bnorm, outer=outer)
            # The inner solve needs no more than the final tolerance, with a margin for the
            # rounding of A32 against A, which the next true residual adds.
            goal = max(self.inner_rtol * rnorm, 0.5 * target)
            e = xp.zeros_like(x)
            # the inner loop updates r in place into r - A32 e; the true one is recomputed below
            out = self._pcg._iterate(backend, A32, e, r, dinv, goal * goal, maxiter - total, every)
            total += int(out.iterations)
            outer += 1
            x += e
            r = b - A @ x
            last, rnorm = rnorm, backend.scalars_to_host(xp.linalg.norm(r))[0]


def float32_valued(backend: Any, A: Any) -> Any:
    """A with its off-diagonal values rounded to float32, the diagonal kept (``ppe_values=float32``'s
    matrix): a :class:`~mpscupy.ppe.PPEOperator` with float32 values for an operator, a float64
    CSR of the backend holding the rounded values for a library matrix."""
    if hasattr(A, "with_float32_values"):
        return A.with_float32_values()
    xp = backend.xp
    indptr, indices = A.indptr, A.indices
    rows = xp.searchsorted(indptr[1:], xp.arange(int(indices.shape[0])), side="right")
    data = xp.where(indices == rows, A.data, A.data.astype(xp.float32).astype(A.data.dtype))
    return backend.sparse.csr_matrix((data, indices.copy(), indptr.copy()), shape=A.shape)
