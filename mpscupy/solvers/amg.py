"""``amg``: CG preconditioned by a pyamg smoothed-aggregation V-cycle, on the host."""

from __future__ import annotations

import time
from typing import Any

import scipy.sparse.linalg

from mpscupy.errors import InputError
from mpscupy.solvers.base import Outcome, Solver, register
from mpscupy.solvers.cg import tolerance_kwargs


def _import_pyamg() -> Any:
    # Lazy, so that ``import mpscupy.solvers`` and the other solvers work without pyamg.
    try:
        import pyamg
    except ImportError:
        raise InputError("solver 'amg' needs pyamg (pip install pyamg)") from None
    return pyamg


@register
class AMGSolver(Solver):
    """SciPy CG with ``M = ml.aspreconditioner(cycle)`` from ``pyamg.smoothed_aggregation_solver``.

    The hierarchy is rebuilt on every call: the MPS matrix changes every time step.
    ``iterations`` counts the Krylov iterations (one V-cycle each). pyamg runs on the
    host only, so on the GPU backend A, b and x0 are copied to the host and x back;
    those copies are timed into ``transfer_seconds``.

    Options: ``cycle`` ("V", "W", "F"); any further keyword goes to
    ``pyamg.smoothed_aggregation_solver`` (e.g. ``max_coarse=``, ``strength=``).
    """

    name = "amg"

    def __init__(self, cycle: str = "V", **setup_options: Any) -> None:
        self.cycle = cycle
        self.setup_options = setup_options

    def _solve(
        self, backend: Any, A: Any, b: Any, x0: Any, rtol: float, maxiter: int, bnorm: float
    ) -> Outcome:
        pyamg = _import_pyamg()
        splinalg = scipy.sparse.linalg  # pyamg works on host arrays whatever the backend
        backend.synchronize()
        t0 = time.perf_counter()
        A_host = A.get() if hasattr(A, "get") else A
        b_host = backend.to_host(b)
        x0_host = None if x0 is None else backend.to_host(x0).copy()
        transfer = time.perf_counter() - t0 if backend.is_gpu else 0.0

        ml = pyamg.smoothed_aggregation_solver(A_host, **self.setup_options)
        count = 0

        def callback(_xk: Any) -> None:
            nonlocal count
            count += 1

        # Measured on a 2D 5-point Poisson matrix of 40,000 unknowns (rtol 1e-8, 8 iterations
        # either way, 2-core host, best of 40 interleaved runs): SciPy cg with M took 83 ms,
        # ml.solve(accel="cg") 107 ms (pyamg's CG also recomputes r = b - A x every 8 steps).
        # The setup, about 230 ms, is the same for both and dominates either.
        M = ml.aspreconditioner(cycle=self.cycle)
        x_host, info = splinalg.cg(
            A_host,
            b_host,
            x0=x0_host,
            maxiter=maxiter,
            M=M,
            callback=callback,
            **tolerance_kwargs(splinalg.cg, rtol),
        )

        if backend.is_gpu:
            t0 = time.perf_counter()
            x = backend.asarray(x_host)
            backend.synchronize()
            transfer += time.perf_counter() - t0
        else:
            x = x_host
        return Outcome(x, count, info == 0, transfer)
