"""CuPy backend: the only module of mpscupy that imports cupy."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import cupy as cp
import cupyx
import cupyx.scipy.sparse
import cupyx.scipy.sparse.linalg

from mpscupy.backends.base import Backend, BackendUnavailable
from mpscupy.backends.cuda_kernels import CudaKernels


def probe() -> bool:
    """True when a CUDA device answers a trivial kernel."""
    try:
        if cp.cuda.runtime.getDeviceCount() < 1:
            return False
        (cp.arange(2) + 1).sum().item()
        return True
    except Exception:
        return False


class CupyBackend(Backend):
    """Device arrays through CuPy; sparse algebra through cuSPARSE."""

    name = "cupy"
    is_gpu = True
    #: cells of edge radius (not radius / 2): once the cell table is built by binary searches
    #: (no atomics) the coarser grid's shorter walk wins, 4.44 against 4.76 ms for the 547k jets'
    #: search on an NVIDIA H200 (docs/results/performance.md); the CPU keeps 2
    cell_split = 1

    def __init__(self) -> None:
        if not probe():
            raise BackendUnavailable("backend 'cupy' needs a usable CUDA GPU, and none was found")
        self.xp = cp
        self.sparse = cupyx.scipy.sparse
        self.splinalg = cupyx.scipy.sparse.linalg
        # cupyx.scipy.sparse.csgraph needs pylibcugraph, which is often absent;
        # callers fall back to label propagation or the host when this is None.
        try:
            import cupyx.scipy.sparse.csgraph as csgraph

            csgraph.connected_components(cupyx.scipy.sparse.identity(2, format="csr"))
            self.csgraph = csgraph
        except Exception:
            self.csgraph = None
        self.kernels = CudaKernels(
            cp, cp.RawModule, lambda: int(cp.cuda.Device().attributes["MultiProcessorCount"])
        )
        self._pending: list[tuple[dict, str, Any, Any]] = []
        props = cp.cuda.runtime.getDeviceProperties(cp.cuda.Device().id)
        name = props["name"]
        self.device_name = name.decode() if isinstance(name, bytes) else str(name)

    def to_host(self, a: Any) -> Any:
        self.transfers += 1
        if isinstance(a, cp.ndarray):
            return cp.asnumpy(a)
        return a

    def synchronize(self) -> None:
        cp.cuda.get_current_stream().synchronize()

    #: True: time stages by synchronising around them (the base class's wall clock); False:
    #: by CUDA events on the stream, read once the step has ended (``settle_timings``), so
    #: that timing a stage does not stop the host from queueing the next one
    sync_timing: bool = False

    @contextmanager
    def timed(self, sink: dict[str, float], key: str) -> Iterator[None]:
        """Accumulate the block's span on the GPU's stream into ``sink[key]`` (see ``sync_timing``).

        The span runs from an event recorded before the block's first kernel to one after its
        last: the stage's own GPU work plus any time the GPU waited for the host inside it, so
        the stages still add up to the step's wall time less what lies between them.
        """
        if self.sync_timing:
            with super().timed(sink, key):
                yield
            return
        start = cp.cuda.Event()
        start.record()
        try:
            yield
        finally:
            end = cp.cuda.Event()
            end.record()
            self._pending.append((sink, key, start, end))

    def settle_timings(self) -> None:
        pending, self._pending = self._pending, []
        if pending:
            pending[-1][3].synchronize()  # events complete in stream order
        for sink, key, start, end in pending:
            sink[key] = sink.get(key, 0.0) + cp.cuda.get_elapsed_time(start, end) * 1e-3

    def scatter_add(self, out: Any, index: Any, values: Any) -> None:
        cp.add.at(out, index, values)  # cupyx.scatter_add is deprecated in CuPy 14

    def segment_min(self, index: Any, values: Any, n: int, initial: Any) -> Any:
        out = cp.array(initial, dtype=cp.result_type(values, initial), copy=True)
        if out.dtype == cp.float64 and values.shape[0]:
            # cupyx.scatter_min rounds float64 to about 7 digits (CuPy 14, measured): exact CAS kernel
            self.kernels.segment_min(index, values, out)
        else:
            cp.minimum.at(out, index, values)
        return out

    def coo_to_csr(self, data: Any, row: Any, col: Any, shape: tuple[int, int]) -> Any:
        m = self.sparse.coo_matrix((data, (row, col)), shape=shape).tocsr()
        m.sum_duplicates()
        return m

    def cell_pairs(
        self,
        x: Any,
        order: Any,
        sorted_keys: Any,
        strides: list[int],
        radius: float,
        split: int,
        lo: Any,
        table: Any = None,
        near: float | None = None,
    ) -> tuple[Any, Any, Any, Any, Any]:
        """The cell-list search's candidate expansion in the ``cell_pairs`` kernel
        (:meth:`mpscupy.backends.cuda_kernels.CudaKernels.cell_pairs`)."""
        return self.kernels.cell_pairs(x, order, sorted_keys, strides, radius, split, lo, table, near)

    def _pair_launch(self, *args: Any) -> Any:
        """Its buffers and launcher, for benchmarks/profiling.py (the neighbour search piece by piece)."""
        return self.kernels._pair_launch(*args)

    def memory_info(self) -> dict[str, float]:
        pool = cp.get_default_memory_pool()
        return {"used_bytes": float(pool.used_bytes()), "total_bytes": float(pool.total_bytes())}

    def device_free_bytes(self) -> float:
        """The device's free memory plus the pool's cached blocks (free to this process too)."""
        free, _total = cp.cuda.runtime.memGetInfo()
        pool = cp.get_default_memory_pool()
        return float(free) + float(pool.total_bytes()) - float(pool.used_bytes())
