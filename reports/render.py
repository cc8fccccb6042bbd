"""Drawing the report's figures on every core: each figure is a job run in a forked process.

A figure costs 0.3 to 1.6 s of matplotlib (the standard suite's report has 34, and 2 GIFs),
and they are independent, so they are drawn side by side. The loaded results reach the workers
by fork (no pickling of the arrays); a job returns the path it wrote, or None.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

Job = tuple[str, Callable[..., Path | None], tuple[Any, ...]]  # (name, function, args)

_JOBS: Sequence[Job] = ()  # set before the fork, read by the workers


def _worker_start() -> None:
    """A drawing worker dies with the report's process: a SIGKILL of the parent would
    otherwise leave it blocked on the pool's pipe for ever, holding what it inherited (the
    results folder's lock among it). SIGINT and SIGTERM are the parent's to handle (no
    traceback from each worker)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        ctypes.CDLL(None).prctl(pr_set_pdeathsig, signal.SIGKILL)
    if os.getppid() != _PARENT[0]:  # the parent died before prctl took hold
        os._exit(1)


_PARENT = [os.getpid()]


def _run(index: int) -> Path | None:
    _, function, args = _JOBS[index]
    return function(*args)


def workers_for(jobs: int) -> int:
    """Processes to use: the cores this process may run on, at most one per job."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, min(jobs, cores or 1))


def render(jobs: Sequence[Job], workers: int | None = None) -> dict[str, Path | None]:
    """Run every job, ``workers`` at a time (default: `workers_for`); {name: its result}.

    Jobs start in the order given, so give the longest first for the best packing. One
    worker, or a platform without fork, runs them in this process. An exception in a job
    is raised here.
    """
    global _JOBS
    count = workers_for(len(jobs)) if workers is None else workers
    if count <= 1 or "fork" not in multiprocessing.get_all_start_methods():
        return {name: function(*args) for name, function, args in jobs}
    _JOBS = jobs
    _PARENT[0] = os.getpid()
    try:
        context = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(
            max_workers=count, mp_context=context, initializer=_worker_start
        ) as pool:
            results = list(pool.map(_run, range(len(jobs))))
    finally:
        _JOBS = ()
    return {name: result for (name, _, _), result in zip(jobs, results, strict=True)}
