"""Interface shared by the NumPy and CuPy backends."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any


class BackendUnavailable(RuntimeError):
    """The requested backend cannot run on this machine."""


class Backend:
    """Everything that differs between array libraries, in one object.

    Attributes
    ----------
    name : "numpy" or "cupy".
    xp : the array module.
    sparse : ``scipy.sparse`` or ``cupyx.scipy.sparse``.
    splinalg : the matching ``sparse.linalg`` module.
    csgraph : ``scipy.sparse.csgraph`` or ``None`` where the GPU library lacks it.
    device_name : human-readable name of the device that computes.
    """

    name: str = "base"
    xp: Any = None
    sparse: Any = None
    splinalg: Any = None
    csgraph: Any = None
    device_name: str = "unknown"
    is_gpu: bool = False
    #: the CUDA kernels (:mod:`mpscupy.backends.cuda_kernels`) behind the fused operations of
    #: :attr:`ops` and the fused CG loop; None: everything runs on the reference
    kernels: Any = None
    #: cells of edge radius / cell_split in the cell-list search (neighbors.find_pairs): at 2 a
    #: 3D search reads about half the candidates of 1 (measured: benchmarks/profiling.py neighbors)
    cell_split: int = 2
    #: calls of :meth:`to_host` so far (:meth:`scalars_to_host` is one), counted alike on every
    #: backend: on a GPU each is a synchronisation with the host, so tests bound them per step
    transfers: int = 0

    @property
    def ops(self) -> Any:
        """The pair operations of the MPS step (:class:`~mpscupy.backends.pair_ops.Ops`): each
        a fused kernel where this backend has one, else the reference in plain ``xp``."""
        from mpscupy.backends.pair_ops import Ops

        return Ops(self)

    # -- transfers -----------------------------------------------------------------
    def asarray(self, a: Any, dtype: Any = None) -> Any:
        """Array on this backend's device (no copy where it is already there)."""
        return self.xp.asarray(a, dtype=dtype)

    def to_host(self, a: Any) -> Any:
        """NumPy copy of ``a`` (identity for host arrays); adds one to :attr:`transfers`."""
        raise NotImplementedError

    def synchronize(self) -> None:
        """Wait until queued device work is done (no-op on the CPU)."""

    def scalars_to_host(self, *values: Any) -> list[float]:
        """Fetch several device scalars with one transfer, as Python floats."""
        xp = self.xp
        if not values:
            return []
        packed = xp.stack([xp.asarray(v, dtype=xp.float64).reshape(()) for v in values])
        return [float(v) for v in self.to_host(packed)]

    # -- reductions over pairs -------------------------------------------------------
    def segment_sum(self, index: Any, values: Any, n: int) -> Any:
        """out[k] = sum of values[m] with index[m] == k; values may be (M,) or (M, c)."""
        xp = self.xp
        if values.ndim == 1:
            return xp.bincount(index, weights=values, minlength=n)[:n]
        cols = [xp.bincount(index, weights=values[:, c], minlength=n)[:n] for c in range(values.shape[1])]
        return xp.stack(cols, axis=1)

    def row_dot(self, a: Any, b: Any) -> Any:
        """sum_k a[m, k] b[m, k] for (M, d) arrays: the dot product of each pair's vectors."""
        return (a * b).sum(axis=1)

    def scatter_add(self, out: Any, index: Any, values: Any) -> None:
        """out[index] += values with repeated indices accumulated (numpy.add.at semantics)."""
        raise NotImplementedError

    def segment_min(self, index: Any, values: Any, n: int, initial: Any) -> Any:
        """out[k] = min(initial[k], min of values[m] with index[m] == k)."""
        raise NotImplementedError

    # -- sparse --------------------------------------------------------------------
    def csr(self, data: Any, indices: Any, indptr: Any, shape: tuple[int, int]) -> Any:
        """CSR matrix in this backend's sparse format."""
        return self.sparse.csr_matrix((data, indices, indptr), shape=shape)

    def coo_to_csr(self, data: Any, row: Any, col: Any, shape: tuple[int, int]) -> Any:
        """CSR matrix from triplets; duplicate entries are summed."""
        m = self.sparse.coo_matrix((data, (row, col)), shape=shape).tocsr()
        m.sum_duplicates()
        return m

    def bounds(self, x: Any) -> tuple[Any, Any]:
        """Per-axis minimum and maximum of an (N, d) array, as host arrays (one transfer).

        A reduction along axis 0 of an (N, 3) array gets one block per output on the GPU (3
        blocks: 0.9 ms at 547k particles on an H100); reducing 1024 row blocks first keeps the
        device busy, and costs nothing on the CPU.
        """
        xp = self.xp
        n, rows = int(x.shape[0]), 1024
        if n >= 4 * rows:
            m = (n // rows) * rows
            head = x[:m].reshape(rows, m // rows, x.shape[1])
            lo = xp.concatenate([head.min(axis=1), x[m:]]).min(axis=0)
            hi = xp.concatenate([head.max(axis=1), x[m:]]).max(axis=0)
        else:
            lo, hi = x.min(axis=0), x.max(axis=0)
        both = self.to_host(xp.stack([lo, hi]))
        return both[0], both[1]

    # -- timing --------------------------------------------------------------------
    @contextmanager
    def timed(self, sink: dict[str, float], key: str) -> Iterator[None]:
        """Accumulate the wall time of the block into ``sink[key]``.

        The device is synchronised on both sides so that asynchronous GPU work is
        charged to the stage that queued it; this costs one sync per stage, which
        is why per-stage timing can be switched off for production runs.
        """
        self.synchronize()
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.synchronize()
            sink[key] = sink.get(key, 0.0) + time.perf_counter() - t0

    def settle_timings(self) -> None:
        """Write into their sinks the stage times that :meth:`timed` left pending (a backend that
        times with device events); the wall-clock version here has none."""

    def memory_info(self) -> dict[str, float]:
        """Bytes in use on the device (empty on the CPU)."""
        return {}

    def device_free_bytes(self) -> float | None:
        """Bytes the device can still give this process (None on the CPU, whose free memory
        :mod:`mpscupy.resources` reads from the operating system)."""
        return None

    def __repr__(self) -> str:
        return f"<Backend {self.name} on {self.device_name}>"
