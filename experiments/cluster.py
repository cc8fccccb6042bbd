"""Run cells on an existing Dask distributed cluster (``verlet-bench suite --scheduler``).

Each cell becomes one task that runs `experiments.execute.execute` on a worker, which
writes the cell into the results folder itself, atomically, exactly as a local worker
does. So the folder must be on a file system every worker sees (a shared disk, or one
machine), and the resume guarantee is the local one: finished cells are on disk and
skipped on the next run. Truth and reference cells run first (the cells scored against
them read them from the folder). A task whose worker dies (a segfault in an engine) is
retried by Dask and, once Dask gives up (``KilledWorker``), recorded as a ``crash`` of
that cell only.
"""

from __future__ import annotations

from collections import deque
from typing import Any

from experiments.cells import Cell, Entry
from experiments.store import ResultsStore

CONNECT_TIMEOUT = 10.0  # seconds to reach the scheduler before giving up


class ClusterError(RuntimeError):
    """The scheduler cannot be reached or the dask extra is not installed."""


def _task(config: dict[str, Any], group: str, root: str) -> tuple[str, str]:
    """What a Dask worker runs: one cell, written to ``root``; (kind, reason)."""
    from experiments.execute import execute

    return execute(Cell.from_config(config), group, root)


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
) -> None:
    """Run each phase's cells on the cluster, one phase after the other.

    finish(entry, kind, reason) records each result ("done" or a failure kind).
    """
    from distributed import as_completed
    from distributed.client import FutureCancelledError

    from experiments.execute import one_line

    for queue in phases:
        futures = {}
        for entry in queue:
            fut = client.submit(
                _task,
                entry.cell.config(),
                entry.group,
                str(store.root),
                key=f"cell-{entry.cell.key}-{entry.group}",
                pure=False,
            )
            futures[fut] = entry
        try:
            for fut in as_completed(futures, timeout=timeout * max(1, len(futures))):
                entry = futures[fut]
                try:
                    kind, reason = fut.result()
                except FutureCancelledError:
                    kind, reason = "crash", "the task was cancelled by the cluster"
                except Exception as exc:  # KilledWorker and friends: the worker died
                    kind, reason = "crash", f"the cluster lost the task ({one_line(exc)})"
                finish(entry, kind, reason)
        finally:
            for fut in futures:
                if not fut.done():
                    fut.cancel()
