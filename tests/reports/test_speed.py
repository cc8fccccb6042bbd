"""The report's speed section: a bench.json in the results folder is shown as its tables."""

from __future__ import annotations

import html
import json
import re
from pathlib import Path

import pytest

from experiments.bench_doc import md_table
from experiments.bench_text import tables
from reports import write_report
from reports.speed import load_speed
from tests.experiments import bench_result
from tests.reports.test_load import small_copy


@pytest.fixture(scope="module")
def tiny_bench() -> dict:
    """A synthetic bench result (tests/experiments/bench_result.py): known figures, nothing
    measured."""
    return bench_result.result()


def report_with(fixture_report: Path, tmp_path: Path, bench_json: str | None) -> Path:
    """The fixture's projectile cells (the speed section does not depend on the cells, and
    a two-figure report is cheap) with ``bench_json``, reported."""
    root = small_copy(fixture_report, tmp_path / "results", "projectile")
    if bench_json is not None:
        (root / "bench.json").write_text(bench_json)
    write_report(root)
    return root


@pytest.fixture(scope="module")
def speed_report(fixture_report: Path, tmp_path_factory, tiny_bench) -> Path:
    """The fixture's projectile cells with the synthetic bench.json, reported once."""
    return report_with(fixture_report, tmp_path_factory.mktemp("speed"), json.dumps(tiny_bench))


def bench_tables(page: str) -> list[list[list[str]]]:
    """The speed section's HTML tables (class bench): rows of cell texts, header first."""
    out = []
    for body in re.findall(r'<table class="bench">(.*?)</table>', page, re.S):
        rows = re.findall(r"<tr>(.*?)</tr>", body, re.S)
        out.append(
            [[html.unescape(c) for c in re.findall(r"<t[hd][^>]*>(.*?)</t[hd]>", r)] for r in rows]
        )
    return out


def test_a_bench_json_shows_every_kernel_and_engine_row(speed_report, tiny_bench):
    root = speed_report
    page = (root / "index.html").read_text()
    md = (root / "report.md").read_text()
    section = page[page.index('id="speed"') : page.index('id="failures"')]
    assert "written by `verlet-bench bench --quick`" in section
    assert "<pre>" not in section  # tables, not a text dump
    shown = bench_tables(section)
    expected = tables(tiny_bench)
    assert len(shown) == len(expected)
    for got, table in zip(shown, expected, strict=True):
        # every cell of the bench's own table, in its place: header, then one row per row
        assert got == [list(table.header), *(list(r) for r in table.rows)]
        assert "\n".join(md_table(table)) in md  # the same table as a Markdown table
    kernels = shown[0]
    for k, row in zip(tiny_bench["kernels"]["rows"], kernels[1:], strict=True):
        assert row[0] == k["label"] and row[1] == f"{k['ns_per_constraint_iteration']:.1f}"
    assert "Goals" in section and "### Goals" in md
    # a goal's ratio with its spread and its verdict, escaped in HTML
    goal = "verlet 10x cheaper than every peer at 100 links (ratio &gt;= 10): 11.2 (9.4-15)"
    assert f"{goal} -&gt; inside the noise" in section


def test_the_cost_figure_marks_verlets_floor(speed_report, tiny_bench):
    speed = load_speed(speed_report)
    # the synthetic floor: 25 ns per constraint-iteration (median of 20, 40, 20, 40, 25) at
    # the speed table's 10 iterations and dt = 1/240 s: 25e-9 * 10 * 240 = 6e-5 s/s per link
    assert speed.floor == pytest.approx(6e-5, rel=1e-12)
    assert "25 ns per constraint-iteration × 10 iterations" in speed.floor_text
    # one line per bench row that has a cost (pybullet multibody's is missing here)
    costed = {r["label"] for r in tiny_bench["speed"] if r.get("wall_per_sim_second")}
    assert set(speed.costs) == costed
    for name in ("index.html", "report.md"):
        assert "figures/speed-links.png" in (speed_report / name).read_text()


def test_without_a_bench_json_the_report_says_how_to_add_one(fixture_report):
    for name in ("index.html", "report.md"):  # the fixture folder has no bench.json
        text = (fixture_report / name).read_text()
        assert "No bench.json in this folder" in text and "verlet-bench bench --out" in text


@pytest.mark.parametrize(
    "content",
    ["{not json", json.dumps({"machine": {}}), "[]"],
    ids=["not-json", "no-tables", "a-list"],
)
def test_an_unreadable_bench_json_is_a_note_not_a_crash(tmp_path, content):
    (tmp_path / "bench.json").write_text(content)
    speed = load_speed(tmp_path)
    assert speed.tables == ()
    assert speed.note.startswith("bench.json could not be read (")


def test_the_exponent_of_a_power_law_is_its_power():
    # cost = c n^k on any sizes: the log-log least-squares slope is k exactly (round-off)
    from reports.speed import exponent

    sizes = (10, 100, 1000, 10000)
    assert exponent(tuple((n, 3e-7 * n**2) for n in sizes)) == pytest.approx(2.0, abs=1e-12)
    assert exponent(tuple((n, 5e-5 * n**1.5) for n in sizes[:2])) == pytest.approx(1.5, abs=1e-12)
    assert exponent(((100, 1.0),)) is None  # one size: no slope


def test_the_scaling_figure_draws_each_engine_that_qualified_at_its_sizes(speed_report, tiny_bench):
    from reports.speed import scaling_points

    points, rule = scaling_points(tiny_bench)
    # only qualifying runs: the synthetic peers qualify at 100 links only, verlet at both
    found = {
        (a["links"], e["name"])
        for a in tiny_bench["accuracy"]
        for e in a["engines"]
        if e.get("found")
    }
    assert {(n, name) for name, pts in points.items() for n, _ in pts} == found
    assert "strain" in rule and "error" in rule
    root = speed_report
    png = root / "figures" / "speed-scaling.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for name in ("index.html", "report.md"):
        assert "figures/speed-scaling.png" in (root / name).read_text()
