"""Surface tension as a continuum surface force (Brackbill et al. 1992) on the MPS pairs.

The alternative to the Kondo potential (``surface_tension_model=csf``; with ``csf_form=stress`` the
surface force of ``scheme=capillary``, the drops' and jets' default): the potential's
pair forces need a cohesive background pressure K ~ 2 sigma/l0 that gives the particle lattice a
shear stiffness ~ sigma/l0, so a drop rings like an elastic solid (docs/results/validation.md, "Droplet:
why the cold drop is stiff"). CSF puts a force only where the colour c (1 in the liquid, 0 outside)
changes, f = sigma kappa grad c, and asks for no bulk pressure.

    grad c_i = A sum_j (x_j - x_i)/r_ij s(r_ij),  s(r) = (1 - r/re)^2   (fluid neighbours, r < re)

is a gradient of c with c = 0 at the missing neighbours (the sum over a full lattice vanishes).
A = 2d / sum_lattice r s(r) makes its integral through a flat lattice surface exactly 1 (a column
of particles carries sum_{b>0} b^2 s/r = half the lattice sum of r s / d), so |grad c| is the surface
delta and grad c points into the liquid. The smooth s instead of the MPS w/r^2 because w/r^2 turns
particle disorder into spurious normals: at a jitter of 0.1 l0 the interior |grad c| reaches
1.4/l0 with w/r^2, 0.36/l0 with s, against 0.8/l0 in a flat surface's outer layer.
The normal nhat is grad c averaged once over the neighbourhood with the weight s, normalised; it is
valid where that average exceeds ``csf_threshold`` (so interior noise, which averages out, has none).
On a lattice disk the raw normals jump at the staircase steps and the curvature of the outer
(convex) corners outweighs that of the inner ones (total turn 1.55 x 2 pi at R = 10 l0); one average
brings it to 1.0-1.1. The curvature, -div nhat over neighbours j with a valid normal,

    kappa_i = -(d - 1) sum_j s (nhat_j - nhat_i) . dx_ij / sum_j s |dx_t|^2

(dx_t: the part of dx_ij across nhat_i) is divided by what that band of neighbours samples of it,
so a circle of radius R gives kappa = 1/R. a_i = sigma kappa_i grad c_i / rho on particles with a
valid normal. Liquid-liquid pairs only, as for the potential (no wetting).
Not a sum of antisymmetric pair forces: momentum is conserved only as far as the discrete surface
integral of kappa grad c vanishes.

Where that curvature goes wrong (``csf_form=curvature``; measured 2026-12-14): the
divergence itself is right (fed the exact radial normals it gives kappa r = 1.08, 1.04, 1.02 in the
outer layer at R/l0 = 10, 20, 40), the estimated normals are not: the outer layer, which carries 0.8
of |grad c|, has kappa r = 1.15, 1.11, 1.16, not converging with R, and a rough surface reads convex
(a jittered flat lattice: mean kappa l0 = 0.0016 at a jitter of 0.05 l0, 0.0065 at 0.1 l0), an error
of fixed size in 1/l0, so of relative size growing with R/l0 (the |grad c|-weighted kappa R of a
lattice disk with 0.1 l0 jitter: 1.32, 1.29, 1.48).

``csf_form=stress`` takes no curvature at all. The surface stress

    T = sigma |grad c| (I - nhat nhat)      (Lafaurie et al. 1994),  f = div T,

is a tension sigma along the surface band (its integral through a flat surface is sigma), and
div T = sigma kappa grad c for a thin band: the force comes out of the band's geometry, its total on
a curved piece of surface is the tension pulling at the piece's ends. Discretised as antisymmetric
central pairs,

    f_i = B D sum_j (x_j - x_i) [dx . (T_i + T_j) . dx / r_ij^2] h(r_ij),   h(r) = (r/re)^2 (1 - r/re)^2,

so that the pair (i, j) pushes j exactly as hard as it pushes i (the total force on the drop is
round-off), along the pair's own direction: the tension that T puts on the pair's line. Central
pairs are what keep the band stable. With the non-central (T_i + T_j) . dx (each pair pulling along
the surface, whatever its direction; the first form, 2026-12-14) a particle lifted out of a flat
surface felt no pull back (+0.01 of a string's 2 sigma delta/l0, outwards), the band of a drop at
R/l0 = 20 roughened and the drop broke up (261 particles ejected); central pairs pull it back with
0.96 of the string force (tests/test_csf.py) and the drop holds (docs/results/validation.md). The
central sum is the divergence of c (tr T I + 2 T) rather than of T (an isotropic fourth moment):
the band carries, besides the tension along the surface (tau_t), one across it (tau_n, 0.25 tau_t
in 2D, 0.36 in 3D on the flat lattice), which pulls the outer layer onto the inner ones and is held
by the band's own pressure. The pressure jump across a curved surface balances the difference
(Kirkwood-Buff), so B makes tau_t - tau_n = sigma: with B set from tau_t alone the drop at
R/l0 = 20 held together but had 0.73 sigma/R inside and 1.14 of the n = 2 period, i.e. a tension of
0.75 sigma, as tau_t/(tau_t - tau_n) = 1.34 predicts. (Removing the isotropic part instead,
T - tr T I/(d + 2), makes the normal pairs repel, and the drop broke up again.)
nhat is grad c_i/|grad c_i| itself (T_i . grad c_i = 0). T is kept only where the averaged normal is
valid (as above): raw grad c in a disordered interior reaches 0.36/l0, and its stress gives interior
forces of the order of the surface force. The pair weight is not that of grad c (s/r, largest at
r -> 0): with it a tension pulls close pairs together harder than far ones (non-central form,
R/l0 = 10: 102 particles ejected); dx h grows with r up to 3 re/5 = 1.86 l0, beyond the nearest
neighbours. D = d / sum_lattice r^2 h (sum_j dx dx h = I/D).
B (``tension_normalisation``, from ``band_tensions``: a flat-lattice constant like A, no drop in
it, 1/B = 0.422 in 2D, 0.392 in 3D) makes the left half of a free slab pulled by 2 tau_t =
2.67 sigma (2D; tests/test_csf.py). A lattice disk gets an inward force per length of 0.98-1.00
tau_t/R at R/l0 = 10, 20, 40, 0.99-1.03 with a jitter of up to 0.1 l0; the force reaches 5 l0 into
the drop (the band plus the pair range).
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np

from mpscupy.operators import lattice_distances, lattice_offsets
from mpscupy.physics.base import StageContext
from mpscupy.physics.surface_tension import SurfaceForce, potential_derivative


def smooth_weight(r: Any, re: float, xp: Any = np) -> Any:
    """s(r) = (1 - r/re)^2 for r < re, else 0: bounded, so close pairs do not dominate."""
    return xp.where(r < re, (1.0 - r / re) ** 2, 0.0)


@cache
def colour_normalisation(dim: int, re: float) -> float:
    """A = 2d / sum_j r_j s(r_j) over a unit lattice (re in l0): flat-surface integral of |grad c| = 1."""
    r = lattice_distances(dim, re)
    return 2.0 * dim / float((r * smooth_weight(r, re)).sum())


def stress_weight(r: Any, re: float, xp: Any = np) -> Any:
    """h(r) = (r/re)^2 (1 - r/re)^2 for r < re: the stress pairs' dx h(r) grows with r up to 3 re/5,
    so a tension along the surface pulls close pairs together less than far ones (the weight s/r of
    grad c, largest at r -> 0, invites tensile clumping; with the non-central pairs of the first
    stress form (r/re)(1 - r/re)^2 and this one still blew up at R/l0 = 20)."""
    q = r / re
    return xp.where(r < re, q * q * (1.0 - q) ** 2, 0.0)


@cache
def divergence_normalisation(dim: int, re: float) -> float:
    """D = d / sum_j r_j^2 h(r_j) over a unit lattice: D sum_j dx dx h = I, a divergence."""
    r = lattice_distances(dim, re)
    return dim / float((r * r * stress_weight(r, re)).sum())


def _band_pairs(dim: int, re: float, threshold: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """The central stress pairs of a flat lattice surface (re, threshold in l0), for the tension
    along the surface (first) and across it (second): each pair's contribution per sigma (B = D = 1)
    by (layer, offset), with the layers' |grad c| and valid normals as the stage computes them, and
    the depth of the pair's midpoint below the equimolar surface (l0/2 outside the outer row's
    centres). A particle at depth k (0: the outer layer) pairs with the lattice offsets (a, .., b)
    whose depth k - b is liquid; a pair with a > 0 crosses a cut at x = 0 from a of the k row's
    columns, one with b > 0 crosses b of the cuts parallel to the surface, l0 apart."""
    k = int(np.ceil(re)) + 1
    offs = lattice_offsets(dim, re)
    r = np.sqrt((offs * offs).sum(axis=1))
    keep = r < re
    offs, r = offs[keep], r[keep]
    s = smooth_weight(r, re)
    A = colour_normalisation(dim, re)
    b = offs[:, -1]  # along the outward normal
    depth = np.arange(4 * k)
    nb_depth = depth[:, None] - b[None, :]
    liquid = nb_depth >= 0
    jd = np.clip(nb_depth, 0, len(depth) - 1).astype(int)
    g = np.abs(A * (liquid * (b * s / r)[None, :]).sum(axis=1))  # |grad c| of each layer
    m = (g + (liquid * s[None, :] * g[jd]).sum(axis=1)) / (1.0 + (liquid * s[None, :]).sum(axis=1))
    w = np.where(m > threshold, g, 0.0)
    a = offs[:, 0]
    h = divergence_normalisation(dim, re) * stress_weight(r, re)
    # central pairs: dx . T . dx / r^2 = w |dx_t|^2 / r^2 for T = w (I - n n), dx_t the offset
    # along the surface; its component across a cut a (b) times the pair's crossings a (b)
    f = (offs[:, :-1] ** 2).sum(axis=1) / r**2 * h
    out = []
    for c in (a, b):
        x = c > 0
        part = liquid[:, x] * (w[:, None] + w[jd[:, x]]) * (f * c * c)[x]
        out.append((part, depth[:, None] - b[None, x] / 2.0 + 0.5))
    return out


def band_tensions(dim: int, re: float, threshold: float) -> tuple[float, float]:
    """(tau_t, tau_n): the tension along (t) and across (n) a flat lattice surface that the central
    stress pairs carry per sigma (B = D = 1), integrated through the band (``_band_pairs``)."""
    (along, _), (across, _) = _band_pairs(dim, re, threshold)
    return float(along.sum()), float(across.sum())


@cache
def tension_normalisation(dim: int, re: float, threshold: float) -> float:
    """B = 1 / (tau_t - tau_n) (``band_tensions``): the mechanical surface tension, the integral of
    the tangential less the normal stress through the band (Kirkwood-Buff), is sigma; it is what the
    pressure jump sigma/R across a curved surface balances."""
    tau_t, tau_n = band_tensions(dim, re, threshold)
    return 1.0 / (tau_t - tau_n)


@cache
def band_depth(dim: int, re: float, threshold: float) -> float:
    """delta: the depth of the flat band's surface tension below the equimolar (Gibbs) surface, in
    l0 (re, threshold in l0). The stress pairs of ``_band_pairs`` carry the tension along the
    surface (tau_t) and across it (tau_n); the pair (i at depth k, j at k - b) is placed at its
    midpoint k - b/2, and the equimolar surface lies l0/2 outside the outer row's centres, so
    delta = sum (depth + 1/2)(tau_t - tau_n) / sum (tau_t - tau_n) (Kirkwood-Buff's mechanical
    tension is the integral of tau_t - tau_n). On a surface of curvature kappa the band's tension
    sits on a surface delta inside the liquid's, so it asks for sigma/(R - delta) and its n = 2 mode
    is stiffer still (the capillary force of the mode goes as 1/R^3); 0.77 l0 in 2D and 0.65 l0 in
    3D at re = 3.1, threshold 0.15."""
    (along, mid_t), (across, mid_n) = _band_pairs(dim, re, threshold)
    tension = float(along.sum()) - float(across.sum())
    return (float((along * mid_t).sum()) - float((across * mid_n).sum())) / tension


#: c of ``csf_pressure_tension`` by dimension: the tension of the sym pressure force's own pair
#: stress in the surface band (``validation.droplet.pressure_anisotropy``), per the surface
#: stress's tension, in resting drops with the capillary scheme before this correction (numpy,
#: 2026-12-24; `python scripts/validation/droplet.py --dim D --resolution R --only circle --set
#: csf_depth_correction=false --set csf_pressure_tension=false`, pressure_tension_ratio over
#: tension_ratio), with the NPCD test: 2D -0.071, -0.075, -0.074 at R/l0 = 10, 20, 40, 3D -0.105
#: at R/l0 = 10. By n* alone they were 2D -0.070, -0.081, -0.066 and 3D -0.113, the 3D flags
#: reaching a third layer; the 2D constant is kept at those runs' mean, 0.1% of B from -0.073.
#: The pairs that would cross the surface are missing, more of them across it than along it, so
#: the band's pressure, which holds the stress's normal part, pushes along the surface harder
#: than across it: a negative tension the continuum's isotropic pressure does not have
PRESSURE_BAND_TENSION = {2: -0.072, 3: -0.105}
#: the bound on the depth correction's |delta kappa / (d - 1)|: where the band is rough the
#: estimated kappa l0 reaches order 1 (a jittered flat surface reads convex), and the tension
#: must stay a tension; the corrections a drop asks for are 0.077 (2D) and 0.065 (3D) at R/l0 = 10
DEPTH_CLIP = 0.3
#: below this sum_j s |dx_t|^2 (in l0^2) a particle has no neighbour across its normal to measure
#: a curvature with
CURVATURE_DEN_MIN = 1e-6


class ContinuumSurfaceForce(SurfaceForce):
    def __init__(self, params: dict) -> None:
        super().__init__(params)
        l0 = self.l0
        self.A = colour_normalisation(self.dim, self.re / l0) / l0
        self.threshold = float(params["csf_threshold"]) / l0
        self.form = str(params["csf_form"])
        self.D = divergence_normalisation(self.dim, self.re / l0) / l0**2
        self.B = tension_normalisation(self.dim, self.re / l0, self.threshold * l0)
        if params["csf_pressure_tension"]:
            # the band's tension is the stress's plus the pressure's own (negative) one
            self.B /= 1.0 + PRESSURE_BAND_TENSION[self.dim]
        #: the band's depth below the liquid's surface (``csf_depth_correction``; 0: off)
        self.delta = (
            band_depth(self.dim, self.re / l0, self.threshold * l0) * l0
            if params["csf_depth_correction"]
            else 0.0
        )
        #: fragment cohesion: the liquid-neighbour count below which a particle's pairs get
        #: Kondo's potential (0: off)
        full = int((lattice_distances(self.dim, self.re / l0) < self.re / l0).sum())
        self.fragment_count = float(params["fragment_cohesion"]) * full

    @property
    def depth_correction(self) -> tuple[float, float, float] | None:
        """(delta, DEPTH_CLIP, the curvature's smallest denominator in m^2), or None where off:
        what the fused kernel of the corrected stress reads."""
        if self.delta <= 0.0:
            return None
        return self.delta, DEPTH_CLIP, CURVATURE_DEN_MIN * self.l0**2

    def colour_gradient(self, ctx: StageContext) -> tuple[Any, Any, Any]:
        """grad c of every fluid particle (1/m), the liquid-pair mask and the weight s it used."""
        xp = ctx.backend.xp
        ok = self.liquid_pairs(ctx)
        s = xp.where(ok, smooth_weight(ctx.r, self.re, xp), 0.0)
        rs = xp.where(ok, ctx.r, 1.0)
        g = self.A * ctx.backend.segment_sum(ctx.i, ctx.dx * (s / rs)[:, None], ctx.n_fluid)
        return g, ok, s

    def averaged_normal(self, ctx: StageContext, g: Any, ok: Any, s: Any) -> tuple[Any, Any, Any, Any]:
        """grad c averaged once with the weight s, its magnitude and the valid mask; local j indices."""
        bk, xp = ctx.backend, ctx.backend.xp
        jl = xp.where(ok, ctx.j - ctx.fluid.start, 0)
        m = (g + bk.segment_sum(ctx.i, g[jl] * s[:, None], ctx.n_fluid)) / (
            1.0 + bk.segment_sum(ctx.i, s, ctx.n_fluid)
        )[:, None]
        mag = xp.sqrt((m * m).sum(axis=1))
        return m, mag, mag > self.threshold, jl

    def curvature(self, ctx: StageContext) -> tuple[Any, Any, Any]:
        """kappa (1/m, > 0 where the liquid is convex; 0 without a valid normal), grad c, valid."""
        g, ok, s = self.colour_gradient(ctx)
        kappa, has = self.band_curvature(ctx, s, *self.averaged_normal(ctx, g, ok, s))
        return kappa, g, has

    def band_curvature(
        self, ctx: StageContext, s: Any, m: Any, mag: Any, valid: Any, jl: Any
    ) -> tuple[Any, Any]:
        """kappa and where it is measured, from the pair weights s (``colour_gradient``) and the
        averaged normals (``averaged_normal``)."""
        bk, xp = ctx.backend, ctx.backend.xp
        nhat = xp.where(valid[:, None], m / xp.maximum(mag, 1e-300)[:, None], 0.0)
        su = xp.where(valid[ctx.i] & valid[jl], s, 0.0)
        dx = ctx.dx
        ni = nhat[ctx.i]
        num = bk.segment_sum(ctx.i, bk.row_dot(nhat[jl] - ni, dx) * su, ctx.n_fluid)
        along = bk.row_dot(dx, ni)
        tang = bk.row_dot(dx, dx) - along * along
        den = bk.segment_sum(ctx.i, tang * su, ctx.n_fluid)
        # no valid neighbour across the normal: no curvature to measure
        has = valid & (den > CURVATURE_DEN_MIN * self.l0**2)
        kappa = xp.where(has, -(self.dim - 1) * num / xp.where(has, den, 1.0), 0.0)
        return kappa, has

    def depth_factor(self, ctx: StageContext, s: Any, m: Any, mag: Any, valid: Any, jl: Any) -> Any:
        """1 - delta kappa/(d - 1), bounded by ``DEPTH_CLIP``: the factor on each particle's tension
        that moves the band's pressure jump from the band's surface, delta inside, to the liquid's.
        Through a band of radius R - delta (2D) the tension sigma asks for sigma/(R - delta); scaled
        by (R - delta)/R = 1 - delta kappa it asks for sigma/R (3D: (1 - delta/R) per principal
        curvature, kappa = 2/R)."""
        xp = ctx.backend.xp
        kappa, _ = self.band_curvature(ctx, s, m, mag, valid, jl)
        return 1.0 - xp.clip(self.delta * kappa / (self.dim - 1), -DEPTH_CLIP, DEPTH_CLIP)

    def stress_acceleration(self, ctx: StageContext) -> Any:
        """B D sigma/rho sum_j dx (dx . (T_i + T_j) . dx / r^2) h, T = |grad c| (I - nhat nhat) where
        valid: the tension of the pair along the pair's own direction."""
        pair, coef = self.stress_pairs(ctx)
        return coef * ctx.backend.segment_sum(ctx.i, pair, ctx.n_fluid)

    def stress_pairs(self, ctx: StageContext) -> tuple[Any, float]:
        """The pair terms of :meth:`stress_acceleration` and their factor: coef * pair[k] is the
        acceleration of i(k) from j(k) (antisymmetric; the pair virial of the surface stress)."""
        xp = ctx.backend.xp
        g, ok, s = self.colour_gradient(ctx)
        m, mag, valid, jl = self.averaged_normal(ctx, g, ok, s)
        gm = xp.sqrt((g * g).sum(axis=1))
        w = xp.where(valid, gm, 0.0)
        if self.delta > 0.0:
            w = w * self.depth_factor(ctx, s, m, mag, valid, jl)
        nhat = g / xp.maximum(gm, 1e-300)[:, None]
        dx = ctx.dx
        ni, nj = nhat[ctx.i], nhat[jl]
        wi, wj = w[ctx.i], xp.where(ok, w[jl], 0.0)
        # dx . (T_i + T_j) . dx / r^2, without d x d tensors; s = 0 on the pairs not liquid-liquid
        r2 = xp.where(ok, ctx.r * ctx.r, 1.0)
        ndx_i, ndx_j = (ni * dx).sum(axis=1), (nj * dx).sum(axis=1)
        tt = (wi + wj) - (wi * ndx_i * ndx_i + wj * ndx_j * ndx_j) / r2
        h = xp.where(ok, stress_weight(ctx.r, self.re, xp), 0.0)
        coef = self.D * self.B * self.sigma / self.rho
        # central pairs: each pulls along its own dx (a string's lateral stiffness)
        return dx * (tt * h)[:, None], coef

    def acceleration(self, ctx: StageContext) -> Any:
        a = ctx.ops.csf_stress(ctx, self) if self.form == "stress" else ctx.ops.csf_curvature(ctx, self)
        if self.fragment_count > 0.0:
            a = a + ctx.ops.fragment_cohesion(ctx, self)
        return a

    def fragment_cohesion(self, ctx: StageContext) -> Any:
        """Kondo's pair force (eq. 16-17, without eq. 18's smoothing) on the fragments the surface
        stress cannot hold.

        The stress needs a band of valid normals, about re_st deep; on a fragment of a few
        particles the averaged colour gradient cancels, no normal is valid and the stress is nil,
        so a stretching ligament coasts apart into single particles (in the jets: twice the lone
        particles of the potential). With m_i the liquid neighbours of i within re_st and M the
        ``fragment_cohesion`` fraction of a full lattice neighbourhood, w_i = max(0, 1 - m_i/M),
        and the pair (i, j) carries C w_ij e'(r_ij) with w_ij = max(w_i, w_j): symmetric, so the
        pair forces stay antisymmetric and the total force zero, also between a fragment and the
        sheet it leaves. A resolved surface (m_i about half of the full count) has w = 0.

        The pairs with w_ij > 0 are gathered first (one host transfer of their number), so the
        cost is one pass over the pair distances plus work on the fragments' pairs alone.
        """
        bk, xp = ctx.backend, ctx.backend.xp
        nb = ctx.fluid.start
        ok = self.liquid_pairs(ctx)
        m = bk.segment_sum(ctx.i, ok.astype(ctx.r.dtype), ctx.n_fluid)
        w = xp.maximum(1.0 - m / self.fragment_count, 0.0)
        jl = xp.where(ok, ctx.j - nb, 0)
        wij = xp.where(ok, xp.maximum(w[ctx.i], w[jl]), 0.0)
        (k,) = xp.nonzero(wij > 0.0)
        out = xp.zeros((ctx.n_fluid, ctx.dim), dtype=ctx.x.dtype)
        if int(k.shape[0]) == 0:
            return out
        i, j, r = ctx.i[k], ctx.j[k], ctx.r[k]
        e = (ctx.x[j] - ctx.x[ctx.fluid][i]) / r[:, None]  # unit vector i -> j
        mag = wij[k] * potential_derivative(r, self.l0, self.re, xp)
        # (x_i - x_j)/r = -e, as in SurfaceTension.pair_force
        return out - self.potential_scale * bk.segment_sum(i, e * mag[:, None], ctx.n_fluid)

    def curvature_acceleration(self, ctx: StageContext) -> Any:
        """sigma kappa grad c / rho (``csf_form=curvature``; no fused kernel: pair-sized xp
        expressions on every backend, ctx.dx built on demand)."""
        kappa, g, _ = self.curvature(ctx)
        return (self.sigma / self.rho) * kappa[:, None] * g
