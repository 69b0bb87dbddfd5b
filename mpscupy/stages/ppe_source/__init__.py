"""The source of the PPE, chosen by ``ppe_source``: one module per source.

A source turns n* (and div u* where it ``needs_divergence``) into the dimensionless right-hand
side b of :mod:`mpscupy.ppe`, or None for eq. 8's relax (n* - n0)/n0, which the assembly
computes itself.
"""

from __future__ import annotations

from mpscupy.stages.ppe_source.base import PPESource
from mpscupy.stages.ppe_source.density import DensitySource
from mpscupy.stages.ppe_source.ecs import ErrorCompensatingSource
from mpscupy.stages.ppe_source.mixed import MixedSource

SOURCES: dict[str, type[PPESource]] = {
    "density": DensitySource,
    "mixed": MixedSource,
    "ecs": ErrorCompensatingSource,
}


def ppe_source(params: dict, n0: float) -> PPESource:
    """The source that ``params["ppe_source"]`` names."""
    return SOURCES[params["ppe_source"]](params, n0)


__all__ = ["SOURCES", "PPESource", "ppe_source"]
