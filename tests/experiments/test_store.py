"""The results folder: cell files, metrics.csv and failures.csv as docs/RESULTS.md says."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from experiments.execute import execute
from experiments.runner import run_entries
from experiments.spec import Entry, parse_spec
from experiments.store import FAILURE_COLUMNS, FORMAT, METRIC_COLUMNS, ResultsStore, manifest

pytestmark = pytest.mark.usefixtures("private_truth_cache")

SPEC = {
    "grid": [
        {
            "group": "headline",
            "scenario": "pendulum",
            "duration": 2,
            "runs": [{"engine": "verlet", "method": "shake"}, {"engine": "pymunk"}],
        },
        {
            "group": "headline",
            "scenario": "cloth-3d",
            "params": {"width": 3, "height": 2},
            "runs": [{"engine": "pymunk"}],
        },
    ]
}


@pytest.fixture(scope="module")
def folder(tmp_path_factory, private_truth_cache):
    root = tmp_path_factory.mktemp("results")
    spec = parse_spec(SPEC, "store")
    run_entries(spec.entries, root, workers=2, quiet=True)
    return root, spec


def read(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_cell_files_hold_the_trajectory_and_its_config(folder):
    root, spec = folder
    store = ResultsStore(root)
    run = next(c for c in spec.cells.values() if c.engine == "verlet")
    with np.load(store.cell_path(run.key)) as z:  # as a user opens it: numpy alone
        data = {k: z[k] for k in z.files}
    for name in ("config", "settings_used", "meta", "metrics"):
        data[name] = json.loads(str(data[name]))
    assert int(data["format"]) == FORMAT
    assert data["positions"].shape == (481, 2, 2) and data["velocities"].shape == (481, 2, 2)
    assert data["times"][-1] == pytest.approx(2.0, rel=1e-12)
    assert data["config"]["settings"]["method"] == "shake" and data["config"]["group"] == "headline"
    assert data["settings_used"]["engine"] == "verlet"
    assert np.isnan(data["blew_up_at"])
    # the model the run used, as arrays: a pendulum pinned at the origin, rest 1 m
    assert np.isinf(data["model_masses"][0]) and data["model_rest"].tolist() == [1.0]
    assert data["meta"]["label"] == "verlet shake" and data["meta"]["scenario"]["periodic"]
    # the series the figures draw: the error series' largest value is the stored metric
    assert np.nanmax(data["series_error"]) <= data["metrics"]["max_position_error"]
    assert data["series_tip"].shape == (len(data["series_times"]), 2)
    # the player's frames: 30 per simulated second, in the drawn plane
    assert data["frames_positions"].shape == (61, 2, 2)
    assert not list((root / "cells").glob(".tmp-*"))  # renamed into place, nothing left over


def test_metrics_csv_has_the_documented_columns_and_one_row_per_metric(folder):
    root, spec = folder
    rows = read(root / "metrics.csv")
    assert tuple(rows[0]) == METRIC_COLUMNS
    run = next(c for c in spec.cells.values() if c.engine == "verlet")
    mine = {r["metric"]: r for r in rows if r["cell"] == run.key}
    metrics = ResultsStore(root).read_metrics(run.key)
    assert set(mine) == set(metrics)
    assert mine["max_position_error"]["unit"] == "m"
    assert mine["max_position_error"]["truth"] == "exact"
    assert float(mine["max_position_error"]["value"]) == metrics["max_position_error"]
    assert mine["stability"]["method"] == "shake" and mine["stability"]["substeps"] == "1"


def test_unsupported_cells_are_na_rows_with_the_reason(folder):
    root, _ = folder
    rows = read(root / "failures.csv")
    assert tuple(rows[0]) == FAILURE_COLUMNS
    (row,) = [r for r in rows if r["scenario"] == "cloth-3d"]
    assert row["kind"] == "unsupported" and row["engine"] == "pymunk"
    assert "planar" in row["reason"]  # pymunk is a 2-D engine; the sheet is 3-D
    assert row["label"] == "pymunk"  # the name it was asked for


def test_config_json_names_every_setting(folder):
    root, spec = folder
    run = next(c for c in spec.cells.values() if c.engine == "pymunk")
    with np.load(root / "cells" / f"{run.key}.npz") as data:
        config = json.loads(str(data["config"]))
    assert {"iterations", "substeps", "error_bias"} <= set(config["settings"])


def test_a_cell_written_by_hand_is_atomic_and_readable(tmp_path):
    spec = parse_spec(SPEC, "store")
    entry = next(e for e in spec.entries if e.cell.role == "truth")
    assert execute(entry.cell, entry.group, tmp_path) == ("done", "")
    store = ResultsStore(tmp_path)
    assert store.finished(entry.cell.key)
    assert store.read_metrics(entry.cell.key)["stability"] == "stable"


def test_tables_list_a_shared_cell_once_per_group(tmp_path):
    spec = parse_spec(SPEC, "store")
    entries = [Entry("other", e.cell) for e in spec.entries] + list(spec.entries)
    run_entries(entries, tmp_path, workers=2, quiet=True)
    rows = read(tmp_path / "metrics.csv")
    groups = {(r["cell"], r["metric"]): set() for r in rows}
    for r in rows:
        groups[(r["cell"], r["metric"])].add(r["group"])
    assert all(g == {"headline", "other"} for g in groups.values())


def test_tables_rebuild_from_cells_alone(folder, tmp_path):
    root, _ = folder
    store = ResultsStore(root)
    copy = ResultsStore(tmp_path)
    copy.prepare()
    for path in (root / "cells").iterdir():
        (tmp_path / "cells" / path.name).write_bytes(path.read_bytes())
    copy.write_tables(copy.entries())  # no spec: the groups come from the cell configs
    for name in ("metrics.csv", "failures.csv"):
        assert (tmp_path / name).read_text() == (root / name).read_text()
    assert {e.cell.key for e in copy.entries()} == {e.cell.key for e in store.entries()}


def test_the_manifest_says_whether_the_checkout_had_uncommitted_changes():
    import subprocess

    from experiments.store import git_dirty

    status = subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=no"],
        cwd=Path(__file__).resolve().parent,
        capture_output=True,
        text=True,
    )
    expected = None if status.returncode else bool(status.stdout.strip())
    assert git_dirty() is expected
    assert manifest({}, "x", "", "cmd", 0)["git_dirty"] is expected
