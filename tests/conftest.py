"""Fixtures shared by every test package."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def private_truth_cache(tmp_path_factory):
    """The test session writes exact-engine truths to its own folder (subprocesses too):
    results do not depend on what an earlier run left in the user's cache."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("VERLET_BENCH_CACHE", str(tmp_path_factory.mktemp("truth")))
        yield
