"""Pressure-Poisson solvers: agreement with the direct solve, residual bookkeeping,
check-every-k iteration counts, preconditioning, failure reporting and edge cases."""

from __future__ import annotations

import inspect
import math
import sys

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import cKDTree

from mpscupy.errors import InputError, SolverNotConverged
from mpscupy.solvers import available_solvers, check_converged, default_maxiter, get_solver
from mpscupy.solvers.cg import tolerance_kwargs

CONFIGS = [
    ("cg", {}),
    ("pcg-jacobi", {"check_every": 1}),
    ("pcg-jacobi", {"check_every": 7}),
    ("pcg-jacobi", {"preconditioner": None}),
    ("pcg-mixed", {}),
    ("amg", {}),
    ("direct", {}),
]
CONFIG_IDS = [name + "".join(f"-{k}={v}" for k, v in opts.items()) for name, opts in CONFIGS]
ITERATIVE = ["cg", "pcg-jacobi", "pcg-mixed", "amg"]


def to_np(backend, a) -> np.ndarray:
    return np.asarray(backend.to_host(a))


# -- test matrices (host scipy CSR) ------------------------------------------------------
def poisson2d(m: int) -> sp.csr_matrix:
    """5-point -Laplacian on an m x m grid with Dirichlet boundary (n = m^2)."""
    t = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(m, m))
    eye = sp.identity(m)
    return (sp.kron(eye, t) + sp.kron(t, eye)).tocsr()


def mps_like(side: int = 26, dim: int = 2, seed: int = 1) -> sp.csr_matrix:
    """An MPS-style pressure matrix: weighted graph Laplacian of a jittered particle
    cloud (w = re/r - 1 for r < re = 2.1 l0, l0 = 1), with the two outer layers of
    particles taken as free surface (Dirichlet p = 0: their rows and columns removed)
    and a small compressibility shift on the diagonal."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*[np.arange(side)] * dim, indexing="ij"), -1).reshape(-1, dim)
    pts = g + rng.uniform(-0.2, 0.2, g.shape)
    re = 2.1
    pairs = cKDTree(pts).query_pairs(re, output_type="ndarray")
    i, j = np.r_[pairs[:, 0], pairs[:, 1]], np.r_[pairs[:, 1], pairs[:, 0]]
    w = re / np.linalg.norm(pts[i] - pts[j], axis=1) - 1.0
    n = len(pts)
    W = sp.coo_matrix((w, (i, j)), shape=(n, n)).tocsr()
    L = (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()
    interior = np.flatnonzero(((g >= 2) & (g < side - 2)).all(axis=1))
    A = L[interior][:, interior]
    return (A + 1e-3 * A.diagonal().mean() * sp.identity(len(interior))).tocsr()


def row_scaled(A: sp.csr_matrix, seed: int = 2) -> sp.csr_matrix:
    """D A D with D spanning 1..1e3 in random order: SPD, badly scaled."""
    d = np.random.default_rng(seed).permutation(np.logspace(0, 3, A.shape[0]))
    D = sp.diags(d)
    return (D @ A @ D).tocsr()


@pytest.fixture(scope="module", params=["poisson", "mps2d", "mps3d"])
def system(request):
    """(host matrix, host rhs, condition number, host direct solution)."""
    builders = {"poisson": lambda: poisson2d(22), "mps2d": mps_like, "mps3d": lambda: mps_like(12, dim=3)}
    A = builders[request.param]()
    b = np.random.default_rng(5).standard_normal(A.shape[0])
    hi = spla.eigsh(A, k=1, which="LA", return_eigenvectors=False)[0]
    lo = spla.eigsh(A.tocsc(), k=1, sigma=0, which="LM", return_eigenvectors=False)[0]
    assert lo > 0  # SPD, as the pressure matrix is
    x_ref = spla.spsolve(A.tocsc(), b)
    return A, b, float(hi / lo), x_ref


def host_residual(A, x, b) -> float:
    return float(np.linalg.norm(b - A @ x) / np.linalg.norm(b))


# -- agreement -------------------------------------------------------------------------
@pytest.mark.parametrize(("name", "opts"), CONFIGS, ids=CONFIG_IDS)
def test_solvers_agree_with_direct(backend, system, name, opts):
    A_h, b_h, cond, _ = system
    A, b = backend.sparse.csr_matrix(A_h), backend.asarray(b_h)
    rtol = 1e-9
    ref = get_solver("direct").solve(backend, A, b, rtol=rtol)
    res = get_solver(name, **opts).solve(backend, A, b, rtol=rtol)
    x, x_d = to_np(backend, res.x), to_np(backend, ref.x)

    assert res.solver == name and res.converged and res.seconds > 0
    assert (res.iterations == 1) if name == "direct" else (res.iterations > 0)
    assert res.residual <= (1e-10 if name == "direct" else 10 * rtol)
    # The reported residual is the true one.
    assert res.residual == pytest.approx(host_residual(A_h, x, b_h), rel=1e-2, abs=1e-14)
    # ||x - x*|| / ||x*|| <= cond * ||b - A x|| / ||b||, for both x and the reference.
    err = np.linalg.norm(x - x_d) / np.linalg.norm(x_d)
    assert err <= 1.5 * cond * (res.residual + ref.residual) + 1e-13
    assert err < 1e-5


@pytest.mark.parametrize("name", ITERATIVE)
def test_loose_tolerance_residual_is_reported_exactly(backend, system, name):
    A_h, b_h, _, _ = system
    res = get_solver(name).solve(backend, backend.sparse.csr_matrix(A_h), backend.asarray(b_h), rtol=1e-3)
    assert res.converged and res.residual <= 1e-2
    assert res.residual == pytest.approx(host_residual(A_h, to_np(backend, res.x), b_h), rel=1e-9)
    # A loose tolerance must actually stop early: a stricter one needs more iterations.
    tight = get_solver(name).solve(backend, backend.sparse.csr_matrix(A_h), backend.asarray(b_h), rtol=1e-10)
    assert tight.iterations > res.iterations and tight.residual < res.residual


# -- check_every -------------------------------------------------------------------------
def test_check_every_counts(backend):
    A_h = mps_like()
    A = backend.sparse.csr_matrix(A_h)
    b = backend.asarray(np.random.default_rng(3).standard_normal(A_h.shape[0]))
    base = get_solver("pcg-jacobi", check_every=1).solve(backend, A, b, rtol=1e-9)
    assert base.converged and base.iterations > 20
    for k in (2, 5, 7, 16, 33):
        res = get_solver("pcg-jacobi", check_every=k).solve(backend, A, b, rtol=1e-9)
        assert res.converged
        if backend.kernels is not None:  # the fused loop stops on the device
            assert res.iterations == base.iterations
        else:
            assert res.iterations % k == 0
            assert base.iterations <= res.iterations <= base.iterations + k - 1
    # maxiter not a multiple of k: the last check happens at maxiter.
    res = get_solver("pcg-jacobi", check_every=7).solve(backend, A, b, rtol=1e-9, maxiter=10)
    assert res.iterations == 10 and not res.converged


def test_default_check_every_depends_on_device(backend):
    A = backend.sparse.csr_matrix(poisson2d(12))
    b = backend.asarray(np.ones(144))
    res = get_solver("pcg-jacobi").solve(backend, A, b, rtol=1e-10)
    assert res.converged
    ref = get_solver("pcg-jacobi", check_every=1).solve(backend, A, b, rtol=1e-10)
    if backend.is_gpu and backend.kernels is None:
        assert res.iterations % 16 == 0
    spill = 16 if backend.is_gpu and backend.kernels is None else 1
    assert ref.iterations <= res.iterations < ref.iterations + spill


# -- preconditioning ---------------------------------------------------------------------
def test_jacobi_beats_plain_cg_on_row_scaled_matrix(backend):
    A_h = row_scaled(poisson2d(16))
    A = backend.sparse.csr_matrix(A_h)
    b = backend.asarray(np.random.default_rng(4).standard_normal(A_h.shape[0]))
    jac = get_solver("pcg-jacobi").solve(backend, A, b, rtol=1e-8, maxiter=1500)
    plain = get_solver("pcg-jacobi", preconditioner=None).solve(backend, A, b, rtol=1e-8, maxiter=1500)
    lib = get_solver("cg").solve(backend, A, b, rtol=1e-8, maxiter=1500)
    assert jac.converged
    # Jacobi undoes D exactly, so it needs what plain CG needs on the unscaled Poisson matrix.
    unscaled = get_solver("cg").solve(backend, backend.sparse.csr_matrix(poisson2d(16)), b, rtol=1e-8)
    assert jac.iterations <= 2 * unscaled.iterations
    assert 3 * jac.iterations < plain.iterations
    assert 3 * jac.iterations < lib.iterations


# -- failures ----------------------------------------------------------------------------
@pytest.mark.parametrize("name", ITERATIVE)
def test_tiny_maxiter_is_reported_and_raised(backend, name):
    A_h = poisson2d(20)
    A = backend.sparse.csr_matrix(A_h)
    b = backend.asarray(np.random.default_rng(6).standard_normal(A_h.shape[0]))
    res = get_solver(name).solve(backend, A, b, rtol=1e-12, maxiter=2)
    assert not res.converged and res.iterations == 2
    assert res.residual == pytest.approx(host_residual(A_h, to_np(backend, res.x), to_np(backend, b)))
    assert res.residual > 1e-6
    with pytest.raises(SolverNotConverged) as err:
        check_converged(res, 1e-12)
    msg = str(err.value)
    assert f"({name})" in msg and f"{res.residual:.2e}" in msg and "2 iterations" in msg
    assert err.value.result is res
    ok = get_solver(name).solve(backend, A, b, rtol=1e-8)
    assert check_converged(ok, 1e-8) is ok


@pytest.mark.parametrize("diag", [0.0, -1.0, float("nan")])
def test_pcg_rejects_non_positive_diagonal(backend, diag):
    A = backend.sparse.csr_matrix(sp.diags([2.0, diag, 3.0]).tocsr())
    with pytest.raises(SolverNotConverged, match=r"row 1.*positive definite"):
        get_solver("pcg-jacobi").solve(backend, A, backend.asarray(np.ones(3)))


@pytest.mark.parametrize("every", [1, 16])
def test_pcg_breakdown_on_indefinite_matrix(backend, every):
    # Positive diagonal but eigenvalues 3 and -1: the second step has p.Ap < 0.
    A = backend.sparse.csr_matrix(sp.csr_matrix(np.array([[1.0, 2.0], [2.0, 1.0]])))
    res = get_solver("pcg-jacobi", check_every=every).solve(backend, A, backend.asarray(np.array([1.0, 0.0])))
    # Breakdown happens in iteration 2 and is seen at the first check from then on; the fused
    # loop (GPU) stops on the device there.
    fused = backend.kernels is not None
    assert not res.converged and res.iterations == (2 if every == 1 or fused else every)
    x = to_np(backend, res.x)
    np.testing.assert_allclose(x, [1.0, 0.0])  # frozen at the last good iterate
    assert math.isfinite(res.residual)


# -- edge cases --------------------------------------------------------------------------
@pytest.mark.parametrize(("name", "opts"), CONFIGS, ids=CONFIG_IDS)
def test_zero_rhs_and_empty_system(backend, name, opts):
    A = backend.sparse.csr_matrix(poisson2d(5))
    solver = get_solver(name, **opts)
    res = solver.solve(backend, A, backend.asarray(np.zeros(25)), x0=backend.asarray(np.ones(25)))
    assert res.converged and res.iterations == 0 and res.residual == 0.0
    assert np.array_equal(to_np(backend, res.x), np.zeros(25))
    A0 = backend.sparse.csr_matrix(sp.csr_matrix((0, 0)))
    empty = solver.solve(backend, A0, backend.asarray(np.zeros(0)))
    assert empty.converged and empty.iterations == 0 and to_np(backend, empty.x).shape == (0,)


@pytest.mark.parametrize("name", ITERATIVE)
def test_exact_start_needs_no_iterations_and_x0_is_kept(backend, name):
    A_h = mps_like(side=14)
    b_h = np.random.default_rng(7).standard_normal(A_h.shape[0])
    x_ref = spla.spsolve(A_h.tocsc(), b_h)
    x0 = backend.asarray(x_ref.copy())
    res = get_solver(name).solve(backend, backend.sparse.csr_matrix(A_h), backend.asarray(b_h), x0=x0)
    assert res.converged and res.iterations == 0
    np.testing.assert_array_equal(to_np(backend, x0), x_ref)
    # A perturbed start is not modified either, and still converges.
    x0 = backend.asarray(x_ref + 0.1)
    res = get_solver(name).solve(backend, backend.sparse.csr_matrix(A_h), backend.asarray(b_h), x0=x0)
    assert res.converged and res.iterations > 0
    np.testing.assert_array_equal(to_np(backend, x0), x_ref + 0.1)


def test_amg_transfer_time_only_on_gpu(backend):
    A = backend.sparse.csr_matrix(poisson2d(20))
    res = get_solver("amg").solve(backend, A, backend.asarray(np.ones(400)), rtol=1e-8)
    assert res.converged and res.iterations > 0
    if backend.is_gpu:
        assert 0 < res.transfer_seconds < res.seconds
    else:
        assert res.transfer_seconds == 0.0


def test_amg_without_pyamg_is_an_input_error(backend, monkeypatch):
    monkeypatch.setitem(sys.modules, "pyamg", None)  # makes `import pyamg` raise ImportError
    A = backend.sparse.csr_matrix(poisson2d(4))
    with pytest.raises(InputError, match=r"needs pyamg \(pip install pyamg\)"):
        get_solver("amg").solve(backend, A, backend.asarray(np.ones(16)))


def test_bad_shapes_and_arguments(backend):
    A = backend.sparse.csr_matrix(poisson2d(4))
    s = get_solver("pcg-jacobi")
    with pytest.raises(InputError, match="right-hand side"):
        s.solve(backend, A, backend.asarray(np.ones(15)))
    with pytest.raises(InputError, match="x0"):
        s.solve(backend, A, backend.asarray(np.ones(16)), x0=backend.asarray(np.ones(3)))
    with pytest.raises(InputError, match="square"):
        s.solve(backend, backend.sparse.csr_matrix(sp.csr_matrix((3, 4))), backend.asarray(np.ones(3)))
    for bad in ({"rtol": -1.0}, {"rtol": float("nan")}, {"maxiter": 0}, {"maxiter": 2.5}):
        with pytest.raises(InputError):
            s.solve(backend, A, backend.asarray(np.ones(16)), **bad)


# -- registry ----------------------------------------------------------------------------
def test_registry_and_options():
    assert available_solvers() == ["cg", "pcg-jacobi", "pcg-mixed", "amg", "direct"]
    with pytest.raises(InputError) as err:
        get_solver("gmres")
    assert str(err.value) == "unknown solver 'gmres'; choose one of cg, pcg-jacobi, pcg-mixed, amg, direct"
    assert get_solver("pcg-jacobi", check_every=8).check_every == 8
    assert get_solver("PCG-Jacobi").name == "pcg-jacobi"
    for bad in ({"check_every": 0}, {"check_every": 1.5}, {"preconditioner": "ilu"}):
        with pytest.raises(InputError):
            get_solver("pcg-jacobi", **bad)
    with pytest.raises(InputError, match="bad options"):
        get_solver("cg", tolerance=1e-3)
    assert default_maxiter(10) == 1000 and default_maxiter(50_000) == 50_000


def test_cg_tolerance_keywords(backend):
    def new_scipy(A, b, x0=None, *, rtol=1e-5, atol=0.0, maxiter=None, M=None, callback=None): ...

    def old_style(A, b, x0=None, tol=1e-5, maxiter=None, M=None, callback=None, atol=None): ...

    def oldest(A, b, x0=None, tol=1e-5, maxiter=None, M=None, callback=None): ...

    assert tolerance_kwargs(new_scipy, 1e-7) == {"rtol": 1e-7, "atol": 0.0}
    assert tolerance_kwargs(old_style, 1e-7) == {"tol": 1e-7, "atol": 0.0}
    assert tolerance_kwargs(oldest, 1e-7) == {"tol": 1e-7}
    # The installed library takes what we pass, and stops on the relative criterion alone:
    # with b scaled by 1e-12 an absolute floor would stop it at once.
    kw = tolerance_kwargs(backend.splinalg.cg, 1e-6)
    assert set(kw) <= set(inspect.signature(backend.splinalg.cg).parameters)
    A_h = poisson2d(10)
    b = backend.asarray(np.random.default_rng(8).standard_normal(100) * 1e-12)
    res = get_solver("cg").solve(backend, backend.sparse.csr_matrix(A_h), b, rtol=1e-6)
    assert res.converged and res.iterations > 5 and res.residual <= 1e-5
