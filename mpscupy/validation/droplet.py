"""Droplet validation: square-to-circle relaxation, Laplace pressure, n = 2 period.

Three runs of the ``droplet`` scene, each to ``periods`` theoretical n = 2 periods (Rayleigh in 2D,
omega^2 = 6 sigma/(rho R^3); Lamb in 3D, 8 sigma/(rho R^3)):

  square  : largest/smallest radius of the outline (outermost particle per sector) after the
            transient, and of the free-surface particles (n < beta n0); ejected particles
            (farther than 2 l0 from every other), centre-of-mass drift;
  circle  : mean pressure of particles more than 3 l0 inside the surface over the second half
            of the run (or from ``DropConfig.sample_from``),
            against sigma/R_e (2D) or 2 sigma/R_e (3D), R_e the drop's equimolar radius
            (``equimolar_radius``; also against the nominal R): the PPE pressure itself, the cohesive pressure
            of the potential (minus its pair virial, of order sigma/l0), and the mechanical pressure
            (virial of the pressure and potential pair forces, the pressure of a pair-force fluid);
            and the kinetic energy of the drop at rest (noise) per surface energy;
  ellipse : period of the extent along x (aspect 1.2) and of the second moment D = <x^2> - <y^2>,
            each from its successive maxima and from a fit of a damped oscillation to the whole
            record (``fit_period``; the criterion's is D's fit), against the theory at R_e.

:func:`measure` runs them and returns the summary; ``scripts/validation/droplet.py`` is its
command line.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from mpscupy.backends import get_backend
from mpscupy.neighbors import find_pairs
from mpscupy.operators import lattice_constants, weight
from mpscupy.physics.surface_tension import coefficient, potential_derivative
from mpscupy.scenes import make_case
from mpscupy.scenes.droplet import n2_period
from mpscupy.simulation import Simulation
from mpscupy.validation.ensemble import jittered_start

#: the drop's radius in every run (R/l0 sets l0)
RADIUS = 1e-3


@dataclass(frozen=True)
class DropConfig:
    """One drop validation: dimension, R/l0, run length in n = 2 periods, backend and solver;
    where the samples start (in periods; None: half-way through the run); and a jitter of the
    start (each fluid particle moved by a normal deviate of ``jitter`` l0, generator ``seed``),
    for an ensemble of runs whose round-off paths part."""

    dim: int = 2
    resolution: float = 10.0
    periods: float = 3.0
    backend: str = "numpy"
    solver: str = "pcg-jacobi"
    sample_from: float | None = None
    jitter: float = 0.0
    seed: int = 0

    @property
    def window_start(self) -> float:
        """The first sampled time, in n = 2 periods."""
        return 0.5 * self.periods if self.sample_from is None else self.sample_from


def outline_ratio(x: np.ndarray, r_over_l0: float) -> float:
    """Largest/smallest radius of the drop's outline: the outermost particle in each of
    about pi R/l0 equal angular sectors (2D), or nearest-direction cells of about
    pi (R/l0)^2 Fibonacci directions (3D).

    The free-surface flag (n < beta n0) is no outline: it marks two layers at a curved
    surface (ratio >= R/(R - l0) = 1.11 at R = 10 l0 for a perfect circle) and interior
    vacancies, so its max/min radius measures thickness and defects, not shape.
    """
    r = np.linalg.norm(x, axis=1)
    if x.shape[1] == 2:
        nb = max(8, int(np.pi * r_over_l0))
        sector = ((np.arctan2(x[:, 1], x[:, 0]) + np.pi) / (2 * np.pi) * nb).astype(int) % nb
    else:
        nb = max(16, int(np.pi * r_over_l0**2))
        k = np.arange(nb) + 0.5
        phi = np.arccos(1 - 2 * k / nb)
        th = np.pi * (1 + 5**0.5) * k
        dirs = np.stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)], axis=1)
        sector = np.argmax((x / np.maximum(r, 1e-300)[:, None]) @ dirs.T, axis=1)
    outer = np.zeros(nb)
    np.maximum.at(outer, sector, r)
    outer = outer[outer > 0]
    return float(outer.max() / outer.min())


def lattice_shear_modulus(
    re_st: float, re_n: float, lattice: str = "hex", spacing: float | None = None
) -> dict:
    """Born (affine) shear modulus of a 2D lattice held by the potential and the pressure, in sigma/l0.

    The drop's pair forces are the potential's (eq. 16, attractive between l0 and re_st) and,
    with ``pressure_gradient=sym``, the pressure pair force (d/n0)(p_i + p_j) w / r^2 (x_i - x_j):
    at a uniform pressure K a repulsion of range re_n. K is the cohesive pressure that zeroes the
    lattice virial (the incompressible balance); G = (1/A) d^2 U/d gamma^2 of simple shear. In a
    continuum of uniform density both terms vanish (the integrand is a total derivative), so G is
    the lattice's (solid-like) stiffness. ``spacing`` (in l0): the nearest distance; default the one
    whose number density over re_n is the square lattice's n0, as the PPE holds it. re_st, re_n in l0.
    """
    n0, _ = lattice_constants(2, re_n, 1.0)
    k = int(np.ceil(max(re_st, re_n))) + 3

    def points(a: float) -> np.ndarray:
        i, j = np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1), indexing="ij")
        if lattice == "hex":
            q = np.stack([a * (i + 0.5 * j), a * np.sqrt(3) / 2 * j], axis=-1).reshape(-1, 2)
        else:
            q = np.stack([a * i, a * j], axis=-1).reshape(-1, 2).astype(np.float64)
        return q[np.linalg.norm(q, axis=1) > 0]

    if spacing is None:
        if lattice == "hex":
            lo, hi = 0.9, 1.3  # n(a) decreases with a: bisection for n(a) = n0
            for _ in range(60):
                a = 0.5 * (lo + hi)
                r = np.linalg.norm(points(a), axis=1)
                lo, hi = (a, hi) if np.where(r < re_n, re_n / r - 1, 0).sum() > n0 else (lo, a)
            spacing = 0.5 * (lo + hi)
        else:
            spacing = 1.0
    q = points(spacing)
    r = np.linalg.norm(q, axis=1)
    area = (np.sqrt(3) / 2 if lattice == "hex" else 1.0) * spacing**2
    C = coefficient(2, 1.0, 1.0, re_st)
    # pair potentials phi with F_i = phi'(r) (x_j - x_i)/r: the potential is -C e (a well at l0)
    d1 = -C * potential_derivative(r, 1.0, re_st)
    d2 = np.where(r < re_st, -C * (2 * r - 1.0 - re_st), 0.0)
    w = np.where(r < re_n, re_n / r - 1.0, 0.0)
    dw = np.where(r < re_n, -re_n / r**2, 0.0)
    q1 = -4.0 * w / (n0 * r)  # pressure pair force at p = 1, d = 2
    q2 = -4.0 * (dw / r - w / r**2) / n0
    c2 = (q[:, 0] * q[:, 1] / r) ** 2
    s2 = q[:, 1] ** 2 - c2

    def modulus(f1: np.ndarray, f2: np.ndarray) -> float:
        return float(0.5 * np.sum(f2 * c2 + f1 / r * s2) / area)

    def virial(f1: np.ndarray) -> float:
        return float(-np.sum(r * f1) / (4 * area))

    K = -virial(d1) / virial(q1)
    g_pot, g_p = modulus(d1, d2), K * modulus(q1, q2)
    return dict(
        lattice=lattice, spacing=spacing, cohesive_K=K, G_potential=g_pot, G_pressure=g_p, G=g_pot + g_p
    )


def backend_for(name: str) -> Any:
    """A backend name, or "numpy-fused": numpy through the fused-kernel path (``XpKernels``, the
    CUDA kernels' tested twin), where ``ppe_values`` acts."""
    if name != "numpy-fused":
        return name
    from mpscupy.backends.numpy_backend import NumpyBackend
    from mpscupy.backends.xp_kernels import XpKernels

    bk = NumpyBackend()
    bk.kernels = XpKernels(bk)
    return bk


def run(shape: str, cfg: DropConfig, extra: dict) -> tuple[Simulation, list, float, np.ndarray]:
    """One run to ``cfg.periods`` n = 2 periods: samples from ``cfg.window_start`` on (every fifth
    step), and per step
    (t, D) with D = <x^2> - <y^2> (2D) or <x^2> - (<y^2> + <z^2>)/2 (3D), in l0^2."""
    R = RADIUS
    l0 = R / cfg.resolution
    case = make_case("droplet", dim=cfg.dim, R=R, l0=l0, shape=shape, **extra)
    p = case.params
    T = n2_period(p["dim"], p["sigma"], p["rho"], R)
    bk = get_backend(backend_for(cfg.backend))
    state = jittered_start(case, bk, cfg.jitter, cfg.seed)
    sim = Simulation(case, backend=bk, solver=cfg.solver, timing=False, state=state)
    samples, moment = [], []

    def cb(s):
        if s.step_count % 5 == 0 and s.time > cfg.window_start * T:
            samples.append(s.state.to_host())
        if shape == "ellipse":
            x = s.state.position[s.state.fluid]
            m2 = ((x - x.mean(axis=0)) ** 2).mean(axis=0)
            moment.append((s.time, float(m2[0] - m2[1:].mean()) / l0**2))

    t0 = time.perf_counter()
    sim.run(t_end=cfg.periods * T, progress=False, callback=cb)
    return sim, samples, time.perf_counter() - t0, np.array(moment)


def maxima_period(t: np.ndarray, y: np.ndarray) -> tuple[float, list[float]]:
    """Mean spacing of the interior local maxima of y: y smoothed over ~1/60 of the record, a
    maximum being the largest value within +-1/12 of the record (+-T/4 over three periods, so
    that the jitter of a surface particle cannot split one crest into two), and none taken at
    the record's ends (the smoothing moves a drop's initial crest, t = 0, to t ~ 0.05-0.1 T, and
    counting it shortens the period from the x-extent by 5%, e.g. 0.948 instead of 1.000 T for the
    2D drop at R/l0 = 10). NaN if fewer than two maxima."""
    k = max(1, len(y) // 60)
    ys = np.convolve(y, np.ones(k) / k, mode="same")
    w = max(k, len(y) // 12)
    # only maxima whose whole +-w window lies inside the record
    peaks = [i for i in range(w + 1, len(ys) - w - 1) if ys[i] == ys[i - w : i + w + 1].max()]
    per = float(np.mean(np.diff(t[peaks]))) if len(peaks) >= 2 else float("nan")
    return per, t[peaks].tolist()


def equimolar_radius(n: int, l0: float, dim: int) -> float:
    """Radius of the disk (2D) or sphere (3D) that holds ``n`` particles at the bulk density, one
    l0^d of liquid each: Gibbs' equimolar dividing surface of the drop. Laplace's pressure and
    Rayleigh's and Lamb's periods are laws of the drop's radius, and the lattice points within a
    nominal R are not pi R^2 / l0^2 of them (305 instead of 314 at R/l0 = 10 in 2D: R_e = 0.985 R)."""
    v = n * l0**dim
    return float(np.sqrt(v / np.pi) if dim == 2 else (3.0 * v / (4.0 * np.pi)) ** (1.0 / 3.0))


def fit_period(t: np.ndarray, y: np.ndarray, guess: float) -> dict:
    """Least-squares fit of a damped oscillation about a drifting mean,

        y = c0 + c1 t + exp(-g t) (a cos(w t) + b sin(w t)),

    to the whole record: period 2 pi/w, damping rate g (1/s), and the rms residual over the
    amplitude. The maxima of ``maxima_period`` time the crests that fall inside the record, two or
    three over three periods, each to the jitter of the signal (+-0.05 T for the x-extent of a 3D
    drop at R/l0 = 10); the fit takes every sample. For fixed (w, g) the model is linear in
    (c0, c1, a, b): those are solved exactly, (w, g) by a grid about ``guess`` (the theory's
    period) refined by Nelder-Mead. NaN where the record holds less than one period."""
    from scipy.optimize import minimize

    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    nan = dict(period=float("nan"), damping=float("nan"), residual=float("nan"))
    if len(t) < 20 or t[-1] - t[0] < guess:
        return nan
    t0, ts = t[0], t[-1] - t[0]
    u = (t - t0) / ts  # the fit in the record's own time, so (w, g) are of order 1-100

    def solve(q: np.ndarray) -> tuple[float, np.ndarray]:
        w, g = q
        e = np.exp(-g * u)
        M = np.stack([np.ones_like(u), u, e * np.cos(w * u), e * np.sin(w * u)], axis=1)
        coef, *_ = np.linalg.lstsq(M, y, rcond=None)
        r = y - M @ coef
        return float(r @ r), coef

    w0 = 2 * np.pi * ts / guess
    grid = [(w, g) for w in w0 * np.linspace(0.7, 1.4, 71) for g in np.linspace(0.0, 3.0, 16)]
    best = min(grid, key=lambda q: solve(np.array(q))[0])
    opt = minimize(
        lambda q: solve(q)[0], np.array(best), method="Nelder-Mead", options=dict(xatol=1e-6, fatol=1e-14)
    )
    w, g = opt.x
    sse, coef = solve(opt.x)
    amp = float(np.hypot(coef[2], coef[3]))
    return dict(
        period=float(2 * np.pi * ts / w),
        damping=float(g / ts),
        residual=float(np.sqrt(sse / len(y)) / amp) if amp > 0 else float("nan"),
    )


def square(cfg: DropConfig, extra: dict, res: dict, p: dict, n0: float) -> None:
    """Square start: outline and free-surface radius ratios, ejected particles, drift."""
    l0, R = p["l0"], p["R"]
    sim, samples, wall, _ = run("square", cfg, extra)
    ratios, outline, drift, ejected = [], [], [], 0
    com0 = 0.0
    for h in samples:
        x = h["position"]
        pr = find_pairs(x, p["re_n"] * l0)
        nd = np.bincount(pr.i, weight(pr.r, p["re_n"] * l0, l0), minlength=len(x))
        c = x.mean(axis=0)
        rr = np.linalg.norm(x - c, axis=1)[nd < p["beta"] * n0]
        ratios.append(rr.max() / rr.min())
        outline.append(outline_ratio(x - c, R / l0))
        drift.append(np.linalg.norm(c - com0) / l0)
        near = find_pairs(x, 2 * l0)
        ejected = max(ejected, int((np.bincount(near.i, minlength=len(x)) == 0).sum()))
    res["square"] = dict(
        outline_ratio_mean=float(np.mean(outline)),
        outline_ratio_max=float(np.max(outline)),
        radius_ratio_mean=float(np.mean(ratios)),
        radius_ratio_max=float(np.max(ratios)),
        ejected=ejected,
        com_drift_l0_max=float(np.max(drift)),
        wall_seconds=wall,
        n=sim.state.n,
        steps=sim.step_count,
        backend=sim.backend.name,
        device=sim.backend.device_name,
    )


def block_sem(values: np.ndarray, blocks: int) -> float:
    """Standard error of the mean of a time series from the means of ``blocks`` consecutive
    blocks of equal length (the batch-means estimate; NaN with fewer samples than blocks)."""
    n = len(values) // blocks
    if n == 0:
        return math.nan
    means = np.asarray(values[: n * blocks], dtype=float).reshape(blocks, n).mean(axis=1)
    return float(means.std(ddof=1) / math.sqrt(blocks))


def shell_sums(rad: np.ndarray, values: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sum and count of ``values`` in the shells edges[k] <= rad < edges[k + 1] (beyond the last
    edge: the last shell), for a radial profile of the pressure."""
    k = np.clip(np.searchsorted(edges, rad, side="right") - 1, 0, len(edges) - 2)
    n = len(edges) - 1
    return np.bincount(k, values, minlength=n), np.bincount(k, minlength=n).astype(float)


def pair_anisotropy(x: np.ndarray, i: np.ndarray, force: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """S_tt - S_rr of each particle's pair virial S_i = 1/2 sum_k force_k dx_k (the pairs k of i,
    force_k the force per volume on i from j, dx_k = x_j - x_i) [Pa], the surface taken normal to
    the radius from the drop's centre (S_tt averaged over the d - 1 directions along it)."""
    d = x.shape[1]
    S = np.zeros((len(x), d, d))
    np.add.at(S, i, 0.5 * force[:, :, None] * dx[:, None, :])
    rv = x - x.mean(axis=0)
    nr = rv / np.maximum(np.linalg.norm(rv, axis=1), 1e-30)[:, None]
    srr = np.einsum("ni,nij,nj->n", nr, S, nr)
    return (np.trace(S, axis1=1, axis2=2) - srr) / (d - 1) - srr


def csf_anisotropy(x: np.ndarray, p: dict) -> np.ndarray:
    """S_tt - S_rr of every particle of a drop held by the stress CSF (``csf_form=stress``) [Pa]:
    the virial stress of its pairs, S_i = 1/2 sum_j rho a_ij (x_j - x_i), along the surface less
    across it (``pair_anisotropy``). Its integral through the band is the tension."""
    from mpscupy.physics.base import StageContext
    from mpscupy.physics.csf import ContinuumSurfaceForce

    bk = get_backend("numpy")
    st = ContinuumSurfaceForce(p)
    ctx = StageContext.at_rest(bk, x, st.re, p["l0"])
    pair, coef = st.stress_pairs(ctx)
    return pair_anisotropy(x, ctx.i, p["rho"] * coef * pair, ctx.dx)


def pressure_anisotropy(x: np.ndarray, pressure: np.ndarray, p: dict, n0: float) -> np.ndarray:
    """S_tt - S_rr of the pair stress of the pressure force with ``pressure_gradient=sym``
    (eq. 5 with p_i + p_j for p_j - p_hat_i) [Pa]: rho a_ij = -(d/n0)(p_i + p_j) w dx/r^2, so
    S_i = -1/2 (d/n0) sum_j (p_i + p_j) w dx dx/r^2, which is -p I inside a uniform pressure.
    Near the free surface the pairs that would cross it are missing, more of them across the
    surface than along it, so a pressure in the band is stressed more along the surface than
    across: a negative tension of the pressure itself, which the continuum's isotropic pressure
    does not have."""
    d, l0 = p["dim"], p["l0"]
    re = p["re_n"] * l0
    pr = find_pairs(x, re)
    dx = x[pr.j] - x[pr.i]
    c = -(d / n0) * (pressure[pr.i] + pressure[pr.j]) * weight(pr.r, re, l0) / pr.r**2
    return pair_anisotropy(x, pr.i, c[:, None] * dx, dx)


def stress_balance(x: np.ndarray, aniso: np.ndarray, p: dict, inner: float = 0.0) -> tuple[float, float]:
    """(gamma, p_mech) of a resting drop's pair stress anisotropy S_tt - S_rr (``csf_anisotropy``,
    ``pressure_anisotropy``), averaged in 1 l0 shells about the centre into a field: the tension
    gamma = int (S_tt - S_rr) dr [N/m] and the interior pressure that mechanical balance of that
    stress asks for, p_mech = (d - 1) int (S_tt - S_rr)/r dr [Pa] (d Sigma_rr/dr +
    (d - 1)(Sigma_rr - Sigma_tt)/r = 0 with Sigma_rr = 0 outside and -p inside). ``inner``: the
    radius (in R) from which the shells count: a stress whose anisotropy inside is noise (the
    pressure's) would have it weighted by 1/r, largest in the few particles at the centre."""
    l0, R, d = p["l0"], p["R"], p["dim"]
    rad = np.linalg.norm(x - x.mean(axis=0), axis=1)
    aniso = np.where(rad >= inner * R, aniso, 0.0)
    edges = np.arange(0.0, R / l0 + 4.0) * l0
    total, _ = shell_sums(rad, aniso, edges)
    ring = edges[1:] ** d - edges[:-1] ** d
    field = total * l0**d / (np.pi * ring if d == 2 else 4.0 / 3.0 * np.pi * ring)
    rc = 0.5 * (edges[1:] + edges[:-1])
    return float((field * l0).sum()), float((d - 1) * (field / rc * l0).sum())


def csf_stress_balance(x: np.ndarray, p: dict) -> tuple[float, float]:
    """(gamma, p_mech) of a drop held by the stress CSF (``csf_form=stress``): ``stress_balance``
    of the surface stress alone (``csf_anisotropy``)."""
    return stress_balance(x, csf_anisotropy(x, p), p)


def circle(cfg: DropConfig, extra: dict, res: dict, p: dict, n0: float) -> None:
    """Circle at rest: PPE, cohesive and mechanical pressure inside; kinetic energy (noise)."""
    l0, R, d = p["l0"], p["R"], p["dim"]
    sim, samples, wall, _ = run("circle", cfg, extra)
    re_st = p["re_st"] * l0
    C = coefficient(d, p["sigma"], l0, re_st)
    ppe, cohesive, mech, ke, tension = [], [], [], [], []
    p_tension, p_mech = [], []  # the sym pressure force's own pair stress (stress CSF)
    # the potential's virial means nothing for the stress CSF, which has its own stress balance
    stress_csf = p.get("surface_tension_model") == "csf" and p.get("csf_form") == "stress"
    # the PPE pressure against the distance from the centre, in 1 l0 shells: whether the inner
    # region has reached its plateau (the surface force reaches about 5 l0 into the drop)
    edges = np.arange(0.0, R / l0 + 2.0) * l0
    shell_sum, shell_n = np.zeros(len(edges) - 1), np.zeros(len(edges) - 1)
    for h in samples:
        x = h["position"]
        c = x.mean(axis=0)
        rad = np.linalg.norm(x - c, axis=1)
        inner = rad < R - 3 * l0
        total, count = shell_sums(rad, h["pressure"], edges)
        shell_sum += total
        shell_n += count
        ppe.append(h["pressure"][inner].mean())
        ke.append(0.5 * p["rho"] * l0**d * (h["velocity"] ** 2).sum())
        if stress_csf:
            gam, pm = csf_stress_balance(x, p)
            tension.append(gam)
            mech.append(pm)
            if p["pressure_gradient"] == "sym":
                # the band alone: the surface stress reaches 5 l0 into the drop, within R/2 from
                # R/l0 = 10 on
                pa = pressure_anisotropy(x, h["pressure"], p, n0)
                p_gam, p_pm = stress_balance(x, pa, p, inner=0.5)
                p_tension.append(p_gam)
                p_mech.append(p_pm)
            continue
        pr = find_pairs(x, max(re_st, p["re_n"] * l0))
        # virial pressure of the potential pair forces, (1/(2 d l0^d)) sum_j r_ij . F_ij
        vir = (
            C
            / (2 * d * l0**d)
            * np.bincount(pr.i, potential_derivative(pr.r, l0, re_st) * pr.r, minlength=len(x))
        )
        pp = h["pressure"]
        if p["pressure_gradient"] == "sym":
            # the pressure pair force (p_i + p_j) w/r^2 dx has the virial (1/(2 n0)) sum_j (p_i + p_j) w
            w = weight(pr.r, p["re_n"] * l0, l0)
            p_vir = np.bincount(pr.i, (pp[pr.i] + pp[pr.j]) * w, minlength=len(x)) / (2 * n0)
        else:
            p_vir = pp  # not a pair force: take the PPE pressure itself
        cohesive.append(-vir[inner].mean())
        mech.append((p_vir + vir)[inner].mean())
    # Laplace's jump at the drop's equimolar radius (``equimolar_radius``), and at the nominal R
    r_e = equimolar_radius(int(sim.state.n_fluid), l0, d)
    laplace = p["sigma"] / r_e * (1 if d == 2 else 2)
    nominal = p["sigma"] / R * (1 if d == 2 else 2)
    profile = shell_sum / np.maximum(shell_n, 1) / laplace
    core = np.flatnonzero(edges[1:] <= 0.5 * R)  # shells inside R/2
    res["laplace"] = dict(
        theory=laplace,
        equimolar_radius_over_R=r_e / R,
        ppe_pressure=float(np.mean(ppe)),
        ppe_ratio=float(np.mean(ppe) / laplace),
        # its standard error from the means of four consecutive blocks of the window: the
        # pressure of a resting drop swings slowly (by +-6% between half periods with the mixed
        # source at R/l0 = 10), so the samples are not independent and their own scatter would
        # understate it
        ppe_ratio_block_sem=block_sem(np.asarray(ppe) / laplace, 4),
        ppe_ratio_nominal_R=float(np.mean(ppe) / nominal),
        # the same over the shells inside R/2 (particle-weighted), and shell by shell from the centre
        ppe_ratio_core=float(shell_sum[core].sum() / max(shell_n[core].sum(), 1) / laplace),
        ppe_profile_per_l0=[round(float(v), 4) for v in profile],
        # potential: minus its pair virial (of order sigma/l0); stress CSF: none
        cohesive_pressure=float(np.mean(cohesive)) if cohesive else None,
        cohesive_ratio=float(np.mean(cohesive) / laplace) if cohesive else None,
        # potential: the virial of the pressure and potential pairs; stress CSF: p_mech of
        # csf_stress_balance (what the PPE pressure would be if it balanced the surface stress)
        mechanical_pressure=float(np.mean(mech)),
        mechanical_ratio=float(np.mean(mech) / laplace),
        mechanical_ratio_std=float(np.std(mech) / laplace),
        tension_ratio=float(np.mean(tension) / p["sigma"]) if tension else None,
        # stress CSF with the sym gradient: the tension of the pressure's own pair stress
        # (``pressure_anisotropy``), and the interior pressure that the surface stress and the
        # pressure's band stress together ask for (the PPE pressure where the drop is at rest)
        pressure_tension_ratio=float(np.mean(p_tension) / p["sigma"]) if p_tension else None,
        total_mechanical_ratio=float((np.mean(mech) + np.mean(p_mech)) / laplace) if p_mech else None,
        kinetic_energy_mean=float(np.mean(ke)),
        kinetic_energy_per_surface_energy=float(
            np.mean(ke) / (p["sigma"] * (2 * np.pi * R if d == 2 else 4 * np.pi * R**2))
        ),
        wall_seconds=wall,
        n=sim.state.n,
    )


def ellipse(cfg: DropConfig, extra: dict, res: dict, p: dict) -> None:
    """Elliptic start: the n = 2 period from the maxima of the x-extent and of D, and from a fit
    of a damped oscillation to the whole record of each (``fit_period``); the theory's period at
    the drop's equimolar radius (``equimolar_radius``)."""
    d, R = p["dim"], p["R"]
    sim, _, wall, mom = run("ellipse", cfg, extra)
    r_e = equimolar_radius(int(sim.state.n_fluid), p["l0"], d)
    T = n2_period(d, p["sigma"], p["rho"], r_e)
    t = np.array([r["time"] for r in sim.history])
    ex = np.array([r["extent_x"] for r in sim.history])
    per, peaks = maxima_period(t, ex)
    per_m, peaks_m = maxima_period(mom[:, 0], mom[:, 1])
    fit_x = fit_period(t, ex, T)
    fit_m = fit_period(mom[:, 0], mom[:, 1], T)
    every = max(1, len(mom) // 400)
    res["oscillation"] = dict(
        theory_period=T,
        theory_period_nominal_R=n2_period(d, p["sigma"], p["rho"], R),
        equimolar_radius_over_R=r_e / R,
        # D = <x^2> - <y^2>: the mode's own second moment, every particle in it; the x-extent is
        # the outermost particle's, which carries its jitter
        fit_period=fit_m["period"],
        fit_ratio=fit_m["period"] / T,
        fit_damping=fit_m["damping"],
        fit_residual=fit_m["residual"],
        extent_fit_ratio=fit_x["period"] / T,
        extent_fit_residual=fit_x["residual"],
        moment_record=mom[::every].tolist(),
        measured_period=per,
        ratio=per / T,
        peaks_at_T=(np.array(peaks) / T).tolist(),
        moment_period=per_m,
        moment_ratio=per_m / T,
        moment_peaks_at_T=(np.array(peaks_m) / T).tolist(),
        # D = <x^2> - <y^2>: what is left of the start's deformation over the last period
        moment_left=float(mom[mom[:, 0] > (cfg.periods - 1) * T, 1].mean() / mom[0, 1]),
        wall_seconds=wall,
        n=sim.state.n,
        steps=sim.step_count,
    )


RUNS = ("square", "circle", "ellipse")


def measure(
    cfg: DropConfig | None = None, extra: dict[str, Any] | None = None, runs: tuple[str, ...] = RUNS
) -> dict:
    """Run the drop validation's ``runs`` (a subset of :data:`RUNS`) and return their summary:
    ``square`` (outline ratios, ejected particles, drift), ``laplace`` (the resting drop's
    pressures against sigma/R or 2 sigma/R), ``oscillation`` (the n = 2 period against theory)
    and, in 2D, ``lattice`` (:func:`lattice_shear_modulus`)."""
    cfg = cfg or DropConfig()
    extra = dict(extra or {})
    res: dict = dict(
        dim=cfg.dim,
        resolution=cfg.resolution,
        periods=cfg.periods,
        window_from=cfg.window_start,
        jitter=cfg.jitter,
        seed=cfg.seed,
        params=extra,
    )
    p = make_case("droplet", dim=cfg.dim, R=RADIUS, l0=RADIUS / cfg.resolution, **extra).params
    res["scheme"] = p["scheme"]
    l0, d = p["l0"], p["dim"]
    n0, _ = lattice_constants(d, p["re_n"] * l0, l0)
    if d == 2:
        # the crystal the cold drop freezes into: its shear stiffness against the capillary sigma/R
        res["lattice"] = lattice_shear_modulus(p["re_st"], p["re_n"])
        res["lattice"]["G_over_capillary_stress"] = res["lattice"]["G"] * cfg.resolution
    if "square" in runs:
        square(cfg, extra, res, p, n0)
    if "circle" in runs:
        circle(cfg, extra, res, p, n0)
    if "ellipse" in runs:
        ellipse(cfg, extra, res, p)
    return res
