"""The array-module abstraction: one ``Backend`` object carries everything that
differs between NumPy and CuPy (array module, sparse matrices, sparse linear
algebra, graph routines, scatter/segment reductions, device synchronisation and
transfers). Every other module receives a backend and never imports cupy.
"""

from __future__ import annotations

from mpscupy.backends.base import Backend, BackendUnavailable
from mpscupy.backends.numpy_backend import NumpyBackend

__all__ = ["Backend", "BackendUnavailable", "NumpyBackend", "get_backend", "cupy_available"]

_CACHE: dict[str, Backend] = {}


def cupy_available() -> bool:
    """True when CuPy imports and at least one CUDA device answers."""
    try:
        from mpscupy.backends.cupy_backend import probe
    except Exception:  # pragma: no cover - depends on the machine
        return False
    return probe()


def get_backend(name: str | Backend | None = "numpy") -> Backend:
    """Return the backend called ``name``: ``"numpy"``, ``"cupy"`` or ``"auto"``.

    ``auto`` picks cupy when a GPU is usable, numpy otherwise. A ``Backend``
    instance is returned unchanged, ``None`` means numpy. Asking for cupy where
    no GPU is usable raises :class:`BackendUnavailable` with one clear message.
    """
    if isinstance(name, Backend):
        return name
    if name is None:
        name = "numpy"
    key = str(name).lower()
    if key == "auto":
        key = "cupy" if cupy_available() else "numpy"
    if key in _CACHE:
        return _CACHE[key]
    if key == "numpy":
        backend: Backend = NumpyBackend()
    elif key == "cupy":
        try:
            from mpscupy.backends.cupy_backend import CupyBackend
        except ImportError as exc:
            raise BackendUnavailable(
                "backend 'cupy' needs CuPy (pip install 'mpscupy[gpu]'): " + str(exc).splitlines()[0]
            ) from None
        backend = CupyBackend()
    else:
        raise BackendUnavailable(f"unknown backend {name!r}; choose numpy, cupy or auto")
    _CACHE[key] = backend
    return backend
