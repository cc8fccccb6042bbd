"""Cells sent to a Dask distributed cluster land in the same store with the same metrics."""

from __future__ import annotations

import threading
from collections import deque

import distributed
import pytest

import experiments.cluster as cluster_mod
from experiments.runner import run_entries
from experiments.store import ResultsStore
from reference import registry
from tests.experiments.fake_engines import FAKE
from tests.experiments.test_runner import fake_cell, small_spec
from tests.verlet_bench.test_cli import comparable, rows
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


@pytest.fixture
def threads_cluster(monkeypatch):
    """A cluster of threads in this process (so the test's engines are registered there)."""
    monkeypatch.setitem(registry.ENGINES, "slow", FAKE["slow"])
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as c:
        yield c


def test_a_hung_cell_is_a_timeout_row_and_the_run_goes_on(tmp_path, threads_cluster):
    entries = [fake_cell("slow"), *small_spec().entries]
    summary = run_entries(
        entries, tmp_path, quiet=True, timeout=1.0, scheduler=threads_cluster.scheduler_address
    )
    assert summary.failed == {"timeout": 1}  # not a TimeoutError for the whole suite
    assert summary.done == len(small_spec().cells)
    (row,) = [r for r in rows(tmp_path / "failures.csv") if r["engine"] == "slow"]
    assert row["kind"] == "timeout" and "longer than 1 s" in row["reason"]


def test_without_workers_the_run_says_so_and_goes_on_when_one_comes(tmp_path, monkeypatch):
    monkeypatch.setattr(cluster_mod, "NO_WORKER_NOTICE", 0.5)
    lines: list[str] = []
    spec = small_spec()
    with (
        distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None) as c,
        distributed.Client(c.scheduler_address) as client,
    ):
        threading.Timer(2.0, lambda: c.scale(1)).start()  # a worker arrives later
        store = ResultsStore(tmp_path)
        store.prepare()
        phases = [
            deque(e for e in spec.entries if e.cell.role != "run"),
            deque(e for e in spec.entries if e.cell.role == "run"),
        ]
        done: list[str] = []
        cluster_mod.drain_on_cluster(
            phases, client, store, lambda e, k, r: done.append(k), 60.0, lines.append
        )
    assert lines and "no Dask worker is connected" in lines[0]
    assert done == ["done"] * len(spec.entries)


def test_a_retried_task_of_a_finished_cell_is_not_computed_again(tmp_path, monkeypatch):
    spec = small_spec()
    run_entries(spec.entries, tmp_path, workers=1, quiet=True)
    entry = spec.entries[-1]

    def must_not_run(*args):
        raise AssertionError("computed again")

    monkeypatch.setattr("experiments.execute.execute", must_not_run)
    assert cluster_mod._task(entry.cell.config(), entry.group, str(tmp_path)) == ("done", "")
