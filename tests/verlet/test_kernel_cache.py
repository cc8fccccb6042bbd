"""numba's cache must not hide an edit of a kernel inlined into another cached kernel.

numba stamps a cached function with its own file only; `verlet.kernel_cache` stamps the
project's kernels with every `verlet` module. The probe is the shape of the real case
(`kernels.run_trajectory` inlining `projections.project_*`), small enough to compile in
about a second: a caller and a callee in two modules of a copied `verlet` package.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import verlet
from verlet import kernel_cache

CALLEE = """from numba import njit


@njit(cache=True)
def correction(x):
    return 0.5 * x
"""
CALLER = """from numba import njit

from verlet._probe_callee import correction


@njit(cache=True)
def step(x):
    return x + correction(x)
"""
SCRIPT = "import verlet._probe_caller as p; print(repr(p.step(1.0)))"


def step_of_one(project: Path, cache_dir: Path | None) -> float:
    """``step(1.0)`` computed by the ``verlet`` package copied into ``project``, with
    NUMBA_CACHE_DIR set to ``cache_dir`` when given."""
    env = {"PYTHONPATH": str(project), "PATH": "/usr/bin:/bin"}
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT],
        cwd=project,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return float(out.stdout)


@pytest.mark.parametrize("user_dir", [False, True], ids=["in-tree", "NUMBA_CACHE_DIR"])
def test_editing_a_callee_recompiles_its_cached_caller(tmp_path, user_dir):
    project = tmp_path / "project"
    cache_dir = tmp_path / "numba-cache" if user_dir else None
    package = project / "verlet"
    shutil.copytree(
        Path(verlet.__file__).parent, package, ignore=shutil.ignore_patterns("__pycache__")
    )
    (package / "_probe_callee.py").write_text(CALLEE)
    (package / "_probe_caller.py").write_text(CALLER)
    assert step_of_one(project, cache_dir) == 1.5
    where = cache_dir if cache_dir is not None else package / "__pycache__"
    assert list(where.rglob("_probe_caller.step*.nbi"))  # it was cached there
    assert step_of_one(project, cache_dir) == 1.5  # and the cache is read back
    (package / "_probe_callee.py").write_text(CALLEE.replace("0.5 * x", "0.25 * x"))
    # the caller's own file is unchanged: numba's own stamp would serve the stale 1.5
    assert step_of_one(project, cache_dir) == 1.25


def test_the_locator_stamps_the_whole_kernel_package(tmp_path):
    own = Path(kernel_cache.__file__).parent / "kernels.py"
    names = {p.name for p in kernel_cache.kernel_sources()}
    assert {"kernels.py", "projections.py", "ordering.py"} <= names
    assert kernel_cache.sources_digest(own) == kernel_cache.sources_digest(own)
    other = tmp_path / "x.py"
    other.write_text("x = 1\n")
    assert kernel_cache.sources_digest(other) != kernel_cache.sources_digest(own)


RACER = """import os, sys, time
from pathlib import Path
import verlet._probe_caller as p
from verlet.kernel_cache import compile_lock

Path(f"ready-{os.getpid()}").touch()
while len(list(Path().glob("ready-*"))) < int(sys.argv[1]):  # start together
    time.sleep(0.01)
with compile_lock(p.step):
    p.step(1.0)
    time.sleep(0.3)  # hold it: without the lock the others would compile meanwhile
print(sum(p.step.stats.cache_misses.values()), sum(p.step.stats.cache_hits.values()))
"""


def test_processes_that_start_together_compile_a_kernel_once(tmp_path):
    """The lock makes one process compile and the others load its cache (numba's own
    counters: a cache miss is a compile, a hit a load)."""
    project = tmp_path / "project"
    package = project / "verlet"
    shutil.copytree(
        Path(verlet.__file__).parent, package, ignore=shutil.ignore_patterns("__pycache__")
    )
    (package / "_probe_callee.py").write_text(CALLEE)
    (package / "_probe_caller.py").write_text(CALLER)
    (project / "racer.py").write_text(RACER)
    env = {"PYTHONPATH": str(project), "PATH": "/usr/bin:/bin"}
    racers = [
        subprocess.Popen(
            [sys.executable, "racer.py", "3"],
            cwd=project,
            env=env,
            stdout=subprocess.PIPE,
            text=True,
        )
        for _ in range(3)
    ]
    counts = sorted(tuple(map(int, r.communicate()[0].split())) for r in racers)
    assert [r.returncode for r in racers] == [0, 0, 0]
    # one compile (miss), two loads of its cache (hits)
    assert counts == [(0, 1), (0, 1), (1, 0)], counts
