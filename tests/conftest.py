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


SHARED_RESULTS = {  # session fixture -> the xdist group of every test that uses it
    "standard_report": "standard-suite",
    "fixture_report": "small-reports",
    "custom_report": "small-reports",
}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Groups for pytest-xdist's ``--dist loadgroup`` (pyproject's addopts): the tests of
    one module run on one worker (its module fixtures are built once), and so do all the
    tests that read one session results folder (the standard suite runs once). The shared
    folders' groups go first: the longest group (the standard suite, ~100 s) started last
    would leave the other core idle at the end."""
    first = {group: rank for rank, group in enumerate(dict.fromkeys(SHARED_RESULTS.values()))}
    ranks = {}
    for item in items:
        used = set(getattr(item, "fixturenames", ()))
        callspec = getattr(item, "callspec", None)
        if callspec is not None:  # a fixture named by a parameter (getfixturevalue)
            used |= {v for v in callspec.params.values() if isinstance(v, str)}
        shared = sorted({SHARED_RESULTS[name] for name in used & SHARED_RESULTS.keys()})
        group = shared[-1] if shared else item.nodeid.split("::")[0]
        item.add_marker(pytest.mark.xdist_group(group))
        ranks[item.nodeid] = first.get(group, len(first))
    items.sort(key=lambda item: ranks[item.nodeid])  # stable: module order kept within
