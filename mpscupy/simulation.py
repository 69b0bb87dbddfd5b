"""The time loop: a case, a backend, a PPE solver, snapshots and diagnostics.

>>> from mpscupy import Simulation, make_case
>>> sim = Simulation(make_case("dam-break", dim=2), backend="numpy", solver="pcg-jacobi")
>>> sim.run(t_end=0.05, snapshot_every=0.01, out="runs/dam")      # doctest: +SKIP
"""

from __future__ import annotations

import math
import platform
import signal
import threading
import time as _time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from mpscupy import __version__
from mpscupy.backends import Backend, get_backend
from mpscupy.errors import Diverged, InputError, Interrupted, SolverNotConverged
from mpscupy.params import positive_number
from mpscupy.progress import DEFAULT_EVERY, Progress
from mpscupy.resources import check_run
from mpscupy.scenes import Case, Scene, make_case
from mpscupy.state import ParticleState
from mpscupy.step import MPSMethod, StepReport, _untimed


def _restorable(params: dict[str, Any]) -> dict[str, Any]:
    """Parameters as run.json stored them, minus derived ones left as None."""
    return {k: v for k, v in params.items() if v is not None}


class Simulation:
    """An MPS simulation of one case on one backend with one pressure solver."""

    def __init__(
        self,
        case: Case | str,
        backend: Backend | str | None = "numpy",
        solver: str = "pcg-jacobi",
        *,
        solver_options: dict | None = None,
        timing: bool = True,
        state: ParticleState | None = None,
        time: float = 0.0,
        step: int = 0,
        force: bool = False,
    ) -> None:
        self.case = make_case(case) if isinstance(case, str) else case
        self.backend = get_backend(backend)
        self.params = self.case.params
        self.solver_name = solver
        self.method = MPSMethod(
            self.params, self.case.scene.physics, self.backend, solver, solver_options, timing
        )
        if state is None:
            if not force:
                # before a single particle is allocated: a typo in l0 must not fill the memory
                check_run(self.case, 0.0, self.backend, max_steps=math.inf, force_hint="pass force=True")
            init = self.case.build()
            state = ParticleState.from_host(self.backend, init.position, init.velocity, init.kind)
        self.state = state
        self._warn_dt_clamp()
        self.time = float(time)
        self.step_count = int(step)
        self.history: list[dict[str, Any]] = []
        #: what a scene keeps between steps beyond the particles (e.g. the inflow phase);
        #: saved with every snapshot so that a resumed run continues exactly
        self.scene_state: dict[str, Any] = {}
        self.writer: Any = None
        self.last_report: StepReport | None = None
        #: run settings of the run this one was resumed from (folder, t_end, snapshot interval):
        #: run() takes them where its caller gives none
        self.resumed_from: dict[str, Any] = {}
        self._stop_signal: int | None = None

    # -- one step ------------------------------------------------------------------
    def step(self) -> StepReport:
        """Advance by one adaptive time step, under the stability guard.

        A step that gives non-finite values, a speed beyond the scene's bound, a
        fluid pair closer than ``pile_up`` l0 or an unconverged pressure solve is
        undone and retried with dt halved, up to ``max_retries`` times; then the
        run stops with :class:`~mpscupy.errors.Diverged` naming the step, time,
        cause and worst particle.
        """
        t0 = _time.perf_counter()
        # the scene's inflow/outflow and the guard's bookkeeping are timed as stages too,
        # so that a step's time is accounted for (benchmarks/bench_backends.py prints them)
        bk = self.backend
        timed = bk.timed if self.method.timing else _untimed
        outside: dict[str, float] = {}
        with timed(outside, "scene"):
            self.case.scene.before_step(self)
        every = int(self.params["reorder_every"])
        # timed on every step (zero where it does not sort): one diagnostics column throughout
        with timed(outside, "reorder"):
            if every and self.step_count % every == 0:
                # before the guard's copies, so that a retried step restores the sorted state
                self.reorder()
        with timed(outside, "guard"):
            vmax = self._max_speed()
            dt, limit = self.method.time_step(vmax)
            st = self.state
            n = st.n
            saved = (st.position[:n].copy(), st.velocity[:n].copy(), st.pressure[:n].copy())
        retries = int(self.params["max_retries"])
        for attempt in range(retries + 1):
            try:
                report = self.method.advance(st, dt, self.time, limit)
                cause = self._failure(report)
            except SolverNotConverged as exc:
                cause = str(exc)
            if cause is None:
                break
            st.position[:n], st.velocity[:n], st.pressure[:n] = saved
            if attempt == retries:
                raise Diverged(
                    f"step {self.step_count + 1} at t = {self.time:.6g} s diverged: {cause} "
                    f"(still after {retries} retries with dt halved down to {dt:.3g} s)"
                )
            dt *= 0.5
            limit = f"{limit.split('/')[0]}/{2 ** (attempt + 1)}"
        self.time += dt
        self.step_count += 1
        self.last_report = report
        self._reported_step = self.step_count
        with timed(outside, "scene"):
            self.case.scene.after_step(self)
        if self.method.timing:
            bk.settle_timings()
        for k, v in outside.items():
            report.timings[k] = report.timings.get(k, 0.0) + v
        row = {
            "step": self.step_count,
            "time": self.time,
            "dt": report.dt,
            "dt_limit": report.dt_limit,
            "n_particles": self.state.n,
            "n_surface": report.n_surface,
            "solver_iterations": report.solver_iterations,
            "solver_residual": report.solver_residual,
            "kinetic_energy": report.kinetic_energy,
            "max_speed": report.max_speed,
            "wall_time": _time.perf_counter() - t0,
        }
        row.update({f"t_{k}": v for k, v in report.timings.items()})
        row.update(self.case.scene.monitor(self))
        self.history.append(row)
        if self.writer is not None:
            self.writer.add_diagnostics(row)
        return report

    def reorder(self) -> None:
        """Sort the particles in memory by the cell keys of the step's first neighbour search
        (radius re_max + skin, the backend's cell split): :meth:`ParticleState.sort_by_cell`."""
        m = self.method
        self.state.sort_by_cell(m.re_max + m.skin, int(getattr(self.backend, "cell_split", 1)))

    def _warn_dt_clamp(self) -> None:
        """A dt_max the user asked for above a stability limit is clamped: say so once."""
        asked = self.case.overrides.get("dt_max")
        if asked is None:
            return
        for name, lim in self.method.static_limits().items():
            if float(self.params["dt_max"]) > lim:
                warnings.warn(
                    f"dt_max = {float(self.params['dt_max']):.3g} s exceeds the {name} limit {lim:.3g} s; "
                    f"the time step is clamped to the limit",
                    stacklevel=3,
                )

    def _failure(self, report: StepReport) -> str | None:
        """Why a step must be undone, or None."""
        p = self.params
        if not report.finite or report.max_speed != report.max_speed:
            return "non-finite position, velocity or pressure"
        pile = float(p["pile_up"]) * float(p["l0"])
        if report.min_distance < pile:
            return (
                f"particles piling up: fluid particle id {report.min_distance_id} is "
                f"{report.min_distance / float(p['l0']):.3g} l0 from another"
            )
        bound = p["speed_limit"] or self.case.scene.speed_bound(p)
        if bound is not None and report.max_speed > bound:
            return f"speed {report.max_speed:.3g} m/s exceeds the bound {bound:.3g} m/s"
        energy = self.case.scene.energy_bound(p)
        if energy is not None and report.kinetic_energy > energy:
            return f"kinetic energy {report.kinetic_energy:.3g} J exceeds the bound {energy:.3g} J"
        return None

    def _max_speed(self) -> float:
        """The largest fluid speed now (for dt): the last step's report has it, unless the
        scene changes particles between steps (inflow, outflow, held nozzle layers), and then
        it costs one transfer."""
        st = self.state
        if st.n_fluid == 0:
            return 0.0
        rep, scene = self.last_report, type(self.case.scene)
        if (
            rep is not None
            and self._reported_step == self.step_count
            and scene.before_step is Scene.before_step
            and scene.after_step is Scene.after_step
        ):
            # the same reduction of the same velocities, already on the host
            return rep.max_speed
        u = st.velocity[st.fluid]
        return math.sqrt(float(self.backend.to_host((u * u).sum(axis=1).max())))

    # -- the loop ------------------------------------------------------------------
    def run(
        self,
        t_end: float | None = None,
        snapshot_every: float | None = None,
        out: str | Path | None = None,
        *,
        mode: str | None = None,
        progress: bool | str | None = None,
        progress_every: float = DEFAULT_EVERY,
        max_steps: int | None = None,
        callback: Callable[[Simulation], None] | None = None,
        force: bool = False,
    ) -> Simulation:
        """Run to ``t_end`` (default: the scene's), writing snapshots every ``snapshot_every``.

        With ``out`` (a folder or a :class:`~mpscupy.io.RunWriter`) the run's files are
        written there (run.json, particles.h5, particles.xdmf, diagnostics.nc; the format:
        ``docs/file_format.md``); ``mode`` is "new", "overwrite" or "append". A simulation
        made by :meth:`resume` keeps the settings of the run it continues where these are
        None: its end time, its snapshot interval, and its folder (appended to).

        The run's status lands in run.json whatever happens: "completed", "diverged",
        "failed" (with the error) or "interrupted". SIGINT (Ctrl-C) and SIGTERM stop the run
        after the step in progress: it writes a snapshot of the state reached and its
        diagnostics, marks run.json "interrupted" and raises
        :class:`~mpscupy.errors.Interrupted`, so that :meth:`resume` continues from there.

        ``progress``: False (silent), "bar", "lines", or None/True: a bar on a terminal and a
        line every ``progress_every`` seconds elsewhere (logs, notebooks). A case estimated to
        need more memory than the device has or an unreasonable number of steps is refused
        before it starts (:func:`mpscupy.resources.check_run`) unless ``force``.
        """
        scene, p = self.case.scene, self.params
        prior = self.resumed_from
        if t_end is None:
            t_end = prior.get("t_end")
        t_end = scene.t_end(p) if t_end is None else positive_number("t_end", t_end)
        if snapshot_every is None:
            snapshot_every = prior.get("snapshot_every")
        if snapshot_every is None:
            every = scene.snapshot_every(p)
        else:
            every = positive_number("snapshot interval", snapshot_every)
        if out is None and prior.get("out") is not None:
            out = prior["out"]
        if progress is False or progress == "off":
            prog_mode: str | None = "off"
        elif progress is None or progress is True:
            prog_mode = None
        elif progress in ("bar", "lines"):
            prog_mode = str(progress)
        else:
            raise InputError(f"progress must be True, False, 'bar', 'lines' or 'off', got {progress!r}")
        positive_number("progress interval", progress_every)
        if not force:
            check_run(
                self.case,
                t_end,
                self.backend,
                t_start=self.time,
                static_limits=self.method.static_limits(),
                force_hint="pass force=True",
            )
        if out is not None:
            from mpscupy.io import RunWriter

            if isinstance(out, RunWriter):
                self.writer = out
            else:
                if mode is None:
                    same = (
                        prior.get("out") is not None and Path(out).resolve() == Path(prior["out"]).resolve()
                    )
                    mode = "append" if same else "new"
                self.writer = RunWriter(out, mode=mode)
            mode = self.writer.mode
        self._every = every
        wall0 = _time.perf_counter()
        status, error = "running", None
        self._write_info(status, 0.0, t_end)
        next_snap = (math.floor(self.time / every + 1e-9) + 1) * every
        if self.writer is not None and mode != "append":
            self.snapshot()
        bar = Progress(self.time, t_end, prog_mode, every=progress_every, predict=self._predicted_count())
        bar.start(self.step_count, self.state.n)
        handlers = self._catch_stop_signals()
        between_steps = False
        steps = 0
        try:
            while self.time < t_end * (1 - 1e-12) and (max_steps is None or steps < max_steps):
                between_steps = False
                self.step()
                steps += 1
                bar.update(self.time, self.step_count, self.state.n)
                if self.time >= next_snap * (1 - 1e-9):
                    self.snapshot()
                    next_snap = (math.floor(self.time / every + 1e-9) + 1) * every
                if callback is not None:
                    callback(self)
                between_steps = True
                if self._stop_signal is not None:
                    raise Interrupted(
                        self._stop_signal, f"stopped by {signal.Signals(self._stop_signal).name}"
                    )
            status = "completed"
        except KeyboardInterrupt as exc:
            status = "interrupted"
            error = str(exc) if isinstance(exc, Interrupted) else "stopped by KeyboardInterrupt"
            raise
        except Diverged as exc:
            status, error = "diverged", str(exc)
            raise
        except Exception as exc:
            status, error = "failed", f"{type(exc).__name__}: {exc}"
            raise
        finally:
            try:
                bar.close(self.time, self.step_count, self.state.n)
                if self.writer is not None:
                    # a run stopped between two steps holds a consistent state: keep it, so that
                    # resume goes on from where it stopped (one stopped inside a step does not)
                    consistent = status == "completed" or (status == "interrupted" and between_steps)
                    if consistent and self.history and self._last_snapshot_step != self.step_count:
                        self.snapshot()
                    self.writer.flush_diagnostics()
                    self._write_info(status, _time.perf_counter() - wall0, t_end, error)
            finally:
                self._restore_signals(handlers)
                self._stop_signal = None
        return self

    def _predicted_count(self) -> Callable[[float], float] | None:
        scene, p = self.case.scene, self.params
        if scene.estimate_particles(p, self.time) is None:
            return None
        return lambda t: float(sum(scene.estimate_particles(p, t)))

    def _catch_stop_signals(self) -> dict[int, Any]:
        """SIGINT and SIGTERM set a flag that the loop reads between steps (a second SIGINT
        stops at once); only the main thread may install handlers, elsewhere nothing changes."""
        if threading.current_thread() is not threading.main_thread():
            return {}

        def handler(signum: int, frame: Any) -> None:
            if signum == signal.SIGINT and self._stop_signal is not None:
                raise KeyboardInterrupt  # Ctrl-C twice: stop now, inside the step
            self._stop_signal = signum

        previous = {}
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                old = signal.getsignal(sig)
                if old is signal.SIG_IGN:  # e.g. nohup: the user asked not to be stopped by it
                    continue
                signal.signal(sig, handler)
                previous[sig] = old
            except (ValueError, OSError):
                continue
        return previous

    @staticmethod
    def _restore_signals(previous: dict[int, Any]) -> None:
        for sig, old in previous.items():
            try:
                signal.signal(sig, old if old is not None else signal.SIG_DFL)
            except (ValueError, OSError):
                pass

    _last_snapshot_step = -1
    #: the step whose end ``last_report`` describes (its max speed is the state's)
    _reported_step = -1
    _every: float | None = None

    def snapshot(self) -> dict[str, np.ndarray]:
        """Write the current particles (and scene probes) to particles.h5; return the host arrays."""
        host = self.state.to_host()
        if self.writer is not None:
            attrs = {"state_next_id": int(self.state.next_id)}
            attrs.update({f"state_{k}": v for k, v in self.scene_state.items()})
            self.writer.write_snapshot(step=self.step_count, time=self.time, attrs=attrs, **host)
            self.writer.flush_diagnostics()
        self._last_snapshot_step = self.step_count
        return host

    @classmethod
    def resume(
        cls, out: str | Path, backend: Backend | str | None = None, solver: str | None = None, **kwargs: Any
    ) -> Simulation:
        """Rebuild a simulation from the last snapshot in ``out`` (run.json says what it was).

        Its :meth:`run` continues the run in ``out``: it appends there, to the end time
        and with the snapshot interval of the run it continues, unless told otherwise.

        Particles (with their ids and pressures, the warm start of the next solve),
        time, step and the scene's state come back exactly, so on a deterministic
        backend the continued run equals an uninterrupted one.
        """
        from mpscupy.io import read_run_info, read_snapshot

        info = read_run_info(out)
        snap = read_snapshot(out, -1)
        case = make_case(info["scene"], _restorable(info["parameters"]))
        bk = get_backend(backend or info.get("backend", "numpy"))
        state = ParticleState.from_host(
            bk, snap["position"], snap["velocity"], snap["kind"], ids=snap["id"], pressure=snap["pressure"]
        )
        attrs = snap.get("attrs", {})
        state.next_id = max(state.next_id, int(attrs.get("state_next_id", state.next_id)))
        sim = cls(
            case,
            backend=bk,
            solver=solver or info.get("solver", "pcg-jacobi"),
            state=state,
            time=snap["time"],
            step=snap["step"],
            **kwargs,
        )
        sim.scene_state = {
            k[len("state_") :]: v for k, v in attrs.items() if k.startswith("state_") and k != "state_next_id"
        }
        sim._last_snapshot_step = sim.step_count
        sim.resumed_from = {
            "out": Path(out),
            "t_end": info.get("t_end"),
            "snapshot_every": info.get("snapshot_every"),
        }
        return sim

    def info(self) -> dict[str, Any]:
        """Everything run.json records about this run (``docs/file_format.md``)."""
        return {
            "scene": self.case.name,
            "parameters": dict(self.params),
            "physics": list(self.case.scene.physics),
            "backend": self.backend.name,
            "solver": self.solver_name,
            "device": self.backend.device_name,
            "version": __version__,
            "python": platform.python_version(),
            "numpy": np.__version__,
            "dim": int(self.params["dim"]),
        }

    def _write_info(self, status: str, wall: float, t_end: float, error: str | None = None) -> None:
        if self.writer is None:
            return
        info = self.info()
        info.update(
            status=status,
            wall_time=wall,
            t_end=t_end,
            snapshot_every=self._every,
            time=self.time,
            steps=self.step_count,
            n_particles=self.state.n,
        )
        if error:
            info["error"] = error
        self.writer.write_run_info(info)
