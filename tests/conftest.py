"""Backend selection for the whole suite: ``pytest --backend cupy`` runs every
test on the GPU; cupy tests skip cleanly where no GPU exists."""

from __future__ import annotations

import pytest


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--backend",
        default="numpy",
        choices=["numpy", "cupy", "cuda-emu"],
        help="array backend to test (cuda-emu: numpy with the CUDA kernels emulated on the CPU)",
    )


@pytest.fixture(scope="session")
def backend(request: pytest.FixtureRequest):
    from mpscupy.backends import BackendUnavailable, get_backend

    name = request.config.getoption("--backend")
    if name == "cuda-emu":
        return _emulated()
    try:
        return get_backend(name)
    except BackendUnavailable as exc:
        pytest.skip(f"backend {name} unavailable: {exc}")


def _emulated():
    from mpscupy.testing.cuda_emulator import available, emulated_backend

    if not available():
        pytest.skip("no C++ compiler here to emulate the CUDA kernels")
    return emulated_backend()


@pytest.fixture(scope="session")
def cuda(backend):
    """A backend with the CUDA kernels: the GPU's under ``--backend cupy``, else the same source
    run by :mod:`mpscupy.testing.cuda_emulator` on NumPy arrays."""
    if backend.kernels is not None and backend.kernels.name == "cuda":
        return backend
    return _emulated()


@pytest.fixture(scope="session")
def xp(backend):
    return backend.xp


def to_np(backend, a):
    import numpy as np

    return np.asarray(backend.to_host(a))


@pytest.fixture(scope="session")
def dam_break_pressures():
    """run(bk, options) -> (p_default, p_options, scale): the 2D dam break at a/10 for 5 steps
    (the first is all clamped to 0) with the defaults and with ``options``, the two pressure
    fields on the host and the default's largest pressure; checks that both runs saw the same
    free surface and that the pressure is a real field."""
    import numpy as np

    from mpscupy import Simulation, make_case

    def run(bk, options, **common):
        sims = [
            Simulation(make_case("dam-break", dim=2, l0=0.146 / 10, **common, **extra), backend=bk)
            for extra in ({}, options)
        ]
        for _ in range(5):
            ra, rb = (s.step() for s in sims)
        pa, pb = (bk.to_host(s.state.pressure[: s.state.n]) for s in sims)
        assert ra.n_surface == rb.n_surface and ra.solver_iterations > 0
        scale = np.abs(pa).max()
        assert scale > 100.0  # a real pressure field, not the clamped first step
        return pa, pb, scale

    return run


@pytest.fixture
def terminal_sigint():
    """SIGINT as a terminal's foreground process has it (Python's KeyboardInterrupt handler), for
    the tests of Ctrl-C. A test run started in the background (``cmd &``, nohup) inherits SIGINT
    ignored, and the code rightly leaves an ignored SIGINT alone; restored afterwards."""
    import signal

    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, before)
