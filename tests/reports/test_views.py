"""Views follow what varies (issue: a spec with made-up group names gets a full report):
the fixture `custom_report` runs tests/reports/specs/mine.toml, whose groups are named
``swing`` (amplitude x dt x two engines) and ``rope-work`` (iterations x substeps)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from reports.load import load_results
from reports.views import all_views, run_axes
from tests.reports.pages import PNG_SIGNATURE, parse_page


def player_scenes(root: Path) -> list[dict]:
    text = (root / "index.html").read_text()
    data = re.search(r'id="player-data"[^>]*>(.*?)</script>', text, re.S).group(1)
    return json.loads(data)["scenes"]


def test_each_group_finds_the_axes_it_varies(custom_report: Path):
    results = load_results(custom_report)
    swing = [c for c in results.group("swing") if not c.is_truth]
    rope = [c for c in results.group("rope-work") if not c.is_truth]
    assert run_axes(swing, params=True) == ["dt", "param:amplitude"]
    assert run_axes(rope) == ["iterations", "substeps"]


@pytest.mark.parametrize(
    "figure",
    [
        "swing-order-dt",  # dt: observed order
        "swing-work-dt",  # dt: work-precision
        "swing-param-amplitude",  # a scenario parameter: metrics against it
        "rope-work-ladder-iterations",  # iterations: strain and error ladders
        "rope-work-ladder-substeps",
        "rope-work-map-iterations-substeps",  # two axes: a stability map
    ],
)
def test_a_figure_for_each_varied_axis(custom_report: Path, figure: str):
    assert f'src="figures/{figure}.png"' in (custom_report / "index.html").read_text()
    assert (custom_report / "figures" / f"{figure}.png").read_bytes()[:8] == PNG_SIGNATURE
    assert f"figures/{figure}.png" in (custom_report / "report.md").read_text()


def test_every_scenario_of_every_group_has_a_table_and_a_figure(custom_report: Path):
    page = parse_page(custom_report / "index.html")
    slugs = {t.scenario for t in page.tables}
    assert slugs == {
        "swing-pendulum-amplitude-30-deg",
        "swing-pendulum-amplitude-90-deg",
        "rope-work-rope",
    }
    for slug in slugs:
        assert f"figures/scenario_{slug}.png" in page.images
    swing = next(t for t in page.tables if t.scenario == "swing-pendulum-amplitude-30-deg")
    # a row per engine and time step: verlet shake and pymunk at three dt each
    assert len(swing.rows) == 6
    assert {r[0] for r in swing.rows} >= {"verlet shake, dt 1/240", "pymunk, dt 1/60"}


def test_no_claims_table_and_no_link_to_a_figure_not_drawn(custom_report: Path):
    text = (custom_report / "index.html").read_text()
    assert "Claims of the Verlet tutorial and the field, tested" not in text  # no standard group
    # one line on the claims, not one per claim the user's spec never meant to measure
    assert "these results have none of them" in text and "dt-ladder&#x27;" not in text
    page = parse_page(custom_report / "index.html")
    links = re.findall(r'href="(figures/[^"]+)"', text)
    for src in [*page.images, *links]:
        assert (custom_report / src).is_file(), src
    md = (custom_report / "report.md").read_text()
    for src in re.findall(r"\]\((figures/[^)]+)\)", md):
        assert (custom_report / src).is_file(), src


def test_the_player_shows_every_scenario(custom_report: Path):
    scenes = player_scenes(custom_report)
    assert {s["slug"] for s in scenes} == {
        "swing-pendulum-amplitude-30-deg",
        "swing-pendulum-amplitude-90-deg",
        "rope-work-rope",
    }
    for scene in scenes:
        labels = {r["label"] for r in scene["runs"]}
        assert len(scene["times"]) >= 20 and all(
            len(r["frames"]) == len(scene["times"]) for r in scene["runs"]
        )
        if scene["scenario"] == "pendulum":
            assert labels == {"truth", "verlet shake", "pymunk"}


def test_views_of_the_standard_groups(fixture_report: Path):
    names = {v.name for v in all_views(load_results(fixture_report))}
    # the dt ladder gives observed order and work-precision, the iterations group its
    # ladder, the stability-map group (dt x iterations) its map: the claims link to them
    assert {
        "dt-ladder-order-dt",
        "dt-ladder-work-dt",
        "iterations-ladder-iterations",
        "stability-map-map-dt-iterations",
    } <= names


@pytest.mark.parametrize("report", ["custom_report", "fixture_report"])
def test_the_page_and_its_markdown_are_titled_by_the_spec(report: str, request):
    # a group's release figure (naming.release_name) once took the title's variable: every
    # page was titled by its last group's '<group>-release' (stranger)
    root = request.getfixturevalue(report)
    name = json.loads((root / "manifest.json").read_text())["spec_name"]
    page = (root / "index.html").read_text()
    assert re.search(r"<title>([^<]*)</title>", page).group(1) == f"verlet-bench report: {name}"
    assert re.search(r"<h1>([^<]*)</h1>", page).group(1) == f"verlet-bench report: {name}"
    assert (root / "report.md").read_text().splitlines()[0] == f"# verlet-bench report: {name}"
