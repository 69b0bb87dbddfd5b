"""Still water in an open tank under gravity: the pressure must become rho g (H - y).

Convention (as in common MPS codes): wall particles sit on the tank faces, the
first fluid layer one l0 above the bottom wall and the top fluid layer at y = H,
so "40 particles over the depth" means H = 40 l0 and the Dirichlet p = 0 of the
free surface sits on the top layer, where rho g (H - y) is zero too.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mpscupy.params import Param, positive
from mpscupy.scenes.base import Initial, Scene
from mpscupy.scenes.geometry import combine, fluid, lattice_block, open_tank, open_tank_count


def _count(length: float, l0: float, name: str) -> int:
    k = int(round(length / l0))
    if k < 2:
        from mpscupy.errors import InputError

        raise InputError(f"parameter {name!r} = {length} is less than two particle spacings (l0 = {l0})")
    return k


class Hydrostatic(Scene):
    name = "hydrostatic"
    doc = "water at rest in an open tank; pressure should be rho g (H - y)"
    physics = ("gravity", "viscosity", "walls")
    uses = ("l0", "rho", "nu", "g", "dim")
    # rtol 1e-4: the pressure error is that of 1e-8 within the scatter at 20 and 40 layers,
    # with 35-55% fewer CG iterations (docs/results/performance.md, error against run time)
    defaults = {"rtol": 1e-4}
    own_params = (
        Param(
            "H",
            0.4,
            float,
            "water depth (height of the top fluid layer above the bottom wall)",
            "m",
            check=positive,
        ),
        Param(
            "width",
            0.2,
            float,
            "tank width (inner, between the wall faces; both axes in 3D)",
            "m",
            check=positive,
        ),
    )

    def derive(self, p: dict[str, Any]) -> dict[str, Any]:
        if p["dt_max"] is None:
            # free fall over the depth bounds the speeds a disturbance can reach
            p["dt_max"] = p["cfl"] * p["l0"] / math.sqrt(2.0 * max(abs(p["g"]), 1e-12) * p["H"])
        return p

    def build(self, p: dict[str, Any]) -> Initial:
        l0, dim = p["l0"], p["dim"]
        nh = _count(p["H"], l0, "H")
        nw = _count(p["width"], l0, "width")
        inner = (nw,) * (dim - 1) + (nh + 4,)
        walls = open_tank(inner, l0)
        water = lattice_block((nw - 1,) * (dim - 1) + (nh,), l0, (1,) * dim)
        pos, kind = combine(walls, fluid(water))
        return Initial(pos, np.zeros_like(pos), kind)

    def estimate_particles(self, p: dict[str, Any], t: float) -> tuple[float, float]:
        dim, nh, nw = p["dim"], p["H"] / p["l0"], p["width"] / p["l0"]
        inner = (round(nw),) * (dim - 1) + (round(nh) + 4,)
        return (nw - 1) ** (dim - 1) * nh, open_tank_count(inner)

    def speed_bound(self, p: dict[str, Any]) -> float | None:
        return 10.0 * math.sqrt(2.0 * abs(p["g"]) * p["H"]) if p["g"] else None

    def t_end(self, p: dict[str, Any]) -> float:
        return 1.0

    def energy_bound(self, p: dict[str, Any]) -> float | None:
        # the column's potential energy above the floor, rho g w H^2 / 2 (times the depth w in
        # 3D): still water at rest has none to spend, so motion of this size is a broken step
        if not p["g"]:
            return None
        return 0.5 * p["rho"] * abs(p["g"]) * p["width"] ** (p["dim"] - 1) * p["H"] ** 2

    def probes(self, host: dict[str, np.ndarray], p: dict[str, Any]) -> dict[str, float]:
        f = host["kind"] == 0
        return {"max_height": float(host["position"][f, -1].max()) if f.any() else math.nan}
