"""Session fixtures: the fixture results folder and its report, written once."""

from __future__ import annotations

from pathlib import Path

import pytest

from reports import write_report
from tests.reports.results_fixture import write_results


@pytest.fixture(scope="session")
def fixture_report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A results folder with real verlet/exact runs, a failed, an unsupported and an
    exploded cell (tests/reports/results_fixture.py), and its report written into it."""
    root = write_results(tmp_path_factory.mktemp("fixture") / "results")
    write_report(root)
    return root
