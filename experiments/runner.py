"""Run cells in worker processes: crash isolation, per-cell timeout, resume, progress.

Each worker is a forked process that runs one cell at a time and writes it to the
results folder itself (atomically); the parent hands out cells over a pipe and watches
the worker's life. A worker that dies (a segfault in an engine) costs only its current
cell, recorded as kind ``crash``, and is replaced. Truth and reference cells run first,
then the cells scored against them. Finished cells are skipped, so an interrupted run
resumes where it stopped.
"""

from __future__ import annotations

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

from experiments.cells import Cell, Entry
from experiments.execute import execute
from experiments.store import ResultsStore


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


def _warm(engines: set[str], quiet: bool = False) -> None:
    """Compile the numba kernels and import the engines' libraries once in the parent, so
    forked workers inherit them instead of each importing its own (`import newton` alone
    costs about 3 s of CPU a process). Unless ``quiet``, a cold kernel cache is said on
    stderr first: the compile takes some 20 s with nothing else to show."""
    import verlet
    from verlet import kernels
    from verlet.kernel_cache import is_cached

    if not quiet and is_cached(kernels.run_trajectory) is False:
        print(
            "verlet-bench: compiling the solver's kernels (numba, once for this checkout: "
            "about 20 s; cached beside the sources afterwards)",
            file=sys.stderr,
            flush=True,
        )
    try:
        model = verlet.chain([0.5], 1.0, 1.0)
        verlet.simulate(model, 0.01, 2)
        from reference import get_engine

        if "exact" in engines:
            get_engine("exact").simulate(model, 0.01, 2, cache=False)
        if "dae" in engines:
            from reference import dae_kernel

            dae_kernel.warm_up()
        for name in sorted(engines):
            preload = getattr(get_engine(name), "preload", None)  # a plug-in may lack it
            if preload is not None:
                preload()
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
    # truths first, then the references scored against them, then the runs; the truths
    # finest sampling first: a dt sweep's coarser truths are then its samples
    # (`reference.truth_cache.Family`), not solves of their own
    phases = [deque(e for e in todo if e.cell.role == role) for role in ("truth", "reference")]
    phases[0] = deque(sorted(phases[0], key=_sample_spacing))
    phases.append(deque(e for e in todo if e.cell.role not in ("truth", "reference")))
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
            _warm({e.cell.engine for e in todo}, quiet)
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


def _sample_spacing(entry: Entry) -> float:
    """The time [s] between a cell's samples: dt x its record_every (1 when not set)."""
    every = dict(entry.cell.settings).get("record_every", 1)
    return entry.cell.dt * (every if isinstance(every, int) else 1)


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
