"""Backend selection for the whole suite: ``pytest --backend cupy`` runs every
test on the GPU; cupy tests skip cleanly where no GPU exists."""

from __future__ import annotations

import pytest


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--backend", default="numpy", choices=["numpy", "cupy"], help="array backend to test")


@pytest.fixture(scope="session")
def backend(request: pytest.FixtureRequest):
    from mpscupy.backends import BackendUnavailable, get_backend

    name = request.config.getoption("--backend")
    try:
        return get_backend(name)
    except BackendUnavailable as exc:
        pytest.skip(f"backend {name} unavailable: {exc}")


@pytest.fixture(scope="session")
def xp(backend):
    return backend.xp


def to_np(backend, a):
    import numpy as np

    return np.asarray(backend.to_host(a))
