"""numba's cache must not hide an edit of a projection inlined into the cached stepper."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import verlet
from verlet import kernel_cache

SCRIPT = """
import verlet
model = verlet.chain([1.0, 1.2, 0.8], 0.5, 1.0)
traj = verlet.simulate(model, 1 / 60, 30, method="jakobsen", iterations=1)
print(repr(float(traj.positions[-1, -1, 0])))
"""
LINE = "diff = (dist - rest[c]) / (dist * ws)"


def tip_x(project: Path) -> float:
    """The chain's last x [m] computed by the ``verlet`` package copied into ``project``."""
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT],
        cwd=project,
        env={"PYTHONPATH": str(project), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        check=True,
    )
    return float(out.stdout)


@pytest.mark.slow
def test_editing_a_projection_recompiles_the_cached_stepper(tmp_path):
    source = Path(verlet.__file__).parent
    package = tmp_path / "verlet"
    shutil.copytree(source, package, ignore=shutil.ignore_patterns("__pycache__"))
    first = tip_x(tmp_path)
    assert list((package / "__pycache__").glob("kernels.run_trajectory*.nbi"))  # cached
    assert tip_x(tmp_path) == first  # the cache is used and gives the same bits
    projections = package / "projections.py"
    text = projections.read_text()
    assert LINE in text
    # a half-strength correction: one sweep then leaves the chain visibly stretched
    projections.write_text(text.replace(LINE, "diff = 0.5 * (dist - rest[c]) / (dist * ws)"))
    edited = tip_x(tmp_path)
    assert abs(edited - first) > 1e-6  # measured 0.037 m; a stale cache: exactly 0


def test_the_locator_stamps_the_whole_kernel_package(tmp_path):
    own = Path(kernel_cache.__file__).parent / "kernels.py"
    names = {p.name for p in kernel_cache.kernel_sources()}
    assert {"kernels.py", "projections.py", "ordering.py"} <= names
    assert kernel_cache.sources_digest(own) == kernel_cache.sources_digest(own)
    other = tmp_path / "x.py"
    other.write_text("x = 1\n")
    assert kernel_cache.sources_digest(other) != kernel_cache.sources_digest(own)
