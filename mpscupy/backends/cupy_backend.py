"""CuPy backend: the only module of mpscupy that imports cupy."""

from __future__ import annotations

from typing import Any

import cupy as cp
import cupyx
import cupyx.scipy.sparse
import cupyx.scipy.sparse.linalg

from mpscupy.backends.base import Backend, BackendUnavailable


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
        props = cp.cuda.runtime.getDeviceProperties(cp.cuda.Device().id)
        name = props["name"]
        self.device_name = name.decode() if isinstance(name, bytes) else str(name)

    def to_host(self, a: Any) -> Any:
        if isinstance(a, cp.ndarray):
            return cp.asnumpy(a)
        return a

    def synchronize(self) -> None:
        cp.cuda.get_current_stream().synchronize()

    def scatter_add(self, out: Any, index: Any, values: Any) -> None:
        cupyx.scatter_add(out, index, values)

    def segment_min(self, index: Any, values: Any, n: int, initial: Any) -> Any:
        out = cp.array(initial, dtype=cp.result_type(values, initial), copy=True)
        cupyx.scatter_min(out, index, values)
        return out

    def coo_to_csr(self, data: Any, row: Any, col: Any, shape: tuple[int, int]) -> Any:
        m = self.sparse.coo_matrix((data, (row, col)), shape=shape).tocsr()
        m.sum_duplicates()
        return m

    def memory_info(self) -> dict[str, float]:
        pool = cp.get_default_memory_pool()
        return {"used_bytes": float(pool.used_bytes()), "total_bytes": float(pool.total_bytes())}
