"""``pcg-mixed``: float32-valued inner CG solves inside a float64 defect correction.

The systems are real PPE systems (eq. 8-9) taken from a few steps of a small 2D dam break and a
small 3D drop, with the warm start the step gives: the assembled CSR on ``backend`` and the
fused-kernel :class:`~mpscupy.ppe.PPEOperator` on ``cuda`` (the GPU's kernels under ``--backend
cupy``, else the emulator). The float64 reference is pcg-jacobi at the same rtol, and the exact
solution of the float64 matrix a pcg-jacobi solve at rtol 1e-13.
"""

from __future__ import annotations

import numpy as np
import pytest

from mpscupy import Simulation, make_case
from mpscupy.errors import InputError, SolverNotConverged
from mpscupy.ppe import PPEOperator
from mpscupy.solvers import check_converged, get_solver
from mpscupy.solvers.mixed import float32_valued

CASES = {
    "dam2d": ("dam-break", {"dim": 2, "l0": 0.146 / 10, "rtol": 1e-8}, 4),
    "drop3d": ("droplet", {"dim": 3, "R": 0.0005, "l0": 0.0001, "scheme": "paper", "rtol": 1e-8}, 3),
}


def to_np(bk, a) -> np.ndarray:
    return np.asarray(bk.to_host(a))


def captured_system(bk, case: str):
    """(A, b, x0) of the pressure solve of the last of a few steps of ``case`` on ``bk``."""
    scene, params, steps = CASES[case]
    sim = Simulation(make_case(scene, params), backend=bk, timing=False)
    solver = sim.method.solve.solver
    seen = {}
    inner = solver.solve

    def record(backend, A, b, x0=None, **kw):
        seen.update(A=A, b=b, x0=None if x0 is None else x0.copy())
        return inner(backend, A, b, x0=x0, **kw)

    solver.solve = record
    for _ in range(steps):
        sim.step()
    return seen["A"], seen["b"], seen["x0"]


def host_csr(A):
    """A (an operator, a scipy or a cupyx CSR) as a host scipy CSR."""
    A = A.tocsr() if isinstance(A, PPEOperator) else A
    return A.get() if hasattr(A, "get") else A


def true_residual(bk, A, x, b) -> float:
    """||b - A x|| / ||b|| on the host, with the host CSR of A (independent of the solvers)."""
    A_h = host_csr(A)
    x_h, b_h = to_np(bk, x), to_np(bk, b)
    return float(np.linalg.norm(b_h - A_h @ x_h) / np.linalg.norm(b_h))


@pytest.fixture(scope="module", params=sorted(CASES))
def csr_system(request, backend):
    """(backend, the assembled CSR, b, x0) of a real step."""
    return (backend, *captured_system(backend, request.param))


@pytest.fixture(scope="module", params=[(c, w) for c in sorted(CASES) for w in ("csr", "operator")],
                ids=lambda p: "-".join(p))  # fmt: skip
def any_system(request):
    """csr_system's, or the fused kernels' PPEOperator on ``cuda``."""
    case, which = request.param
    bk = request.getfixturevalue("backend" if which == "csr" else "cuda")
    A, b, x0 = captured_system(bk, case)
    if which == "operator":
        assert isinstance(A, PPEOperator) and A.val.dtype == np.float64
    return bk, A, b, x0


@pytest.fixture(scope="module", params=sorted(CASES))
def op_system(request, cuda):
    A, b, x0 = captured_system(cuda, request.param)
    assert isinstance(A, PPEOperator) and A.val.dtype == np.float64
    return (cuda, A, b, x0)


def rel(bk, a, ref) -> float:
    a, ref = to_np(bk, a), to_np(bk, ref)
    return float(np.linalg.norm(a - ref) / np.linalg.norm(ref))


def test_mixed_reaches_float64_accuracy(any_system):
    """The same true-residual bound as pcg-jacobi float64 (rtol, not 10 rtol: the outer test is
    the true residual), and the same solution to rtol-level relative error; more than one
    refinement step, and every inner iteration counted."""
    bk, A, b, x0 = any_system
    rtol = 1e-8
    ref = get_solver("pcg-jacobi").solve(bk, A, b, x0=x0, rtol=rtol)
    exact = get_solver("pcg-jacobi").solve(bk, A, b, x0=x0, rtol=1e-13).x
    mix = get_solver("pcg-mixed").solve(bk, A, b, x0=x0, rtol=rtol)
    assert ref.converged and mix.converged and mix.solver == "pcg-mixed"
    assert mix.residual <= rtol
    # the reported residual is the true one of the float64 matrix
    assert mix.residual == pytest.approx(true_residual(bk, A, mix.x, b), rel=1e-6)
    assert mix.outer_iterations >= 2 and mix.iterations >= ref.iterations // 2
    err_mix, err_ref = rel(bk, mix.x, exact), rel(bk, ref.x, exact)
    # both stop at a residual of about rtol, pcg-jacobi on its recursive one, often below it
    assert err_ref < 10 * rtol and err_mix < 10 * rtol
    assert rel(bk, mix.x, ref.x) < 10 * rtol


def test_float32_matrix_alone_gives_another_solution(any_system):
    """CG on the float32-valued matrix (ppe_values=float32) converges to that matrix's solution,
    which differs from the float64 one by the rounding of the values times the condition; the
    mixed solve, whose inner solves use the very same matrix, lands on the float64 solution."""
    bk, A, b, x0 = any_system
    A32 = float32_valued(bk, A)
    exact = get_solver("pcg-jacobi").solve(bk, A, b, x0=x0, rtol=1e-13).x
    only32 = get_solver("pcg-jacobi").solve(bk, A32, b, x0=x0, rtol=1e-13)
    mix = get_solver("pcg-mixed").solve(bk, A, b, x0=x0, rtol=1e-10)
    assert only32.converged and mix.converged
    err32, err_mix = rel(bk, only32.x, exact), rel(bk, mix.x, exact)
    assert err32 > 1e-9  # the float32 matrix is another matrix
    assert err_mix < err32 / 20
    # and its residual against the float64 matrix is far above rtol
    assert true_residual(bk, A, only32.x, b) > 100 * 1e-10 > true_residual(bk, A, mix.x, b) / 10


def test_float32_copy_of_operator_and_csr_agree(op_system):
    """A32 of the operator (float32 values, float64 diagonal) and of its CSR (the same values
    rounded and kept in float64) are one matrix, entry for entry."""
    bk, A, _, _ = op_system
    A32 = A.with_float32_values()
    assert A32.val.dtype == np.float32 and A32.diag is A.diag and A32.col is A.col
    assert A32.with_float32_values() is A32
    a_h, c_h, f_h = host_csr(A32), host_csr(float32_valued(bk, A.tocsr())), host_csr(A)
    np.testing.assert_array_equal(a_h.toarray(), c_h.toarray())
    assert np.array_equal(f_h.diagonal(), c_h.diagonal())  # the diagonal is not rounded
    assert not np.array_equal(f_h.toarray(), c_h.toarray())  # the off-diagonals are


def test_kernels_equal_the_reference_path(op_system):
    """The fused kernels (emulated, or the GPU's) against the plain array expressions and the
    library CSR path: the same iterates to rounding, so the same counts and solutions."""
    bk, A, b, x0 = op_system
    # checked every iteration: the fused loop stops on the device at the first iterate that
    # meets the tolerance, the plain loop only where the host checks (every 16 on a GPU), and
    # its extra iterations change the refinement's counts
    fused = get_solver("pcg-mixed", check_every=1).solve(bk, A, b, x0=x0, rtol=1e-8)
    plain = get_solver("pcg-mixed", fused=False, check_every=1).solve(bk, A, b, x0=x0, rtol=1e-8)
    csr = get_solver("pcg-mixed", check_every=1).solve(bk, A.tocsr(), b, x0=x0, rtol=1e-8)
    for other in (plain, csr):
        assert other.converged and other.outer_iterations == fused.outer_iterations
        assert abs(other.iterations - fused.iterations) <= (2 if bk.is_gpu else 1)
        assert rel(bk, other.x, fused.x) < 1e-9


def test_warm_start_and_zero_rhs(csr_system):
    bk, A, b, x0 = csr_system
    solver = get_solver("pcg-mixed")
    exact = get_solver("pcg-jacobi").solve(bk, A, b, rtol=1e-13).x
    res = solver.solve(bk, A, b, x0=exact, rtol=1e-8)
    assert res.converged and res.iterations == 0 and res.outer_iterations == 0
    assert float(np.abs(to_np(bk, res.x) - to_np(bk, exact)).max()) == 0.0  # x0 copied, not moved
    zero = solver.solve(bk, A, b * 0.0, x0=x0, rtol=1e-8)
    assert zero.converged and zero.iterations == 0 and float(np.abs(to_np(bk, zero.x)).max()) == 0.0


@pytest.mark.parametrize(
    "opts",
    [
        {"inner_rtol": 0.0},
        {"inner_rtol": 1.0},
        {"inner_rtol": "loose"},
        {"max_outer": 0},
        {"max_outer": 2.5},
        {"max_outer": True},
        {"check_every": 0},
        {"precision": "mixed"},
    ],
)
def test_bad_options_are_one_input_error(opts):
    with pytest.raises(InputError, match="pcg-mixed"):
        get_solver("pcg-mixed", **opts)


def test_options_come_from_the_parameters():
    """mixed_inner_rtol / mixed_max_outer (``--set``) reach the solver; an explicit option wins;
    a value out of range is an InputError before anything runs."""
    case = make_case("dam-break", dim=2, l0=0.146 / 10, mixed_inner_rtol=1e-3, mixed_max_outer=4)
    solver = Simulation(case, solver="pcg-mixed").method.solve.solver
    assert (solver.inner_rtol, solver.max_outer) == (1e-3, 4)
    sim = Simulation(case, solver="pcg-mixed", solver_options={"inner_rtol": 1e-2})
    assert sim.method.solve.solver.inner_rtol == 1e-2
    with pytest.raises(InputError, match="mixed_inner_rtol"):
        make_case("dam-break", dim=2, mixed_inner_rtol=2.0)


def test_non_convergence_is_reported_and_raised(csr_system):
    """Too few refinement steps, or an inner budget that runs out: not converged, with the true
    residual; check_converged raises SolverNotConverged naming the solver and the steps."""
    bk, A, b, x0 = csr_system
    res = get_solver("pcg-mixed", inner_rtol=0.5, max_outer=2).solve(bk, A, b, x0=x0, rtol=1e-12)
    assert not res.converged and res.outer_iterations == 2 and res.residual > 1e-12
    assert res.residual == pytest.approx(true_residual(bk, A, res.x, b), rel=1e-6)
    with pytest.raises(SolverNotConverged, match=r"pcg-mixed.*after \d+ iterations in 2 refinement steps"):
        check_converged(res, 1e-12)
    short = get_solver("pcg-mixed").solve(bk, A, b, x0=x0, rtol=1e-12, maxiter=3)
    assert not short.converged and short.iterations <= 3


def test_non_positive_diagonal_is_refused(backend):
    import scipy.sparse as sp

    A = backend.sparse.csr_matrix(sp.diags([1.0, -1.0, 2.0]).tocsr())
    b = backend.asarray(np.ones(3))
    with pytest.raises(SolverNotConverged, match=r"pcg-mixed.*row 1"):
        get_solver("pcg-mixed").solve(backend, A, b)


@pytest.mark.parametrize("fast", [True, False])
def test_dam_break_steps_match_the_float64_solver(backend, fast):
    """Five steps of the 2D dam break at rtol 1e-8, pcg-mixed against pcg-jacobi: the same
    surface, pressures to 1e-6 of the largest (measured 1.7e-9 on numpy) and positions to 1e-9 l0;
    with float32 values alone (ppe_values=float32) the pressures move by about 1e-7."""
    l0 = 0.146 / 10
    case = make_case("dam-break", dim=2, l0=l0, rtol=1e-8, fast_kernels=fast)
    sims = [Simulation(case, backend=backend, solver=s, timing=False) for s in ("pcg-jacobi", "pcg-mixed")]
    for _ in range(5):
        ra, rb = (s.step() for s in sims)
        assert ra.n_surface == rb.n_surface and rb.solver_residual <= 1e-8
    pa, pb = (to_np(backend, s.state.pressure[: s.state.n]) for s in sims)
    xa, xb = (to_np(backend, s.state.position[: s.state.n]) for s in sims)
    scale = np.abs(pa).max()
    assert scale > 100.0
    assert np.abs(pa - pb).max() < 1e-6 * scale
    assert np.abs(xa - xb).max() < 1e-9 * l0


def test_recomputed_values_operator(cuda):
    """With ppe_values=free the outer residuals use the recomputed float64 values and the inner
    solves a float32 copy of them: the float64 solution, as with stored values."""
    from mpscupy.ppe import PPEFreeOperator

    CASES["dam2d-free"] = ("dam-break", {**CASES["dam2d"][1], "ppe_values": "free"}, 4)
    try:
        A, b, x0 = captured_system(cuda, "dam2d-free")
    finally:
        del CASES["dam2d-free"]
    assert isinstance(A, PPEFreeOperator)
    A32 = A.with_float32_values()
    assert type(A32) is PPEOperator and A32.val.dtype == np.float32
    ref = get_solver("pcg-jacobi").solve(cuda, A, b, x0=x0, rtol=1e-8)
    mix = get_solver("pcg-mixed").solve(cuda, A, b, x0=x0, rtol=1e-8)
    assert mix.converged and mix.residual <= 1e-8 and mix.outer_iterations >= 1
    assert rel(cuda, mix.x, ref.x) < 1e-7


def test_a_step_that_does_not_reduce_the_residual_stops_the_solve(backend):
    """Positive diagonal, eigenvalues 3 and -1: the inner CG breaks down in its second iteration
    at x = (1, 0), whose true residual (0, -2) is larger than b's; the solve stops there, not
    converged, after one step, rather than refine a matrix that is not SPD."""
    import scipy.sparse as sp

    A = backend.sparse.csr_matrix(sp.csr_matrix(np.array([[1.0, 2.0], [2.0, 1.0]])))
    res = get_solver("pcg-mixed").solve(backend, A, backend.asarray(np.array([1.0, 0.0])), rtol=1e-8)
    assert not res.converged and res.outer_iterations == 1 and res.iterations == 2
    assert res.residual == pytest.approx(2.0)
    np.testing.assert_allclose(to_np(backend, res.x), [1.0, 0.0])
