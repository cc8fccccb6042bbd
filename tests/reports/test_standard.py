"""Acceptance 1 on the standard suite's groups: the report of a run of
experiments/specs/standard.toml, every group and scenario kept, durations capped so the
run fits the test budget (the full suite takes ~1.5 min on 2 cores; this ~1/4 of it)."""

from __future__ import annotations

from pathlib import Path

import pytest
import tomllib
from PIL import Image

from experiments.commands.run_cmd import execute
from experiments.spec import STANDARD, parse_spec
from reports import write_report
from reports.load import load_results
from reports.tables import headline_tables
from tests.reports.pages import PNG_SIGNATURE, parse_page

# Simulated seconds per cell, by group: long enough for every metric (1 s for
# energy_left_1s, a few periods for the order fit), short enough for the test budget.
CAPS = {
    "headline": 2.0,
    "dt-ladder": 2.0,
    "integrators": 4.0,
    "energy": 20.0,
    "damping": 2.0,
    "iterations": 1.0,
    "stability-map": 1.0,
}


def reduced_standard() -> tuple[dict, str]:
    text = Path(STANDARD).read_text()
    data = tomllib.loads(text)
    defaults = {"pendulum": 10.0, "double-pendulum": 10.0, "hanging-rope": 10.0}
    for grid in data["grid"]:
        cap = CAPS.get(grid["group"], 1.0)
        given = grid.get("duration", defaults.get(grid["scenario"], 2.0))
        grid["duration"] = min(float(given), cap) if given != "default" else cap
    data["name"] = "standard-reduced"
    return data, text


@pytest.fixture(scope="session")
def standard_report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    data, text = reduced_standard()
    spec = parse_spec(data, "standard-reduced")
    out = tmp_path_factory.mktemp("standard") / "results"
    note = "# standard.toml with durations capped by tests/reports/test_standard.py\n" + text
    assert execute(spec, out, note, "pytest tests/reports/test_standard.py", 2, True, False) == 0
    write_report(out)
    return out


pytestmark = pytest.mark.slow


def test_every_group_of_the_suite_is_present(standard_report: Path):
    results = load_results(standard_report)
    for group in CAPS:
        assert results.group(group), group


def test_every_referenced_image_is_a_valid_png(standard_report: Path):
    page = parse_page(standard_report / "index.html")
    tables = headline_tables(load_results(standard_report))
    # one figure per headline scenario plus the seven group figures
    assert len(page.images) == len(tables) + 7, page.images
    for src in page.images:
        data = (standard_report / src).read_bytes()
        assert data[:8] == PNG_SIGNATURE, src
        with Image.open(standard_report / src) as img:
            img.load()
            assert img.width > 300 and img.height > 200


def test_every_table_has_a_row_per_engine_the_scenario_supports(standard_report: Path):
    from experiments.scenarios import make_scenario
    from reference import get_engine

    page = parse_page(standard_report / "index.html")
    results = load_results(standard_report)
    by_slug = {t.slug: t for t in headline_tables(results)}
    assert {t.scenario for t in page.tables} == set(by_slug)
    scenarios = {c.scenario for c in results.group("headline")}
    assert {"pendulum", "double-pendulum", "chain", "rope", "hanging-rope", "cloth"} <= scenarios
    for table in page.tables:
        t = by_slug[table.scenario]
        rows = {r[0]: r for r in table.rows}
        model = make_scenario(t.scenario, __import__("json").loads(t.params_key)).model
        for name in ("verlet", "pymunk", "pybullet", "pybullet-p2p", "mujoco"):
            engine = get_engine(name)
            mine = [label for label in rows if label.split(" ")[0] == name]
            assert mine, (t.title, name)  # a row, whether it ran or not
            reason = engine.unsupported_reason(model)
            for label in mine:
                if reason is None:
                    assert not rows[label][1].startswith("n/a"), (t.title, label)
                else:
                    assert rows[label][1].startswith("n/a"), (t.title, label)
        assert {"verlet shake", "verlet jakobsen", "verlet xpbd"} <= set(rows)


def test_every_tutorial_claim_is_measured(standard_report: Path):
    from reports.claims import tutorial_claims

    claims = tutorial_claims(load_results(standard_report))
    # the suite's groups are the ones the claims read: none may be "not measured"
    assert [c.kind for c in claims if c.kind == "missing"] == [], [c.evidence for c in claims]
    text = (standard_report / "index.html").read_text()
    for c in claims:
        assert c.verdict.replace("'", "&#x27;") in text
