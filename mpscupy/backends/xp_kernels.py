"""The fused-kernel interface written in plain ``backend.xp``: the reference for the CUDA kernels.

The step, the physics stages and ``pcg-jacobi`` call ``backend.kernels`` (when a backend
has them and ``fast_kernels`` is on) instead of building pair-sized temporaries. The CUDA
implementation lives in :mod:`mpscupy.backends.cupy_backend`; this class computes the same
quantities, argument for argument, with array operations, so that

* the tests check the CUDA kernels against it on the GPU, and
* the CPU tests exercise the whole fast path (PPE operator, fused CG loop, the step's
  fused branch) on NumPy, where CUDA is not available.

Array conventions are those of :mod:`mpscupy.backends.cuda_source`.
"""

from __future__ import annotations

from typing import Any


class XpKernels:
    """Fused MPS kernels as array expressions on ``backend``."""

    name = "xp"

    def __init__(self, backend: Any) -> None:
        self.bk = backend
        self.xp = backend.xp

    # -- helpers -------------------------------------------------------------------
    def _rows(self, indptr: Any, first: int, count: int) -> tuple[Any, Any]:
        """(pair slice start, local row of each pair) for rows first .. first + count."""
        xp = self.xp
        k0 = int(self.bk.to_host(indptr[first]))
        k1 = int(self.bk.to_host(indptr[first + count]))
        local = indptr[first : first + count + 1] - k0
        row = xp.searchsorted(local, xp.arange(k1 - k0), side="right") - 1
        return k0, row.astype(xp.int64), k1

    def _weight(self, r: Any, re: float, rmin: float) -> Any:
        xp = self.xp
        return xp.where(r < re, re / xp.maximum(r, rmin) - 1.0, 0.0)

    # -- explicit stages (eq. 6, 16-18) ------------------------------------------------
    def viscosity(self, u, indptr, J, R, nb, nf, dim, re, rmin, coef):  # noqa: ANN001, ANN201
        """coef sum_j (u_j - u_i) w(r, re) for fluid rows i = nb .. nb + nf (eq. 6)."""
        k0, row, k1 = self._rows(indptr, nb, nf)
        j, r = J[k0:k1], R[k0:k1]
        w = self._weight(r, re, rmin)
        du = u[j] - u[nb + row]
        return coef * self.bk.segment_sum(row, du * w[:, None], nf)

    def collision(self, x, u, indptr, J, nb, nf, dim, dist, coef):  # noqa: ANN001, ANN201
        """Collision model (physics/collision.py) over the rows of fluid i = nb .. nb + nf at
        positions x, velocities u: -sum_j e coef share v for approaching pairs, 0 < r < dist."""
        xp = self.xp
        k0, row, k1 = self._rows(indptr, nb, nf)
        j = J[k0:k1]
        dx = x[j] - x[nb + row]
        r = xp.sqrt((dx * dx).sum(axis=1))
        close = (r < dist) & (r > 0)
        e = dx / xp.where(close, r, 1.0)[:, None]
        v = ((u[nb + row] - u[j]) * e).sum(axis=1)
        share = xp.where(j >= nb, 0.5, 1.0)
        mag = xp.where(close & (v > 0), coef * share * v, 0.0)
        return -self.bk.segment_sum(row, e * mag[:, None], nf)

    def st_raw(self, x, indptr, J, R, nb, nf, dim, re, l0, scale):  # noqa: ANN001, ANN201
        """-scale sum_j (r - l0)(r - re) e_ij over fluid j, 0 < r < re (eq. 16-17)."""
        xp = self.xp
        k0, row, k1 = self._rows(indptr, nb, nf)
        j, r = J[k0:k1], R[k0:k1]
        ok = (j >= nb) & (r < re) & (r > 0)
        rs = xp.where(ok, r, 1.0)
        e = (x[j] - x[nb + row]) / rs[:, None]
        mag = xp.where(ok, (r - l0) * (r - re), 0.0)
        return -scale * self.bk.segment_sum(row, e * mag[:, None], nf)

    def st_smooth(self, f, x, indptr, J, R, nb, nf, dim, re, re_s, rmin, coef):  # noqa: ANN001, ANN201
        """f_i + coef sum_j ((f_j - f_i) . e) e w(r, re_s) over fluid j, 0 < r < min(re, re_s) (eq. 18)."""
        xp = self.xp
        k0, row, k1 = self._rows(indptr, nb, nf)
        j, r = J[k0:k1], R[k0:k1]
        near = (j >= nb) & (r < re) & (r > 0) & (r < re_s)
        rs = xp.where(near, r, 1.0)
        e = (x[j] - x[nb + row]) / rs[:, None]
        w = xp.where(near, self._weight(r, re_s, rmin), 0.0)
        jl = xp.where(near, j - nb, 0)
        proj = ((f[jl] - f[row]) * e).sum(axis=1) * w
        return f + coef * self.bk.segment_sum(row, e * proj[:, None], nf)

    # -- number density, PPE -----------------------------------------------------------
    def density(self, x, indptr, J, row0, m, dim, re, rmin):  # noqa: ANN001, ANN201
        """n_i = sum_j w(|x_j - x_i|, re) for rows i = row0 .. row0 + m (eq. 4)."""
        xp = self.xp
        k0, row, k1 = self._rows(indptr, row0, m)
        dx = x[J[k0:k1]] - x[row0 + row]
        r = xp.sqrt((dx * dx).sum(axis=1))
        return self.bk.segment_sum(row, self._weight(r, re, rmin), m)

    def ppe_build(
        self,
        x,
        indptr,
        J,
        row0,
        m,
        dim,
        surface,
        n_star,
        re,
        rmin,
        c,
        alpha,
        relax,
        n0,
        f32=False,
        values=True,
    ):  # noqa: ANN001, ANN201
        """Compact CSR (offsets, col, val) of the off-diagonal PPE entries, diag and b (eq. 8).

        ``f32``: val in float32 (rounded once; the products in :meth:`matvec` are float64);
        ``values=False``: val None (the columns for :meth:`matvec_free`)."""
        xp = self.xp
        k0, row, k1 = self._rows(indptr, row0, m)
        jl = J[k0:k1].astype(xp.int64) - row0
        jc = xp.maximum(jl, 0)
        dx = x[row0 + jc] - x[row0 + row]
        r = xp.sqrt((dx * dx).sum(axis=1))
        w = self._weight(r, re, rmin)
        unknown = ~surface
        ok = unknown[row] & (jl >= 0) & (w > 0)
        s = self.bk.segment_sum(row, xp.where(ok, w, 0.0), m)
        d = s * c + alpha
        isolated = d <= 0
        diag = xp.where(unknown, xp.where(isolated, 1.0, d), 1.0)
        b = xp.where(unknown & ~isolated, relax * (n_star - n0) / n0, 0.0)
        keep = ok & unknown[jc]
        counts = self.bk.segment_sum(row, keep.astype(xp.float64), m).astype(xp.int64)
        offsets = xp.zeros(m + 1, dtype=xp.int64)
        xp.cumsum(counts, out=offsets[1:])
        val = -c * w[keep]
        if not values:
            val = None
        elif f32:
            val = val.astype(xp.float32)
        return offsets, jl[keep].astype(xp.int32), val, diag, b

    def free_values(self, x, offsets, col, row0, re, rmin, c):  # noqa: ANN001, ANN201
        """(row, values): each stored entry's row and its value -c w(r_ij) recomputed from x with
        :meth:`ppe_build`'s expressions (the same bits; ``ppe_values=free``)."""
        xp = self.xp
        row = xp.searchsorted(offsets[1:], xp.arange(int(col.shape[0])), side="right")
        jl = col.astype(xp.int64)
        dx = x[row0 + jl] - x[row0 + row]
        return row, -c * self._weight(xp.sqrt((dx * dx).sum(axis=1)), re, rmin)

    def matvec_free(self, x, offsets, col, row0, dim, re, rmin, c, diag, v, out):  # noqa: ANN001, ANN201
        """out = diag v + sum over the stored columns of (-c w(r_ij)) v_j (:meth:`free_values`)."""
        row, val = self.free_values(x, offsets, col, row0, re, rmin, c)
        out[...] = diag * v + self.bk.segment_sum(row, val * v[col], int(diag.shape[0]))
        return out

    def matvec_free_dot(self, x, offsets, col, row0, dim, re, rmin, c, diag, v, out, ws):  # noqa: ANN001, ANN201
        """:meth:`matvec_free`; returns v . out."""
        self.matvec_free(x, offsets, col, row0, dim, re, rmin, c, diag, v, out)
        return self.xp.dot(v, out)

    def matvec(self, offsets, col, val, diag, v, out):  # noqa: ANN001, ANN201
        """out = diag v + (offsets, col, val) v."""
        xp = self.xp
        m = int(diag.shape[0])
        nnz = int(col.shape[0])
        row = xp.searchsorted(offsets[1:], xp.arange(nnz), side="right")
        out[...] = diag * v + self.bk.segment_sum(row, val * v[col], m)
        return out

    # -- conjugate gradient ------------------------------------------------------------
    def cg_workspace(self, n: int) -> dict:
        """The loop's state {good, running, iterations} and its last r . r (no reduction buffers
        are needed here)."""
        xp = self.xp
        return {"state": xp.asarray([1, 1, 0], dtype=xp.int32), "rr": xp.full(1, xp.inf)}

    def matvec_dot(self, offsets, col, val, diag, v, out, ws):  # noqa: ANN001, ANN201
        """out = A v; returns v . out. (The CUDA kernel skips the work once the loop has stopped;
        here it is done anyway: the update below then leaves x, r and p as they are.)"""
        self.matvec(offsets, col, val, diag, v, out)
        return self.xp.dot(v, out)

    def cg_update(self, p, Ap, dinv, rz, pAp, x, r, z, ws, threshold=-1.0):  # noqa: ANN001, ANN201
        """alpha = rz/pAp unless broken down; x += alpha p; r -= alpha Ap; z = dinv r.

        Returns (r . z, r . r) of the updated vectors: the next rz and the convergence check.
        While ``ws["state"]`` says the loop runs, counts the iteration and stops the loop once
        r . r <= threshold, on a breakdown (p . Ap <= 0, also clearing "good") or on NaN; once
        stopped, nothing changes. Written without a host transfer, like the CUDA kernel.
        """
        xp = self.xp
        st = ws["state"]
        live = st[1:2] != 0
        good = (st[0:1] != 0) & (pAp > 0)
        act = live & good
        alpha = xp.where(act, rz / xp.where(act, pAp, 1.0), 0.0)
        x += alpha * p
        r -= alpha * Ap
        if dinv is not None:
            xp.multiply(dinv, r, out=z)
        rz_new, rr = xp.dot(r, z), xp.dot(r, r)
        st[2:3] += live.astype(st.dtype)
        st[0:1] = xp.where(live & ~good, 0, st[0:1])
        st[1:2] = xp.where(live & (~good | ~(rr > threshold)), 0, st[1:2])
        ws["rr"][...] = xp.where(live, rr, ws["rr"])
        return rz_new, rr

    def cg_direction(self, z, rz_new, rz_old, p, ws):  # noqa: ANN001, ANN201
        """p = z + beta p with beta = rz_new / rz_old (1 when rz_old is 0), unless stopped."""
        xp = self.xp
        beta = rz_new / xp.where(rz_old > 0, rz_old, 1.0)
        p[...] = xp.where(ws["state"][1:2] != 0, z + beta * p, p)

    # -- pressure gradient (eq. 5) -----------------------------------------------------
    def pressure_gradient(self, x, p, indptr, J, nb, nd, nf, dim, re, rmin, use_min, coef):  # noqa: ANN001, ANN201
        """grad p with p_hat = min(p_i, min_j p_j) (or p_i), and each row's closest fluid pair."""
        xp = self.xp
        k0, row, k1 = self._rows(indptr, nb, nf)
        if k1 == k0:
            return xp.zeros((nf, dim)), xp.full(nf, xp.inf), xp.full(nf, -1, dtype=xp.int32)
        j = J[k0:k1]
        dx = x[j] - x[nb + row]
        r = xp.sqrt((dx * dx).sum(axis=1))
        g_ok = (j >= nd) & (r < re)
        w = xp.where(g_ok, self._weight(r, re, rmin), 0.0)
        p_i = p[nb : nb + nf]
        if use_min:
            p_hat = self.bk.segment_min(row, xp.where(g_ok, p[j], xp.inf), nf, p_i)
        else:
            p_hat = p_i
        cf = (p[j] - p_hat[row]) * w / xp.maximum(r * r, rmin * rmin)
        grad = coef * self.bk.segment_sum(row, dx * cf[:, None], nf)
        rf = xp.where(j >= nb, r, xp.inf)
        rmin_row = self.bk.segment_min(row, rf, nf, xp.full(nf, xp.inf))
        # index of the closest fluid neighbour: the first pair of the row at that distance
        hit = (rf == rmin_row[row]) & xp.isfinite(rf)
        first = self.bk.segment_min(row, xp.where(hit, xp.arange(k1 - k0), k1 - k0), nf, xp.full(nf, k1 - k0))
        jmin_row = xp.where(first < k1 - k0, j[xp.minimum(first, k1 - k0 - 1)], -1).astype(xp.int32)
        return grad, rmin_row, jmin_row
