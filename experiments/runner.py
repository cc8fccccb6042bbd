"""Run cells in worker processes: crash isolation, per-cell timeout, resume, progress.

Each worker is a forked process that runs one cell at a time and writes it to the
results folder itself (atomically); the parent hands out cells over a pipe and watches
the worker's life. A worker that dies (a segfault in an engine) costs only its current
cell, recorded as kind ``crash``, and is replaced. Truth and reference cells run first,
then the cells scored against them. Finished cells are skipped, so an interrupted run
resumes where it stopped.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import signal
import sys
import time
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

import numpy as np

from experiments import metrics as mt
from experiments.scenarios import Scenario, make_scenario
from experiments.spec import Cell, Entry
from experiments.store import ResultsStore
from experiments.truth import (
    CLOSED_FORM,
    RIGID_LINK,
    closed_form_positions,
    final_shape,
    true_period,
)


def one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


@dataclass
class Summary:
    """What a run did: cells total, skipped (already finished), done, failed by kind."""

    total: int = 0
    skipped: int = 0
    done: int = 0
    failed: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0

    def line(self) -> str:
        fails = ", ".join(f"{n} {k}" for k, n in sorted(self.failed.items())) or "none failed"
        return (
            f"{self.total} cells: {self.done} run, {self.skipped} already done, {fails} "
            f"({self.seconds:.1f} s)"
        )


# --- one cell, in a worker -------------------------------------------------------------
def _truth_arrays(
    cell: Cell, scen: Scenario, traj: Any, store: ResultsStore
) -> tuple[np.ndarray, np.ndarray] | str:
    """(times, positions) of the cell's truth, or the reason there is none."""
    if cell.truth is None:
        return "no truth"
    if cell.truth == CLOSED_FORM:
        return traj.times, closed_form_positions(scen, traj.times)
    if cell.truth == RIGID_LINK:
        inertia = traj.settings.get("inertia")
        if not isinstance(inertia, (int, float)):
            return f"exact-rigid-link: needs one link inertia, the run used {inertia!r}"
        from reference import get_engine

        every = int(dict(cell.settings).get("record_every", 1))
        truth = get_engine("exact").simulate(
            scen.model, cell.dt, cell.steps, link_inertia=float(inertia), record_every=every
        )
        return truth.times, truth.positions
    if not store.cell_path(cell.truth).exists():
        return f"truth cell {cell.truth} has no trajectory (it failed)"
    data = store.read_cell(cell.truth)
    return data["times"], data["positions"]


def _reversal(cell: Cell, scen: Scenario, positions: np.ndarray) -> float | None:
    """reversal_error of a verlet run (state swap), or None where it does not apply."""
    s = dict(cell.settings)
    if s.get("substeps") != 1 or s.get("record_every") != 1 or s.get("integrator") != "verlet":
        return None
    if len(positions) < 3:
        return None
    import verlet

    back = dataclasses.replace(scen.model, positions=positions[-2], velocities=None)
    iterations = s["iterations"] or verlet.DEFAULT_ITERATIONS[s["method"]]
    run = verlet.simulate(
        back,
        cell.dt,
        len(positions) - 2,
        method=s["method"],
        iterations=iterations,
        tolerance=s["tolerance"],
        damping=s["damping"],
        previous_positions=positions[-1],
    )
    if run.blew_up_at is not None:
        return float("inf")
    return mt.reversal_error(positions[0], run.positions[-1])


def _self_convergence(cell: Cell, scen: Scenario, traj: Any) -> float:
    """4/3 max |x(h) - x(h/2)| [m] of a converged reference (its error, second order)."""
    from reference import get_engine

    s = dict(cell.settings)
    s["record_every"] = 2 * s["record_every"]
    fine = get_engine(cell.engine).simulate(scen.model, cell.dt / 2, 2 * cell.steps, **s)
    k = min(len(fine.times), len(traj.times))
    return 4 / 3 * mt.max_position_error(traj.positions[:k], fine.positions[:k])


def score(
    cell: Cell, scen: Scenario, traj: Any, walls: list[float], store: ResultsStore
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The cell's metrics and notes, computed from its trajectory and its truth."""
    model = scen.model
    times, pos = traj.times, traj.positions
    vel = mt.velocities_or_differences(times, pos, traj.velocities)
    simulated = traj.blew_up_at if traj.blew_up_at is not None else cell.steps * cell.dt
    out: dict[str, Any] = {
        "wall_per_sim_second": mt.wall_per_sim_second(walls, simulated),
        "realtime_factor": mt.realtime_factor(walls, simulated),
        "blew_up_at": float("nan") if traj.blew_up_at is None else float(traj.blew_up_at),
        "max_strain": mt.max_strain(model, pos),
    }
    notes: dict[str, Any] = {
        "velocities": "recorded"
        if traj.velocities is not None
        else "central differences of positions"
    }
    v_min, scale = mt.energy_range(model)
    e = mt.energy(model, pos, vel)
    gain = float("nan")
    if scale > 0 and len(times):
        out["energy_error_max"] = mt.energy_error_max(e, scale)
        out["energy_drift"] = mt.energy_drift(times, e, scale)
        gain = float(np.max(e - e[0]) / scale)
        if cell.duration >= 1.0:
            out["energy_left_1s"] = mt.energy_left(times, e, v_min, scale)
    elif len(times):
        gain = 0.0
        notes["energy"] = "energy range E(0) - V_min is not positive: no energy metrics"
    blown = traj.blew_up_at is not None or not bool(np.all(np.isfinite(pos)))
    out["stability"] = mt.stability(blown, gain, out["max_strain"])
    if cell.role == "reference":
        out["reference_error_estimate"] = _self_convergence(cell, scen, traj)
    if cell.engine == "pybullet-p2p":
        notes["energy"] = "point-mass energy: the spheres' spin energy is not included"
    if cell.role != "run":
        return out, notes
    truth = _truth_arrays(cell, scen, traj, store)
    if isinstance(truth, str):
        notes["truth"] = truth
    else:
        t_times, t_pos = truth
        keep = times <= t_times[-1] + 1e-9
        ref = mt.sample_at(t_times, t_pos, times[keep])
        err = mt.distances(pos[keep], ref).max(axis=1)
        if err.size:
            out["max_position_error"] = float(np.max(err))
            out["rms_position_error"] = mt.rms_position_error(pos[keep], ref)
            out["final_position_error"] = mt.final_position_error(pos[keep][-1], ref[-1])
            out["predictability_horizon"] = mt.predictability_horizon(times[keep], err, scen.size)
    shape = final_shape(scen)
    if shape is not None and len(pos):
        out["final_position_error"] = mt.final_position_error(pos[-1], shape)
        notes["final_position_error"] = "vs reference.closed_forms.hanging_shape"
    period = true_period(scen)
    if period is not None:
        out["period_error"] = mt.period_error(times, pos[:, -1, 0] - model.positions[0, 0], period)
    if cell.engine == "verlet":
        rev = _reversal(cell, scen, pos)
        if rev is not None:
            out["reversal_error"] = rev
    return out, notes


def execute(cell: Cell, group: str, root: str | Path) -> tuple[str, str]:
    """Run ``cell`` in this process and write it to ``root``; ("done", "") or (kind, reason)."""
    from reference import UnsupportedModel, get_engine

    store = ResultsStore(root)
    try:
        scen = make_scenario(cell.scenario, dict(cell.params))
        engine = get_engine(cell.engine)
        reason = engine.unsupported_reason(scen.model)
        if reason is not None:
            return "unsupported", f"{cell.engine}: {reason}"
        defaults = {k: s.default for k, s in engine.settings_spec.items()}
        given = {k: v for k, v in cell.settings if k not in defaults or v != defaults[k]}
        walls = []
        for _ in range(cell.repeats):
            traj = engine.simulate(scen.model, cell.dt, cell.steps, **given)
            walls.append(traj.wall_seconds)
        out, notes = score(cell, scen, traj, walls, store)
        info = {k: v for k, v in traj.info.items() if not isinstance(v, np.ndarray)}
        store.write_cell(
            cell,
            group,
            traj.times,
            traj.positions,
            traj.velocities,
            wall_seconds=float(np.median(walls)),
            blew_up_at=traj.blew_up_at,
            settings_used=traj.settings,
            info={**info, "scoring": notes, "walls": walls},
            metrics=out,
        )
        return "done", ""
    except UnsupportedModel as exc:
        return "unsupported", str(exc)
    except Exception as exc:
        return "error", one_line(exc)


# --- the worker pool -----------------------------------------------------------------
def _worker_main(conn: Connection, root: str, parent: int) -> None:
    import faulthandler

    faulthandler.disable()  # the parent reports a crash as one line
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # engines print to the C-level stdout (pybullet's "argv[0]=")
    while True:
        try:
            if not conn.poll(0.5):
                if os.getppid() != parent:
                    return
                continue
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        config, group = msg
        conn.send(execute(Cell.from_config(config), group, root))


class _Worker:
    def __init__(self, ctx: Any, root: str) -> None:
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child, root, os.getpid()), daemon=True)
        self.proc.start()
        child.close()
        self.job: Entry | None = None
        self.started = 0.0

    def give(self, entry: Entry) -> None:
        self.job = entry
        self.started = time.monotonic()
        self.conn.send((entry.cell.config(), entry.group))

    def stop(self) -> None:
        if self.proc.is_alive():
            self.proc.kill()
        self.proc.join(timeout=5)
        self.conn.close()


def _warm(engines: set[str]) -> None:
    """Compile the numba kernels once in the parent, so forked workers inherit them."""
    import verlet

    try:
        model = verlet.chain([0.5], 1.0, 1.0)
        verlet.simulate(model, 0.01, 2)
        if "exact" in engines:
            from reference import get_engine

            get_engine("exact").simulate(model, 0.01, 2, cache=False)
    except Exception:  # a broken engine fails its own cells, not the warm-up
        pass


def _death(proc: Any) -> str:
    code = proc.exitcode
    if code is not None and code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = str(-code)
        return f"the worker process died ({name})"
    return f"the worker process exited with status {code}"


def run_entries(
    entries: Iterable[Entry],
    root: str | Path,
    *,
    workers: int | None = None,
    quiet: bool = False,
    timeout: float = 600.0,
    desc: str = "cells",
    scheduler: Any = None,
) -> Summary:
    """Run every unfinished cell of ``entries`` into the results folder ``root``, then
    write metrics.csv and failures.csv (also when interrupted).

    scheduler: a Dask scheduler address (or cluster) to send the cells to instead of
    local worker processes (`experiments.cluster`); None runs them locally.
    """
    from tqdm import tqdm

    t0 = time.monotonic()
    entries = list(entries)
    store = ResultsStore(root)
    store.prepare()
    first: dict[str, Entry] = {}
    for e in entries:
        first.setdefault(e.cell.key, e)
    todo = [e for k, e in first.items() if not store.finished(k)]
    summary = Summary(total=len(first), skipped=len(first) - len(todo))
    phases = [
        deque(e for e in todo if e.cell.role != "run"),
        deque(e for e in todo if e.cell.role == "run"),
    ]
    bar = tqdm(
        total=len(first),
        initial=summary.skipped,
        unit="cell",
        desc=desc,
        disable=quiet or not sys.stderr.isatty(),
        file=sys.stderr,
    )
    pool: list[_Worker] = []
    try:
        if todo and scheduler is not None:
            from experiments.cluster import connect, drain_on_cluster

            def finish(entry: Entry, kind: str, reason: str) -> None:
                _record(entry, kind, reason, store, summary, bar)

            with connect(scheduler) as client:
                drain_on_cluster(phases, client, store, finish, timeout)
        elif todo:
            _warm({e.cell.engine for e in todo})
            ctx = multiprocessing.get_context("fork")
            size = max(1, min(workers or os.cpu_count() or 1, len(todo)))
            pool = [_Worker(ctx, str(store.root)) for _ in range(size)]
            for queue in phases:
                _drain(queue, pool, ctx, store, summary, bar, timeout)
    finally:
        bar.close()
        for w in pool:
            try:
                if w.proc.is_alive() and w.job is None:
                    w.conn.send(None)
            except OSError:
                pass
            w.stop()
        store.write_tables(entries)
        summary.seconds = time.monotonic() - t0
    return summary


def _record(
    entry: Entry, kind: str, reason: str, store: ResultsStore, summary: Summary, bar: Any
) -> None:
    """Count a finished cell; a failure also goes to failures.csv."""
    if kind == "done":
        summary.done += 1
    else:
        summary.failed[kind] = summary.failed.get(kind, 0) + 1
        store.write_failure(entry.cell, entry.group, kind, reason)
    bar.update(1)


def _drain(
    queue: deque[Entry],
    pool: list[_Worker],
    ctx: Any,
    store: ResultsStore,
    summary: Summary,
    bar: Any,
    timeout: float,
) -> None:
    def finish(w: _Worker, kind: str, reason: str) -> None:
        assert w.job is not None
        _record(w.job, kind, reason, store, summary, bar)
        w.job = None

    while queue or any(w.job is not None for w in pool):
        for w in pool:
            if w.job is None and queue:
                w.give(queue.popleft())
        busy = [w for w in pool if w.job is not None]
        wait([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout=0.5)
        for i, w in enumerate(pool):
            if w.job is None:
                continue
            result = None
            try:
                if w.conn.poll():
                    result = w.conn.recv()
            except (EOFError, OSError):
                result = None
            if result is not None:
                finish(w, *result)
            elif not w.proc.is_alive():
                finish(w, "crash", _death(w.proc))
                w.stop()
                pool[i] = _Worker(ctx, str(store.root))
            elif time.monotonic() - w.started > timeout:
                finish(w, "timeout", f"the cell ran longer than {timeout:g} s and was stopped")
                w.stop()
                pool[i] = _Worker(ctx, str(store.root))
