"""A pytest entry point: assert "no accuracy regression" in one line (docs/CHECK.md).

Either call the helper::

    from verlet_bench.pytest_plugin import assert_no_regression

    def test_solver_accuracy():
        assert_no_regression()                      # experiments/specs/regression.toml

or load the plugin in ``conftest.py`` (``pytest_plugins = ["verlet_bench.pytest_plugin"]``)
and use the fixture, which keeps the results in the test's ``tmp_path``::

    def test_solver_accuracy(verlet_regression):
        verlet_regression(fail_on=["max_position_error:5%"])

Both run the spec afresh, compare it with its baseline exactly as ``verlet-bench check``
does, and fail with the rows that are not ok (REGRESSED, missing, a cell without a
baseline) and the summary line.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import pytest


def assert_no_regression(
    spec: str | Path | None = None,
    baselines: str | Path | None = None,
    fail_on: Iterable[str] = (),
    *,
    out: str | Path | None = None,
    workers: int | None = None,
) -> Any:
    """Run ``spec`` (default: the regression spec) and raise AssertionError listing the
    regressions if any value is worse than its baseline's rule allows; returns the
    `experiments.regression.Comparison` when all hold. ``fail_on``: ``METRIC:RULE``
    overrides, as on the command line. A bad spec, baseline or rule raises ValueError."""
    __tracebackhide__ = True
    from verlet_bench.commands.check_cmd import check

    outcome = check(spec, baselines, fail_on, out=out, workers=workers, quiet=True, echo=_silent)
    if outcome.status != 0:
        name = Path(str(spec)).stem if spec is not None else "regression"
        text = "\n".join(outcome.lines)
        raise AssertionError(f"accuracy regression in spec {name}:\n{text}")
    return outcome.comparison


def _silent(line: str) -> None:
    del line


@pytest.fixture
def verlet_regression(tmp_path: Path) -> Callable[..., Any]:
    """``verlet_regression(spec=None, baselines=None, fail_on=())``: `assert_no_regression`
    with the results folder kept in ``tmp_path / "check"``."""

    def run(
        spec: str | Path | None = None,
        baselines: str | Path | None = None,
        fail_on: Iterable[str] = (),
    ) -> Any:
        __tracebackhide__ = True
        return assert_no_regression(spec, baselines, fail_on, out=tmp_path / "check")

    return run
