"""`verlet-bench compare A B` (issue 16, point 2): two folders of one tiny spec, one made
with a deliberately worse solver (jakobsen's default sweeps cut from 10 to 2, as the check
tests do); timing verdicts on crafted repeat walls; bad input; both pages, one of them in
headless Chromium."""

from __future__ import annotations

import csv
import fcntl
import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

import reference.verlet_engine
from experiments import comparison as cmp
from experiments.spec import read_spec
from reports.compare_sections import ratio_text
from tests.reports.browser import chromium
from verlet_bench.cli import main
from verlet_bench.commands.run_cmd import run_spec

pytestmark = pytest.mark.usefixtures("private_truth_cache")  # truths of this session only

SPEC = """name = "cords"
description = "a 5-link chain under two verlet methods and pymunk"
timeout = 60

[[grid]]
group = "cords"
scenario = "chain"
params = { links = 5 }
duration = 0.5
repeats = 2
runs = [{ engine = "verlet", method = ["jakobsen", "shake"] }, { engine = "pymunk" }]
"""
JAKOBSEN = "cords: chain(links=5) verlet:jakobsen dt=1/240 0.5s"
SHAKE = "cords: chain(links=5) verlet:shake dt=1/240 0.5s"
PYMUNK = "cords: chain(links=5) pymunk dt=1/240 0.5s"


@pytest.fixture(scope="module")
def folders(tmp_path_factory, private_truth_cache) -> tuple[Path, Path]:
    """(A: today's solver, B: jakobsen with 2 default sweeps instead of 10), the same spec,
    run as `verlet-bench suite` runs it (the forked workers inherit the patch)."""
    root = tmp_path_factory.mktemp("compare")
    (root / "cords.toml").write_text(SPEC)
    spec, text = read_spec(root / "cords.toml")
    run_spec(spec, root / "A", text, "pytest: A", 1, True)
    with pytest.MonkeyPatch.context() as mp:
        mp.setitem(reference.verlet_engine.DEFAULT_ITERATIONS, "jakobsen", 2)
        run_spec(spec, root / "B", text, "pytest: B, 2 sweeps", 1, True)
    return root / "A", root / "B"


def listing(folder: Path) -> dict[str, int]:
    """Every file below ``folder`` with its modification time [ns]."""
    return {str(p.relative_to(folder)): p.stat().st_mtime_ns for p in folder.rglob("*")}


def table_rows(text: str) -> dict[tuple[str, str], list[str]]:
    """The metric tables' lines -> {(cell, metric): [A, B, B/A, rule, verdict]}."""
    out = {}
    for line in text.splitlines():
        cols = re.split(r"\s{2,}", line.strip())
        if len(cols) == 7 and cols[0] != "cell":
            out[(cols[0], cols[1])] = cols[2:]
    return out


def run_json(capsys, *argv: str) -> tuple[int, dict]:
    status = main(["compare", *argv, "--json"])

    def strict(name: str) -> None:
        raise ValueError(f"{name} in strict JSON")

    return status, json.loads(capsys.readouterr().out, parse_constant=strict)


# --- a worse solver against today's ---------------------------------------------------------
def test_worse_solver_lists_the_regressions_and_exits_1(folders, capsys):
    a, b = folders
    assert main(["compare", str(a), str(b)]) == 1
    out = capsys.readouterr().out
    rows = table_rows(out.split("Timings beyond the noise")[0])  # the regressions table
    # fewer Gauss-Seidel sweeps leave more of each step's stretch uncorrected
    strain = rows[(JAKOBSEN, "max_strain")]
    assert strain[4] == "worse" and float(strain[1]) > float(strain[0])
    assert float(strain[2]) == pytest.approx(float(strain[1]) / float(strain[0]), rel=1e-3)
    # only jakobsen runs use the default sweeps: shake iterates to its tolerance
    assert {cell for cell, _ in rows} == {JAKOBSEN}
    assert out.splitlines()[-1].startswith("compare: REGRESSED: ")


def test_regressions_are_printed_first(folders, capsys):
    a, b = folders
    main(["compare", str(a), str(b)])
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("Regressions")
    assert lines[2].startswith(JAKOBSEN)


def test_json_lists_the_same_verdicts_with_b_over_a(folders, capsys):
    a, b = folders
    status, data = run_json(capsys, str(a), str(b))
    assert status == data["status"] == 1 and data["format"] == cmp.FORMAT_VERSION
    worse = {(r["label"], r["metric"]) for r in data["metrics"] if r["verdict"] == "worse"}
    assert (JAKOBSEN, "max_strain") in worse and all(lab == JAKOBSEN for lab, _ in worse)
    for r in data["metrics"]:
        if isinstance(r["a"], float) and isinstance(r["b"], float) and r["a"] != 0:
            assert r["ratio"] == pytest.approx(r["b"] / r["a"], rel=1e-12)
        if r["label"] != JAKOBSEN:  # untouched cells: bit-identical values
            assert r["verdict"] == "same" and r["a"] == r["b"], r
    assert {t["label"] for t in data["timings"]} == {JAKOBSEN, SHAKE, PYMUNK}


def test_a_folder_against_itself_exits_0_with_nothing_worse(folders, capsys):
    a, _ = folders
    before = listing(a)
    status, data = run_json(capsys, str(a), str(a))
    assert status == 0 and not [w for w in data["warnings"] if "differ" in w]
    assert "A and B are the same folder: every value is compared with itself" in data["warnings"]
    assert data["metrics"] and {r["verdict"] for r in data["metrics"]} == {"same"}
    assert {r["ratio"] for r in data["metrics"] if isinstance(r["a"], float) and r["a"]} == {1}
    # the same two repeats on both sides: the ranges coincide, so they overlap
    assert {t["verdict"] for t in data["timings"]} == {cmp.NOISE}
    assert listing(a) == before  # nothing written without --out


RATIOS = {  # B/A -> as shown: a changed value never reads as 1
    "equal": (1.0, "1"),
    "last-bits": (1 + 2.3e-10, "1+2.3e-10"),
    "within-1%": (1 - 0.0038, "1-0.0038"),
    "seven-fold": (7.0699, "7.07"),
    "undefined": (None, "-"),
}


@pytest.mark.parametrize(("ratio", "shown"), RATIOS.values(), ids=RATIOS)
def test_ratio_text(ratio, shown):
    assert ratio_text(ratio) == shown


# --- timings ----------------------------------------------------------------------------------
def timing(*walls: float) -> cmp.Timing:
    """A Timing of a 0.5 s run whose repeats took ``walls`` [s]."""
    return cmp.timing_of(float(np.median(walls)) / 0.5, list(walls))


VERDICTS = {  # (A's walls, B's walls) [s] -> verdict
    "2x-slower-tight": ((1.00, 1.02, 1.01), (2.00, 2.03, 2.01), cmp.SLOWER),
    "2x-faster-tight": ((2.00, 2.03, 2.01), (1.00, 1.02, 1.01), cmp.FASTER),
    "overlapping-ranges": ((1.0, 1.3, 1.1), (1.2, 1.5, 1.4), cmp.NOISE),
    "2x-median-inside-a-wide-spread": ((1.0, 1.1, 4.0), (2.0, 2.2, 2.1), cmp.NOISE),
    "one-repeat-in-b": ((1.0, 1.01), (2.0,), cmp.UNKNOWN),
    "one-repeat-in-a": ((1.0,), (2.0, 2.1), cmp.UNKNOWN),
}


@pytest.mark.parametrize(("a", "b", "verdict"), VERDICTS.values(), ids=VERDICTS)
def test_timing_verdicts_from_the_spread_of_the_repeats(a, b, verdict):
    assert cmp.timing_verdict(timing(*a), timing(*b)) == verdict


def test_timing_is_scaled_to_seconds_per_simulated_second():
    t = timing(1.0, 3.0, 2.0)  # a 0.5 s run: 2 s of wall per simulated second at the median
    assert (t.value, t.fastest, t.slowest, t.repeats) == (4.0, 2.0, 6.0, 3)


def read_metrics(folder: Path) -> tuple[list[str], list[dict[str, str]]]:
    with open(folder / "metrics.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        return list(reader.fieldnames or ()), list(reader)


def write_metrics(folder: Path, fields: list[str], rows: list[dict[str, str]]) -> None:
    with open(folder / "metrics.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)


def rows_of(rows: list[dict[str, str]], run: str) -> list[dict[str, str]]:
    """The rows of one run: ``engine`` or ``engine:method``."""
    engine, _, method = run.partition(":")
    return [r for r in rows if r["engine"] == engine and r["method"] == method]


def set_walls(folder: Path, run: str, walls: list[float]) -> None:
    """Rewrite the repeats of ``run``'s cell (``engine`` or ``engine:method``: its npz
    info["walls"], and wall_per_sim_second and realtime_factor in metrics.csv) as a run
    whose repeats took ``walls`` [s] would store them."""
    fields, rows = read_metrics(folder)
    key = rows_of(rows, run)[0]["cell"]
    path = folder / "cells" / f"{key}.npz"
    with np.load(path) as z:
        arrays = {name: z[name] for name in z.files}
    info = json.loads(str(arrays["info"]))
    arrays["info"] = np.array(json.dumps({**info, "walls": walls}))
    np.savez(path, **arrays)
    simulated = json.loads(str(arrays["config"]))["duration"]
    median = float(np.median(walls))
    for r in rows:
        if r["cell"] == key and r["metric"] == "wall_per_sim_second":
            r["value"] = repr(median / simulated)
        if r["cell"] == key and r["metric"] == "realtime_factor":
            r["value"] = repr(simulated / median)
    write_metrics(folder, fields, rows)


@pytest.fixture
def slower_b(folders, tmp_path) -> tuple[Path, Path]:
    """Copies of A where B's shake cell is 2x slower than A's, both with a tight spread."""
    a, b = tmp_path / "A", tmp_path / "B"
    shutil.copytree(folders[0], a)
    shutil.copytree(folders[0], b)
    set_walls(a, "verlet:shake", [0.010, 0.0102, 0.0101])
    set_walls(b, "verlet:shake", [0.020, 0.0203, 0.0201])
    return a, b


def test_a_2x_slower_cell_is_slower_and_fails_only_when_asked(slower_b, capsys):
    a, b = slower_b
    status, data = run_json(capsys, str(a), str(b))
    (row,) = [t for t in data["timings"] if t["label"] == SHAKE]
    assert status == 0 and row["verdict"] == cmp.SLOWER  # timings never fail unasked
    assert row["ratio"] == pytest.approx(2.0, rel=0.01)  # medians 0.0101 and 0.0201 s
    assert row["a"]["repeats"] == row["b"]["repeats"] == 3
    # +99 % is beyond 10 % and within 150 %
    assert main(["compare", str(a), str(b), "--fail-on", "wall_per_sim_second:10%"]) == 1
    out = capsys.readouterr().out
    assert f"{cmp.SLOWER}, beyond 10%" in out and "compare: REGRESSED" in out
    # the two other cells' walls are copies (B/A = 1): (2.0 x 1 x 1)^(1/3) ~ 1.26
    assert "B/A 1.26 in the geometric mean over 3 cells" in out
    assert main(["compare", str(a), str(b), "--fail-on", "wall_per_sim_second:150%"]) == 0


def test_another_engines_slower_timing_never_fails(slower_b, capsys):
    a, b = slower_b
    set_walls(a, "pymunk", [0.010, 0.0102, 0.0101])
    set_walls(b, "pymunk", [0.030, 0.0303, 0.0301])
    argv = [str(a), str(b), "--fail-on", "wall_per_sim_second:150%"]  # shake: +99 %, pymunk +198 %
    status, data = run_json(capsys, *argv)
    verdicts = {t["label"]: (t["verdict"], t["informational"], t["fails"]) for t in data["timings"]}
    assert status == 0 and verdicts[PYMUNK] == (cmp.SLOWER, True, False)


def test_one_repeat_says_the_spread_is_unknown(slower_b, capsys):
    a, b = slower_b
    set_walls(b, "verlet:shake", [0.0201])
    status, data = run_json(capsys, str(a), str(b))
    (row,) = [t for t in data["timings"] if t["label"] == SHAKE]
    assert status == 0 and row["verdict"] == cmp.UNKNOWN and row["b"]["repeats"] == 1
    assert any("1 timings have one repeat" in w for w in data["warnings"])
    # nothing tells the 2x from noise, so a timing rule asked for decides alone
    assert main(["compare", str(a), str(b), "--fail-on", "wall_per_sim_second:10%"]) == 1
    assert f"{cmp.UNKNOWN}, beyond 10%" in capsys.readouterr().out


# --- cells on one side, failed cells, provenance -------------------------------------------
def drop_cell(folder: Path, method: str, failure: str | None = None) -> None:
    """Remove the verlet ``method`` cell from ``folder`` (file and rows); with ``failure``,
    record it in failures.csv as an ``error`` with that reason instead."""
    fields, rows = read_metrics(folder)
    r = rows_of(rows, f"verlet:{method}")[0]
    key = r["cell"]
    (folder / "cells" / f"{key}.npz").unlink()
    write_metrics(folder, fields, [x for x in rows if x["cell"] != key])
    if failure is not None:
        with open(folder / "failures.csv", "a", newline="") as fh:
            row = [key, r["scenario"], r["params"], "verlet", r["settings"], r["dt"], "error"]
            csv.writer(fh, lineterminator="\n").writerow([*row, failure, "cords", "verlet"])


def test_judge_makes_another_engines_slower_timing_fail(slower_b, capsys):
    # a user's own engine (here pymunk stands for it) guarded between two of its versions
    a, b = slower_b
    set_walls(a, "pymunk", [0.010, 0.0102, 0.0101])
    set_walls(b, "pymunk", [0.030, 0.0303, 0.0301])
    argv = [str(a), str(b), "--fail-on", "wall_per_sim_second:150%", "--judge", "pymunk"]
    status, data = run_json(capsys, *argv)
    verdicts = {t["label"]: (t["verdict"], t["informational"], t["fails"]) for t in data["timings"]}
    assert status == 1 and verdicts[PYMUNK] == (cmp.SLOWER, False, True)
    assert verdicts[SHAKE][1] is True  # verlet is informational unless judged too
    status, _ = run_json(capsys, str(a), str(b), "--judge", "all")
    assert status == 0  # no rule on timings asked: still none fails


def test_folders_that_share_no_cell_fail_with_a_warning(folders, tmp_path, capsys):
    b = tmp_path / "B"
    shutil.copytree(folders[0], b)
    fields, _ = read_metrics(b)
    write_metrics(b, fields, [])  # B's cells all gone (as another spec's keys would be)
    for path in (b / "cells").glob("*.npz"):
        path.unlink()
    status, data = run_json(capsys, str(folders[0]), str(b))
    assert status == 1 and data["summary"].startswith("compare: NOTHING COMPARED")
    assert any(w.startswith("A and B share no cell") for w in data["warnings"])


def test_cells_only_in_one_folder_are_listed_and_do_not_fail(folders, tmp_path, capsys):
    b = tmp_path / "B"
    shutil.copytree(folders[0], b)
    drop_cell(b, "shake")
    status, data = run_json(capsys, str(folders[0]), str(b))
    assert status == 0
    assert [(c["label"], c["kind"]) for c in data["cells"]] == [(SHAKE, cmp.ONLY_A)]
    status, data = run_json(capsys, str(b), str(folders[0]))
    assert [(c["label"], c["kind"]) for c in data["cells"]] == [(SHAKE, cmp.ONLY_B)]


def test_a_cell_that_failed_in_b_is_a_regression(folders, tmp_path, capsys):
    b = tmp_path / "B"
    shutil.copytree(folders[0], b)
    drop_cell(b, "shake", failure="RuntimeError: solver broke")
    assert main(["compare", str(folders[0]), str(b)]) == 1
    out = capsys.readouterr().out
    assert re.search(rf"{re.escape(SHAKE)}\s+\(the cell\)\s+measured\s+failed: error: ", out)
    assert main(["compare", str(b), str(folders[0])]) == 0  # fixed in B
    assert cmp.FIXED_IN_B in capsys.readouterr().out


def test_provenance_side_by_side_warns_when_machines_or_specs_differ(folders, tmp_path, capsys):
    b = tmp_path / "B"
    shutil.copytree(folders[0], b)
    manifest = json.loads((b / "manifest.json").read_text())
    manifest["cpu"] = "Another CPU (64 cores)"
    manifest["spec"]["grid"][0]["duration"] = 1.0
    manifest["versions"]["numpy"] = "0.0.1"
    (b / "manifest.json").write_text(json.dumps(manifest))
    status, data = run_json(capsys, str(folders[0]), str(b))
    assert status == 0
    assert any(w.startswith("the machines differ") for w in data["warnings"])
    assert any(w.startswith("the specs differ") for w in data["warnings"])
    fields = {p["field"]: (p["a"], p["b"]) for p in data["provenance"]}
    assert fields["cpu"][1] == "Another CPU (64 cores)" and fields["versions.numpy"][1] == "0.0.1"
    assert {"git_commit", "git_dirty", "created", "command"} <= set(fields)


# --- bad input ------------------------------------------------------------------------------
def _cut(path: Path, keep: float) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


def _first_cell(folder: Path) -> Path:
    return sorted((folder / "cells").glob("*.npz"))[0]


def _drop_last_rows(folder: Path) -> None:
    lines = (folder / "metrics.csv").read_text().splitlines(keepends=True)
    key = lines[-1].split(",")[0]
    (folder / "metrics.csv").write_text("".join(x for x in lines if not x.startswith(key)))


def _spoil_timings(folder: Path) -> None:
    text = (folder / "metrics.csv").read_text()
    spoilt = text.replace(",wall_per_sim_second,0", ",wall_per_sim_second,x0")
    assert spoilt != text
    (folder / "metrics.csv").write_text(spoilt)


BROKEN = {  # what is done to a copy of A -> what the one line names
    "no-manifest": (lambda f: (f / "manifest.json").unlink(), "is not a results folder"),
    "format-1": (
        lambda f: (f / "manifest.json").write_text('{"format": 1}'),
        "has format 1; this verlet-bench reads format 2",
    ),
    "manifest-not-json": (
        lambda f: (f / "manifest.json").write_text("{"),
        "manifest.json cannot be read",
    ),
    "no-metrics": (lambda f: (f / "metrics.csv").unlink(), "metrics.csv is missing"),
    "metrics-cut-mid-line": (
        lambda f: _cut(f / "metrics.csv", 0.5),
        "metrics.csv is truncated",
    ),
    "metrics-cut-at-a-line": (_drop_last_rows, "metrics.csv lists 3 of its 4 cell files"),
    "cell-file-cut": (lambda f: _cut(_first_cell(f), 0.5), "cannot be read (BadZipFile"),
    "no-failures": (lambda f: (f / "failures.csv").unlink(), "failures.csv is missing"),
    "no-value-column": (
        lambda f: (f / "metrics.csv").write_text("cell,metric\nabc,max_strain\n"),
        "metrics.csv has no column 'scenario'",
    ),
    "timing-not-a-number": (_spoil_timings, "wall_per_sim_second of cell "),
}


@pytest.mark.parametrize(("damage", "message"), BROKEN.values(), ids=BROKEN)
def test_a_broken_folder_is_one_line_exit_2(damage, message, folders, tmp_path, capsys):
    b = tmp_path / "B"
    shutil.copytree(folders[0], b)
    damage(b)
    assert main(["compare", str(folders[0]), str(b), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and str(b) in err
    assert not (tmp_path / "out").exists()  # nothing written


def _foreign_page(tmp: Path) -> list[str]:
    (tmp / "out").mkdir()
    (tmp / "out" / "compare.html").write_text("<p>my notes</p>")
    return ["--out", str(tmp / "out")]


def _a_file(tmp: Path) -> list[str]:
    (tmp / "f").write_text("x")
    return ["--out", str(tmp / "f")]


USAGE = {  # extra argv (given tmp_path) -> what the one line names
    "a-missing": (lambda t: [], "A '/nonexistent/A': does not exist"),
    "unknown-metric": (lambda t: ["--fail-on", "max_strian:5%"], "'max_strian' is unknown"),
    "realtime-factor": (
        lambda t: ["--fail-on", "realtime_factor:5%"],
        "realtime_factor is 1 / wall_per_sim_second",
    ),
    "bad-timing-rule": (lambda t: ["--fail-on", "wall_per_sim_second:fast"], "is not a rule"),
    "rank-on-a-number": (lambda t: ["--fail-on", "max_strain:rank"], "does not fit metric"),
    "out-is-a-file": (_a_file, "exists and is not a folder"),
    "out-holds-a-foreign-page": (_foreign_page, "was not written by verlet-bench compare"),
}


@pytest.mark.parametrize(("extra", "message"), USAGE.values(), ids=USAGE)
def test_usage_errors_are_one_line_exit_2(extra, message, folders, tmp_path, capsys):
    a = "/nonexistent/A" if message.startswith("A '/nonexistent") else str(folders[0])
    assert main(["compare", a, str(folders[1]), *extra(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    if (tmp_path / "out").exists():  # the user's page is left as it was
        assert (tmp_path / "out" / "compare.html").read_text() == "<p>my notes</p>"


def test_a_folder_being_written_is_refused(folders, capsys):
    """A run holds the folder's lock while it writes (experiments.store): its tables may be
    half done, so compare waits for it instead of listing half its cells as missing."""
    fd = os.open(folders[1] / ".lock", os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        assert main(["compare", *map(str, folders)]) == 2
    finally:
        os.close(fd)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "a run is writing it right now" in err


def test_help_gives_an_example_and_the_exit_statuses(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["compare", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert stop.value.code == 0 and "example: verlet-bench compare results/main" in text
    assert "exit status: 0 no regression, 1 a value worse than its rule" in text


# --- the pages ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def pages(folders, tmp_path_factory) -> Path:
    """compare A B --out DIR, as a user runs it (exit 1: B regressed)."""
    out = tmp_path_factory.mktemp("pages") / "cmp"
    before = [listing(f) for f in folders]
    assert main(["compare", *map(str, folders), "--out", str(out)]) == 1
    assert [listing(f) for f in folders] == before  # never into A or B
    return out


def test_both_pages_are_written_atomically_with_the_regressions(pages):
    assert sorted(p.name for p in pages.iterdir()) == ["compare.html", "compare.md"]
    md = (pages / "compare.md").read_text()
    regressions = md.split("## Regressions")[1].split("## ")[0]
    assert re.search(rf"\| \*\*{re.escape(JAKOBSEN)}\*\* \| max_strain \| ", regressions)
    for heading in ("Timings beyond the noise", "Improvements", "Unchanged", "Provenance"):
        assert f"## {heading}" in md
    page = (pages / "compare.html").read_text()
    assert "<script" not in page and 'src="http' not in page and '<link rel="style' not in page


def test_pages_are_rewritten_by_a_second_compare(pages, folders):
    assert main(["compare", str(folders[0]), str(folders[0]), "--out", str(pages)]) == 0
    assert "no regression" in (pages / "compare.md").read_text()
    assert main(["compare", *map(str, folders), "--out", str(pages)]) == 1  # as it was


def test_json_with_out_prints_only_json_on_stdout(folders, tmp_path, capsys):
    status, data = run_json(capsys, *map(str, folders), "--out", str(tmp_path / "cmp"))
    assert status == data["status"] == 1
    assert (tmp_path / "cmp" / "compare.html").exists()


# JS: how many cells of the tables' value, rule and verdict columns lay out on two lines
WRAPPED = """
let wrapped = 0, cells = 0;
for (const td of document.querySelectorAll('td:not(:first-child)')) {
  const r = document.createRange();
  r.selectNodeContents(td);
  cells += 1;
  if (new Set(Array.from(r.getClientRects()).map(x => Math.round(x.top))).size > 1) wrapped += 1;
}
return [cells, wrapped];
"""

REGRESSION_ROWS = """
return Array.from(document.querySelectorAll('#table-regressions tbody tr')).map(
  tr => [tr.className, Array.from(tr.cells).map(td => td.textContent)]);
"""


def test_compare_page_loads_in_chromium_and_shows_the_regression_rows(pages):
    with chromium() as driver:
        driver.get((pages / "compare.html").resolve().as_uri())
        assert driver.execute_script("return document.readyState") == "complete"
        rows = driver.execute_script(REGRESSION_ROWS)
        shown = {(cells[0], cells[1]) for cls, cells in rows if cls == "fails"}
        assert (JAKOBSEN, "max_strain") in shown
        summary = driver.find_element("id", "summary")
        assert summary.text.startswith("compare: REGRESSED") and summary.is_displayed()
        sections = driver.execute_script(
            "return Array.from(document.querySelectorAll('section')).map(s => s.id);"
        )
        assert sections[:2] == ["regressions", "timings"] and "provenance" in sections
        # in a narrow window no value breaks in two ("rel=1e-9,abs=1e-" / "9")
        driver.set_window_size(640, 900)
        cells, wrapped = driver.execute_script(WRAPPED)
        assert cells > 50 and wrapped == 0, (cells, wrapped)
        errors = [x for x in driver.get_log("browser") if x["level"] in ("SEVERE", "ERROR")]
        assert not errors, errors
