"""The runner: crash isolation, timeouts, errors, unsupported models, resume, truth first."""

from __future__ import annotations

import csv
import io
import json
import sys

import numpy as np
import pytest

from experiments.runner import run_entries
from experiments.spec import Cell, Entry, parse_spec
from experiments.store import ResultsStore
from reference import registry
from tests.experiments.fake_engines import FAKE

pytestmark = pytest.mark.usefixtures("private_truth_cache")

PENDULUM = (("amplitude", 60.0), ("length", 1.0), ("mass", 1.0))


@pytest.fixture
def fake_engines(monkeypatch):
    """Register the misbehaving engines (forked workers inherit the registry)."""
    for name, target in FAKE.items():
        monkeypatch.setitem(registry.ENGINES, name, target)


def fake_cell(engine: str, scenario: str = "pendulum", params=PENDULUM) -> Entry:
    return Entry("headline", Cell(scenario, params, engine, (), 1 / 240, 0.5))


def small_spec():
    data = {
        "grid": [
            {
                "group": "headline",
                "scenario": "pendulum",
                "duration": 1,
                "runs": [{"engine": "verlet", "method": ["shake", "jakobsen"]}],
            }
        ]
    }
    return parse_spec(data, "small")


def failures(root) -> list[dict[str, str]]:
    with open(root / "failures.csv") as fh:
        return list(csv.DictReader(fh))


def test_a_segfault_costs_only_its_own_cell(tmp_path, fake_engines):
    entries = [fake_cell("segfault"), *small_spec().entries]
    summary = run_entries(entries, tmp_path, workers=2, quiet=True)
    assert summary.failed == {"crash": 1}
    assert summary.done == len(small_spec().cells)  # truth + both verlet runs finished
    (row,) = failures(tmp_path)
    assert row["kind"] == "crash" and "SIGSEGV" in row["reason"] and row["engine"] == "segfault"


def test_a_hanging_cell_times_out_and_the_run_goes_on(tmp_path, fake_engines):
    entries = [fake_cell("hang"), *small_spec().entries]
    summary = run_entries(entries, tmp_path, workers=2, quiet=True, timeout=2.0)
    assert summary.failed == {"timeout": 1}
    assert summary.done == len(small_spec().cells)


def test_an_exception_is_an_error_with_a_one_line_reason(tmp_path, fake_engines):
    run_entries([fake_cell("raise")], tmp_path, workers=1, quiet=True)
    (row,) = failures(tmp_path)
    assert row["kind"] == "error"
    assert row["reason"] == "RuntimeError: solver diverged at step 3"


def test_unsupported_is_recorded_as_na_with_the_reason_and_not_rerun(tmp_path, fake_engines):
    chain = (("angle", 90.0), ("link_length", 0.1), ("links", 10), ("mass", 0.1))
    entry = fake_cell("tiny", "chain", chain)
    run_entries([entry], tmp_path, workers=1, quiet=True)
    (row,) = failures(tmp_path)
    assert row["kind"] == "unsupported"
    assert row["reason"] == "tiny: needs at most 2 particles, the model has 11"
    again = run_entries([entry], tmp_path, workers=1, quiet=True)
    assert again.skipped == 1 and again.done == 0


def test_resume_skips_finished_cells_and_rebuilds_the_same_tables(tmp_path):
    spec = small_spec()
    first = run_entries(spec.entries, tmp_path, workers=2, quiet=True)
    assert first.done == len(spec.cells) and not first.failed
    table = (tmp_path / "metrics.csv").read_text()
    (tmp_path / "metrics.csv").unlink()
    second = run_entries(spec.entries, tmp_path, workers=2, quiet=True)
    assert second.skipped == len(spec.cells) and second.done == 0
    assert (tmp_path / "metrics.csv").read_text() == table  # rebuilt from cells/ alone


def test_runs_are_scored_against_a_truth_that_ran_first(tmp_path):
    spec = small_spec()
    run_entries(spec.entries, tmp_path, workers=2, quiet=True)
    store = ResultsStore(tmp_path)
    for cell in spec.cells.values():
        metrics = store.read_metrics(cell.key)
        if cell.role == "run":
            with np.load(store.cell_path(cell.truth)) as truth:
                assert json.loads(str(truth["config"]))["engine"] == "exact"
            assert np.isfinite(metrics["max_position_error"])
        else:
            assert "max_position_error" not in metrics  # a truth is not scored


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize(
    ("terminal", "quiet", "shows"),
    [(True, False, True), (True, True, False), (False, False, False)],
    ids=["terminal", "quiet", "not-a-terminal"],
)
def test_progress_bar_only_on_a_terminal(tmp_path, monkeypatch, terminal, quiet, shows):
    stream = FakeTerminal() if terminal else io.StringIO()
    monkeypatch.setattr(sys, "stderr", stream)
    spec = small_spec()
    run_entries(spec.entries, tmp_path, workers=1, quiet=quiet, desc="small")
    text = stream.getvalue()
    total = len(spec.cells)
    assert ("small: 100%" in text and f"{total}/{total}" in text) == shows
    assert shows or text == ""


def test_a_converged_reference_cross_checks_the_dae_truth_it_ran_after(tmp_path):
    data = {
        "grid": [
            {
                "group": "headline",
                "scenario": "cloth",
                "duration": 0.5,
                "runs": [{"engine": "verlet", "method": "shake"}],
            }
        ]
    }
    spec = parse_spec(data, "cloth")
    run_entries(spec.entries, tmp_path, workers=2, quiet=True)
    store = ResultsStore(tmp_path)
    cells = {cell.role: cell for cell in spec.cells.values()}
    assert cells["truth"].engine == "dae" and cells["reference"].truth == cells["truth"].key
    run = store.read_metrics(cells["run"].key)
    ref = store.read_metrics(cells["reference"].key)
    # the cloth's reference is Yoshida's fourth-order composition of shake at dt / 4
    # (experiments.truth.CROSS_CHECK_INTEGRATOR): measured 2.4e-8 m against the run's
    # 1.72e-4 m; shake at dt / 4 alone would be 1/16 of it, the bound
    assert ref["truth_distance"] < run["max_position_error"] / 16
    # its self-convergence estimate (the factor of order 2; measured order 3.7 here) is
    # its error to within its order (measured ratio 0.82)
    assert 0.5 < ref["truth_distance"] / ref["reference_error_estimate"] < 2


def test_a_run_whose_truth_failed_is_not_scored_without_it_and_resumes(tmp_path):
    # a crashed truth (here: its cell never written) must not leave its runs scored without
    # a truth for good: they fail as waiting for it, and a resume runs the truth, then them
    spec = small_spec()
    truth = next(e for e in spec.entries if e.cell.role == "truth")
    runs = [e for e in spec.entries if e.cell.role == "run"]
    first = run_entries(runs, tmp_path, workers=1, quiet=True)
    assert first.failed == {"error": len(runs)}
    assert all("truth cell" in r["reason"] for r in failures(tmp_path))
    store = ResultsStore(tmp_path)
    assert not any(store.cell_path(e.cell.key).exists() for e in runs)
    second = run_entries([truth, *runs], tmp_path, workers=1, quiet=True)
    assert second.done == len(runs) + 1 and not second.failed
    for e in runs:
        assert np.isfinite(store.read_metrics(e.cell.key)["max_position_error"])


def test_a_dt_sweeps_truths_are_solved_once_finest_first(tmp_path, private_truth_cache):
    # the truth phase runs the finest sampling first, so the coarser truths of one model and
    # duration are its samples (reference.truth_cache.Family), even listed before it
    data = {
        "grid": [
            {
                "group": "dt-ladder",
                "scenario": "pendulum",
                "params": {"amplitude": 37},
                "duration": 1,
                "dt": ["1/30", "1/60", "1/120"],
                "runs": [{"engine": "verlet", "method": "shake"}],
            }
        ]
    }
    spec = parse_spec(data, "sweep")
    run_entries(spec.entries, tmp_path, workers=1, quiet=True)
    store = ResultsStore(tmp_path)
    cached = {}
    for e in spec.entries:
        if e.cell.role == "truth":
            with np.load(store.cell_path(e.cell.key)) as z:
                settings = json.loads(str(z["settings_used"]))
            cached[round(1 / e.cell.dt)] = settings["cached"]
    assert cached == {120: False, 60: True, 30: True}


@pytest.mark.parametrize(
    ("cached", "quiet", "said"),
    [(False, False, True), (True, False, False), (False, True, False), (None, False, False)],
    ids=["cold", "warm", "cold-quiet", "cannot-tell"],
)
def test_a_cold_kernel_cache_is_said_before_its_compile(monkeypatch, capsys, cached, quiet, said):
    # stranger: a first run from a fresh clone spent 41 s in numba's compile, silently
    import experiments.runner as runner_mod
    import verlet.kernel_cache

    monkeypatch.setattr(verlet.kernel_cache, "is_cached", lambda dispatcher: cached)
    runner_mod._warm(set(), quiet)
    err = capsys.readouterr().err
    assert ("compiling the solver's kernels" in err) is said


def test_the_kernel_cache_knows_a_loaded_kernel():
    import verlet
    from verlet import kernels
    from verlet.kernel_cache import is_cached

    verlet.simulate(verlet.chain([0.5], 1.0, 1.0), 0.01, 2)  # compiled or loaded, cached
    assert is_cached(kernels.run_trajectory) is True
