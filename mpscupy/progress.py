"""A one-line progress bar on stderr (time simulated, steps/s, particles, ETA).

It draws only when stderr is a terminal, so logs and CI output stay clean.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    def __init__(
        self, t_start: float, t_end: float, enabled: bool | None = None, stream: TextIO | None = None
    ):
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.t_start, self.t_end = t_start, t_end
        self.wall0 = time.perf_counter()
        self.last = 0.0
        self.steps = 0

    def update(self, t: float, step: int, n_particles: int) -> None:
        self.steps += 1
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.last < 0.2 and t < self.t_end:
            return
        self.last = now
        elapsed = now - self.wall0
        frac = min(max((t - self.t_start) / max(self.t_end - self.t_start, 1e-300), 0.0), 1.0)
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        width = 24
        bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
        rate = self.steps / elapsed if elapsed > 0 else 0.0
        self.stream.write(
            f"\r[{bar}] t={t:.4g}/{self.t_end:.4g} s  step {step}  {rate:.1f} steps/s  "
            f"{n_particles} particles  ETA {_fmt(eta)}   "
        )
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def _fmt(seconds: float) -> str:
    if seconds != seconds:
        return "--"
    m, s = divmod(int(seconds), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"
