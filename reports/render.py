"""Drawing the report's figures on every core: each figure is a job run in a forked process.

A figure costs 0.3 to 1.6 s of matplotlib (the standard suite's report has 34, and 2 GIFs),
and they are independent, so they are drawn side by side. The loaded results reach the workers
by fork (no pickling of the arrays); a job returns the path it wrote, or None.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

Job = tuple[str, Callable[..., Path | None], tuple[Any, ...]]  # (name, function, args)

_JOBS: Sequence[Job] = ()  # set before the fork, read by the workers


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
    try:
        context = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(max_workers=count, mp_context=context) as pool:
            results = list(pool.map(_run, range(len(jobs))))
    finally:
        _JOBS = ()
    return {name: result for (name, _, _), result in zip(jobs, results, strict=True)}
