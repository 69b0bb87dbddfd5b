"""Dam-break validation: surge front and residual height against the references.

:func:`measure` runs the ``dam-break`` scene (a = 0.146 m) to T = t sqrt(2g/a) = 3.75 and compares
the surge front x/a against t sqrt(2g/a) with the experiment (Martin & Moyce 1952, a = 2.25 in),
an independent inviscid particle code (PySPH EDAC) and Koshizuka & Oka (1996, MPS), and the water
height at the left wall eta/(2a) against t sqrt(g/a) with Martin & Moyce (1952). The references
ship with the package (mpscupy/data). ``scripts/validation/dam_break.py`` is its command line.
"""

from __future__ import annotations

import math
import time
from importlib import resources

import numpy as np

from mpscupy.backends import get_backend
from mpscupy.scenes import make_case
from mpscupy.simulation import Simulation
from mpscupy.validation.ensemble import jittered_start


def reference(name: str) -> np.ndarray:
    """The numeric rows of a reference table shipped in mpscupy/data (comments and header dropped)."""
    text = resources.files("mpscupy.data").joinpath(name).read_text()
    rows = [ln for ln in text.splitlines() if ln and not ln.startswith("#")][1:]
    return np.array([[float(v) for v in ln.split(",")] for ln in rows])


def measure(
    resolution: int = 40,
    dim: int = 2,
    backend: str = "numpy",
    solver: str = "pcg-jacobi",
    every: int = 5,
    extra: dict[str, str] | None = None,
    jitter: float = 0.0,
    seed: int = 0,
) -> dict:
    """Run the dam break (a = 0.146 m, l0 = a/resolution) to T = 3.75 and return the summary.

    ``front_rms_rel_vs_koshizuka_oka``: RMS over the K&O points with T = t sqrt(2g/a) <= 3 of
    (Z_sim - Z_ref)/Z_ref, Z = front x/a, the simulation interpolated linearly in T;
    ``front_rms_rel_vs_martin_moyce``: the same against the experiment's points with T <= 3;
    ``height_rms_rel_vs_martin_moyce``: the same for the wall height eta/(2a) against
    Martin & Moyce at tau = t sqrt(g/a) up to the end of the run;
    ``front_rms_rel_vs_pysph``: the same for the front against the independent inviscid code
    (PySPH EDAC at a/40, its one spacing wider column subtracted) at its seven times, which
    ``front_pysph_T``, ``front_pysph_sim`` and ``front_pysph_ref`` list;
    ``front_lag_vs_martin_moyce``: the delay Delta T (in T) of the simulated front that brings it
    closest (RMS) to the experiment's, a measure of the gate's opening time that the instant
    release of the model lacks (reported, never applied to the other errors). The probe is read
    every ``every`` steps. The time series are returned too (``series_*``).

    ``jitter`` > 0 moves the fluid's initial positions by a normal deviate of that standard
    deviation (in l0, generator seed ``seed``): runs that differ by far less than any physics
    does, whose spread is the round-off scatter of each metric (the splash after the collapse
    amplifies differences of 1e-6 l0).
    """
    a = 0.146
    extra = dict(extra or {})
    case = make_case("dam-break", dim=dim, l0=a / resolution, a=a, **extra)
    g = case.params["g"]
    bk = get_backend(backend)
    state = jittered_start(case, bk, jitter, seed)
    sim = Simulation(case, backend=bk, solver=solver, timing=False, state=state)
    rows = []

    def probe(s: Simulation) -> None:
        if s.step_count % every:
            return
        pr = s.case.scene.probes(s.state.to_host(), s.params)
        rows.append((s.time, pr["front"], pr["height"]))

    t0 = time.perf_counter()
    t_end = 3.0 / math.sqrt(2 * g / a) * 1.25  # to T = 3.75 so that tau covers the height data too
    sim.run(t_end=t_end, progress=False, callback=probe)
    wall = time.perf_counter() - t0
    r = np.array(rows)
    T = r[:, 0] * math.sqrt(2 * g / a)
    Z = r[:, 1] / a
    tau = r[:, 0] * math.sqrt(g / a)
    Hh = r[:, 2] / (2 * a)
    ko = reference("dam_break_koshizuka_oka_1996.csv")
    mm = reference("dam_break_height_martin_moyce_1952.csv")
    sel = ko[:, 0] <= 3.0
    z_sim = np.interp(ko[sel, 0], T, Z)
    front_rms = float(np.sqrt(np.mean(((z_sim - ko[sel, 1]) / ko[sel, 1]) ** 2)))
    fe = reference("dam_break_front_martin_moyce_1952.csv")
    esel = fe[:, 0] <= 3.0
    z_exp = np.interp(fe[esel, 0], T, Z)
    front_rms_exp = float(np.sqrt(np.mean(((z_exp - fe[esel, 1]) / fe[esel, 1]) ** 2)))
    msel = mm[:, 0] <= tau[-1]
    h_sim = np.interp(mm[msel, 0], tau, Hh)
    height_rms = float(np.sqrt(np.mean(((h_sim - mm[msel, 1]) / mm[msel, 1]) ** 2)))
    ps = reference("dam_break_front_pysph_edac.csv")
    ps = ps[ps[:, 0] == 40]
    z_ps = ps[:, 3] - (ps[:, 1] - 1.0)
    z_sim_ps = np.interp(ps[:, 2], T, Z)
    front_rms_ps = float(np.sqrt(np.mean(((z_sim_ps - z_ps) / z_ps) ** 2)))
    lags = np.arange(0.0, 0.5001, 0.005)
    lag_rms = [
        float(np.sqrt(np.mean(((np.interp(fe[esel, 0] - lag, T, Z) - fe[esel, 1]) / fe[esel, 1]) ** 2)))
        for lag in lags
    ]
    k_lag = int(np.argmin(lag_rms))
    its = [row["solver_iterations"] for row in sim.history]
    return dict(
        backend=sim.backend.name,
        device=sim.backend.device_name,
        solver=solver,
        dim=dim,
        resolution=resolution,
        jitter=jitter,
        seed=seed,
        n_particles=sim.state.n,
        steps=sim.step_count,
        wall_seconds=wall,
        mean_solver_iterations=float(np.mean(its)) if its else 0.0,
        front_rms_rel_vs_koshizuka_oka=front_rms,
        front_rms_rel_vs_martin_moyce=front_rms_exp,
        height_rms_rel_vs_martin_moyce=height_rms,
        front_rms_rel_vs_pysph=front_rms_ps,
        front_lag_vs_martin_moyce=float(lags[k_lag]),
        front_rms_rel_vs_martin_moyce_lagged=lag_rms[k_lag],
        scheme=case.params["scheme"],
        front_T=ko[sel, 0].tolist(),
        front_sim=z_sim.tolist(),
        front_ref=ko[sel, 1].tolist(),
        front_exp_T=fe[esel, 0].tolist(),
        front_exp_sim=z_exp.tolist(),
        front_exp_ref=fe[esel, 1].tolist(),
        front_pysph_T=ps[:, 2].tolist(),
        front_pysph_sim=z_sim_ps.tolist(),
        front_pysph_ref=z_ps.tolist(),
        height_tau=mm[msel, 0].tolist(),
        height_sim=h_sim.tolist(),
        height_ref=mm[msel, 1].tolist(),
        params={k: v for k, v in extra.items()},
        series_T=T.tolist(),
        series_Z=Z.tolist(),
        series_tau=tau.tolist(),
        series_H=Hh.tolist(),
    )
