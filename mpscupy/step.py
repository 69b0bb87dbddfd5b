"""One SMAC time step of the MPS method (paper fig. 1, eq. 4-11), top to bottom.

    1. neighbours at r^n (one search, with a Verlet skin, serves both stages)
    2. explicit stages:  u* = u + dt (nu lap u + g + f_st),  r* = r + dt u*
    3. collision model (optional) on u*, r*
    4. number density n* at r*; free surface n* < beta n0
    5. PPE (eq. 8, or the Tanaka-Masunaga mixed source with ppe_source=mixed; surface
       particles Dirichlet p = 0 or, with free_surface_pressure=ghost, unknowns with p = 0 at
       their missing neighbours) assembled and solved; p = max(p, 0) by default
    6. u' = -(dt/rho) grad p (eq. 5 with p_hat = min_j p_j, p_i, or the momentum-conserving
       p_i + p_j), u = u* + u', r = r* + u' dt

Only the stages the scene asked for run; boundary particles (dummy, wall) sit at
the front of the arrays and never move, so "fluid" is a slice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from mpscupy.backends import Backend
from mpscupy.errors import SolverNotConverged
from mpscupy.neighbors import Pairs, find_pairs
from mpscupy.operators import R_MIN, divergence, lattice_constants, weight
from mpscupy.physics import Stage, StageContext, build_stages
from mpscupy.ppe import free_surface, mixed_source, ppe_operator, ppe_system
from mpscupy.solvers import check_converged, get_solver
from mpscupy.state import ParticleState
from mpscupy.timestep import capillary_limit, cfl_limit, choose_dt


@dataclass
class StepReport:
    """What one step did; the scalars are host values (one transfer per step)."""

    dt: float
    dt_limit: str
    n_particles: int
    n_surface: int
    solver_iterations: int
    solver_residual: float
    kinetic_energy: float
    max_speed: float
    timings: dict[str, float] = field(default_factory=dict)
    neighbor_rebuilds: int = 1
    #: for the stability guard: all fluid values finite, and the closest fluid pair at r*
    finite: bool = True
    min_distance: float = math.inf
    min_distance_id: int = -1


class MPSMethod:
    """The constants, stages and pressure solver of one case; ``advance`` is the step."""

    def __init__(
        self,
        params: dict,
        physics: tuple[str, ...],
        backend: Backend,
        solver: str = "pcg-jacobi",
        solver_options: dict | None = None,
        timing: bool = True,
    ) -> None:
        p = self.params = params
        self.backend = backend
        self.dim = int(p["dim"])
        self.l0 = l0 = float(p["l0"])
        self.rho = float(p["rho"])
        self.re_n = float(p["re_n"]) * l0
        self.re_lap = float(p["re_lap"]) * l0
        self.n0, _ = lattice_constants(self.dim, self.re_n, l0)
        self.n0_lap, self.lam = lattice_constants(self.dim, self.re_lap, l0)
        stages = build_stages(physics, p)
        if p.get("collision", False):
            stages += build_stages(("collision",), p)
        self.explicit: list[Stage] = [s for s in stages if s.explicit]
        self.corrections: list[Stage] = [s for s in stages if not s.explicit]
        radii = [self.re_n, self.re_lap] + [getattr(s, "re", 0.0) for s in stages]
        self.re_max = max(radii)
        #: the reach of the short-radius stages (number density and gradient at re_n, the
        #: collision distance): the radius of the near rows their fused kernels walk
        self.re_near = max([self.re_n] + [s.reach for s in self.corrections])
        self.skin = float(p["skin"]) * l0
        self.solver = get_solver(solver, **(solver_options or {}))
        self.rtol = float(p["rtol"])
        self.maxiter = p.get("maxiter")
        self.timing = timing
        self.fast = bool(p.get("fast_kernels", True))
        self.near_rows = bool(p.get("near_rows", True))

    # -- time step ---------------------------------------------------------------
    def time_step(self, max_speed: float) -> tuple[float, str]:
        """dt = min(CFL, capillary, viscous, dt_max) and the name of the active limit."""
        p = self.params
        limits = {"cfl": cfl_limit(float(p["cfl"]), self.l0, max_speed), **self.static_limits()}
        if p.get("dt_max") is not None:
            limits["dt_max"] = float(p["dt_max"])
        return choose_dt(limits)

    def static_limits(self) -> dict[str, float]:
        """The limits that do not depend on the flow (capillary, viscous)."""
        p = self.params
        out = {}
        if any(s.name == "surface_tension" for s in self.explicit):
            out["capillary"] = capillary_limit(
                self.rho, self.l0, float(p["sigma"]), float(p["capillary_safety"])
            )
        for s in self.explicit:
            lim = s.time_step_limit()
            if lim is not None:
                out[s.name] = lim
        return out

    # -- the step ------------------------------------------------------------------
    def advance(self, st: ParticleState, dt: float, time: float, dt_limit: str = "") -> StepReport:
        bk, xp = self.backend, self.backend.xp
        timings: dict[str, float] = {}
        timed = bk.timed if self.timing else _untimed
        n, nd, nb, d, l0 = st.n, st.n_dummy, st.n_boundary, st.dim, self.l0
        fl = st.fluid
        x = st.position[:n]
        u = st.velocity[:n]

        # the backend's fused kernels (GPU) replace the pair-sized array expressions; the
        # corrective-matrix gradient, the mixed source, the ghost surface and the symmetric
        # gradient have no kernel, so they keep the whole step on the xp path
        prm = self.params
        plain = (
            prm.get("gradient_correction", False)
            or prm.get("ppe_source", "density") == "mixed"
            or prm.get("free_surface_pressure", "dirichlet") == "ghost"
            or prm["pressure_gradient"] == "sym"
        )
        kern = bk.kernels if self.fast and not plain else None
        # the fused kernels of the short-radius stages (density and gradient at re_n, the
        # collision distance) walk each row's pairs within that radius only, which the search
        # writes beside the whole rows: at re_n = 2.1 l0 and a 3.6 l0 search, 38% of each row
        near_r = self.re_near if kern is not None and self.near_rows else None

        # 1. neighbours at r^n; the skin lets the same pairs serve r* below
        with timed(timings, "neighbors"):
            near_n = None if near_r is None else near_r + self.skin
            pairs = find_pairs(x, self.re_max + self.skin, bk, near=near_n)
            f0 = int(bk.to_host(pairs.indptr[nb]))  # fluid rows are the tail of the pair list
            # (a copy of the pair-sized row index only where there are boundary rows to skip,
            # and only for stages without a kernel: the fused ones read the CSR rows)
            fi = None if kern is not None else (pairs.i[f0:] - nb if nb else pairs.i[f0:])
            fj = pairs.j[f0:]
            # displacements are built only if a stage without a kernel asks for them
            fdx = None if kern is not None else x[fj] - x[fl][fi]

        # 2. explicit stages on the fluid
        with timed(timings, "explicit"):
            ctx = StageContext(
                bk,
                x,
                u,
                fi,
                fj,
                fdx,
                pairs.r[f0:],
                st.n_fluid,
                fl,
                d,
                l0,
                dt,
                time,
                pairs=pairs,
                kernels=kern,
            )
            u_star = u.copy()
            if self.explicit:
                acc = self.explicit[0].acceleration(ctx)
                for stage in self.explicit[1:]:
                    acc = acc + stage.acceleration(ctx)
                u_star[fl] += dt * acc
            x_star = x.copy()
            x_star[fl] += dt * u_star[fl]

        # 3. collision model
        rebuilds = 1
        with timed(timings, "collision"):
            if (
                kern is not None
                and self.corrections
                and all(hasattr(s, "correct_fused") for s in self.corrections)
            ):
                # one warp a fluid row, nothing pair-sized built
                rows = pairs.kernel_rows
                for stage in self.corrections:
                    du = stage.correct_fused(kern, x_star, u_star, rows, nb, st.n_fluid, d)
                    u_star[fl] += du
                    x_star[fl] += dt * du
            elif self.corrections:
                # only pairs within reach at r^n (plus the skin) can be within reach at r*
                reach = max(s.reach for s in self.corrections) + self.skin
                in_reach = xp.nonzero(pairs.r[f0:] < reach)[0]
                ci, cj = ctx.i[in_reach], fj[in_reach]
                dx_s = x_star[cj] - x_star[fl][ci]
                cctx = StageContext(
                    bk, x_star, u_star, ci, cj, dx_s, _norm(bk, dx_s), st.n_fluid, fl, d, l0, dt, time
                )
                for stage in self.corrections:
                    du = stage.correct(cctx, u_star)
                    u_star[fl] += du
                    x_star[fl] += dt * du

        # 4. pairs at r*: rebuild if some particle moved more than half the skin
        with timed(timings, "neighbors"):
            disp = x_star[fl] - x[fl]
            moved = math.sqrt(float(bk.to_host((disp * disp).sum(axis=1).max()))) if st.n_fluid else 0.0
            if 2.0 * moved > self.skin:
                pairs = find_pairs(x_star, self.re_max, bk, near=near_r)
                rebuilds = 2
            if kern is None:
                dx_star, r_star = pairs.update(x_star)

        if kern is not None:
            pressure, surface, iterations, residual, grad, rf, jf = self._pressure_fused(
                st, pairs, x_star, dt, time, timings, timed, kern
            )
        else:
            # the fluid rows start where they did unless the pairs were rebuilt at r*
            pf0 = f0 if rebuilds == 1 else int(bk.to_host(pairs.indptr[nb]))
            pressure, surface, iterations, residual, grad, rf, jf = self._pressure_xp(
                st, pairs, pf0, x_star, u_star, dx_star, r_star, dt, time, timings, timed
            )
        with timed(timings, "correction"):
            du = -(dt / self.rho) * grad
            st.velocity[fl] = u_star[fl] + du
            st.position[fl] = x_star[fl] + dt * du
            st.pressure[nd:n] = pressure
            st.pressure[:nd] = 0.0

        # one transfer for every scalar the diagnostics and the stability guard need
        with timed(timings, "diagnostics"):
            uf = st.velocity[fl]
            sp2 = (uf * uf).sum(axis=1)
            k_min = xp.argmin(rf) if rf.shape[0] else xp.asarray(0)
            n_surf, ke, vmax2, finite, rmin, id_min = bk.scalars_to_host(
                surface[nb - nd :].sum(),
                0.5 * self.rho * l0**d * sp2.sum(),
                sp2.max() if st.n_fluid else 0.0,
                xp.isfinite(sp2.sum() + st.position[fl].sum() + pressure.sum()),
                rf[k_min] if rf.shape[0] else xp.inf,
                st.id[fl][jf[k_min]] if rf.shape[0] else -1,
            )
        if self.timing:
            bk.settle_timings()
        return StepReport(
            dt=dt,
            dt_limit=dt_limit,
            n_particles=n,
            n_surface=int(n_surf),
            solver_iterations=int(iterations),
            solver_residual=float(residual),
            kinetic_energy=ke,
            max_speed=math.sqrt(vmax2) if vmax2 == vmax2 else math.nan,
            timings=timings,
            finite=bool(finite),
            min_distance=float(rmin),
            min_distance_id=int(id_min) if id_min == id_min else -1,
            neighbor_rebuilds=rebuilds,
        )

    # -- pressure: number density, PPE, solve, gradient ---------------------------------
    def _solve(self, system: Any, x0: Any, time: float, timings: dict) -> tuple[Any, int, float]:
        """Solve the assembled PPE; raise SolverNotConverged rather than go on with it."""
        res = self.solver.solve(self.backend, system.A, system.b, x0=x0, rtol=self.rtol, maxiter=self.maxiter)
        try:
            check_converged(res, self.rtol)
        except SolverNotConverged as exc:
            raise SolverNotConverged(f"{exc} (t = {time:.6g} s, {system.n_unknown} unknowns)", res) from None
        timings["solve_transfer"] = res.transfer_seconds
        return res.x, res.iterations, res.residual

    def _pressure_xp(
        self,
        st: ParticleState,
        pairs: Pairs,
        pf0: int,
        x_star: Any,
        u_star: Any,
        dx_star: Any,
        r_star: Any,
        dt: float,
        time: float,
        timings: dict,
        timed: Any,
    ) -> tuple:
        """Steps 5-7 as array expressions over the pairs (the reference path, and the CPU's).

        ``pf0`` is where the fluid rows start in the pair list.
        """
        bk, xp = self.backend, self.backend.xp
        n, nd, nb, d, l0 = st.n, st.n_dummy, st.n_boundary, st.dim, self.l0
        # 5. number density and free surface of the pressure-carrying particles [nd, n)
        with timed(timings, "density"):
            p0 = int(bk.to_host(pairs.indptr[nd]))
            pi = pairs.i[p0:] - nd
            pj = pairs.j[p0:] - nd  # negative: dummy neighbour
            pr = r_star[p0:]
            m = n - nd
            w_n = weight(pr, self.re_n, l0, xp)
            n_star = bk.segment_sum(pi, w_n, m)
            surface = free_surface(n_star, self.n0, float(self.params["beta"]))
            source = surface_div = None
            mixed = self.params.get("ppe_source", "density") == "mixed"
            ghost = self.params.get("free_surface_pressure", "dirichlet") == "ghost"
            if mixed or ghost:
                # div u* at r* over every neighbour (walls and dummies at rest take part);
                # u* carries this step's explicit forces
                div_u = divergence(
                    bk, u_star, pairs.i[p0:], pairs.j[p0:], dx_star[p0:], pr, w_n, self.n0, d, n, l0
                )[nd:]
                if mixed:
                    source = mixed_source(n_star, self.n0, div_u, dt, float(self.params["source_gamma"]))
                if ghost:
                    surface_div = dt * div_u
        # 6. PPE (eq. 8)
        with timed(timings, "assembly"):
            system = ppe_system(
                bk,
                pi,
                pj,
                weight(pr, self.re_lap, l0, xp),
                n_star,
                surface,
                source=source,
                surface_divergence=surface_div,
                **self._ppe_constants(dt),
            )
        with timed(timings, "solve"):
            pressure = xp.zeros(m, dtype=x_star.dtype)
            iterations, residual = 0, 0.0
            if system.n_unknown:
                x0 = st.pressure[nd:n][system.unknown]
                sol, iterations, residual = self._solve(system, x0, time, timings)
                pressure[system.unknown] = sol
            if self.params.get("clamp_negative_pressure", True):
                pressure = xp.maximum(pressure, 0.0)
        # 7. pressure gradient on the fluid (eq. 5)
        with timed(timings, "correction"):
            gi = pairs.i[pf0:] - nb
            gj = pairs.j[pf0:]
            g_ok = (gj >= nd) & (r_star[pf0:] < self.re_n)
            gw = xp.where(g_ok, weight(r_star[pf0:], self.re_n, l0, xp), 0.0)
            p_all = xp.zeros(n, dtype=x_star.dtype)
            p_all[nd:] = pressure
            p_fluid = p_all[st.fluid]
            scheme = self.params["pressure_gradient"]
            if scheme == "eq5":
                pair_p = p_all[gj] - p_fluid[gi]
            elif scheme == "sym":
                # (p_i + p_j) w dx/r^2 is antisymmetric in (i, j): fluid momentum is conserved,
                # which neither p_hat = min nor eq. 5 is (the drift of a free drop)
                pair_p = p_all[gj] + p_fluid[gi]
            else:
                # p_hat_i = min(p_i, min_j p_j) keeps every pair repulsive (Koshizuka & Oka 1996)
                p_nb = xp.where(g_ok, p_all[gj], xp.inf)
                p_hat = bk.segment_min(gi, p_nb, st.n_fluid, p_fluid)
                pair_p = p_all[gj] - p_hat[gi]
            # r is capped as in w: coincident particles (dx = 0) get no force, never inf/NaN
            r2g = xp.maximum(r_star[pf0:] ** 2, (R_MIN * l0) ** 2)
            coef = pair_p * gw / r2g
            grad = (d / self.n0) * bk.segment_sum(gi, dx_star[pf0:] * coef[:, None], st.n_fluid)
            if self.params.get("gradient_correction", False):
                grad = corrected(bk, grad, gi, dx_star[pf0:], gw / r2g, st.n_fluid, d, self.n0)
            # for the stability guard: distances of fluid pairs, and the row of each
            rf = xp.where(gj >= nb, r_star[pf0:], xp.inf)
        return pressure, surface, iterations, residual, grad, rf, gi

    def _pressure_fused(
        self,
        st: ParticleState,
        pairs: Pairs,
        x_star: Any,
        dt: float,
        time: float,
        timings: dict,
        timed: Any,
        kern: Any,
    ) -> tuple:
        """Steps 5-7 with the backend's fused kernels: the same quantities, nothing pair-sized."""
        bk, xp = self.backend, self.backend.xp
        n, nd, nb, d, l0 = st.n, st.n_dummy, st.n_boundary, st.dim, self.l0
        rmin = R_MIN * l0
        m = n - nd
        # the rows within re_n (+ skin) where the search kept them (NearRows), else whole rows
        rows = pairs.kernel_rows
        with timed(timings, "density"):
            n_star = kern.density(x_star, rows.indptr, rows.j, nd, m, d, self.re_n, rmin)
            surface = free_surface(n_star, self.n0, float(self.params["beta"]))
        with timed(timings, "assembly"):
            system = ppe_operator(
                bk, x_star, pairs, nd, n_star, surface, re=self.re_lap, rmin=rmin, **self._ppe_constants(dt)
            )
        with timed(timings, "solve"):
            iterations, residual = 0, 0.0
            if system.n_unknown:
                x0 = xp.where(system.unknown, st.pressure[nd:n], 0.0)
                pressure, iterations, residual = self._solve(system, x0, time, timings)
            else:
                pressure = xp.zeros(m, dtype=x_star.dtype)
            if self.params.get("clamp_negative_pressure", True):
                pressure = xp.maximum(pressure, 0.0)
        with timed(timings, "correction"):
            p_all = xp.zeros(n, dtype=x_star.dtype)
            p_all[nd:] = pressure
            use_min = self.params["pressure_gradient"] != "eq5"
            grad, rf, _ = kern.pressure_gradient(
                x_star,
                p_all,
                rows.indptr,
                rows.j,
                nb,
                nd,
                st.n_fluid,
                d,
                self.re_n,
                rmin,
                use_min,
                d / self.n0,
            )
        return pressure, surface, iterations, residual, grad, rf, xp.arange(st.n_fluid)

    def _ppe_constants(self, dt: float) -> dict[str, float]:
        return dict(
            n0_lap=self.n0_lap,
            lam=self.lam,
            n0=self.n0,
            dim=self.dim,
            dt=dt,
            rho=self.rho,
            alpha=float(self.params["alpha"]),
            relax=float(self.params["relax"]),
            values=str(self.params.get("ppe_values", "float64")),
        )


def corrected(bk: Backend, grad: Any, i: Any, dx: Any, w_r2: Any, n: int, d: int, n0: float) -> Any:
    """First-order corrected gradient: C_i^-1 applied to the eq. 5 sum (Khayyer & Gotoh 2011).

    C_i = (d/n0) sum_j w dx dx^T / r^2 is the identity on a full lattice, so this leaves eq. 5
    unchanged there, and restores exactness for linear fields where the neighbourhood is cut off
    (free surface). Rows whose C_i is near singular (too few neighbours) keep eq. 5.
    """
    xp = bk.xp
    outer = (dx[:, :, None] * dx[:, None, :]).reshape(-1, d * d) * w_r2[:, None]
    C = (d / n0) * bk.segment_sum(i, outer, n).reshape(n, d, d)
    det = xp.linalg.det(C)
    ok = det > 0.1**d  # C ~ I on a lattice; a cut-off half-space still has det ~ 0.5^(d-1)
    eye = xp.broadcast_to(xp.eye(d, dtype=C.dtype), C.shape)
    Cinv = xp.linalg.inv(xp.where(ok[:, None, None], C, eye))
    return xp.where(ok[:, None], (Cinv @ grad[:, :, None])[:, :, 0], grad)


def _norm(bk: Any, dx: Any) -> Any:
    return bk.xp.sqrt(bk.row_dot(dx, dx))


class _untimed:
    def __init__(self, sink: dict, key: str) -> None:
        pass

    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: Any) -> None:
        return None


__all__ = ["MPSMethod", "Pairs", "StepReport"]
