"""Machine-readable output: `--json` of list, run and suite (docs/JSON.md; check's is in
test_check.py, beside its fixtures), the
Python API for a results folder (`verlet_bench.open_results`), and the provenance the
manifest records and the pages show."""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from experiments.metrics import METRICS
from reference import engine_names, get_engine
from verlet_bench import open_results
from verlet_bench.cli import main
from verlet_bench.results import ResultsFolderError

pytestmark = pytest.mark.usefixtures("private_truth_cache")
EXE = [shutil.which("verlet-bench") or "verlet-bench"]
RUN = "run projectile --engines verlet --duration 0.5 --quiet"


def strict_json(text: str):
    """Parse as JSON proper: NaN and Infinity are not JSON."""

    def refuse(name: str):
        raise ValueError(f"{name} is not JSON")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture
def projectile(pendulum_run):
    """The README's run example (tests/verlet_bench/conftest.py): (folder, its --json
    stdout)."""
    return pendulum_run, (pendulum_run.parent / "run.json").read_text()


def labels_stored(root: Path) -> set[str]:
    """The run labels the cell files' meta give (what the report names the runs)."""
    out = set()
    for path in (root / "cells").glob("*.npz"):
        with np.load(path) as data:
            config, meta = json.loads(str(data["config"])), json.loads(str(data["meta"]))
        if config["role"] == "run":
            out.add(meta["label"])
    return out


def cell_metrics(root: Path) -> dict[str, dict]:
    """Each cell file's stored metrics (the record metrics.csv is built from)."""
    out = {}
    for path in (root / "cells").glob("*.npz"):
        with np.load(path) as data:
            out[path.stem] = json.loads(str(data["metrics"]))
    return out


# --- run --json ----------------------------------------------------------------------------
def test_run_json_is_the_whole_stdout_and_names_the_folder_and_its_counts(projectile):
    out, stdout = projectile
    doc = strict_json(stdout)  # nothing but the document on stdout
    assert (doc["command"], doc["exit_status"], doc["format"]) == ("run", 0, 1)
    assert doc["out"] == str(out)
    cells = doc["cells"]
    # the default engines that cannot run the pendulum (pybullet's cloth) are cells too:
    # unsupported, with a .fail.json record and no trajectory
    refused = len(list((out / "cells").glob("*.fail.json")))
    assert cells["total"] == len(list((out / "cells").glob("*.npz"))) + refused > 0
    assert cells["failed"] == ({"unsupported": refused} if refused else {})
    assert cells["done"] + cells["skipped"] + refused == cells["total"]
    for name in ("manifest", "metrics", "failures"):
        assert Path(doc["files"][name]).is_file()
    assert doc["files"]["report_html"] is None  # --no-report: no page is claimed


def test_run_json_records_are_the_stored_metrics_of_the_runs(projectile):
    out, stdout = projectile
    doc = strict_json(stdout)
    stored = cell_metrics(out)
    seen = 0
    for rec in doc["records"]:
        assert rec["role"] == "run"
        value = stored[rec["cell"]][rec["metric"]]
        if isinstance(value, str):
            assert (rec["value"], rec["category"]) == (None, value)
        elif math.isnan(value):
            assert rec["value"] is None  # JSON has no NaN: null is "undefined"
        else:
            assert rec["value"] == value
            seen += 1
    runs = sum(len(m) for k, m in stored.items() if k in {r["cell"] for r in doc["records"]})
    assert len(doc["records"]) == runs and seen > 10


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["run", "nosuch", "--json"], "'nosuch' is unknown"),
        (["list", "--json", "--bogus"], "unrecognized arguments: --bogus"),  # argparse's own
        (["bench", "--repeats", "2", "--json", "-"], "--repeats: '2'"),
        (["bench", "--markdown", "x.json", "--json", "-"], "--json: --markdown runs nothing"),
    ],
    ids=["run", "argparse", "bench", "bench-markdown"],
)
def test_a_usage_error_under_json_is_a_document_and_one_line(argv, named, capsys):
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse's errors leave through SystemExit(2)
        status = exc.code
    captured = capsys.readouterr()
    doc = strict_json(captured.out)
    assert status == doc["exit_status"] == 2 and named in doc["error"]
    assert doc["command"] == argv[0]
    assert captured.err.count("\n") == 1 and named in captured.err


# --- list --json ---------------------------------------------------------------------------
def test_list_json_gives_every_engine_setting_and_metric_unit(capsys):
    assert main(["list", "--json"]) == 0
    doc = strict_json(capsys.readouterr().out)
    engines = {e["name"]: e for e in doc["engines"]}
    assert list(engines) == engine_names()
    for name, entry in engines.items():
        spec = get_engine(name).settings_spec
        assert {s["name"]: s["default"] for s in entry["settings"]} == {
            k: s.default for k, s in spec.items()
        }
    assert {m["name"]: m["unit"] for m in doc["metrics"]} == {k: u for k, (u, _) in METRICS.items()}
    assert all(m["unit"] for m in doc["metrics"])  # every metric has a unit
    pendulum = next(s for s in doc["scenarios"] if s["name"] == "pendulum")
    assert {p["name"] for p in pendulum["params"]} >= {"amplitude", "length", "mass"}


# --- the Python API ------------------------------------------------------------------------
def test_open_results_types_every_record_and_gives_every_metric_a_unit(projectile):
    out, _ = projectile
    folder = open_results(out)
    assert folder.problems == ()
    stored = cell_metrics(out)
    for r in folder.metrics:
        assert r.unit == METRICS[r.metric][0] != ""
        if r.dt is None:  # a row across cells (observed_order): not in any cell file
            continue
        value = stored[r.cell][r.metric]
        if isinstance(value, str):
            assert (r.value, r.category, r.unit) == (None, value, "category")
        else:
            assert r.category is None and (r.value == value or math.isnan(value))
    labels = {r.label for r in folder.records(metric="stability", role="run")}
    assert labels == labels_stored(out) >= {"verlet shake", "mujoco rk4", "pymunk"}
    assert {r.variant for r in folder.records(engine="verlet")} == {"shake", "jakobsen", "xpbd"}
    with pytest.raises(TypeError, match="no field 'colour'"):
        folder.records(colour="red")


def test_the_dataframe_has_numeric_values_and_categories_apart(projectile):
    out, _ = projectile
    frame = open_results(out).dataframe()
    assert str(frame["value"].dtype) == "float64"  # no word in the numbers' column
    stab = frame[frame.metric == "stability"]
    assert set(stab.category) <= {"stable", "stretched", "exploded"} and stab.value.isna().all()
    best = frame[(frame.metric == "max_position_error") & (frame.role == "run")]
    assert best.groupby("label").value.min().index.tolist() == sorted(set(best.label))


def test_a_folder_written_before_the_category_column_reads_the_same(projectile, tmp_path):
    out, _ = projectile
    old = tmp_path / "old"
    shutil.copytree(out, old)
    with open(out / "metrics.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    columns = [c for c in rows[0] if c not in ("variant", "category")]
    with open(old / "metrics.csv", "w", newline="") as fh:  # the format before this change
        writer = csv.DictWriter(fh, fieldnames=columns, lineterminator="\n")
        writer.writeheader()
        for row in rows:
            row["value"] = row["category"] or row["value"]
            writer.writerow({c: row[c] for c in columns})
    now, before = open_results(out).metrics, open_results(old).metrics
    assert [r.__repr__() for r in before] == [r.__repr__() for r in now]


def test_a_truncated_metrics_csv_is_one_line_naming_the_line(projectile, tmp_path):
    out, _ = projectile
    cut = tmp_path / "cut"
    shutil.copytree(out, cut)
    text = (cut / "metrics.csv").read_text()
    (cut / "metrics.csv").write_text(text[: len(text) // 2])  # cut inside a row
    with pytest.raises(ResultsFolderError, match=r"metrics.csv line \d+: .* truncated"):
        open_results(cut)
    with pytest.raises(ResultsFolderError, match=r"no metrics\.csv"):
        open_results(tmp_path)


# --- provenance ----------------------------------------------------------------------------
def test_the_manifest_keeps_the_options_and_earlier_runs_and_the_page_shows_them(tmp_path):
    out = tmp_path / "R"
    base = [*RUN.split(), "--out", str(out)]
    for workers in ("1", "2"):  # the second run resumes the first's folder: one cell lost
        assert main([*base, "--workers", workers]) == 0
        sorted((out / "cells").glob("*.npz"))[0].unlink()
    m = json.loads((out / "manifest.json").read_text())
    assert m["options"] == {"workers": 2, "scheduler": None}
    assert [h["options"]["workers"] for h in m["history"]] == [1]
    assert "--workers 2" in m["command"] and "--workers 1" in m["history"][0]["command"]
    page = (out / "index.html").read_text()
    assert "2 worker processes" in page and "earlier runs into this folder" in page
    # a run that finds every cell done computes nothing: it leaves the record alone
    for _ in range(2):  # the first computes the cell lost last, the second nothing
        assert main([*base, "--workers", "1"]) == 0
    assert json.loads((out / "manifest.json").read_text())["history"][-1]["options"] == {
        "workers": 2,
        "scheduler": None,
    }
    assert re.search(r"\b1 worker process(?!es)", page)  # the first run, as its history says
