"""Shared fixtures of the experiments tests: a private truth cache, small specs."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def private_truth_cache(tmp_path_factory, monkeypatch):
    """Each test session writes exact-engine truths to its own folder (also for subprocesses)."""
    monkeypatch.setenv("VERLET_BENCH_CACHE", str(tmp_path_factory.getbasetemp() / "truth"))
