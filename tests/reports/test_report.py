"""Acceptance 1, 3 and 4 of the report on the fixture results folder: index.html's images
are valid PNGs, every headline table has a row per engine, report.md holds the same
tables, and failed / unsupported / exploded cells are shown with their reason or time."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from reports.load import load_results
from reports.tables import headline_tables
from tests.reports.pages import PNG_SIGNATURE, markdown_tables, parse_page


def engines_per_scenario(root: Path) -> dict[str, set[str]]:
    """Engine labels each headline scenario has a cell for (run or failure), truth aside."""
    results = load_results(root)
    return {t.slug: {r.label for r in t.rows} for t in headline_tables(results)}


def test_every_image_is_a_png_that_exists(fixture_report: Path):
    page = parse_page(fixture_report / "index.html")
    # a scenario figure per table (13 in the fixture) and the groups' views and claim figures
    assert len(page.images) >= 20, page.images
    for src in page.images:
        path = fixture_report / src
        assert path.is_file(), src
        assert path.read_bytes()[:8] == PNG_SIGNATURE, src
        with Image.open(path) as img:
            img.verify()
        with Image.open(path) as img:
            assert img.width >= 300 and img.height >= 200, (src, img.size)


def test_every_headline_table_has_a_row_per_engine(fixture_report: Path):
    page = parse_page(fixture_report / "index.html")
    tables = {t.scenario: t for t in page.tables}
    expected = engines_per_scenario(fixture_report)
    assert set(tables) == set(expected)
    for slug, labels in expected.items():
        assert {row[0] for row in tables[slug].rows} == labels, slug
    # every engine of the spec's pendulum headline grid is a row
    assert {"verlet shake", "verlet jakobsen", "verlet xpbd", "pymunk", "mujoco euler"} == (
        expected["headline-pendulum"]
    )


def test_best_value_is_the_smallest_error(fixture_report: Path):
    page = parse_page(fixture_report / "index.html")
    table = next(t for t in page.tables if t.scenario == "headline-pendulum")
    col = next(k for k, h in enumerate(table.header) if h.startswith("max position error"))
    values = {r[0]: float(r[col]) for r in table.rows if r[col] not in ("n/a", "-")}
    best = [r[0] for r, b in zip(table.rows, table.best, strict=True) if b[col]]
    assert best == [min(values, key=values.get)]
    # second-order shake beats the first-order projections at dt = 1/240 by far more than
    # 10x (DESIGN.md: 4.7e-4 vs 5.6e-1 m over 10 s; this fixture runs 2 s)
    assert values["verlet shake"] * 10 < min(values["verlet jakobsen"], values["verlet xpbd"])


def test_markdown_holds_the_same_tables(fixture_report: Path):
    page = parse_page(fixture_report / "index.html")
    md = markdown_tables((fixture_report / "report.md").read_text())
    headline = [t for t in md if t[0][:2] == ["engine", "status"]]
    assert len(headline) == len(page.tables)
    for html_table, md_table in zip(page.tables, headline, strict=True):
        rows = [[c.replace("**", "") for c in r] for r in md_table[1:]]
        assert rows == html_table.rows, html_table.scenario
        md_header = [h.replace(" ", "") for h in md_table[0]]
        assert md_header == [h.replace(" ", "") for h in html_table.header]
        bold = [[c.startswith("**") for c in r] for r in md_table[1:]]
        assert bold == html_table.best, html_table.scenario


def test_markdown_marks_the_best_values_in_bold(fixture_report: Path):
    text = (fixture_report / "report.md").read_text()
    pend = next(t for t in markdown_tables(text) if any("verlet shake" in r[0] for r in t[1:]))
    shake = next(r for r in pend if r[0] == "verlet shake")
    assert any(c.startswith("**") for c in shake[2:])


def blow_up_time(root: Path, scenario: str, integrator: str) -> float:
    """blew_up_at of the headline cell, read from its cells/*.npz with numpy alone."""
    for path in (root / "cells").glob("*.npz"):
        with np.load(path) as z:
            cfg = json.loads(str(z["config"]))
            if cfg["scenario"] == scenario and cfg["settings"].get("integrator") == integrator:
                return float(z["blew_up_at"])
    raise LookupError(scenario)


def test_an_exploded_cell_is_shown_with_its_time(fixture_report: Path):
    t = blow_up_time(fixture_report, "cloth", "euler")
    assert 0 < t < 2.0  # explicit Euler + one sweep blows the cloth up within the 2 s run
    expected = f"exploded at t = {t:.3g} s"
    page = parse_page(fixture_report / "index.html")
    table = next(t for t in page.tables if t.scenario == "headline-cloth")
    row = next(r for r in table.rows if r[0] == "verlet euler+jakobsen")
    assert row[1].startswith(expected)
    assert expected in (fixture_report / "report.md").read_text()


def test_unsupported_cell_shows_na_with_its_reason(fixture_report: Path):
    text = (fixture_report / "index.html").read_text()
    results = load_results(fixture_report)
    unsupported = [c for c in results.cells if c.status == "unsupported"]
    assert unsupported
    for c in unsupported:
        assert c.failure is not None and c.failure.reason
        assert c.failure.reason.replace('"', "&quot;") in text


def test_footer_names_versions_commit_and_command(fixture_report: Path):
    text = (fixture_report / "index.html").read_text()
    footer = text[text.index("<footer>") :]
    for needle in ("numpy", "CPU", "git commit", "report-fixture", "verlet-bench report"):
        assert needle in footer, needle


def synthetic(strains: dict[str, float], tmp: Path):
    from reports.load import CellRecord, Results

    cells = tuple(
        CellRecord(
            key=f"k{n}",
            scenario="pendulum",
            params={"amplitude": 60.0, "length": 1.0, "mass": 1.0},
            engine=label.split(" ")[0],
            settings={"method": label.split(" ")[1]} if " " in label else {},
            dt=1 / 240,
            group="headline",
            groups=frozenset({"headline"}),
            metrics={"max_strain": value, "stability": "stable"},
            meta={"label": label},
        )
        for n, (label, value) in enumerate(strains.items())
    )
    return Results(root=tmp, manifest={}, cells=cells, problems=())


def test_an_engine_error_is_shown_with_its_reason(tmp_path: Path):
    from reports.load import CellRecord, Failure, Results

    failed = CellRecord(
        key="k0",
        scenario="pendulum",
        params={},
        engine="pymunk",
        settings={},
        dt=1 / 240,
        group="g",
        groups=frozenset({"g"}),
        failure=Failure("error", "RuntimeError: boom"),
    )
    (table,) = headline_tables(Results(tmp_path, {}, (failed,), ()))
    assert table.rows[0].status == "failed (error): RuntimeError: boom"


def test_round_off_values_tie_for_best(tmp_path: Path):
    # 1e-16 and 2e-16 are both round-off of a rigid constraint: neither is "better"
    strains = {"verlet shake": 2e-16, "pybullet": 1e-16, "pymunk": 3e-3}
    (table,) = headline_tables(synthetic(strains, tmp_path))
    best = {row.label: row.best[0] for row in table.rows}
    assert best == {"verlet shake": True, "pybullet": True, "pymunk": False}


@pytest.mark.parametrize("name", ["headline-chain", "headline-cloth"], ids=["chain", "cloth"])
def test_animation_gif_shows_motion(fixture_report: Path, name: str):
    path = fixture_report / "figures" / f"{name}.gif"
    assert f'href="figures/{name}.gif"' in (fixture_report / "index.html").read_text()
    with Image.open(path) as gif:
        assert gif.format == "GIF" and gif.n_frames >= 20
        gif.seek(0)
        first = np.asarray(gif.convert("RGB"), dtype=int)
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"), dtype=int)
    # the bodies swing under gravity: below the title (its time stamp changes anyway) a
    # visible share of the pixels changes; measured 2.3 % (chain) and 18 % (cloth)
    top = first.shape[0] // 8
    assert np.mean(np.any(first[top:] != last[top:], axis=-1)) > 0.005


def test_a_dt_sweep_names_each_cross_check_and_an_all_na_table_the_runs_dt(tmp_path: Path):
    # stranger: a sweep's caption gave one of its four cross-checks (not the finest), and a
    # table whose every run was n/a gave the reference's dt (1/3840 s) for the runs' 1/240
    from experiments.runner import run_entries
    from experiments.spec import parse_spec

    data = {
        "grid": [
            {
                "group": "sweep",
                "scenario": "chain-3d",
                "params": {"links": 3},
                "duration": 0.25,
                "dt": ["1/120", "1/240"],
                "runs": [{"engine": "verlet", "method": "shake"}],
            },
            {
                "group": "none-ran",
                "scenario": "soft-body",
                "duration": 0.05,
                "runs": [{"engine": "newton-xpbd"}],
            },
        ]
    }
    spec = parse_spec(data, "captions")
    run_entries(spec.entries, tmp_path, workers=1, quiet=True)
    tables = {t.group: t for t in headline_tables(load_results(tmp_path))}
    sweep = tables["sweep"].meta()
    (line,) = [m for m in sweep if m.startswith("cross-check")]
    # one reference per run dt, at 1/16 of it, finest first
    assert "dt = 1/3840 s" in line and "dt = 1/1920 s" in line
    assert line.index("1/3840") < line.index("1/1920")
    none = tables["none-ran"]
    assert all(r.status.startswith("n/a") for r in none.rows) or not none.rows
    assert "dt = 1/240 s" in none.meta()


@pytest.mark.parametrize(
    ("estimate", "vouches"), [(0.145, False), (0.005, True)], ids=["loose", "converged"]
)
def test_a_cross_check_whose_own_error_is_not_well_below_the_runs_does_not_vouch(estimate, vouches):
    # stranger: cloth-3d released at 0.5 s: the cross-check's own error estimate (0.145 m)
    # was above the best run's error (0.092 m), and the caption still said "converged";
    # the rule: its estimate must lie 10x (VOUCH) below the best run's error
    from types import SimpleNamespace

    from reports.tables import VOUCH, Row, Table

    def cell(**values):
        return SimpleNamespace(value=values.get, dt=1 / 960, settings={"method": "shake"})

    rows = tuple(
        Row(name, "stable", (), (), cell(max_position_error=e))
        for name, e in (("mujoco rk4", 0.092), ("verlet shake", 0.101))
    )
    check = cell(truth_distance=0.0855, reference_error_estimate=estimate)
    table = Table("t", "t", "", "cloth-3d", "", 1 / 240, 1.0, "dae", (), rows, None,
                  cross_checks=(check,))  # fmt: skip
    meta = " · ".join(table.meta())
    assert ("cross-check: converged verlet shake" in meta) == vouches
    assert ("does not vouch for the truth" in meta) == (not vouches)
    assert (estimate * VOUCH > 0.092) == (not vouches)


def test_a_ragdoll_table_says_how_often_the_limits_engaged_and_how_far_each_run_pierced(
    tmp_path: Path,
):
    # stranger: nothing said whether the limits held or engaged at all (at limits 0.5 the
    # truth has none, measured). The truth's count of engagements and releases is in the
    # caption, and each run's largest pierce past a bound is its own column
    from experiments.runner import run_entries
    from experiments.spec import parse_spec

    runs = [{"engine": "verlet", "method": "jakobsen"}, {"engine": "pymunk"}]
    grid = {"group": "limits", "scenario": "ragdoll", "duration": 1.0, "runs": runs}
    data = {"grid": [{**grid, "params": {"limits": 0.9}}]}
    run_entries(parse_spec(data, "limits").entries, tmp_path, workers=1, quiet=True)
    (table,) = headline_tables(load_results(tmp_path))
    meta = " · ".join(table.meta())
    import re

    (count,) = re.findall(r"scored against: dae \((\d+) limit engagements and releases\)", meta)
    assert int(count) > 0
    assert "limit_pierce" in [c.metric for c in table.columns]
    pierce = {r.label: r.cell.value("limit_pierce") for r in table.rows}
    assert pierce["verlet jakobsen"] < 1e-12  # projected onto every violated bound
    assert pierce["pymunk"] > 1e-3  # its SlideJoints are soft (measured 1.1 %)


def test_a_shake_run_short_of_its_tolerance_is_said_under_its_table(tmp_path: Path):
    # stranger: after a release Gauss-Seidel SHAKE stopped converging and nothing said so;
    # a sweep cap of 2 on a 10-link chain leaves every step short of 1e-10
    from experiments.runner import run_entries
    from experiments.spec import parse_spec

    runs = [{"engine": "verlet", "method": "shake", "iterations": [2, 1000]}]
    grid = {"group": "cap", "scenario": "chain", "params": {"links": 10}, "duration": 0.1}
    run_entries(parse_spec({"grid": [{**grid, "runs": runs}]}, "cap").entries, tmp_path,
                workers=1, quiet=True)  # fmt: skip
    (table,) = headline_tables(load_results(tmp_path))
    notes = [n for n in table.constraint_notes if "sweep cap" in n]
    assert len(notes) == 1 and "sweep cap (2) in 24 of 24 steps" in notes[0]
