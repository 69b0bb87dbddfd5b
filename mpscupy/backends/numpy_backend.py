"""NumPy/SciPy backend: the reference implementation, runs everywhere."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import platform
from typing import Any

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
import scipy.sparse.linalg
from scipy.spatial import cKDTree

from mpscupy.backends.base import Backend


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "cpu"


def stable_order(keys: Any, n: int) -> Any:
    """The permutation that sorts integer keys in [0, n) stably (``argsort(kind="stable")``).

    numpy's stable sort of 16-bit keys is a radix sort, of wider ones a merge sort: for the
    pair rows' 350,000-700,000 keys the radix passes are 4 times faster (16 against 66 ms at
    700,000 random keys on a 2-core CPU). One pass where n fits 16 bits, else two (low, high).
    """
    if n <= 1 << 16:
        return np.argsort(keys.astype(np.uint16), kind="stable")
    if n > 1 << 32:
        return np.argsort(keys, kind="stable")
    first = np.argsort((keys & 0xFFFF).astype(np.uint16), kind="stable")
    high = (keys >> 16).astype(np.uint16)[first]
    return first[np.argsort(high, kind="stable")]


_MALLOC_TUNED: bool | None = None


def keep_freed_memory() -> bool:
    """Ask glibc's malloc to serve large arrays from the heap and keep freed memory (once per
    process); True where it did. Off with ``MPSCUPY_MALLOC_TUNING=0``.

    A step allocates and frees dozens of pair-sized temporaries (a few MB to hundreds of MB).
    By default glibc gives each one above its mmap threshold fresh pages from the kernel and
    returns them on free, so every temporary pays a page fault per 4 KiB on first touch: about a
    third of the demo jets' step on a 2-core CPU (docs/results/performance.md). Raising the mmap and trim
    thresholds and padding the heap's growth keeps the pages mapped for reuse. The peak memory is
    unchanged; memory freed after a peak stays with the process until it exits.
    """
    global _MALLOC_TUNED
    if _MALLOC_TUNED is not None:
        return _MALLOC_TUNED
    _MALLOC_TUNED = False
    if os.environ.get("MPSCUPY_MALLOC_TUNING", "1") == "0" or platform.system() != "Linux":
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc (musl has no mallopt)
        return False
    m_trim_threshold, m_top_pad, m_mmap_threshold = -1, -2, -3  # glibc's malloc.h
    ok = mallopt(m_mmap_threshold, 1 << 30) == 1  # 1 GiB: larger blocks still get their own map
    ok &= mallopt(m_trim_threshold, (1 << 31) - 1) == 1
    ok &= mallopt(m_top_pad, 1 << 28) == 1  # grow the heap 256 MiB at a time (address space only)
    _MALLOC_TUNED = bool(ok)
    return _MALLOC_TUNED


class NumpyBackend(Backend):
    """Host arrays through NumPy and SciPy."""

    name = "numpy"
    is_gpu = False

    def __init__(self) -> None:
        self.xp = np
        self.sparse = scipy.sparse
        self.splinalg = scipy.sparse.linalg
        self.csgraph = scipy.sparse.csgraph
        self.device_name = _cpu_name()
        keep_freed_memory()

    def to_host(self, a: Any) -> Any:
        self.transfers += 1  # counted here as on the GPU, where it synchronises
        return np.asarray(a)

    def scatter_add(self, out: Any, index: Any, values: Any) -> None:
        np.add.at(out, index, values)

    def row_dot(self, a: Any, b: Any) -> Any:
        """sum_k a[m, k] b[m, k], column by column: numpy reduces a short last axis about 4 times
        slower than it multiplies columns (10 against 2.3 ms at (350,000, 3)); the same bits."""
        out = a[:, 0] * b[:, 0]
        for k in range(1, a.shape[1]):
            out = out + a[:, k] * b[:, k]
        return out

    def segment_sum(self, index: Any, values: Any, n: int) -> Any:
        """out[k] = sum of values[m] with index[m] == k, (M,) or (M, c) values.

        Pair lists come sorted by i, and then each row's sum is one contiguous ``add.reduceat``
        segment: 4-5 times faster than a bincount per column (which also copies each strided
        column) at 350,000 pairs (docs/results/performance.md). Unsorted or out-of-range indices take
        the bincount of the base class. The sums agree to rounding, not bitwise (another order).
        """
        m = int(index.shape[0])
        if m < 1024 or not (0 <= index[0] and index[-1] < n) or not bool((index[1:] >= index[:-1]).all()):
            return super().segment_sum(index, values, n)
        starts = np.searchsorted(index, np.arange(n + 1))
        filled = starts[1:] > starts[:-1]
        out = np.zeros((n, *values.shape[1:]), dtype=np.result_type(values, np.float64))
        # from each non-empty row's start to the next non-empty row's start: exactly its entries
        out[filled] = np.add.reduceat(values, starts[:-1][filled], axis=0)
        return out

    def segment_min(self, index: Any, values: Any, n: int, initial: Any) -> Any:
        out = np.array(initial, dtype=np.result_type(values, initial), copy=True)
        np.minimum.at(out, index, values)
        return out

    def native_pairs(self, x: Any, radius: float) -> tuple[Any, Any, Any]:
        """Ordered pairs closer than ``radius`` through SciPy's k-d tree (compiled).

        A measured fast path behind :func:`mpscupy.neighbors.find_pairs` (about 5x the
        vectorised cell list on the CPU); tests check it equals the xp version. Pairs
        come sorted by i.
        """
        # query at a hair above the radius, then apply the contract sqrt(d.d) < radius on
        # the same rounded distance as the xp path, so ties are decided identically
        upper = cKDTree(x).query_pairs(radius * (1 + 1e-12), output_type="ndarray")
        i = np.concatenate([upper[:, 0], upper[:, 1]]).astype(np.int32)
        j = np.concatenate([upper[:, 1], upper[:, 0]]).astype(np.int32)
        order = stable_order(i, x.shape[0])
        i, j = i[order], j[order]
        d = x[j] - x[i]
        r = np.sqrt(self.row_dot(d, d))
        keep = r < radius
        if not keep.all():
            i, j, r = i[keep], j[keep], r[keep]
        return i, j, r
