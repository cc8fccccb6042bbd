"""Cells sent to a Dask distributed cluster land in the same store with the same metrics."""

from __future__ import annotations

import distributed
import pytest

from experiments.runner import run_entries
from tests.experiments.test_runner import small_spec
from tests.verlet_bench.test_cli import comparable
from verlet_bench.cli import main

pytestmark = pytest.mark.usefixtures("private_truth_cache")


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as c:
        yield c


def test_a_spec_runs_through_a_local_cluster_like_it_runs_locally(tmp_path, cluster):
    # the metrics of a deterministic solver do not depend on where the cell ran: the cluster
    # run's metrics.csv equals the local one row for row (timing values aside)
    spec = small_spec()
    remote, local = tmp_path / "remote", tmp_path / "local"
    summary = run_entries(spec.entries, remote, quiet=True, scheduler=cluster.scheduler_address)
    assert summary.done == len(spec.cells) and not summary.failed
    run_entries(spec.entries, local, workers=2, quiet=True)
    assert comparable(remote / "metrics.csv") == comparable(local / "metrics.csv")
    # resume: a second cluster run finds every cell finished and runs none
    again = run_entries(spec.entries, remote, quiet=True, scheduler=cluster.scheduler_address)
    assert again.skipped == len(spec.cells) and again.done == 0


def test_an_unreachable_scheduler_is_a_one_line_usage_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("experiments.cluster.CONNECT_TIMEOUT", 1.0)  # nothing listens there
    spec = tmp_path / "tiny.toml"
    spec.write_text(
        'name = "tiny"\n[[grid]]\ngroup = "headline"\nscenario = "pendulum"\nduration = 0.1\n'
        'runs = [{engine = "verlet"}]\n'
    )
    code = main(
        [
            "suite",
            str(spec),
            "--out",
            str(tmp_path / "out"),
            "--quiet",
            "--no-report",
            "--scheduler",
            "tcp://127.0.0.1:9",
        ]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith("verlet-bench: error: --scheduler: cannot reach") and "\n" not in err
