"""Surface tension by the free-energy inter-particle potential of Kondo et al. (paper eq. 12-18).

Between fluid particles closer than re_st the potential E = C e(r) with
e(r) = 1/3 (r - 3/2 l0 + 1/2 re)(r - re)^2 (eq. 13) gives the pair acceleration

    a_i = sum_j C (r_ij - l0)(r_ij - re) (x_i - x_j) / r_ij / (rho l0^d)     (eq. 16-17)

repulsive below l0 and attractive between l0 and re. C follows from sigma by
the lattice sum of e over particle pairs across a plane (eq. 15). The raw force
is then smoothed along pair directions (eq. 18). Both sums are antisymmetric
in (i, j), so the total force on any particle set is zero.
"""

from __future__ import annotations

import itertools
from functools import cache
from typing import Any

import numpy as np

from mpscupy.operators import lattice_constants, weight
from mpscupy.params import Param, closed_fraction, non_negative
from mpscupy.physics.base import Stage, StageContext

PARAMS = (
    Param(
        "c_smooth",
        1.0,
        float,
        "smoothing coefficient of the surface-tension force (eq. 18)",
        check=non_negative,
    ),
    Param(
        "surface_tension_model",
        "potential",
        str,
        "'potential': Kondo's inter-particle potential (eq. 12-18; scheme=paper); 'csf': continuum "
        "surface force (Brackbill 1992), no bulk cohesion (mpscupy/physics/csf.py; scheme=capillary)",
        choices=("potential", "csf"),
    ),
    Param(
        "csf_form",
        "curvature",
        str,
        "csf: 'curvature': sigma kappa grad c with kappa = -div n (curvature 10-20% high on a lattice "
        "disk); 'stress': divergence of the surface stress sigma (I - n n) |grad c| (Lafaurie 1994) by "
        "antisymmetric central pairs (no curvature, momentum exact; scheme=capillary)",
        choices=("stress", "curvature"),
    ),
    Param(
        "fragment_cohesion",
        0.0,
        float,
        "csf: Kondo's pair potential (eq. 16-17) also on the fragments too small for the surface "
        "band: on the pairs of a particle with fewer liquid neighbours within re_st than this "
        "fraction of a full lattice neighbourhood, weighted by how far below it is (0: off; the "
        "capillary stress alone holds no fragment of a few particles; scheme=capillary: 0.2)",
        check=closed_fraction,
    ),
    Param(
        "csf_depth_correction",
        False,
        bool,
        "csf stress: scale each particle's tension by 1 - delta kappa/(d - 1), delta the band's depth "
        "below the liquid's equimolar surface on a flat lattice (0.77 l0 in 2D, 0.65 l0 in 3D at "
        "re_st = 3.1): the band lies inside the liquid, and uncorrected it asks for sigma/(R - delta) "
        "and rings too fast (scheme=capillary, with csf_pressure_tension, which makes up the "
        "pressure deficit it leaves at finer resolutions: docs/results/validation_schemes.md, 'The "
        "band's depth')",
    ),
    Param(
        "csf_pressure_tension",
        False,
        bool,
        "csf stress with the sym gradient: raise the stress's normalisation B by 1/(1 + c), c the "
        "tension of the pressure's own pair stress in the surface band per the band's tension "
        "(measured on resting drops: -0.072 in 2D, -0.113 in 3D), so that the whole band, the surface "
        "stress and the pressure that holds it, carries sigma (docs/results/validation_schemes.md, "
        "'The pressure's own tension')",
    ),
    Param(
        "csf_threshold",
        0.15,
        float,
        "csf: a particle has a surface normal where the neighbourhood average of grad c exceeds this, "
        "in 1/l0 (flat lattice, re_st = 3.1: 0.54, 0.28, 0.09 in the outer three layers, which "
        "carry 0.815, 0.184, 0.001 of |grad c|)",
        check=non_negative,
    ),
)


def potential(r: Any, l0: float, re: float, xp: Any = np) -> Any:
    """e(r) of eq. 13 (zero for r >= re)."""
    return xp.where(r < re, (r - 1.5 * l0 + 0.5 * re) * (r - re) ** 2 / 3.0, 0.0)


def potential_derivative(r: Any, l0: float, re: float, xp: Any = np) -> Any:
    """de/dr = (r - l0)(r - re) for r < re, else 0."""
    return xp.where(r < re, (r - l0) * (r - re), 0.0)


@cache
def plane_sum(dim: int, re: float) -> float:
    """Sum of e(r)/l0^3 over lattice pairs across a plane, per l0^(d-1) of plane (re in l0).

    One particle per l0^(d-1) of the plane: the column of particles i at
    (0, ..., -k), k >= 0, paired with every lattice point j on the other side.
    """
    k = int(np.ceil(re)) + 1
    col = np.array([[0] * (dim - 1) + [-m] for m in range(k + 1)], dtype=np.float64)
    other = np.array(
        [list(t) + [z] for t in itertools.product(range(-k, k + 1), repeat=dim - 1) for z in range(1, k + 2)],
        dtype=np.float64,
    )
    r = np.sqrt(((other[None, :, :] - col[:, None, :]) ** 2).sum(axis=2)).ravel()
    return float(potential(r, 1.0, re).sum())


def coefficient(dim: int, sigma: float, l0: float, re: float) -> float:
    """C of eq. 15: 2 sigma l0^2 / Sigma in 3D and 2 sigma l0 / Sigma in 2D.

    Sigma = plane_sum * l0^3 is the potential sum across a plane per particle of
    it; 3D, re = 3.1 l0 gives C = 0.0756 sigma / l0.
    """
    s = plane_sum(dim, re / l0) * l0**3
    return 2.0 * sigma * l0 ** (dim - 1) / s


class SurfaceForce(Stage):
    """What every surface-tension model reads: sigma, l0, dim, the range re_st and rho.

    One stage name for all models, so that the step applies the capillary time-step limit
    to whichever ``surface_tension_model`` is chosen.
    """

    name = "surface_tension"

    def __init__(self, params: dict) -> None:
        super().__init__(params)
        self.sigma = float(params["sigma"])
        self.enabled = self.sigma > 0.0
        self.l0 = float(params["l0"])
        self.dim = int(params["dim"])
        self.re = float(params["re_st"]) * self.l0
        self.rho = float(params["rho"])
        #: Kondo's potential coefficient C (eq. 15): the potential's force, and the CSF's on
        #: fragments (``fragment_cohesion``)
        self.C = coefficient(self.dim, self.sigma, self.l0, self.re)

    @property
    def potential_scale(self) -> float:
        """C / (rho l0^d): eq. 16-17's pair force as an acceleration."""
        return self.C / (self.rho * self.l0**self.dim)

    def liquid_pairs(self, ctx: StageContext) -> Any:
        """The pairs of two fluid particles closer than re_st (walls take no part: no wetting)."""
        return (ctx.j >= ctx.fluid.start) & (ctx.r < self.re) & (ctx.r > 0)


class SurfaceTension(SurfaceForce):
    """The Kondo inter-particle potential force (eq. 16-17) with the smoothing of eq. 18."""

    def __init__(self, params: dict) -> None:
        super().__init__(params)
        l0 = self.l0
        self.c_smooth = float(params["c_smooth"])
        self.re_smooth = float(params["re_n"]) * l0
        self.n0_smooth, _ = lattice_constants(self.dim, self.re_smooth, l0)

    def acceleration(self, ctx: StageContext) -> Any:
        return ctx.ops.surface_tension(ctx, self)

    def pair_force(self, ctx: StageContext) -> Any:
        """Eq. 16-17 with the smoothing of eq. 18, as array expressions over the pairs (the
        reference of the fused kernels)."""
        bk, xp = ctx.backend, ctx.backend.xp
        scale = self.potential_scale
        ok = self.liquid_pairs(ctx)
        rs = xp.where(ok, ctx.r, 1.0)
        e = ctx.dx / rs[:, None]  # unit vector i -> j
        mag = xp.where(ok, potential_derivative(ctx.r, self.l0, self.re, xp), 0.0)
        # (x_i - x_j)/r = -e
        f = -scale * bk.segment_sum(ctx.i, e * mag[:, None], ctx.n_fluid)
        if self.c_smooth == 0.0:
            return f
        return self.smooth(ctx, f, e, ok)

    def smooth(self, ctx: StageContext, f: Any, e: Any, ok: Any) -> Any:
        """Eq. 18: f_i + C_s (d/n0) sum_j ((f_j - f_i) . e_ij) e_ij w_ij."""
        bk, xp = ctx.backend, ctx.backend.xp
        nb = ctx.fluid.start
        near = ok & (ctx.r < self.re_smooth)
        w = xp.where(near, weight(ctx.r, self.re_smooth, self.l0, xp), 0.0)
        jl = xp.where(near, ctx.j - nb, 0)
        df = f[jl] - f[ctx.i]
        proj = bk.row_dot(df, e) * w
        return f + self.c_smooth * (self.dim / self.n0_smooth) * bk.segment_sum(
            ctx.i, e * proj[:, None], ctx.n_fluid
        )

    def time_step_limit(self) -> float | None:
        return None  # the capillary limit is applied by the step with its safety factor
