"""Probe of the 2D square drop's early run: every ``--every`` steps, the speeds (in
u_c = sqrt(sigma/(rho R))), the largest acceleration of each explicit stage and of the pressure
gradient (in sigma/(rho R l0)), the pressure (in sigma/R: range, interior and surface means, how
many interior particles sit at p = 0), the closest pair, the departure from the square's
four-fold symmetry (mean distance of a particle's rotated and mirrored image to the nearest
particle, in l0) and the three fastest particles (r/R, degrees from the nearest diagonal,
surface flag, p).

    python scripts/validation/square_probe.py --resolution 40 --until 0.34 --set nu=1e-5

Three variants that no parameter spells, wrapped around this run's own stage objects:
``--clamp-surface-only`` clamps the negative pressures of the surface particles only,
``--pressure-floor X`` clamps the pressures at -X sigma/R instead of 0, and
``--background-pressure X`` adds X sigma/R to the pressure in the gradient of the particles not
on the surface (a repulsion from crowded neighbours). The line also gives the mean
(n* - n0)/n0 of the particles within 0.6 R ("deep"), whose pressure it sets.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.spatial import cKDTree

from mpscupy.scenes import make_case
from mpscupy.scenes.droplet import n2_period
from mpscupy.simulation import Simulation

RADIUS = 1e-3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", type=float, default=40, help="R / l0")
    ap.add_argument("--until", type=float, default=0.34, help="run length in n = 2 periods")
    ap.add_argument("--every", type=int, default=100)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--clamp-surface-only", action="store_true")
    ap.add_argument("--pressure-floor", type=float, default=0.0, help="in sigma/R")
    ap.add_argument("--background-pressure", type=float, default=0.0, help="in sigma/R")
    a = ap.parse_args()
    R, l0 = RADIUS, RADIUS / a.resolution
    case = make_case("droplet", dim=2, R=R, l0=l0, shape="square", **dict(kv.split("=", 1) for kv in a.set))
    p = case.params
    T = n2_period(2, p["sigma"], p["rho"], R)
    uc = (p["sigma"] / (p["rho"] * R)) ** 0.5
    ac, pc = uc * uc / l0, p["sigma"] / R
    seen: dict = {"acc": []}
    sim = Simulation(case, backend="numpy", solver="pcg-jacobi", timing=False)

    def record(s, name, acc):
        # a new step starts with the first stage: keep only the latest step's forces
        if seen.get("s") is not s:
            seen["acc"], seen["s"] = [], s
        seen["acc"].append((name, np.asarray(acc).copy()))

    sim.method.explicit.record = record
    if a.clamp_surface_only or a.pressure_floor:
        clamp_pressure(sim, surface_only=a.clamp_surface_only, floor=-a.pressure_floor * pc)
    if a.background_pressure:
        add_background_pressure(sim, a.background_pressure * pc)

    def cb(sim):
        d = seen.get("s")
        if sim.step_count % a.every or d is None:
            return
        st = sim.state
        x, v = np.asarray(st.position[st.fluid]), np.asarray(st.velocity[st.fluid])
        sp = np.linalg.norm(v, axis=1)
        y = x - x.mean(axis=0)
        r = np.linalg.norm(y, axis=1)
        diag = np.abs(np.degrees(np.arctan2(y[:, 1], y[:, 0])) % 90.0 - 45.0)
        f0 = st.n_boundary - st.n_dummy  # the fluid's first row among the pressure carriers
        pr = np.asarray(d.pressure)[f0:]
        surf = np.asarray(d.surface)[f0:].astype(bool)
        gp = np.linalg.norm(np.asarray(d.grad), axis=1) / p["rho"]
        dist = np.asarray(d.closest[0])
        tree = cKDTree(y)
        rot = tree.query(np.stack([-y[:, 1], y[:, 0]], axis=1))[0]
        mirror = tree.query(np.stack([-y[:, 0], y[:, 1]], axis=1))[0]
        asym = np.maximum(rot, mirror).mean() / l0
        n_star = np.asarray(d.n_star)[f0:]
        deep = ~surf & (r < 0.6 * R)
        offset = ((n_star[deep] - sim.method.n0) / sim.method.n0).mean() if deep.any() else np.nan
        forces = " ".join(f"{n} {np.linalg.norm(q, axis=1).max() / ac:.3g}" for n, q in seen["acc"])
        fast = "; ".join(
            f"{r[i] / R:.3f} {diag[i]:.0f} {int(surf[i])} {pr[i] / pc:.2f}" for i in np.argsort(sp)[-3:][::-1]
        )
        print(
            f"{sim.step_count} t/T {sim.time / T:.4f} vmax {sp.max() / uc:.3f} "
            f"vrms {np.sqrt((sp**2).mean()) / uc:.3f} asym {asym:.2e} | {forces} gradp {gp.max() / ac:.3g}"
            f" | p {pr.min() / pc:.2f}..{pr.max() / pc:.2f} interior {pr[~surf].mean() / pc:.2f}"
            f" surface {pr[surf].mean() / pc:.2f} zero {int(((pr <= 0) & ~surf).sum())}/{int((~surf).sum())}"
            f" surface-inside-0.85R {int((surf & (r < 0.85 * R)).sum())}"
            f" deep (n*-n0)/n0 {offset:+.1e} p {pr[deep].mean() / pc if deep.any() else np.nan:.2f}"
            f" | closest {dist.min() / l0 if len(dist) else np.inf:.3f} | fastest {fast}",
            flush=True,
        )

    t0 = time.perf_counter()
    sim.run(t_end=a.until * T, progress=False, callback=cb)
    print(f"wall {time.perf_counter() - t0:.0f} s, {sim.step_count} steps")


def clamp_pressure(sim: Simulation, surface_only: bool, floor: float) -> None:
    """The solve's pressures clamped at ``floor`` (<= 0), on the surface particles only if asked
    (this run's own stage)."""
    solve = sim.method.solve
    solve.clamp = False
    run = solve.run

    def clamped(s, timings):
        run(s, timings)
        low = np.maximum(s.pressure, floor)
        s.pressure = np.where(np.asarray(s.surface, bool), low, s.pressure) if surface_only else low

    solve.run = clamped


def add_background_pressure(sim: Simulation, p_b: float) -> None:
    """grad p += the gradient of a uniform p_b, on the particles not on the surface."""
    gradient = sim.method.gradient
    run = gradient.run

    def with_background(s):
        run(s)
        st = s.state
        uniform = np.zeros(st.n)
        uniform[st.n_dummy :] = p_b
        g, _ = gradient.of(s, uniform)
        inside = ~np.asarray(s.surface, bool)[st.n_boundary - st.n_dummy :]
        s.grad = s.grad + g * inside[:, None]

    gradient.run = with_background


if __name__ == "__main__":
    main()
