"""The README's `run` example, run once per session by the real console script with
``--json``: its folder serves the CLI's acceptance tests and the machine-output tests."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

EXE = [shutil.which("verlet-bench") or "verlet-bench"]  # the installed console script
PENDULUM_RUN = "run pendulum --set amplitude=60 --dt 1/240 --duration 10 --no-report --quiet"


@pytest.fixture(scope="session")
def pendulum_run(tmp_path_factory, private_truth_cache) -> Path:
    """The results folder of PENDULUM_RUN; the command's stdout (its --json document) is
    kept beside it as ``run.json``."""
    out = tmp_path_factory.mktemp("p60") / "D"
    argv = [*EXE, *PENDULUM_RUN.split(), "--out", str(out), "--json"]
    done = subprocess.run(argv, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    (out.parent / "run.json").write_text(done.stdout)
    return out
