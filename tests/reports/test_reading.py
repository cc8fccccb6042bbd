"""What a reader of the page sees: no legend over the data, coinciding curves named and both
visible, a settled shape drawn against its truth, the stability map's numbers named, the
player's frames at the run's own times."""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.figure import Figure

import reports.figures
import reports.sweep_figures
from reports import figures, player, sweep_figures, write_report
from reports.load import Results, load_results
from reports.series import series_of
from reports.speed import costs_figure, load_speed, scaling_figure
from reports.tables import Table, headline_tables
from reports.views import all_views
from tests.experiments import bench_result
from tests.reports.conftest import run_spec


@pytest.fixture(scope="module")
def hanging_report(tmp_path_factory: pytest.TempPathFactory, private_truth_cache) -> Path:
    """The damped hanging rope, small (specs/hanging.toml): its middle settles a few cm
    while the rope spans 0.8 m; its report written into it (about 5 s)."""
    root = run_spec("hanging", tmp_path_factory.mktemp("hanging") / "results")
    write_report(root)
    return root


@pytest.fixture
def drawn(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[Figure]]:
    """The figures the figure functions would save, drawn and kept open (not written)."""
    kept: list[Figure] = []

    def keep(fig: Figure, path: Path) -> Path:
        fig.canvas.draw()
        kept.append(fig)
        return path

    monkeypatch.setattr(reports.figures, "save_png", keep)
    monkeypatch.setattr(reports.sweep_figures, "save_png", keep)
    monkeypatch.setitem(plt.rcParams, "figure.max_open_warning", 0)  # kept open on purpose
    figures.use_style()
    yield kept
    for fig in kept:
        plt.close(fig)


def table_of(results: Results, slug: str) -> Table:
    return next(t for t in headline_tables(results) if t.slug == slug)


def legend_overlaps(fig: Figure) -> list[str]:
    """Each legend box that meets an axes box (in pixels, 1 px of antialiasing spared)."""
    legends = list(fig.legends) + [a.get_legend() for a in fig.axes if a.get_legend()]
    out = []
    for leg in legends:
        box = leg.get_window_extent().padded(-1)
        for ax in fig.axes:
            if box.overlaps(ax.get_window_extent()):
                out.append(f"legend at {box.bounds} over axes {ax.get_title()!r}")
    return out


def standard_figures(fixture_report: Path, custom_report: Path, tmp: Path) -> list[str]:
    """Draws every figure type once (the drawn fixture keeps them); their names."""
    names = []
    for root in (fixture_report, custom_report):
        results = load_results(root)
        fullest = max(headline_tables(results), key=lambda t: len(t.rows))  # longest legend
        if figures.scenario_figure(fullest, tmp / "x.png") is not None:
            names.append(f"scenario {fullest.slug}")
        for v in all_views(results):
            if sweep_figures.view_figure(results, v, tmp / "x.png") is not None:
                names.append(v.kind)
        for name in ("integrators", "energy", "damping"):
            if getattr(sweep_figures, name)(results, tmp / "x.png") is not None:
                names.append(name)
    (tmp / "bench.json").write_text(json.dumps(bench_result.result()))
    speed = load_speed(tmp)
    for name, draw in (("speed-links", costs_figure), ("speed-scaling", scaling_figure)):
        if draw(speed, tmp / "x.png") is not None:
            names.append(name)
    return names


def test_no_legend_covers_the_data(fixture_report, custom_report, tmp_path, drawn):
    names = standard_figures(fixture_report, custom_report, tmp_path)
    kinds = {n.split()[0] for n in names}
    every = {"scenario", "order", "work", "ladder", "map", "param", "integrators", "energy"}
    assert every | {"damping", "speed-links", "speed-scaling"} <= kinds, kinds
    assert len(drawn) == len(names)
    for name, fig in zip(names, drawn, strict=True):
        assert not legend_overlaps(fig), (name, legend_overlaps(fig))


def test_coinciding_runs_are_named_and_drawn_over_each_other(fixture_report, drawn, tmp_path):
    # rigid XPBD (zero compliance, lambda reset each step) makes Jakobsen's corrections
    # exactly, so the two pendulum runs agree to round-off; SHAKE is decades more accurate
    results = load_results(fixture_report)
    table = table_of(results, "headline-pendulum")
    assert figures.table_coincidences(table) == {"verlet xpbd": "verlet jakobsen"}
    page = (fixture_report / "index.html").read_text()
    line = re.search(r'class="meta coincide" data-scenario="headline-pendulum">([^<]*)<', page)
    assert line and "verlet xpbd coincides with verlet jakobsen" in line.group(1)
    assert (
        "verlet xpbd coincides with verlet jakobsen" in (fixture_report / "report.md").read_text()
    )

    figures.scenario_figure(table, tmp_path / "x.png")
    colours = {figures.colour(k): k for k in ("verlet xpbd", "verlet jakobsen")}
    for ax in drawn[0].axes:
        lines = {
            colours[str(ln.get_color())]: ln
            for ln in ax.get_lines()
            if str(ln.get_color()) in colours and len(ln.get_xdata()) > 2
        }
        if len(lines) < 2:
            continue
        over, under = lines["verlet xpbd"], lines["verlet jakobsen"]
        assert over.get_linestyle() == "--" and under.get_linestyle() == "-", ax.get_title()
        assert over.get_zorder() > under.get_zorder()  # the dashes on top: both colours show
        assert over.get_linewidth() == under.get_linewidth() >= figures.COVERED_WIDTH


def test_the_coincidence_rule_is_the_line_width(fixture_report):
    # a copy of a stored run moved by 1e-13 m (pybullet against MuJoCo Euler) coincides;
    # moved by 5 % of the tip window (7x the 1/150 line width) it does not
    results = load_results(fixture_report)
    table = table_of(results, "headline-pendulum")
    cell = next(c for c in figures.representatives(table) if c.label == "verlet shake")
    s = series_of(cell)
    truth = series_of(table.truth_cell, "truth")
    span = 2 * figures.tip_window([s], truth, None)[1]
    near = replace(s, label="twin", tip=s.tip + 1e-13)
    far = replace(s, label="far", tip=s.tip + np.array([0.05 * span, 0.0]))
    assert figures.coincidences([s, near], truth) == {"twin": "verlet shake"}
    assert figures.coincidences([s, far], truth) == {}


def test_coinciding_ladders_are_named_and_drawn_over_each_other(fixture_report, drawn, tmp_path):
    # the order figure (marked lines): rigid XPBD makes Jakobsen's corrections exactly, so
    # their error ladders coincide to round-off and the later is dashed with open markers
    results = load_results(fixture_report)
    (view,) = [v for v in all_views(results) if v.kind == "order" and v.group == "dt-ladder"]
    sweep_figures.order_figure(results, view, tmp_path / "order.png")
    (ax,) = drawn[0].axes
    lines = {ln.get_label().split(" (")[0]: ln for ln in ax.get_lines()}
    over, under = lines["verlet xpbd"], lines["verlet jakobsen"]
    assert "coincides with verlet jakobsen" in over.get_label()
    assert (
        "coincides" not in under.get_label()
        and "coincides" not in lines["verlet shake"].get_label()
    )
    assert over.get_linestyle() == "--" and under.get_linestyle() == "-"
    assert over.get_markerfacecolor() == "white" and over.get_zorder() > under.get_zorder()


def test_the_marked_line_rule_is_the_line_width():
    x = (1 / 240, 1 / 120, 1 / 60)
    base = (1e-4, 4e-4, 1.6e-3)
    lines = {
        "a": (x, base),
        "b": (x, tuple(v * (1 + 1e-9) for v in base)),  # 1e-9 relative: the same line
        "c": (x, tuple(v * 1.5 for v in base)),  # 0.18 decades over a 1.2-decade span: apart
        "d": ((1 / 480, 1 / 240, 1 / 120), base),  # other dts: never the same line
    }
    assert figures.marked_coincidences(lines) == {"b": "a"}


def test_a_settled_shape_is_drawn_against_the_truths_shape(hanging_report, drawn, tmp_path):
    results = load_results(hanging_report)
    table = table_of(results, "headline-hanging-rope")
    runs = figures.representatives(table)
    # the rope's middle sags a few cm while the rope spans 0.8 m: the tip path says little
    assert figures.tip_is_still(runs, table.truth_cell)
    figures.scenario_figure(table, tmp_path / "x.png")
    ax = drawn[0].axes[0]
    assert ax.get_title().startswith("final shape") and "vs the truth" in ax.get_title()
    truth_final = table.truth_cell.frames["positions"][-1]  # the stored truth's last frame
    black = [ln for ln in ax.get_lines() if ln.get_color() == "k"]
    assert len(black) == 1
    xy = np.column_stack([black[0].get_xdata(), black[0].get_ydata()])
    assert {tuple(p) for p in xy[np.isfinite(xy[:, 0])]} == {tuple(p) for p in truth_final}
    for c in runs:  # every particle of each run's stored last frame, as markers
        dots = [
            ln
            for ln in ax.get_lines()
            if ln.get_marker() == "o" and ln.get_color() == figures.colour(c.label)
        ]
        assert len(dots) == 1
        np.testing.assert_array_equal(dots[0].get_xydata(), c.frames["positions"][-1])


def test_a_moving_tip_keeps_its_path(fixture_report):
    # the pendulum's bob sweeps 1.7 m across a body 1 m long
    results = load_results(fixture_report)
    table = table_of(results, "headline-pendulum")
    assert not figures.tip_is_still(figures.representatives(table), table.truth_cell)


def test_the_stability_maps_numbers_are_named(fixture_report, drawn, tmp_path):
    results = load_results(fixture_report)
    view = next(v for v in all_views(results) if v.kind == "map")
    sweep_figures.map_figure(results, view, tmp_path / "x.png")
    title = " ".join(drawn[0].legends[0].get_title().get_text().split())  # wrapped lines
    assert "number: max strain |l − l₀| / l₀" in title and "dimensionless" in title
    cells = [t.get_text() for ax in drawn[0].axes for t in ax.texts]
    assert cells and all("strain" in t or t in ("exploded", "failed") for t in cells), cells
    page = (fixture_report / "index.html").read_text()
    assert "the number in it is the run&#x27;s max strain |l − l₀| / l₀ (dimensionless" in page


def test_player_frames_carry_the_runs_times(fixture_report):
    page = (fixture_report / "index.html").read_text()
    data = json.loads(re.search(r'id="player-data"[^>]*>(.*?)</script>', page, re.S).group(1))
    results = load_results(fixture_report)
    for scene in data["scenes"]:
        table = table_of(results, scene["slug"])
        stored = figures.representatives(table)[0].frames["times"]
        np.testing.assert_allclose(scene["times"], stored, atol=5e-5)  # rounded to 0.1 ms


@pytest.mark.parametrize(
    ("duration", "capped"),
    [(2.0, False), (10.0, False), (20.0, True)],
    ids=["2s", "10s", "20s-capped"],
)
def test_the_player_says_when_frames_are_capped(duration, capped):
    # experiments.scoring: 30 frames per simulated second, at most 300 frames
    count = int(min(300, round(duration * 30) + 1))
    note = player.frames_note(np.linspace(0.0, duration, count))
    assert bool(note) == capped
    if capped:  # 299 intervals over 20 s: 14.95 frames per simulated second
        assert "300 frames over 20 s" in note and "fewer than the 30 real time needs" in note
        rate = float(re.search(r"has ([0-9.]+) frames per simulated second", note).group(1))
        assert rate == pytest.approx(299 / 20, abs=0.05)  # printed to 3 digits


def test_a_users_own_spec_gets_one_line_on_the_tutorials_claims(custom_report, fixture_report):
    # a spec with none of the standard groups is not told claim by claim what it lacks
    mine = (custom_report / "index.html").read_text()
    assert "these results have none of them" in mine and "Claims these results do not" not in mine
    assert "these results have none of them" not in (fixture_report / "index.html").read_text()


def test_no_best_energy_is_marked_where_drag_removes_energy(hanging_report, fixture_report):
    # the damped hanging rope loses energy by design: the least change is not the best
    (rope,) = [t for t in headline_tables(load_results(hanging_report)) if t.group == "headline"]
    energy = [k for k, c in enumerate(rope.columns) if c.metric.startswith("energy_")]
    assert energy and not any(row.best[k] for row in rope.rows for k in energy)
    # and the line under the table says why the columns are a loss
    assert any("drag (2 /s) removes energy" in n for n in rope.constraint_notes)
    pendulum = table_of(load_results(fixture_report), "headline-pendulum")  # no drag: marked
    k = [c.metric for c in pendulum.columns].index("energy_error_max")
    assert any(row.best[k] for row in pendulum.rows)
    assert not any("removes energy" in n for n in pendulum.constraint_notes)
