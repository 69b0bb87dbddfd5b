"""What a scene is: its parameters, the physics it needs, and its initial particles."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mpscupy.params import NUMERICS, PHYSICAL, SCHEMES, Param, merge, resolve


@dataclass
class Initial:
    """Initial particles on the host: positions (N, d), velocities, kinds (0/1/2)."""

    position: np.ndarray
    velocity: np.ndarray
    kind: np.ndarray


def default_capillary_safety(p: dict[str, Any]) -> float:
    """The factor on the capillary step limit when none is given: 0.5, and 0.25 for the CSF as
    a surface stress. At 0.5 the stress-CSF drop's n = 2 period drifts with resolution (0.975 /
    1.075 T at R/l0 = 10 / 20) and goes unstable at R/l0 = 40, and the 3D drop holds 0.83 of the
    Laplace pressure; at 0.25 the period is 0.96-1.05 T at R/l0 = 10-40 and the 3D pressure 1.03
    (docs/results/validation.md): that time-step error, not the model, was the drift."""
    stress = p.get("surface_tension_model") == "csf" and p.get("csf_form") == "stress"
    return 0.25 if stress else 0.5


class Scene:
    """A case family. Subclasses set ``name``, ``physics``, ``own_params`` and ``build``.

    ``physics`` names the stages and structure the scene needs (gravity, viscosity,
    surface_tension, walls, inflow, outflow); the step runs exactly those.
    """

    name = "scene"
    doc = ""
    physics: tuple[str, ...] = ()
    #: physical parameters that apply (a subset of PHYSICAL)
    uses: tuple[str, ...] = ("l0", "rho", "nu", "dim")
    own_params: tuple[Param, ...] = ()
    #: overrides of common defaults for this scene (not of the scheme options: ``scheme`` sets those)
    defaults: dict[str, Any] = {}
    #: the named scheme (mpscupy.params.SCHEMES) this scene runs unless told otherwise
    scheme: str = "validated"

    def parameters(self) -> dict[str, Param]:
        """Every parameter this scene takes, with this scene's defaults: its own, and its scheme's
        values of the scheme options (what ``mpscupy scenes`` lists)."""
        common = [PHYSICAL[k] for k in self.uses]
        table = merge(common, NUMERICS, self.own_params)
        for k, v in {**self.defaults, "scheme": self.scheme, **SCHEMES[self.scheme]}.items():
            if k not in table:
                continue  # a scheme option this scene does not take (no surface tension)
            p = table[k]
            table[k] = Param(p.name, v, p.type, p.doc, p.unit, p.choices, p.check, p.optional)
        return table

    def resolve(self, values: dict[str, Any] | None = None) -> dict[str, Any]:
        p = resolve(self.parameters(), values)
        if p.get("capillary_safety") is None:
            p["capillary_safety"] = default_capillary_safety(p)
        return self.derive(p)

    def derive(self, p: dict[str, Any]) -> dict[str, Any]:
        """Fill derived parameters (e.g. a default dt_max) and check combinations."""
        return p

    def build(self, p: dict[str, Any]) -> Initial:
        raise NotImplementedError

    def t_end(self, p: dict[str, Any]) -> float:
        """Default physical end time."""
        return 1.0

    def speed_bound(self, p: dict[str, Any]) -> float | None:
        """Largest plausible speed (m/s) for the stability guard; None: no bound."""
        return None

    def energy_bound(self, p: dict[str, Any]) -> float | None:
        """Largest plausible kinetic energy of the fluid (J, per unit depth in 2D) for the
        stability guard; None: no bound. A closed scene driven by gravity alone cannot gain more
        kinetic energy than the potential energy its fluid starts with above the floor."""
        return None

    def snapshot_every(self, p: dict[str, Any]) -> float:
        return self.t_end(p) / 20.0

    def estimate_particles(self, p: dict[str, Any], t: float) -> tuple[float, float] | None:
        """(fluid, boundary) particle counts at time ``t`` from the geometry alone, building
        nothing: the memory check before a run and the progress ETA use it. None: unknown."""
        return None

    def flow_speed(self, p: dict[str, Any]) -> float:
        """Typical largest speed of the flow (m/s): the CFL limit in the step-count estimate."""
        return 0.0

    # hooks for inflow/outflow scenes; the simulation calls them every step
    def before_step(self, sim: Any) -> None:
        """Change the particle set before a step (inflow)."""

    def after_step(self, sim: Any) -> None:
        """Change the particle set after a step (outflow)."""

    def monitor(self, sim: Any) -> dict[str, float]:
        """Scene-specific scalars recorded in the diagnostics every step (host floats)."""
        return {}

    def probes(self, host: dict[str, np.ndarray], p: dict[str, Any]) -> dict[str, float]:
        """Scene-specific measurements of one snapshot (e.g. the dam-break surge front)."""
        return {}


@dataclass
class Case:
    """A scene with resolved parameters: what a simulation runs."""

    scene: Scene
    params: dict[str, Any]
    overrides: dict[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.scene.name

    def build(self) -> Initial:
        return self.scene.build(self.params)
