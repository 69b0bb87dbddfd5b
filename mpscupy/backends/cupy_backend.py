"""CuPy backend: the only module of mpscupy that imports cupy."""

from __future__ import annotations

from typing import Any

import cupy as cp
import cupyx
import cupyx.scipy.sparse
import cupyx.scipy.sparse.linalg

from mpscupy.backends.base import Backend, BackendUnavailable

_PAIR_KERNELS = r"""
extern "C" __global__ void pair_pass(
    const double* __restrict__ xs,      // positions sorted by cell key, (n, dim)
    const double* __restrict__ xq,      // positions in particle order, (n, dim)
    const int* __restrict__ order,      // sorted slot -> particle index
    const long long* __restrict__ starts, const long long* __restrict__ ends,  // (n, nrows)
    const int n, const int nrows, const int dim, const double rmax,
    const int fill, const long long* __restrict__ offsets,  // fill = 0: counting pass
    int* __restrict__ counts, int* __restrict__ out_j, double* __restrict__ out_r)
{
    const int p = blockDim.x * blockIdx.x + threadIdx.x;
    if (p >= n) return;
    const double qx = xq[(long long)p * dim], qy = xq[(long long)p * dim + 1];
    const double qz = dim == 3 ? xq[(long long)p * dim + 2] : 0.0;
    long long w = fill ? offsets[p] : 0;
    int c = 0;
    for (int row = 0; row < nrows; ++row) {
        const long long s = starts[(long long)p * nrows + row], e = ends[(long long)p * nrows + row];
        for (long long k = s; k < e; ++k) {
            const double dx = xs[k * dim] - qx, dy = xs[k * dim + 1] - qy;
            double d2 = dx * dx + dy * dy;
            if (dim == 3) { const double dz = xs[k * dim + 2] - qz; d2 += dz * dz; }
            const int j = order[k];
            const double r = sqrt(d2);
            if (r < rmax && j != p) {
                if (fill) { out_j[w] = j; out_r[w] = r; ++w; }
                ++c;
            }
        }
    }
    if (!fill) counts[p] = c;
}
"""
_module = None


def _pair_kernel():
    global _module
    if _module is None:
        # no FMA contraction, so distances round exactly as the xp code's separate kernels do
        _module = cp.RawModule(code=_PAIR_KERNELS, options=("--fmad=false",))
    return _module.get_function("pair_pass")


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

    def expand_pairs(self, x: Any, order: Any, starts: Any, ends: Any, radius: float) -> tuple[Any, Any, Any]:
        """Candidate expansion and distance filter of the cell-list search as one kernel.

        Two passes of one thread per particle over its 3^(d-1) cell rows: count the
        neighbours, exclusive-scan the counts, write j and r. Rows come out sorted by
        i and, within a row, in cell order: the same pairs, in the same order, as the
        chunked xp expansion, without its O(candidates) temporaries.
        """
        n, dim = int(x.shape[0]), int(x.shape[1])
        nrows = int(starts.shape[1])
        xq = cp.ascontiguousarray(x, dtype=cp.float64)
        xs = cp.ascontiguousarray(xq[order])
        order32 = order.astype(cp.int32)
        st = cp.ascontiguousarray(starts, dtype=cp.int64)
        en = cp.ascontiguousarray(ends, dtype=cp.int64)
        counts = cp.empty(n, dtype=cp.int32)
        kern = _pair_kernel()
        threads = 128
        blocks = (n + threads - 1) // threads
        rmax = cp.float64(radius)
        offsets = cp.zeros(n + 1, dtype=cp.int64)
        dummy_j, dummy_r = cp.zeros(1, dtype=cp.int32), cp.zeros(1, dtype=cp.float64)
        args = (xs, xq, order32, st, en, cp.int32(n), cp.int32(nrows), cp.int32(dim), rmax)
        kern((blocks,), (threads,), (*args, cp.int32(0), offsets, counts, dummy_j, dummy_r))
        cp.cumsum(counts, out=offsets[1:])
        m = int(offsets[-1].get())
        out_j = cp.empty(max(m, 1), dtype=cp.int32)
        out_r = cp.empty(max(m, 1), dtype=cp.float64)
        if m:
            kern((blocks,), (threads,), (*args, cp.int32(1), offsets, counts, out_j, out_r))
        # row of each pair: the last row starting at or before it (empty rows share offsets)
        i = (cp.cumsum(cp.bincount(offsets[:-1], minlength=m + 1)[:m]) - 1).astype(cp.int32)
        return i, out_j[:m], out_r[:m]

    def memory_info(self) -> dict[str, float]:
        pool = cp.get_default_memory_pool()
        return {"used_bytes": float(pool.used_bytes()), "total_bytes": float(pool.total_bytes())}
