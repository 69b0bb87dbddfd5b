"""Exceptions that reach the user as one clear line (the CLI prints them without a traceback)."""


class MpsError(Exception):
    """Base of every error mpscupy reports to the user."""


class InputError(MpsError, ValueError):
    """Bad input: unknown scene or key, wrong type, out-of-range value, unwritable path."""


class SolverNotConverged(MpsError):
    """The pressure Poisson solve did not reach its tolerance; the step must not go on."""

    def __init__(self, message: str, result: object = None) -> None:
        super().__init__(message)
        self.result = result


class Diverged(MpsError):
    """The simulation became unstable (non-finite values, runaway speed, piled-up particles)."""
