"""The results folder under careless use: its modes follow the umask, it belongs to one spec
and one writer, a truncated record is unfinished, and the report never deletes or overwrites
a file it did not write (issue: the results folder survives faults)."""

from __future__ import annotations

import fcntl
import json
import os
import stat
from pathlib import Path

import pytest

from experiments.runner import run_entries
from experiments.spec import SpecError, parse_spec
from experiments.store import LOCK_NAME, ResultsStore, StoreError, manifest
from reports import write_report
from reports.load import ReportError, load_results
from tests.experiments.test_runner import small_spec

pytestmark = pytest.mark.usefixtures("private_truth_cache")


def run_small(root: Path, spec=None) -> None:
    spec = spec or small_spec()
    with ResultsStore(root).writing(manifest(spec.data, spec.name, "", "pytest", 0)):
        run_entries(spec.entries, root, workers=1, quiet=True)


@pytest.mark.parametrize(("umask", "mode"), [(0o022, 0o644), (0o077, 0o600)], ids=["022", "077"])
def test_data_files_follow_the_umask(tmp_path: Path, umask: int, mode: int):
    old = os.umask(umask)
    try:
        run_small(tmp_path / "r")
    finally:
        os.umask(old)
    files = [tmp_path / "r" / n for n in ("metrics.csv", "failures.csv", "manifest.json")]
    files += list((tmp_path / "r" / "cells").glob("*.npz"))
    for path in files:
        assert stat.S_IMODE(path.stat().st_mode) == mode, path.name


def test_another_spec_is_refused_and_the_first_runs_rows_stay(tmp_path: Path):
    root = tmp_path / "r"
    run_small(root)
    before = (root / "metrics.csv").read_bytes()
    other = parse_spec(
        {"grid": [{**small_spec().data["grid"][0], "params": {"amplitude": 30}}]}, "small"
    )
    with pytest.raises(StoreError, match="holds the results of another spec"):
        run_small(root, other)
    assert (root / "metrics.csv").read_bytes() == before
    run_small(root)  # the same spec again: a resume, welcome
    # another timeout or description changes no cell: a resume too, the history says so
    looser = parse_spec({**small_spec().data, "timeout": 99, "description": "again"}, "small")
    run_small(root, looser)
    history = json.loads((root / "manifest.json").read_text())["history"]
    assert len(history) == 2 and (root / "metrics.csv").read_bytes() == before


def test_a_second_writer_is_stopped_at_once(tmp_path: Path):
    root = tmp_path / "r"
    run_small(root)
    with open(root / LOCK_NAME) as held:  # another run holds the folder
        fcntl.flock(held, fcntl.LOCK_EX)
        with pytest.raises(StoreError, match="another verlet-bench run is writing"):
            run_small(root)


def test_a_folder_of_other_files_is_refused(tmp_path: Path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(StoreError, match="not empty and holds no results"):
        run_small(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_truncated_records_are_unfinished(tmp_path: Path):
    root = tmp_path / "r"
    run_small(root)
    store = ResultsStore(root)
    keys = sorted(p.name[:16] for p in (root / "cells").glob("*.npz"))
    cell = root / "cells" / f"{keys[0]}.npz"
    cell.write_bytes(cell.read_bytes()[:200])
    (root / "cells" / f"{keys[1]}.fail.json").write_text('{"kind": "unsupp')
    (root / "cells" / ".tmp-abcd.npz").write_bytes(b"PK\x03\x04 half a file")
    assert not store.finished(keys[0])
    assert len(store.entries()) == len(keys) - 1  # the broken cell is not listed
    summary = run_entries(small_spec().entries, root, workers=1, quiet=True)
    assert summary.done == 1 and store.finished(keys[0])  # recomputed, once


def test_the_report_keeps_a_users_files(tmp_path: Path):
    root = tmp_path / "r"
    run_small(root)
    write_report(root)
    (root / "figures" / "mine.png").write_bytes(b"a user's figure")
    with pytest.raises(ReportError, match=r"mine\.png"):
        write_report(root)
    assert (root / "figures" / "mine.png").read_bytes() == b"a user's figure"
    out = tmp_path / "elsewhere"
    out.mkdir()
    (out / "index.html").write_text("my page")
    with pytest.raises(ReportError, match=r"index\.html"):
        write_report(root, out)
    assert (out / "index.html").read_text() == "my page"
    (root / "figures" / "mine.png").unlink()
    write_report(root)  # its own files it rewrites freely


def test_a_figure_the_report_no_longer_draws_is_removed_and_only_that(tmp_path: Path):
    root = tmp_path / "r"
    run_small(root)
    write_report(root)
    listed = (root / ".report-files.json").read_text()
    stale = root / "figures" / "stale.png"
    stale.write_bytes(b"drawn by an earlier report")
    (root / ".report-files.json").write_text(listed.replace("[", '["figures/stale.png",', 1))
    write_report(root)
    assert not stale.exists()


def test_a_metrics_csv_cut_inside_a_row_is_said_and_still_reported(tmp_path: Path):
    root = tmp_path / "r"
    run_small(root)
    text = (root / "metrics.csv").read_text()
    (root / "metrics.csv").write_text(text[: len(text) // 2])  # a copy cut mid-row
    problems = load_results(root).problems
    assert any("metrics.csv line" in p and "truncated?" in p for p in problems), problems
    assert "truncated" in write_report(root).read_text()  # the page says so, no crash


def test_a_truncated_metrics_csv_is_said_loudly(tmp_path: Path):
    root = tmp_path / "r"
    run_small(root)
    lines = (root / "metrics.csv").read_text().splitlines()
    (root / "metrics.csv").write_text("\n".join(lines[:3]) + "\n")
    problems = " ".join(load_results(root).problems)
    assert "metrics.csv lists" in problems and "truncated" in problems
    text = write_report(root).read_text()
    assert "truncated" in text and "truncated" in (root / "report.md").read_text()


@pytest.mark.parametrize("name", [".", "..", "a/b", ""], ids=["dot", "dotdot", "slash", "empty"])
def test_spec_names_that_are_paths_are_refused(name: str):
    with pytest.raises(SpecError, match="name"):
        parse_spec({**small_spec().data, "name": name}, "x")
