"""Fixtures shared by every test package."""

from __future__ import annotations

import atexit
import gc
import os
import subprocess
import sys

import pytest

# numba kernels (and Warp's) compiled at the start of an xdist session, in processes side
# by side (the trajectory kernel alone takes ~28 s cold), while the workers start and
# collect: the first kernel call of a worker waits on the compile lock
# (`verlet.kernel_cache.compile_lock`) and then loads the cache (~1.5 s) instead of
# compiling again beside the other worker.
WARM_UPS = (
    "import verlet; verlet.simulate(verlet.chain([0.5], 1.0, 1.0), 0.01, 2)",
    "import numpy as np; from reference import npendulum, dae_kernel; npendulum.warm_up(); "
    "dae_kernel.warm_up(); "
    "from experiments import bench; bench.warm_up(); from verlet.ordering import color_order; "
    "color_order(np.arange(2), np.arange(1, 3), 3)",
    # Warp's kernels of Newton's XPBD and VBD (~26 s and ~20 s cold), under the lock of
    # `reference.newton_common.compile_lock`: the workers' first Newton runs load them. A
    # warm cache (its marker there) skips the ~7 s of one core that loading them here costs
    "from reference.newton_common import warm_up; warm_up(skip_if_warm=True)",
)
_warming: list[subprocess.Popen] = []


def pytest_configure(config: pytest.Config) -> None:
    """Every object frozen out of the collector before this process's teardown (as the
    program does, verlet_bench.cli.main): the exit's collections scan nothing."""
    atexit.register(gc.freeze)


def pytest_sessionstart(session: pytest.Session) -> None:
    """The controller of an xdist session starts the kernels' compile (or cache load)."""
    config = session.config
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return  # a worker, or a session without workers: kernels compile when first used
    # a failed warm-up only costs time: the tests compile what is missing
    _warming.extend(subprocess.Popen([sys.executable, "-c", code]) for code in WARM_UPS)


def pytest_sessionfinish(session: pytest.Session) -> None:
    while _warming:
        _warming.pop().wait()


@pytest.fixture(scope="session")
def private_truth_cache(tmp_path_factory):
    """The test session writes exact and DAE truths to its own folder (subprocesses too):
    results do not depend on what an earlier run left in the user's cache. The xdist
    workers of one session share it (the folder above each worker's base temp), so a truth
    is solved once per session, not once per worker; the cache writes atomically."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        folder = tmp_path_factory.getbasetemp().parent / "truth-cache"
        folder.mkdir(exist_ok=True)
    else:
        folder = tmp_path_factory.mktemp("truth")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("VERLET_BENCH_CACHE", str(folder))
        yield


SHARED_RESULTS = {  # session fixture -> the xdist group of every test that uses it
    "standard_report": "standard-suite",
    "fixture_report": "small-reports",
    "custom_report": "small-reports",
    "pendulum_run": "pendulum-run",
}


WIDE_SCOPES = ("module", "package", "class")  # fixtures built once per worker that holds them


def _uses_wide_fixture(item: pytest.Item) -> bool:
    info = getattr(item, "_fixtureinfo", None)
    defs = getattr(info, "name2fixturedefs", {}) if info is not None else {}
    return any(d and d[-1].scope in WIDE_SCOPES for d in defs.values())


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Groups for pytest-xdist's ``--dist loadgroup`` (pyproject's addopts): all the tests
    that read one session results folder run on one worker (the standard suite runs once),
    the tests of a module with a module or class fixture run on one worker (it is built
    once), and every other test goes alone to whichever worker is free. The shared folders'
    groups go first: the longest group (the standard suite, ~60 s) started last would leave
    the other core idle at the end."""
    first = {group: rank for rank, group in enumerate(dict.fromkeys(SHARED_RESULTS.values()))}
    ranks = {}
    for item in items:
        used = set(getattr(item, "fixturenames", ()))
        callspec = getattr(item, "callspec", None)
        if callspec is not None:  # a fixture named by a parameter (getfixturevalue)
            used |= {v for v in callspec.params.values() if isinstance(v, str)}
        shared = sorted({SHARED_RESULTS[name] for name in used & SHARED_RESULTS.keys()})
        if shared:
            group = shared[-1]
        elif _uses_wide_fixture(item):
            group = item.nodeid.split("::")[0]
        else:
            group = None
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))
        ranks[item.nodeid] = first.get(group, len(first)) if group else len(first)
    items.sort(key=lambda item: ranks[item.nodeid])  # stable: module order kept within
