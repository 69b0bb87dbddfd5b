"""The interface every pressure-Poisson solver follows, the registry, and shared checks.

A solver takes a sparse symmetric positive definite matrix ``A`` in the backend's CSR
format and a right-hand side ``b`` on the backend's device, and returns a
:class:`SolveResult`. :meth:`Solver.solve` does the bookkeeping shared by all of them
(validation, the ``b == 0`` and empty cases, timing, the true residual) and leaves the
solve proper to :meth:`Solver._solve`.
"""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass
from typing import Any, NamedTuple

from mpscupy.errors import InputError, SolverNotConverged

#: Modules that register the built-in solvers, in the order they are listed to users.
_BUILTIN_MODULES = ("cg", "pcg", "mixed", "amg", "direct")

_REGISTRY: dict[str, type[Solver]] = {}


@dataclass
class SolveResult:
    """Outcome of one pressure solve.

    ``residual`` is the true relative residual ||b - A x|| / ||b||, computed once at the
    end with one SpMV (0 when b == 0); ``seconds`` is the wall time of the whole call with
    the device synchronised on both sides; ``transfer_seconds`` is the part of it spent
    copying between host and device (only the amg solver on the GPU copies).
    ``outer_iterations`` counts the refinement steps of a two-level method (``pcg-mixed``,
    whose ``iterations`` are then the inner iterations of all steps together); 0 for the others.
    """

    x: Any
    iterations: int
    residual: float
    seconds: float
    converged: bool
    transfer_seconds: float = 0.0
    solver: str = ""
    outer_iterations: int = 0


class Outcome(NamedTuple):
    """What :meth:`Solver._solve` hands back to :meth:`Solver.solve`."""

    x: Any
    iterations: int
    ok: bool  # the method's own verdict (library info == 0, recursive residual reached)
    transfer_seconds: float = 0.0
    #: the true relative residual of ``x``, where the method has just computed it with A itself
    #: (pcg-mixed's outer loop): :meth:`Solver.solve` then spares its own SpMV
    residual: float | None = None
    outer: int = 0


def default_maxiter(n: int) -> int:
    """Iteration limit used when ``maxiter`` is None: max(1000, n).

    Unpreconditioned CG needs O(sqrt(cond)) iterations, which for the MPS pressure matrix
    stays far below n once n is more than a few hundred; 1000 covers the small systems.
    """
    return max(1000, int(n))


class Solver:
    """Base class: subclasses set ``name`` and implement :meth:`_solve`."""

    name: str = ""
    #: True when the method needs only ``A @ v`` and ``A.diagonal()``, so that a matrix-free
    #: operator (:class:`mpscupy.ppe.PPEOperator`) can be handed to it without building a CSR
    accepts_operator: bool = False

    def solve(
        self,
        backend: Any,
        A: Any,
        b: Any,
        x0: Any = None,
        rtol: float = 1e-8,
        maxiter: int | None = None,
    ) -> SolveResult:
        """Solve A x = b to relative residual ``rtol`` on ``backend``.

        ``x0`` is the starting guess (not modified); ``maxiter`` defaults to
        :func:`default_maxiter`. Never raises for non-convergence: inspect
        ``result.converged`` or pass the result to :func:`check_converged`.
        """
        xp = backend.xp
        if hasattr(A, "matvec_into") and not self.accepts_operator:
            A = A.tocsr()
        if not hasattr(A, "matvec_into"):
            A = _as_backend_csr(backend, A)
        n = A.shape[0]
        rtol = _check_rtol(rtol)
        maxiter = default_maxiter(n) if maxiter is None else _check_maxiter(maxiter)
        backend.synchronize()
        t0 = time.perf_counter()
        b = backend.asarray(b)
        if b.shape != (n,):
            raise InputError(f"right-hand side has shape {tuple(b.shape)}; the matrix needs ({n},)")
        if x0 is not None:
            x0 = backend.asarray(x0)
            if x0.shape != (n,):
                raise InputError(f"x0 has shape {tuple(x0.shape)}; the matrix needs ({n},)")
        dtype = xp.result_type(A.dtype, b.dtype, xp.float32)
        bnorm = backend.scalars_to_host(xp.linalg.norm(b))[0] if n else 0.0
        if bnorm == 0.0:
            # A is SPD, so A x = 0 has the single solution x = 0; nothing to iterate.
            x = xp.zeros(n, dtype=dtype)
            backend.synchronize()
            return SolveResult(x, 0, 0.0, time.perf_counter() - t0, True, 0.0, self.name)
        out = self._solve(backend, A, b, x0, rtol, maxiter, bnorm)
        residual = relative_residual(backend, A, out.x, b, bnorm) if out.residual is None else out.residual
        converged = bool(out.ok) and residual <= self.acceptable_residual(rtol)
        backend.synchronize()
        seconds = time.perf_counter() - t0
        return SolveResult(
            out.x, int(out.iterations), residual, seconds, converged, out.transfer_seconds, self.name,
            int(out.outer),
        )  # fmt: skip

    def acceptable_residual(self, rtol: float) -> float:
        """Largest true relative residual still called converged.

        The methods stop on a recursively updated residual, which drifts from the true
        one by rounding; a factor 10 tolerates the drift and still catches real failures.
        """
        return 10.0 * rtol

    def _solve(
        self, backend: Any, A: Any, b: Any, x0: Any, rtol: float, maxiter: int, bnorm: float
    ) -> Outcome:
        """The method proper, called with n >= 1 and ||b|| = bnorm > 0 and checked arguments.

        Must not modify ``x0``. The residual and the final verdict are :meth:`solve`'s.
        """
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<Solver {self.name}>"


def relative_residual(backend: Any, A: Any, x: Any, b: Any, bnorm: float) -> float:
    """||b - A x|| / bnorm, with one SpMV and one device-to-host scalar transfer."""
    xp = backend.xp
    return backend.scalars_to_host(xp.linalg.norm(b - A @ x))[0] / bnorm


def register(cls: type[Solver]) -> type[Solver]:
    """Class decorator: make ``cls`` reachable through :func:`get_solver` by ``cls.name``."""
    _REGISTRY[cls.name] = cls
    return cls


def _load_builtins() -> None:
    # Imported on first use, not at module import, so that base.py has no cycle with
    # the solver modules (they import base) and a solver module can be replaced alone.
    for mod in _BUILTIN_MODULES:
        importlib.import_module(f"mpscupy.solvers.{mod}")


def available_solvers() -> list[str]:
    """Names accepted by :func:`get_solver`, built-ins first (in the order of their modules)."""
    _load_builtins()
    # by module, not by registration: importing one solver module first (pcg-mixed imports
    # pcg) must not reorder the list users see
    order = {f"mpscupy.solvers.{m}": k for k, m in enumerate(_BUILTIN_MODULES)}
    return sorted(_REGISTRY, key=lambda n: order.get(_REGISTRY[n].__module__, len(order)))


def solver_class(name: str) -> type[Solver]:
    """The solver class registered as ``name``; an InputError listing the names if none is."""
    names = available_solvers()
    cls = _REGISTRY.get(str(name).lower())
    if cls is None:
        raise InputError(f"unknown solver {name!r}; choose one of {', '.join(names)}")
    return cls


def get_solver(name: str, **options: Any) -> Solver:
    """A solver instance by name (see :func:`available_solvers`), built with ``options``."""
    cls = solver_class(name)
    try:
        return cls(**options)
    except TypeError as exc:
        raise InputError(f"solver {cls.name!r}: bad options {sorted(options)}: {exc}") from None


def check_converged(result: SolveResult, rtol: float) -> SolveResult:
    """Return ``result`` if it converged, else raise :class:`SolverNotConverged` carrying it."""
    if not result.converged:
        outer = f" in {result.outer_iterations} refinement steps" if result.outer_iterations else ""
        raise SolverNotConverged(
            f"pressure solve ({result.solver}) did not converge: residual {result.residual:.2e} "
            f"> rtol {rtol:.1e} after {result.iterations} iterations{outer}",
            result,
        )
    return result


def _as_backend_csr(backend: Any, A: Any) -> Any:
    if not backend.sparse.issparse(A):
        # A host scipy matrix handed to the cupy backend lands here and is copied over.
        A = backend.sparse.csr_matrix(A)
    elif A.format != "csr":
        A = A.tocsr()
    if len(A.shape) != 2 or A.shape[0] != A.shape[1]:
        raise InputError(f"the pressure matrix must be square, got shape {tuple(A.shape)}")
    return A


def _check_rtol(rtol: float) -> float:
    rtol = float(rtol)
    if not (0.0 <= rtol < 1.0):
        raise InputError(f"rtol must be in [0, 1), got {rtol!r}")
    return rtol


def _check_maxiter(maxiter: int) -> int:
    if int(maxiter) != maxiter or maxiter < 1:
        raise InputError(f"maxiter must be a positive integer, got {maxiter!r}")
    return int(maxiter)
