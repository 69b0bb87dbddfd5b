"""mpscupy: Moving Particle Semi-implicit simulation of liquid jets, sheets and droplets,
on a GPU through CuPy or a CPU through NumPy, from one code base."""

__version__ = "0.1.0"

from mpscupy.backends import get_backend  # noqa: E402
from mpscupy.scenes import SCENES, make_case  # noqa: E402
from mpscupy.simulation import Simulation  # noqa: E402

__all__ = ["SCENES", "Simulation", "__version__", "get_backend", "make_case"]
