"""Declared, typed, validated parameters: every constant of the method is one.

A scene declares the parameters it takes (its own plus the common physical and
numerical ones it needs); values come from defaults, a TOML file and
``--set KEY=VALUE``, are parsed to the declared type and checked, and anything
unknown or out of range is an :class:`~mpscupy.errors.InputError`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from mpscupy.errors import InputError


@dataclass(frozen=True)
class Param:
    """One named parameter: default, type, unit, meaning, and an optional check."""

    name: str
    default: Any
    type: type
    doc: str
    unit: str = ""
    choices: tuple[Any, ...] | None = None
    check: Callable[[Any], str | None] | None = field(default=None, compare=False)
    optional: bool = False  # None is allowed (meaning: derived from the others)

    def parse(self, value: Any) -> Any:
        """Convert ``value`` (a string from the command line or a TOML value) to the type."""
        if value is None or (isinstance(value, str) and value.lower() in ("none", "auto", "")):
            if self.optional:
                return None
            raise InputError(f"parameter {self.name!r} needs a value")
        try:
            if self.type is bool:
                if isinstance(value, str):
                    low = value.lower()
                    if low in ("1", "true", "yes", "on"):
                        out: Any = True
                    elif low in ("0", "false", "no", "off"):
                        out = False
                    else:
                        raise ValueError(value)
                elif isinstance(value, (bool, int)):
                    out = bool(value)
                else:
                    raise ValueError(value)
            elif self.type is int:
                if isinstance(value, float) and not value.is_integer():
                    raise ValueError(value)
                if isinstance(value, bool):
                    raise ValueError(value)
                out = int(float(value)) if isinstance(value, str) and "." in value else int(value)
            elif self.type is float:
                if isinstance(value, bool):
                    raise ValueError(value)
                out = float(value)
            else:
                out = self.type(value)
        except (TypeError, ValueError):
            raise InputError(f"parameter {self.name!r} must be {self.type.__name__}, got {value!r}") from None
        if self.type is float and not math.isfinite(out):
            raise InputError(f"parameter {self.name!r} must be a finite number, got {value!r}")
        if self.choices is not None and out not in self.choices:
            raise InputError(
                f"parameter {self.name!r} must be one of {', '.join(map(str, self.choices))}; got {out!r}"
            )
        if self.check is not None:
            msg = self.check(out)
            if msg:
                raise InputError(f"parameter {self.name!r} {msg}, got {out!r}")
        return out


def positive_number(label: str, value: Any) -> float:
    """``value`` as a positive finite float, or an InputError naming ``label``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{label} must be a number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise InputError(f"{label} must be a positive finite number, got {value!r}")
    return v


def positive(v: Any) -> str | None:
    return None if v > 0 else "must be positive"


def non_negative(v: Any) -> str | None:
    return None if v >= 0 else "must be >= 0"


def fraction(v: Any) -> str | None:
    return None if 0 < v <= 1 else "must lie in (0, 1]"


def closed_fraction(v: Any) -> str | None:
    return None if 0 <= v <= 1 else "must lie in [0, 1]"


def open_fraction(v: Any) -> str | None:
    return None if 0 < v < 1 else "must lie in (0, 1)"


# Physical properties (SI). Water at 20 C, as in the paper.
PHYSICAL = {
    "l0": Param("l0", 0.01, float, "initial particle spacing", "m", check=positive),
    "rho": Param("rho", 998.2, float, "liquid density", "kg/m^3", check=positive),
    "nu": Param("nu", 1.002e-6, float, "kinematic viscosity", "m^2/s", check=non_negative),
    "sigma": Param("sigma", 0.073, float, "surface tension coefficient", "N/m", check=non_negative),
    "g": Param("g", 9.81, float, "gravitational acceleration (acts along -y in 2D, -z in 3D)", "m/s^2"),
    "dim": Param("dim", 2, int, "spatial dimension", choices=(2, 3)),
}

# Numerical method. Radii are in units of l0.
NUMERICS = {
    "re_n": Param("re_n", 2.1, float, "radius of number density and gradient, in l0", check=positive),
    "re_lap": Param("re_lap", 3.1, float, "radius of the Laplacian (viscosity, PPE), in l0", check=positive),
    "re_st": Param("re_st", 3.1, float, "radius of the surface-tension potential, in l0", check=positive),
    "beta": Param("beta", 0.97, float, "free surface when n* < beta n0", check=fraction),
    "surface_centroid": Param(
        "surface_centroid",
        0.0,
        float,
        "free surface: where > 0, a particle with n* < beta n0 is surface only if its neighbours' "
        "w-weighted centroid (at re_lap) lies farther than this from it, in l0 (the NPCD test of "
        "Tsukamoto, Cheng & Motezuki 2016); a thinned interior particle, whose neighbours still "
        "surround it, stays interior (0: n* alone)",
        check=non_negative,
    ),
    "alpha": Param(
        "alpha", 0.45e-9, float, "artificial compressibility on the PPE diagonal", "1/Pa", check=non_negative
    ),
    "relax": Param("relax", 0.2, float, "relaxation of the PPE source term", check=fraction),
    "ppe_values": Param(
        "ppe_values",
        "float64",
        str,
        "storage of the PPE matrix's off-diagonal values (vectors, sums and the diagonal stay "
        "float64): float32 cuts the GPU SpMV's memory traffic by a third; 'free' stores none and "
        "recomputes them from the positions in every product (fused kernels; otherwise float64): "
        "8 bytes an entry less memory, but a slower solve (about twice float64's on a GPU)",
        choices=("float64", "float32", "free"),
    ),
    "ppe_source": Param(
        "ppe_source",
        "density",
        str,
        "PPE source: 'density' = relax (n* - n0)/n0 (eq. 8), 'mixed' = -dt div u* + gamma (n* - n0)/n0 "
        "(Tanaka & Masunaga 2010) or 'ecs' = -dt div u* (1 + |delta|) + (|dt div u*| + gamma) delta, "
        "delta = (n* - n0)/n0 (the error-compensating terms of Khayyer & Gotoh 2011 added to the mixed "
        "source)",
        choices=("density", "mixed", "ecs"),
    ),
    "source_gamma": Param(
        "source_gamma",
        0.01,
        float,
        "weight gamma of the density term of the mixed and ecs PPE sources (0: none; with "
        "ppe_source=ecs, Khayyer & Gotoh's terms alone)",
        check=closed_fraction,
    ),
    "source_divergence": Param(
        "source_divergence",
        "velocity",
        str,
        "the velocity whose divergence the mixed and ecs sources and the ghost free surface read: "
        "'velocity' = u* (Tanaka & Masunaga 2010), 'increment' = u* - u^n, this step's explicit "
        "change alone (the previous step's pressure correction is not fed back; with the "
        "momentum-conserving gradient that feedback rings the pressure from step to step)",
        choices=("velocity", "increment"),
    ),
    "free_surface_pressure": Param(
        "free_surface_pressure",
        "dirichlet",
        str,
        "'dirichlet': p = 0 at free-surface particles; 'ghost': they are unknowns and p = 0 holds at "
        "their missing lattice neighbours (source -dt div u* there)",
        choices=("dirichlet", "ghost"),
    ),
    "pressure_gradient": Param(
        "pressure_gradient",
        "min",
        str,
        "pressure term of eq. 5: 'min' = p_j - min(p_i, min_j p_j) (Koshizuka & Oka 1996), 'eq5' = "
        "p_j - p_i (as written) or 'sym' = p_j + p_i (antisymmetric pair forces: conserves momentum)",
        choices=("min", "eq5", "sym"),
    ),
    "gradient_correction": Param(
        "gradient_correction",
        False,
        bool,
        "apply the first-order corrective matrix to the pressure gradient (exact for linear fields "
        "at the free surface too; Khayyer & Gotoh 2011)",
    ),
    "clamp_negative_pressure": Param(
        "clamp_negative_pressure", True, bool, "set negative pressures to zero after the solve"
    ),
    "fast_kernels": Param(
        "fast_kernels",
        True,
        bool,
        "use the backend's fused pair kernels where it has them (the GPU); false runs the plain array code",
    ),
    "near_rows": Param(
        "near_rows",
        True,
        bool,
        "fused kernels: the search also keeps each row's pairs within re_n (+ skin), which the "
        "density, pressure-gradient and collision kernels walk instead of whole rows",
    ),
    "reorder_every": Param(
        "reorder_every",
        10,
        int,
        "every this many steps the fluid particles are sorted in memory by the neighbour search's "
        "cell keys (the boundary once), so that pair walks read neighbours from nearly contiguous "
        "addresses; results agree to round-off, files stay in id order (0: off)",
        check=non_negative,
    ),
    "collision": Param("collision", True, bool, "collision model for too-close particles"),
    "collision_distance": Param(
        "collision_distance", 0.5, float, "collision distance, in l0", check=positive
    ),
    "restitution": Param(
        "restitution", 0.2, float, "coefficient of restitution of the collision model", check=non_negative
    ),
    "cfl": Param("cfl", 0.2, float, "Courant number of the time-step limit", check=positive),
    "capillary_safety": Param(
        "capillary_safety",
        None,
        float,
        "factor on the capillary limit sqrt(rho l0^3 / (2 pi sigma)) (default: 0.5, or 0.25 with "
        "surface_tension_model=csf csf_form=stress, whose drop needs the shorter step)",
        check=positive,
        optional=True,
    ),
    "viscous_safety": Param(
        "viscous_safety", 0.125, float, "factor on the viscous limit l0^2/nu", check=positive
    ),
    "dt_max": Param(
        "dt_max", None, float, "largest time step (default: the scene's)", "s", check=positive, optional=True
    ),
    "skin": Param(
        "skin",
        0.5,
        float,
        "Verlet skin of the neighbour list, in l0 (one search serves both stages)",
        check=non_negative,
    ),
    "max_retries": Param(
        "max_retries", 3, int, "stability guard: retries of a failed step with dt halved", check=non_negative
    ),
    "pile_up": Param(
        "pile_up",
        0.05,
        float,
        "stability guard: a fluid pair closer than this (in l0) is a failure (0: off)",
        check=non_negative,
    ),
    "speed_limit": Param(
        "speed_limit",
        None,
        float,
        "stability guard: largest plausible speed (default: the scene's)",
        "m/s",
        check=positive,
        optional=True,
    ),
    "rtol": Param("rtol", 1e-8, float, "relative tolerance of the pressure solve", check=positive),
    "maxiter": Param(
        "maxiter", None, int, "iteration limit of the pressure solve", check=positive, optional=True
    ),
    "mixed_inner_rtol": Param(
        "mixed_inner_rtol",
        1e-6,
        float,
        "solver pcg-mixed: relative tolerance of each float32-valued inner solve of the defect "
        "correction (the outer loop still stops on the float64 residual at rtol)",
        check=open_fraction,
    ),
    "mixed_max_outer": Param(
        "mixed_max_outer",
        10,
        int,
        "solver pcg-mixed: refinement steps before the solve is reported not converged",
        check=positive,
    ),
}


#: The method's scheme options, as named groups (``scheme``). Every preset sets every name in
#: SCHEME_PARAMS, so that the scheme alone decides them; a value given explicitly (a TOML file or
#: ``--set``) still wins over the preset. Names a scene does not declare (the surface-tension ones
#: in a scene without surface tension) are skipped.
SCHEME_PARAMS = (
    "ppe_source",
    "source_gamma",
    "gradient_correction",
    "pressure_gradient",
    "free_surface_pressure",
    "clamp_negative_pressure",
    "surface_tension_model",
    "csf_form",
    "c_smooth",
    "fragment_cohesion",
    "csf_depth_correction",
    "csf_pressure_tension",
    "surface_centroid",
)

SCHEMES: dict[str, dict[str, Any]] = {
    # Koshizuka & Oka (1996) as the paper uses it (eq. 3-11): eq. 8's density source relaxed by
    # `relax`, Dirichlet p = 0 on the free surface, the p_hat = min gradient of eq. 5, negative
    # pressures clamped; surface tension by Kondo's potential with eq. 18's smoothing (eq. 12-18)
    "paper": {
        "ppe_source": "density",
        "source_gamma": 0.01,
        "gradient_correction": False,
        "pressure_gradient": "min",
        "free_surface_pressure": "dirichlet",
        "clamp_negative_pressure": True,
        "surface_tension_model": "potential",
        "csf_form": "curvature",
        "c_smooth": 1.0,
        "fragment_cohesion": 0.0,
        "csf_depth_correction": False,
        "csf_pressure_tension": False,
        "surface_centroid": 0.0,
    },
    # free-surface water under gravity (hydrostatic, dam break; docs/results/validation_schemes.md):
    # the velocity-divergence source of Tanaka & Masunaga (2010) with a small density term, which
    # does not turn number-density noise into pressure with a 1/dt^2 gain, and the first-order
    # corrected gradient (Khayyer & Gotoh 2011), exact for the linear hydrostatic field over the
    # half neighbourhood of the surface; Dirichlet p = 0 on the surface particles. Surface tension,
    # where a scene has it, as the divergence of the capillary stress (Lafaurie et al. 1994).
    # gamma = 0.03, not 0.01: the dam break's front comes 0.2 points closer to an independent
    # inviscid code (means of ten runs), still water stays within 4% and its energy bounded
    "validated": {
        "ppe_source": "mixed",
        "source_gamma": 0.03,
        "gradient_correction": True,
        "pressure_gradient": "min",
        "free_surface_pressure": "dirichlet",
        "clamp_negative_pressure": True,
        "surface_tension_model": "csf",
        "csf_form": "stress",
        "c_smooth": 1.0,
        "fragment_cohesion": 0.0,
        "csf_depth_correction": False,
        "csf_pressure_tension": False,
        "surface_centroid": 0.0,
    },
    # surface-tension-dominated liquid (drops, the jets' sheet and droplets): the capillary stress
    # (Lafaurie et al. 1994) needs no cohesive bulk pressure, so the drop is a liquid, not the
    # potential's elastic crystal; the momentum-conserving gradient (p_i + p_j) keeps a free drop
    # from drifting and heating, and the surface particles carry pressure (p = 0 at their missing
    # neighbours: the capillary jump sits across the surface band, not outside it). The PPE
    # source is Tanaka & Masunaga's velocity divergence with a density term of weight 0.1: eq. 8's
    # density source, whose gain on the number density's noise grows as (R/l0)^3 at the capillary
    # step, rings the 3D drop 5.5% fast at R/l0 = 10 and runs the drop at 40 65 times hotter
    # (measured); the corrected gradient, which breaks the sym gradient's antisymmetry, heats the
    # drop (measured). The stress needs a band of valid normals, so fragments thinner than it get
    # Kondo's pair force instead (fragment_cohesion): without it the jets' ligaments coast apart
    # into single particles. Two flat-band corrections make the band's tension sigma at the
    # liquid's surface: the band lies 0.77 l0 (2D) inside it, so its tension is moved out by
    # 1 - delta kappa (csf_depth_correction: else the 2D drop at R/l0 = 10 holds 1.054 sigma/R),
    # and the band's pressure has a negative tension of its own, 7% of the stress's in 2D, 10% in
    # 3D, which B makes up (csf_pressure_tension: else the finer drops hold 0.95-0.97 sigma/R).
    # The free surface takes the NPCD test (surface_centroid = 0.13 l0): by n* alone, disorder
    # flags interior particles as surface, the ghost condition gives them no density term, they
    # thin further and the flags spread, until the 2D square at R/l0 = 40 flies apart
    "capillary": {
        "ppe_source": "mixed",
        "source_gamma": 0.1,
        "gradient_correction": False,
        "pressure_gradient": "sym",
        "free_surface_pressure": "ghost",
        "clamp_negative_pressure": True,
        "surface_tension_model": "csf",
        "csf_form": "stress",
        "c_smooth": 1.0,
        "fragment_cohesion": 0.2,
        "csf_depth_correction": True,
        "csf_pressure_tension": True,
        "surface_centroid": 0.13,
    },
}

NUMERICS["scheme"] = Param(
    "scheme",
    "validated",
    str,
    "named group of the scheme options (" + ", ".join(SCHEME_PARAMS) + "): 'paper' = the paper's "
    "method (Koshizuka & Oka 1996, Kondo's potential with eq. 18's smoothing); 'validated' = mixed "
    "PPE source and corrected gradient (still water, dam break); 'capillary' = capillary-stress "
    "surface force, sym gradient, ghost free surface, mixed source (drops, jets); each scene's "
    "default is the one that passes its checks (docs/results/validation_schemes.md); an option "
    "given explicitly overrides its scheme's value",
    choices=tuple(SCHEMES),
)


def merge(*groups: Iterable[Param] | Mapping[str, Param]) -> dict[str, Param]:
    """One ordered name -> Param table; later groups override earlier ones."""
    out: dict[str, Param] = {}
    for g in groups:
        items = g.values() if isinstance(g, Mapping) else g
        for p in items:
            out[p.name] = p
    return out


def resolve(declared: Mapping[str, Param], values: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Defaults overlaid with the scheme's preset (``SCHEMES[scheme]``, where ``scheme`` is declared)
    and then with ``values``, each parsed and checked; unknown keys are errors."""
    values = dict(values or {})
    unknown = sorted(set(values) - set(declared))
    if unknown:
        raise InputError(f"unknown parameter {unknown[0]!r}; this scene takes: {', '.join(sorted(declared))}")
    preset: dict[str, Any] = {}
    if "scheme" in declared:
        sp = declared["scheme"]
        preset = SCHEMES[sp.parse(values["scheme"]) if "scheme" in values else sp.default]
    out: dict[str, Any] = {}
    for name, p in declared.items():
        if name in values:
            out[name] = p.parse(values[name])
        elif name in preset:
            out[name] = p.parse(preset[name])
        else:
            out[name] = p.default
    return out


def parse_assignments(items: Iterable[str]) -> dict[str, str]:
    """``["a=1", "b=x"]`` -> ``{"a": "1", "b": "x"}`` (the ``--set`` syntax)."""
    out: dict[str, str] = {}
    for item in items:
        if "=" not in item:
            raise InputError(f"--set takes KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        k = k.strip()
        if not k:
            raise InputError(f"--set takes KEY=VALUE, got {item!r}")
        out[k] = v.strip()
    return out
