"""Collapse of a water column (Koshizuka & Oka 1996; Martin & Moyce 1952).

Column width a, height 2a, against the left wall of a tank 4a long. As in the
hydrostatic scene, wall particles sit on the faces and the fluid lattice starts
one l0 inside, so the column's last particle column is at x = a. Gravity along
-y (2D) or -z (3D); in 3D the tank and column are ``width`` deep along y.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mpscupy.params import Param, positive
from mpscupy.scenes.base import Initial, Scene
from mpscupy.scenes.geometry import combine, fluid, lattice_block, open_tank, open_tank_count
from mpscupy.scenes.hydrostatic import _count


class DamBreak(Scene):
    name = "dam-break"
    doc = "collapse of a water column of width a and height 2a in a tank 4a long"
    physics = ("gravity", "viscosity", "walls")
    uses = ("l0", "rho", "nu", "g", "dim")
    # rtol 1e-4: the front and height errors are those of 1e-8 within the run-to-run scatter
    # at a/20 and a/40, with 35-45% fewer CG iterations (docs/results/performance.md, error against
    # run time); the surface-tension scenes keep 1e-8 (the drop degrades at 1e-4)
    defaults = {"l0": 0.146 / 20, "rtol": 1e-4}
    own_params = (
        Param("a", 0.146, float, "column width (height 2a, tank length 4a)", "m", check=positive),
        Param("width", 0.0365, float, "depth of tank and column along y (3D only)", "m", check=positive),
        Param("tank_height", 0.365, float, "height of the tank walls", "m", check=positive),
    )

    def derive(self, p: dict[str, Any]) -> dict[str, Any]:
        if p["dt_max"] is None:
            p["dt_max"] = p["cfl"] * p["l0"] / math.sqrt(2.0 * max(abs(p["g"]), 1e-12) * 2.0 * p["a"])
        return p

    def build(self, p: dict[str, Any]) -> Initial:
        l0, dim = p["l0"], p["dim"]
        na = _count(p["a"], l0, "a")
        nh = max(_count(p["tank_height"], l0, "tank_height"), 2 * na + 2)
        if dim == 2:
            inner: tuple[int, ...] = (4 * na, nh)
            water = lattice_block((na, 2 * na), l0, (1, 1))
        else:
            nw = _count(p["width"], l0, "width")
            inner = (4 * na, nw, nh)
            water = lattice_block((na, nw - 1, 2 * na), l0, (1, 1, 1))
        pos, kind = combine(open_tank(inner, l0), fluid(water))
        return Initial(pos, np.zeros_like(pos), kind)

    def estimate_particles(self, p: dict[str, Any], t: float) -> tuple[float, float]:
        na = round(p["a"] / p["l0"])
        nh = max(round(p["tank_height"] / p["l0"]), 2 * na + 2)
        if p["dim"] == 2:
            return na * 2 * na, open_tank_count((4 * na, nh))
        nw = round(p["width"] / p["l0"])
        return na * (nw - 1) * 2 * na, open_tank_count((4 * na, nw, nh))

    def flow_speed(self, p: dict[str, Any]) -> float:
        return math.sqrt(2.0 * abs(p["g"]) * 2.0 * p["a"])  # free fall over the column height

    def speed_bound(self, p: dict[str, Any]) -> float | None:
        # free fall over the column height, with a wide margin for splashes
        return 10.0 * math.sqrt(2.0 * abs(p["g"]) * 2.0 * p["a"]) if p["g"] else None

    def energy_bound(self, p: dict[str, Any]) -> float | None:
        # The column's potential energy above the floor, rho g (a 2a) a per unit depth (times
        # the depth in 3D). The collapse can turn at most 3/4 of it into motion (the water ends
        # a layer a/2 deep over the tank's 4a), less what viscosity takes; a step beyond it made
        # energy, as a far too large time step does while every particle stays under the speed
        # bound (retried steps, each halved, keep the fastest one just below it).
        if not p["g"]:
            return None
        depth = 1.0 if p["dim"] == 2 else p["width"]
        return 2.0 * p["rho"] * abs(p["g"]) * p["a"] ** 3 * depth

    def t_end(self, p: dict[str, Any]) -> float:
        # T = t sqrt(2g/a) = 3, the range of the Koshizuka & Oka data
        return 3.0 / math.sqrt(2.0 * abs(p["g"]) / p["a"])

    def snapshot_every(self, p: dict[str, Any]) -> float:
        return self.t_end(p) / 30.0

    def probes(self, host: dict[str, np.ndarray], p: dict[str, Any]) -> dict[str, float]:
        """Surge front (max x of fluid, from the left wall face) and residual height
        at the left wall (max height of fluid within 2.5 l0 of it)."""
        f = host["kind"] == 0
        x = host["position"][f]
        if not len(x):
            return {"front": math.nan, "height": math.nan}
        near = x[:, 0] < 2.5 * p["l0"]
        return {
            "front": float(x[:, 0].max()),
            "height": float(x[near, -1].max()) if near.any() else 0.0,
        }
