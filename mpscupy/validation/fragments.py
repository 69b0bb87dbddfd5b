"""Fragments of a few particles: what holds a stretching ligament together.

A line of n particles at spacing l0 whose ends move apart at +-v (a linear velocity profile)
coasts to an extent of (n - 1) l0 + 2 v t if no surface force acts; the capillary stress
(``scheme=capillary``) acts through a band of valid normals and gives none on such a fragment,
Kondo's pair potential (``scheme=paper``, or ``fragment_cohesion`` with the stress) pulls it back.
``scripts/validation/small_clusters.py`` prints the table; the tests assert it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mpscupy.scenes import make_case
from mpscupy.simulation import Simulation
from mpscupy.state import ParticleState


def stretched_line(n: int, l0: float, v: float) -> tuple[np.ndarray, np.ndarray]:
    """n particles on the x axis (3D) at spacing l0, centred, with u_x = v x / max|x|."""
    pos = np.zeros((n, 3))
    pos[:, 0] = (np.arange(n) - (n - 1) / 2.0) * l0
    vel = np.zeros_like(pos)
    vel[:, 0] = v * pos[:, 0] / np.abs(pos[:, 0]).max()
    return pos, vel


def ligament_extent(backend: Any, n: int, v: float, t: float, l0: float = 5e-5, **params: Any) -> float:
    """The extent (in l0) along x of the stretched line of n particles after time t, in a drop
    scene's physics with water's properties and ``params`` (e.g. ``scheme``, ``fragment_cohesion``)."""
    pos, vel = stretched_line(n, l0, v)
    # the drop scene only for its stages and properties; R builds no particle here
    case = make_case("droplet", dim=3, R=4 * l0, l0=l0, **params)
    sim = Simulation(case, backend=backend, state=ParticleState.from_host(backend, pos, vel))
    sim.run(t_end=t, progress=False)
    return float(np.ptp(sim.state.to_host()["position"][:, 0])) / l0


def coasting_extent(n: int, v: float, t: float, l0: float = 5e-5) -> float:
    """The extent (in l0) the line reaches with no force: (n - 1) + 2 v t / l0."""
    return (n - 1) + 2.0 * v * t / l0
