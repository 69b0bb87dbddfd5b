"""Pictures of a run (``mpscupy render``): the paper's fig. 4/6 views of the spray.

A view normal to the sheet (y-z plane, looking along x) and a side view (x-y
plane, looking along z); fluid particles coloured by speed, a scale bar in mm.
2D runs get one x-y view. Needs matplotlib (``pip install 'mpscupy[plot]'``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mpscupy.errors import InputError
from mpscupy.io import list_snapshots, read_snapshot


def _pick(out: str | Path, time: float | None) -> int:
    snaps = list_snapshots(out)
    if not snaps:
        raise InputError(f"{out} holds no snapshots")
    if time is None:
        return len(snaps) - 1
    times = np.array([t for _, t, _ in snaps])
    return int(np.argmin(np.abs(times - time)))


def _scale_bar(ax: Any, length_mm: float) -> None:
    from matplotlib.patches import Rectangle

    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    L = length_mm
    bx, by = x0 + 0.05 * (x1 - x0), y0 + 0.05 * (y1 - y0)
    ax.add_patch(Rectangle((bx, by), L, 0.008 * (y1 - y0), color="k"))
    ax.text(bx + L / 2, by + 0.02 * (y1 - y0), f"{L:g} mm", ha="center", va="bottom", fontsize=8)


def render(out: str | Path, time: float | None = None, dpi: int = 130) -> list[Path]:
    """Write PNG views of the snapshot nearest ``time`` (default: the last); return their paths."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InputError("mpscupy render needs matplotlib (pip install 'mpscupy[plot]')") from None
    idx = _pick(out, time)
    snap = read_snapshot(out, idx)
    f = snap["kind"] == 0
    x = snap["position"][f] * 1e3  # mm
    u = snap["velocity"][f]
    speed = np.sqrt((u * u).sum(axis=1))
    dim = x.shape[1]
    views = [("y-z", 1, 2, "x"), ("x-y", 0, 1, "z")] if dim == 3 else [("x-y", 0, 1, "")]
    fig, axs = plt.subplots(1, len(views), figsize=(5.2 * len(views), 5.0), squeeze=False)
    span = float(np.ptp(x, axis=0).max()) if len(x) else 1.0
    size = max(0.3, 2000.0 / max(len(x), 1)) if dim == 3 else max(1.0, 8000.0 / max(len(x), 1))
    sc = None
    for ax, (name, a, b, depth) in zip(axs[0], views):
        order = np.argsort(x[:, 3 - a - b]) if dim == 3 else slice(None)  # far particles first
        sc = ax.scatter(x[order, a], x[order, b], c=speed[order], s=size, cmap="viridis", linewidths=0)
        ax.set_aspect("equal")
        labels = "xyz"
        ax.set_xlabel(f"{labels[a]} [mm]")
        ax.set_ylabel(f"{labels[b]} [mm]")
        ax.set_title(f"{name} view" + (f" (along {depth})" if depth else ""))
        bar = 10 ** np.floor(np.log10(max(span / 4, 1e-6)))
        _scale_bar(ax, float(bar))
    if sc is not None:
        cb = fig.colorbar(sc, ax=list(axs[0]), shrink=0.8)
        cb.set_label("speed [m/s]")
    fig.suptitle(f"t = {snap['time'] * 1e3:.3f} ms, step {snap['step']}, {int(f.sum())} fluid particles")
    path = Path(out) / f"render_{snap['step']:06d}.png"
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return [path]
