"""Ensembles of validation runs: starts that differ by far less than any physics does, so that
the spread of a metric over the runs is its round-off scatter."""

from __future__ import annotations

from typing import Any

import numpy as np

from mpscupy.state import ParticleState


def jittered_start(case: Any, backend: Any, jitter: float, seed: int) -> ParticleState | None:
    """The case's initial state with every fluid particle moved by a normal deviate of standard
    deviation ``jitter`` l0 (generator seed ``seed``); None (the case's own start) at jitter 0."""
    if jitter <= 0.0:
        return None
    init = case.build()
    pos = init.position.copy()
    fluid = init.kind == 0
    pos[fluid] += jitter * case.params["l0"] * np.random.default_rng(seed).standard_normal(pos[fluid].shape)
    return ParticleState.from_host(backend, pos, init.velocity, init.kind)
