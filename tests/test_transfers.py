"""Host transfers (synchronisations on a GPU) per step: counted by the backend, bounded here."""

from __future__ import annotations

import pytest

from mpscupy import Simulation, make_case

#: transfers of one step besides the pressure solve's loop checks (one every ``check_every``
#: iterations, every iteration on the CPU): the step's search offsets, the displacement at r*,
#: the number of unknowns, ||b||, the warm start's residual with the diagonal check, the true
#: residual, and the report; a step that sorts the particles adds the cell grid's bounds
STEP = 7


@pytest.mark.parametrize(
    "scene,params,extra",
    [
        ("dam-break", {"dim": 2, "l0": 0.146 / 10, "scheme": "validated"}, 0),
        ("droplet", {"dim": 2, "R": 0.0005, "l0": 0.0001, "scheme": "capillary"}, 1),  # its monitor
        # inflow and the held nozzle layers change velocities after the report: dt needs its own
        ("impinging-jets", {"preset": "demo", "jet_length": 0.0015, "scheme": "paper"}, 1),
    ],
)
def test_transfers_per_step_are_bounded(backend, scene, params, extra):
    if backend.is_gpu or backend.kernels is not None:
        pytest.skip("the bound counts the plain CG's check every iteration")
    sim = Simulation(make_case(scene, {**params, "reorder_every": 4}), backend=backend, timing=False)
    for _ in range(3):
        sim.step()
    counts = []
    for _ in range(2):  # step 4 does not sort, step 5 (step_count 4) does
        t0 = backend.transfers
        rep = sim.step()
        counts.append(backend.transfers - t0 - rep.solver_iterations)
    assert counts == [STEP + extra, STEP + extra + 1]


@pytest.mark.parametrize("warm", [False, True])
def test_pcg_still_refuses_a_diagonal_that_is_not_positive(backend, warm):
    # the check now rides on the warm start's transfer: it must still name the first bad row
    import numpy as np
    import scipy.sparse as sp

    from mpscupy.errors import SolverNotConverged
    from mpscupy.solvers import get_solver

    a = sp.diags([[4.0, 4.0, -1.0, 0.0, 4.0]], [0], format="csr")
    b = backend.asarray(np.ones(5))
    x0 = backend.asarray(np.zeros(5)) if warm else None
    with pytest.raises(SolverNotConverged, match=r"2 diagonal entries are not positive \(row 2: -1\)"):
        get_solver("pcg-jacobi").solve(backend, a, b, x0=x0, rtol=1e-8)
