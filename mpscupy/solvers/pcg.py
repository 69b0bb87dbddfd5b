"""``pcg-jacobi``: preconditioned CG written once in ``backend.xp``, built for the GPU."""

from __future__ import annotations

import math
from typing import Any

from mpscupy.errors import InputError, SolverNotConverged
from mpscupy.solvers.base import Outcome, Solver, register

_PRECONDITIONERS = ("jacobi", None)


@register
class JacobiPCG(Solver):
    """Preconditioned conjugate gradient (Hestenes-Stiefel) with a Jacobi preconditioner.

    The whole loop stays on the device. Testing convergence needs ||r|| on the host, and
    on a GPU every such device-to-host transfer is a synchronisation that drains the
    queue of launched kernels; with a few small kernels per iteration that stall costs
    more than the iteration. So convergence is tested only every ``check_every``
    iterations (and at ``maxiter``). On the plain path at most ``check_every - 1``
    iterations are wasted beyond the first one that met the tolerance, and the iteration
    count is a multiple of ``check_every`` unless ``maxiter`` stops the loop (the fused
    path stops on the device; see ``fused``). The stopping test uses the
    recursively updated residual; the true residual is computed once at the end.

    Breakdown (p.Ap <= 0: the matrix is not positive definite) sets a flag on the
    device that freezes x and r at the last good iterate; the next check reports it
    as not converged, without a per-iteration sync.

    Options: ``check_every`` (default 1 on the CPU, where a check is free, and 16 on
    the GPU); ``preconditioner`` "jacobi" (default) or None for plain CG in the same loop;
    ``fused`` (default True): where the backend has fused kernels, one iteration is three
    launches (SpMV with p . Ap; the x, r, z update with r . z and r . r; the new direction),
    whose scalars (alpha, beta, the breakdown flag, the sums) never leave the device; False runs
    the plain array expressions (the reference).

    On the fused path the loop also stops on the device: the update clears a "running" flag
    once r . r meets the tolerance (or on a breakdown), and from then on the three kernels
    return at once. The iterations launched before the next host check then cost a few
    microseconds each instead of a full SpMV, and the reported count is the iterations that
    ran, the same as with ``check_every=1`` (with a library matrix, as opposed to the PPE
    operator, the SpMV itself still runs).
    """

    name = "pcg-jacobi"
    accepts_operator = True

    def __init__(
        self, check_every: int | None = None, preconditioner: str | None = "jacobi", fused: bool = True
    ) -> None:
        if check_every is not None and (int(check_every) != check_every or check_every < 1):
            raise InputError(f"pcg-jacobi: check_every must be a positive integer, got {check_every!r}")
        if preconditioner not in _PRECONDITIONERS:
            raise InputError(f"pcg-jacobi: preconditioner must be 'jacobi' or None, got {preconditioner!r}")
        self.check_every = None if check_every is None else int(check_every)
        self.preconditioner = preconditioner
        self.fused = bool(fused)

    def check_interval(self, backend: Any) -> int:
        """Iterations between host checks of convergence: ``check_every``, else 16 on a GPU and
        1 on the CPU (where a check is free)."""
        return self.check_every or (16 if backend.is_gpu else 1)

    def _solve(
        self, backend: Any, A: Any, b: Any, x0: Any, rtol: float, maxiter: int, bnorm: float
    ) -> Outcome:
        xp = backend.xp
        every = self.check_interval(backend)
        dtype = xp.result_type(A.dtype, b.dtype, xp.float32)
        diag = _Diagonal(backend, A) if self.preconditioner == "jacobi" else None
        dinv = None
        threshold = (rtol * bnorm) ** 2

        if x0 is None:
            x = xp.zeros(b.shape[0], dtype=dtype)
            r = b.astype(dtype, copy=True)
            if diag is not None:
                dinv = diag.inverse(backend.scalars_to_host(diag.n_bad)[0])
        else:
            x = x0.astype(dtype, copy=True)
            r = b - A @ x
            # the diagonal's check rides on the warm start's residual: one transfer for both
            rr0, n_bad = backend.scalars_to_host(xp.dot(r, r), 0 if diag is None else diag.n_bad)
            if diag is not None:
                dinv = diag.inverse(n_bad)
            if rr0 <= threshold:
                return Outcome(x, 0, True)
        return self._iterate(backend, A, x, r, dinv, threshold, maxiter, every)

    def _iterate(
        self, backend: Any, A: Any, x: Any, r: Any, dinv: Any, threshold: float, maxiter: int, every: int
    ) -> Outcome:
        """The CG iterations from iterate ``x`` with residual ``r = b - A x`` (both updated in
        place) until r . r <= ``threshold`` or ``maxiter``; ``dinv`` the Jacobi preconditioner or
        None. ``pcg-mixed`` runs its inner solves through this too."""
        xp = backend.xp
        # Without a preconditioner z aliases r, so the in-place update of r updates z.
        z = r if dinv is None else dinv * r
        p = z.copy()
        rz = xp.dot(r, z)
        kernels = backend.kernels if self.fused else None
        if kernels is not None:
            return self._fused(backend, kernels, A, x, r, z, p, rz, dinv, threshold, maxiter, every)
        ok = xp.asarray(True)

        it = 0
        while it < maxiter:
            Ap = A @ p
            pAp = xp.dot(p, Ap)
            ok = xp.logical_and(ok, pAp > 0)
            # Once broken down alpha is 0, so x and r stay at the last good iterate.
            alpha = xp.where(ok, rz / xp.where(ok, pAp, 1.0), 0.0)
            x += alpha * p
            r -= alpha * Ap
            if dinv is not None:
                xp.multiply(dinv, r, out=z)
            rz_new = xp.dot(r, z)
            # rz == 0 only when r == 0 (converged exactly); any finite beta then does.
            beta = rz_new / xp.where(rz > 0, rz, 1.0)
            rz = rz_new
            p *= beta
            p += z
            it += 1
            if it % every == 0 or it == maxiter:
                verdict = _verdict(backend, rz if dinv is None else xp.dot(r, r), ok, threshold)
                if verdict is not None:
                    return Outcome(x, it, verdict)
        return Outcome(x, it, False)

    @staticmethod
    def _fused(
        backend: Any,
        k: Any,
        A: Any,
        x: Any,
        r: Any,
        z: Any,
        p: Any,
        rz: Any,
        dinv: Any,
        threshold: float,
        maxiter: int,
        every: int,
    ) -> Outcome:
        """The loop above with the backend's fused kernels (same iterates to rounding)."""
        xp = backend.xp
        Ap = xp.empty_like(p)
        ws = k.cg_workspace(int(p.shape[0]))
        state = ws["state"]  # {good, running, iterations}, kept on the device by cg_update
        # an operator's SpMV also gives p . Ap; a library matrix needs a separate dot
        matvec_dot = getattr(A, "matvec_dot", None)
        it = done = 0
        while it < maxiter:
            if matvec_dot is not None:
                pAp = matvec_dot(p, Ap, ws)
            else:
                Ap = A @ p
                pAp = xp.dot(p, Ap)
            # updates x, r, z and returns r . z and r . r of the new vectors, computed in passing;
            # stops the loop on the device once r . r <= threshold
            rz_new, _ = k.cg_update(p, Ap, dinv, rz, pAp, x, r, z, ws, threshold)
            k.cg_direction(z, rz_new, rz, p, ws)
            rz = rz_new
            it += 1
            if it % every == 0 or it == maxiter:
                # the iterations that ran, not those launched: the device stopped at the first
                # that met the tolerance
                rr, good, done = backend.scalars_to_host(ws["rr"], state[0], state[2])
                verdict = _judge(rr, good, threshold)
                if verdict is not None:
                    return Outcome(x, int(done), verdict)
        return Outcome(x, int(done), False)


def _verdict(backend: Any, rr: Any, ok: Any, threshold: float) -> bool | None:
    """One host check of the loop (:func:`_judge`); ``rr`` and the breakdown flag ``ok``
    arrive in one transfer."""
    return _judge(*backend.scalars_to_host(rr, ok), threshold)


def _judge(rr: float, ok: float, threshold: float) -> bool | None:
    """True converged (r.r <= threshold), False broken down or non-finite, None go on."""
    if rr <= threshold:
        return True
    if not ok or not math.isfinite(rr):
        return False
    return None


class _Diagonal:
    """1 / diag(A) for the Jacobi preconditioner, and the count of entries that are not positive
    (NaN included), left on the device for the caller to fetch with another scalar."""

    def __init__(self, backend: Any, A: Any, solver: str = "pcg-jacobi") -> None:
        xp = backend.xp
        self.backend, self.d, self.solver = backend, A.diagonal(), solver
        self.bad = xp.logical_not(self.d > 0)  # also catches NaN
        self.n_bad = xp.count_nonzero(self.bad)

    def inverse(self, n_bad: float) -> Any:
        """1 / diag(A), once ``n_bad`` (fetched) says every entry is positive; else raise
        :class:`SolverNotConverged` naming the first bad row."""
        count = int(n_bad)
        if count:
            xp = self.backend.xp
            first = int(self.backend.scalars_to_host(xp.argmax(self.bad))[0])
            value = self.backend.scalars_to_host(self.d[first])[0]
            raise SolverNotConverged(
                f"pressure solve ({self.solver}): {count} diagonal entr{'y is' if count == 1 else 'ies are'} "
                f"not positive (row {first}: {value:g}); the pressure matrix must be symmetric positive "
                "definite"
            )
        return 1.0 / self.d
