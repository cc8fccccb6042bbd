"""Run cells on an existing Dask distributed cluster (``verlet-bench suite --scheduler``).

Each cell becomes one task that runs `experiments.execute.execute` on a worker, which
writes the cell into the results folder itself, atomically, exactly as a local worker
does. So the folder must be on a file system every worker sees (a shared disk, or one
machine), and the resume guarantee is the local one: finished cells are on disk and
skipped on the next run. Truth and reference cells run first (the cells scored against
them read them from the folder). A task whose worker dies (a segfault in an engine) is
retried by Dask and, once Dask gives up (``KilledWorker``), recorded as a ``crash`` of
that cell only; a task Dask retries after its worker wrote the cell is not computed again.
A cell past the spec's ``timeout`` on its worker is recorded as ``timeout`` (its thread
cannot be stopped: the worker stays busy until the engine returns), and while no worker
is connected the run says so instead of waiting silently.
"""

from __future__ import annotations

import sys
import time
from collections import deque
from typing import Any

from experiments.cells import Cell, Entry
from experiments.store import ResultsStore

CONNECT_TIMEOUT = 10.0  # seconds to reach the scheduler before giving up
POLL = 0.5  # seconds between looks at the cluster's progress
NO_WORKER_NOTICE = 10.0  # seconds without any worker before saying so (and between notices)


class ClusterError(RuntimeError):
    """The scheduler cannot be reached or the dask extra is not installed."""


def _task(config: dict[str, Any], group: str, root: str) -> tuple[str, str]:
    """What a Dask worker runs: one cell, written to ``root``; (kind, reason). A cell
    already finished on disk (a task Dask runs again after its worker died having written
    it) is not computed again."""
    from experiments.execute import execute

    cell = Cell.from_config(config)
    if ResultsStore(root).finished(cell.key):
        return "done", ""
    return execute(cell, group, root)


def connect(address: Any, timeout: float | None = None) -> Any:
    """A `distributed.Client` for ``address`` (a scheduler address or a cluster object),
    waiting at most ``timeout`` (default CONNECT_TIMEOUT) seconds for the scheduler;
    ClusterError (one line naming the address) for a malformed or unreachable one."""
    try:
        from distributed import Client
    except ImportError:
        raise ClusterError(
            "--scheduler needs dask's distributed scheduler: pip install 'verlet-bench[dask]'"
        ) from None
    try:
        return Client(address, timeout=CONNECT_TIMEOUT if timeout is None else timeout)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        text = " ".join(str(exc).split())
        raise ClusterError(f"--scheduler: cannot reach {address!r} ({text})") from None


def drain_on_cluster(
    phases: list[deque[Entry]],
    client: Any,
    store: ResultsStore,
    finish: Any,
    timeout: float,
    notice: Any = None,
) -> None:
    """Run each phase's cells on the cluster, one phase after the other.

    finish(entry, kind, reason) records each result ("done" or a failure kind). A cell
    that runs longer than ``timeout`` seconds on its worker (counted from when the
    scheduler first reports it processing) is cancelled and recorded as ``timeout``; the
    rest go on. While no worker is connected, ``notice(line)`` (default: stderr) says so
    once every NO_WORKER_NOTICE seconds.
    """
    from distributed import wait
    from distributed.client import FutureCancelledError

    from experiments.execute import one_line

    say = notice or (lambda line: print(f"verlet-bench: {line}", file=sys.stderr, flush=True))
    for queue in phases:
        pending = {}
        for entry in queue:
            fut = client.submit(
                _task,
                entry.cell.config(),
                entry.group,
                str(store.root),
                key=f"cell-{entry.cell.key}-{entry.group}",
                pure=False,
            )
            pending[fut] = entry
        started: dict[str, float] = {}
        idle_since: float | None = None
        told = 0.0
        try:
            while pending:
                try:
                    done, _ = wait(list(pending), timeout=POLL, return_when="FIRST_COMPLETED")
                except TimeoutError:  # nothing finished within POLL
                    done = set()
                for fut in done:
                    entry = pending.pop(fut)
                    try:
                        kind, reason = fut.result()
                    except FutureCancelledError:
                        kind, reason = "crash", "the task was cancelled by the cluster"
                    except Exception as exc:  # KilledWorker and friends: the worker died
                        kind, reason = "crash", f"the cluster lost the task ({one_line(exc)})"
                    finish(entry, kind, reason)
                now = time.monotonic()
                processing = client.processing()
                if not processing:  # no worker at all
                    idle_since = now if idle_since is None else idle_since
                    if now - idle_since >= NO_WORKER_NOTICE and now - told >= NO_WORKER_NOTICE:
                        say(
                            f"no Dask worker is connected to the scheduler; {len(pending)} "
                            "cells wait (start workers, or Ctrl-C: finished cells are kept)"
                        )
                        told = now
                    continue
                idle_since = None
                running = {str(k) for keys in processing.values() for k in keys}
                for fut, entry in list(pending.items()):
                    if str(fut.key) in running:
                        started.setdefault(str(fut.key), now)
                    t0 = started.get(str(fut.key))
                    if t0 is not None and now - t0 > timeout:
                        fut.cancel()
                        del pending[fut]
                        finish(
                            entry,
                            "timeout",
                            f"the cell ran longer than {timeout:g} s on its worker and was "
                            "cancelled",
                        )
        finally:
            for fut in pending:
                fut.cancel()
