"""Command line: ``mpscupy run | resume | render | analyze | sweep | scenes``.

Bad input gives one line ``mpscupy: error: ...`` on stderr and exit status 2, never a
traceback, and is found before anything is written: a case too large for the memory or
with too many time steps is refused with the estimate unless ``--force``. A failed run
keeps what it wrote and exits 1; one stopped by Ctrl-C or SIGTERM keeps its files, marks
run.json "interrupted" (``mpscupy resume`` continues it) and exits 130 or 143.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from mpscupy.argtypes import finite as _finite
from mpscupy.argtypes import positive as _positive
from mpscupy.argtypes import whole as _whole
from mpscupy.errors import InputError, Interrupted, MpsError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, not usage + message
        raise InputError(message)


BACKENDS = ("numpy", "cupy", "auto")


def _str_choice(choices: tuple[str, ...]) -> Any:
    def check(key: str, v: Any) -> str:
        if not isinstance(v, str) or v not in choices:
            raise InputError(f"[run] {key} must be one of {', '.join(choices)}; got {v!r}")
        return v

    return check


def _run_str(key: str, v: Any) -> str:
    if not isinstance(v, str) or not v:
        raise InputError(f"[run] {key} must be a non-empty string, got {v!r}")
    return v


def _run_bool(key: str, v: Any) -> bool:
    if not isinstance(v, bool):
        raise InputError(f"[run] {key} must be true or false, got {v!r}")
    return v


def _run_positive(key: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
        raise InputError(f"[run] {key} must be a positive finite number (seconds), got {v!r}")
    return float(v)


#: the options a config file's [run] table may set, and how each is checked
RUN_OPTIONS: dict[str, Any] = {
    "backend": _str_choice(BACKENDS),
    "solver": _run_str,
    "t_end": _run_positive,
    "snapshot_every": _run_positive,
    "out": _run_str,
    "overwrite": _run_bool,
    "force": _run_bool,
    "quiet": _run_bool,
    "progress_every": _run_positive,
}


def _load_config(path: str | None) -> tuple[dict[str, Any], dict[str, Any]]:
    """Parameters (top-level keys) and run options (the [run] table, checked) of a TOML file."""
    if not path:
        return {}, {}
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except OSError as exc:
        raise InputError(f"cannot read config {path}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"config {path} is not valid TOML: {exc}") from None
    run = data.pop("run", {})
    if not isinstance(run, dict):
        raise InputError(f"config {path}: [run] must be a table")
    unknown = sorted(set(run) - set(RUN_OPTIONS))
    if unknown:
        raise InputError(
            f"config {path}: unknown [run] option {unknown[0]!r}; [run] takes {', '.join(RUN_OPTIONS)} "
            f"(scene parameters go at the top level)"
        )
    try:
        checked = {k: RUN_OPTIONS[k](k, v) for k, v in run.items()}
    except InputError as exc:
        raise InputError(f"config {path}: {exc}") from None
    return data, checked


def _backend(name: str | None) -> Any:
    """The backend, or one line saying how to get it."""
    from mpscupy.backends import BackendUnavailable, get_backend

    try:
        return get_backend(name or "auto")
    except BackendUnavailable as exc:
        msg = str(exc)
        if "needs CuPy" in msg:
            msg = (
                f'backend {name!r} needs CuPy, which is not installed: pip install "mpscupy[gpu]" '
                f"(CuPy for CUDA 13, cupy-cuda13x; for CUDA 12 pip install cupy-cuda12x), "
                f"or run on the CPU with --backend numpy"
            )
        raise InputError(msg) from None


def _progress(args: argparse.Namespace, run: dict[str, Any]) -> tuple[bool | None, float]:
    from mpscupy.progress import DEFAULT_EVERY

    quiet = args.quiet or run.get("quiet", False)
    every = args.progress_every or run.get("progress_every") or DEFAULT_EVERY
    return (False if quiet else None), every


def _cmd_scenes(args: argparse.Namespace) -> int:
    from mpscupy.scenes import SCENES

    for name, scene in SCENES.items():
        print(f"{name}: {scene.doc}")
        print(f"  physics: {', '.join(scene.physics)}")
        print(f"  scheme: {scene.scheme}")
        for p in scene.parameters().values():
            unit = f" [{p.unit}]" if p.unit else ""
            default = "derived" if p.default is None else repr(p.default)
            print(f"  {p.name:24s} = {default:12s}{unit}  {p.doc}")
        print()
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from mpscupy.params import parse_assignments
    from mpscupy.resources import check_disk, check_run
    from mpscupy.scenes import make_case
    from mpscupy.step import MPSMethod

    values, run = _load_config(args.config)
    values.update(parse_assignments(args.set or []))
    case = make_case(args.scene, values)
    solver = args.solver or run.get("solver", "pcg-jacobi")
    t_end = args.t_end if args.t_end is not None else run.get("t_end")
    every = args.snapshot_every if args.snapshot_every is not None else run.get("snapshot_every")
    out = args.out or run.get("out") or f"runs/{case.name}"
    force = args.force or run.get("force", False)
    overwrite = args.overwrite or run.get("overwrite", False)
    progress, progress_every = _progress(args, run)
    bk = _backend(args.backend or run.get("backend", "auto"))
    # everything is checked before anything is built or written (or, with --overwrite, deleted)
    method = MPSMethod(case.params, case.scene.physics, bk, solver, timing=False)
    t_stop = case.scene.t_end(case.params) if t_end is None else t_end
    if not force:
        est = check_run(case, t_stop, bk, static_limits=method.static_limits())
        check_disk(case, t_stop, every or case.scene.snapshot_every(case.params), out, est)
    from mpscupy.io import RunWriter
    from mpscupy.simulation import Simulation

    sim = Simulation(case, backend=bk, solver=solver, force=True)
    writer = RunWriter(out, mode="overwrite" if overwrite else "new")
    print(
        f"mpscupy: {case.name} on {sim.backend.name} ({sim.backend.device_name}), solver {solver}, "
        f"{sim.state.n} particles -> {out}",
        file=sys.stderr,
    )
    _advance(sim, t_end, every, writer, progress, progress_every)
    print(
        f"mpscupy: done, t = {sim.time:.6g} s in {sim.step_count} steps; files in {Path(out)}",
        file=sys.stderr,
    )
    return 0


def _advance(sim: Any, t_end: Any, every: Any, writer: Any, progress: Any, progress_every: float) -> None:
    """Run ``sim`` to ``t_end`` into ``writer``: the checks that could refuse it have run already."""
    sim.run(
        t_end=t_end,
        snapshot_every=every,
        out=writer,
        progress=progress,
        progress_every=progress_every,
        force=True,
    )


def _cmd_resume(args: argparse.Namespace) -> int:
    from mpscupy.io import RunWriter, read_run_info
    from mpscupy.simulation import Simulation

    info = read_run_info(args.out)
    bk = _backend(args.backend or info.get("backend", "numpy"))
    sim = Simulation.resume(args.out, backend=bk, solver=args.solver)
    t_end = args.t_end if args.t_end is not None else info.get("t_end")
    if t_end is not None and not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
        raise InputError(f"{args.out}/run.json holds no usable t_end ({t_end!r}); pass --t-end")
    if t_end is not None and t_end <= sim.time:
        raise InputError(f"the run in {args.out} is already at t = {sim.time:.6g} s >= --t-end {t_end}")
    every = args.snapshot_every if args.snapshot_every is not None else info.get("snapshot_every")
    progress, progress_every = _progress(args, {})
    if not args.force:
        from mpscupy.resources import check_disk, check_run

        stop = sim.case.scene.t_end(sim.params) if t_end is None else t_end
        est = check_run(sim.case, stop, bk, t_start=sim.time, static_limits=sim.method.static_limits())
        step = every or sim.case.scene.snapshot_every(sim.params)
        check_disk(sim.case, stop, step, args.out, est, t_start=sim.time)
    writer = RunWriter(args.out, mode="append")
    print(
        f"mpscupy: resuming {sim.case.name} in {args.out} at t = {sim.time:.6g} s (step {sim.step_count}) "
        f"on {sim.backend.name}",
        file=sys.stderr,
    )
    _advance(sim, t_end, every, writer, progress, progress_every)
    print(f"mpscupy: done, t = {sim.time:.6g} s in {sim.step_count} steps", file=sys.stderr)
    return 0


def _pair(text: str | None, label: str, example: str) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"{label} must be two numbers LO,HI (e.g. {example}), got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise InputError(f"{label} must be two finite numbers with LO < HI, got {text!r}")
    return lo, hi


def _cmd_render(args: argparse.Namespace) -> int:
    from mpscupy.render import DEFAULT_PERCENTILES, render

    vrange = _pair(args.range, "--range", "11.5,13.5")
    pct = _pair(args.percentiles, "--percentiles", "2,98") or DEFAULT_PERCENTILES
    if not 0 <= pct[0] < pct[1] <= 100:
        raise InputError(f"--percentiles must satisfy 0 <= LO < HI <= 100, got {args.percentiles!r}")
    for path in render(
        args.out,
        time=args.time,
        every=args.every,
        all_snapshots=args.all,
        field=args.field,
        vrange=vrange,
        percentiles=pct,
        animate=not args.no_animation,
    ):
        print(path)
    return 0


def _fractions(text: str) -> tuple[float, float]:
    """'LO,HI' -> (lo, hi) with 0 <= lo < hi: a radial window in fractions of the breakup length."""
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"--angle-window must be two fractions LO,HI (e.g. 0.3,0.8), got {text!r}") from None
    if not (0.0 <= lo < hi and math.isfinite(hi)):
        raise InputError(f"--angle-window must satisfy 0 <= LO < HI, got {text!r}")
    return lo, hi


def _cmd_analyze(args: argparse.Namespace) -> int:
    from mpscupy.analysis import analyze_run, summary_table

    if args.min_droplet_particles < 1:
        raise InputError(f"--min-droplet-particles must be at least 1, got {args.min_droplet_particles}")
    options: dict = {"min_droplet_particles": args.min_droplet_particles}
    if args.angle_window is not None:
        options["angle_window"] = _fractions(args.angle_window)
    for key, flag in (("edge_radii", "--edge-radii"), ("fan_radii", "--fan-radii")):
        text = getattr(args, key)
        if text is not None:  # LO,HI in jet diameters; spray_metrics checks 0 <= LO < HI
            try:
                options[key] = tuple(float(v) for v in text.split(","))
            except ValueError:
                raise InputError(f"{flag} must be two radii LO,HI in jet diameters, got {text!r}") from None
    if args.cycle_threshold is not None:
        options["cycle_threshold"] = args.cycle_threshold
    ds = analyze_run(args.out, from_time=args.from_time, cycle_method=args.cycle_method, **options)
    print(summary_table(ds))
    print(f"mpscupy: wrote {Path(args.out) / 'spray.nc'}", file=sys.stderr)
    return 0


def _common_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--force",
        action="store_true",
        help="run even where the estimated memory or number of steps says it cannot fit or finish",
    )
    p.add_argument(
        "--quiet",
        "--no-progress",
        dest="quiet",
        action="store_true",
        help="no progress bar or progress lines",
    )
    p.add_argument(
        "--progress-every",
        type=_positive,
        default=None,
        metavar="SECONDS",
        help="wall seconds between progress lines when the output is not a terminal (default 15)",
    )


def build_parser() -> argparse.ArgumentParser:
    from mpscupy import __version__

    ap = _Parser(prog="mpscupy", description="MPS liquid jets, sheets and droplets on GPU and CPU")
    ap.add_argument("--version", action="version", version=f"mpscupy {__version__}")
    sub = ap.add_subparsers(dest="command", parser_class=_Parser)
    r = sub.add_parser("run", help="run a scene")
    r.add_argument("scene")
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="set a parameter (repeatable)")
    r.add_argument("--config", metavar="FILE.toml", help="parameters (top level) and [run] options")
    r.add_argument("--backend", choices=list(BACKENDS), default=None)
    r.add_argument("--solver", default=None, help="pressure solver: cg, pcg-jacobi, pcg-mixed, amg, direct")
    r.add_argument("--t-end", type=_positive, default=None, help="physical end time [s]")
    r.add_argument("--snapshot-every", type=_positive, default=None, help="snapshot interval [s]")
    r.add_argument("--out", default=None, help="output folder (default runs/SCENE)")
    r.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a run already in the output folder (its run files and renders, nothing else)",
    )
    _common_run_options(r)
    r.set_defaults(func=_cmd_run)
    rs = sub.add_parser("resume", help="continue a run from its last snapshot, appending to its files")
    rs.add_argument("out", metavar="OUT")
    rs.add_argument("--t-end", type=_positive, default=None, help="new physical end time [s]")
    rs.add_argument("--snapshot-every", type=_positive, default=None, help="snapshot interval [s]")
    rs.add_argument("--backend", choices=list(BACKENDS), default=None)
    rs.add_argument("--solver", default=None)
    _common_run_options(rs)
    rs.set_defaults(func=_cmd_resume)
    rd = sub.add_parser(
        "render",
        help="PNG pictures of a run's snapshots (y-z and x-y views) and, for a series, an animation",
    )
    rd.add_argument("out", metavar="OUT")
    which = rd.add_mutually_exclusive_group()
    which.add_argument(
        "--time", type=_finite, default=None, help="snapshot nearest this time (default: last)"
    )
    which.add_argument("--all", action="store_true", help="every snapshot, and render.gif (render.mp4)")
    which.add_argument("--every", type=_whole, default=None, metavar="N", help="every N-th snapshot")
    rd.add_argument("--field", default="speed", help="colour by: speed (default), pressure, u, v, w")
    rd.add_argument("--range", default=None, metavar="LO,HI", help="colour range (default: from the data)")
    rd.add_argument(
        "--percentiles",
        default=None,
        metavar="LO,HI",
        help="percentiles of the field over all frames that set the colour range (default 2,98)",
    )
    rd.add_argument("--no-animation", action="store_true", help="PNGs only, no render.gif / render.mp4")
    rd.set_defaults(func=_cmd_render)
    an = sub.add_parser("analyze", help="spray metrics (breakup length, spray angle, SMD) -> OUT/spray.nc")
    an.add_argument("out", metavar="OUT")
    an.add_argument(
        "--from",
        dest="from_time",
        type=_finite,
        default=None,
        help="first snapshot time to include (default: the last half of the snapshots)",
    )
    an.add_argument(
        "--min-droplet-particles",
        type=int,
        default=1,
        metavar="N",
        help="components of fewer particles are not droplets (default 1: every component counts, "
        "as docs/spray_metrics.md defines the droplets)",
    )
    an.add_argument(
        "--angle-window",
        default=None,
        metavar="LO,HI",
        help="radial window of the spray angle in fractions of the breakup length (default 0.3,0.8); "
        "a sweep re-analyses a case whose spray.nc was made with another",
    )
    an.add_argument("--edge-radii", metavar="LO,HI", help="radii of the edge angle in jet diameters (4,8)")
    an.add_argument(
        "--fan-radii", metavar="LO,HI", help="ring of the flux-fan angle in jet diameters (5.5,6.5)"
    )
    an.add_argument(
        "--cycle-method", choices=["drop", "crossing"], default="drop", help="breakup-cycle resets"
    )
    an.add_argument("--cycle-threshold", type=float, metavar="M", help="fall of L that is a reset [m]")
    an.set_defaults(func=_cmd_analyze)
    from mpscupy.sweep import add_sweep_parser

    add_sweep_parser(sub)
    s = sub.add_parser("scenes", help="list scenes with their parameters and defaults")
    s.set_defaults(func=_cmd_scenes)
    return ap


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    print(f"mpscupy: warning: {message}", file=sys.stderr)


def _terminate(signum: int, frame: Any) -> None:
    raise Interrupted(signum, "stopped by SIGTERM")


def main(argv: list[str] | None = None) -> int:
    import signal
    import warnings

    from mpscupy.backends import BackendUnavailable

    warnings.showwarning = _one_line_warning
    # a batch system's SIGTERM ends the command as Ctrl-C does (a running simulation catches
    # it itself, between two steps), with the status a shell expects: 128 + 15
    previous = None
    try:
        previous = signal.signal(signal.SIGTERM, _terminate)
    except ValueError:  # not the main thread
        pass
    ap = build_parser()
    try:
        args = ap.parse_args(argv)
        if not getattr(args, "func", None):
            ap.print_help()
            return 2
        return int(args.func(args) or 0)
    except (InputError, BackendUnavailable) as exc:
        print(f"mpscupy: error: {exc}", file=sys.stderr)
        return 2
    except MpsError as exc:
        print(f"mpscupy: error: {exc}", file=sys.stderr)
        return 1
    except MemoryError:
        print(
            "mpscupy: error: out of memory; the files written so far are kept (a larger l0 or a "
            "shorter run needs less)",
            file=sys.stderr,
        )
        return 1
    except Interrupted as exc:
        print(f"mpscupy: interrupted ({exc}); files written so far are kept", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt:
        print("mpscupy: interrupted; files written so far are kept", file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
