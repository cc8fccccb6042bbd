"""The release group's report: the front data each cell stored and its figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from reports import write_report
from reports.load import load_results
from reports.naming import fmt
from tests.reports.conftest import run_spec


@pytest.fixture(scope="module")
def released(tmp_path_factory: pytest.TempPathFactory, private_truth_cache) -> Path:
    root = run_spec("release", tmp_path_factory.mktemp("release") / "results")
    write_report(root)
    return root


def test_the_front_runs_ahead_of_a_transverse_wave_on_a_rigid_rope(released: Path):
    results = load_results(released)
    fronts = [c for c in results.group("release") if "front_arrival" in c.series]
    assert {c.engine for c in fronts} >= {"dae", "verlet", "pymunk"}  # truth and both runs
    for c in fronts:
        dist, when, wave = (
            c.series[k] for k in ("front_distance", "front_arrival", "front_theory")
        )
        far = np.argmax(dist)
        # the wave's own closed form at the released pin: it starts there
        assert wave[np.argmin(dist)] == 0.0
        # a transverse wave needs about 0.49 s to the far pin (sum of ds / sqrt(T / mu));
        # the links are rigid, so the release changes the tension everywhere at once and
        # the whole rope moves 1 mm within 0.05 s (measured: 0.017 s at the released end,
        # 0.042 s 0.95 m away): under half the wave's time on the far half of the rope
        half = dist > dist[far] / 2
        moved = np.isfinite(when) & half
        assert moved.sum() >= half.sum() - 1  # the far pin itself never moves
        assert np.all(when[moved] < wave[moved] / 2)


def test_the_rigid_links_theory_predicts_where_the_front_arrives_first(released: Path):
    # the lowest-order theory of rigid links, t = sqrt(2 * 1 mm / |delta a|), holds while
    # the t^3 term is small: where it predicts arrival within 6 samples (0.025 s at 1/240
    # s), the truth and verlet's SHAKE arrive within one sample (a gap is seen at the
    # first sample after it crosses 1 mm) plus 10 % of it (the t^3 term's share there:
    # measured at most 2.3 %, 4x margin); farther out, where the jump is small, the t^3 term leads
    results = load_results(released)
    checked = 0
    for c in results.group("release"):
        if c.engine not in ("dae", "verlet") or "front_rigid" not in c.series:
            continue
        when, rigid = c.series["front_arrival"], c.series["front_rigid"]
        sample = c.dt * int(c.settings.get("record_every", 1))  # the converged reference's too
        near = np.isfinite(rigid) & (rigid < 6 * sample)
        assert near.sum() >= 10  # the released half of the 21-particle rope
        gap = when[near] - rigid[near]
        assert np.all(np.abs(gap - sample / 2) <= sample / 2 + 0.1 * rigid[near]), (c.label, gap)
        checked += 1
    assert checked >= 2


def test_the_release_figure_is_drawn_and_linked(released: Path):
    assert (released / "figures" / "release.png").is_file()
    assert (released / "report.md").read_text().count("(figures/release.png)") == 1
    assert "figures/release.png" in (released / "index.html").read_text()


def test_the_engines_that_cannot_release_are_named_with_why(released: Path):
    text = (released / "report.md").read_text()
    assert "mujoco-flex: applies no events during a run: a pinned point is on the world" in text


def runs_of(results) -> list:
    return [c for c in results.group("release") if c.role == "run" and c.has_trajectory]


def test_the_error_before_and_after_the_release_is_scored_and_shown(released: Path):
    # the release at 0.5 s: the largest error in [0.4 s, 0.5 s) and in [0.5 s, 0.6 s] of
    # the error series each run stored (241 samples, not downsampled)
    results = load_results(released)
    runs = runs_of(results)
    assert {c.engine for c in runs} == {"verlet", "pymunk", "mujoco"}
    page = (released / "report.md").read_text()
    assert "max error, 0.1 s before release [m]" in page
    for c in runs:
        t, err = c.series["times"], c.series["error"]
        assert len(t) == 241
        before = err[(t >= 0.4 - 1e-9) & (t < 0.5 - 1e-9)].max()
        after = err[(t >= 0.5 - 1e-9) & (t <= 0.6 + 1e-9)].max()
        assert c.value("release_error_before") == pytest.approx(before, rel=1e-12)  # round-off
        assert c.value("release_error_after") == pytest.approx(after, rel=1e-12)
        ratio = c.value("release_error_ratio")
        assert ratio == pytest.approx(after / before, rel=1e-12)
        # each engine is about as accurate in the first 0.1 s after the release as in the
        # 0.1 s before it (measured 1.86 for verlet shake, 1.85 for pymunk: the error's
        # own growth over 0.1 s; 3x margin would flag a run the release throws off)
        assert ratio < 3.0, c.label
        row = next(x for x in page.splitlines() if x.startswith(f"| {c.label} |"))
        assert fmt(after) in row and fmt(ratio) in row


def test_the_tip_is_the_released_particle(released: Path):
    # the rope's right pin (particle 20 of 21) is let go at 0.5 s: the tip series follows
    # it. Pinned, it does not move (but for MuJoCo's soft hold); released, the rope's
    # tension at that end pulls it down on top of gravity, so it falls at least as far as
    # a free fall, g t^2 / 2 = 4.9 cm in 0.1 s (measured 5.8 cm for pymunk, 6.5 cm for the truth)
    results = load_results(released)
    cells = [c for c in results.group("release") if c.has_trajectory]
    assert {c.role for c in cells} >= {"truth", "run"}
    for c in cells:
        ((at, particle),) = c.releases
        assert (at, particle) == (0.5, 20) and c.meta["tip"] == particle
        t, tip = c.series["times"], c.series["tip"]
        # held: still, or within MuJoCo's soft connect equality (measured 3.7e-6 m on this
        # rope; 1e-5 m is 1/5000 of the fall after the release)
        np.testing.assert_allclose(
            tip[t < at - 1e-9], np.broadcast_to(tip[0], tip[t < at - 1e-9].shape), atol=1e-5
        )
        k = np.argmin(np.abs(t - (at + 0.1)))
        assert tip[0, 1] - tip[k, 1] > 0.5 * 9.81 * 0.1**2, c.label


def test_the_release_is_marked_on_the_scenario_figure(released: Path, tmp_path: Path):
    # the same table drawn with and without the cells' release: only the marker differs
    # (a star on the tip path, a dotted line on each panel against time)
    from dataclasses import replace

    from PIL import Image

    from reports.figures import scenario_figure
    from reports.tables import headline_tables

    table = next(t for t in headline_tables(load_results(released)) if t.group == "release")

    def unmarked(c):
        return None if c is None else replace(c, releases=())

    plain = replace(
        table,
        rows=tuple(replace(r, cell=unmarked(r.cell)) for r in table.rows),
        truth_cell=unmarked(table.truth_cell),
    )
    pictures = []
    for t, name in ((table, "marked"), (plain, "plain")):
        path = scenario_figure(t, tmp_path / f"{name}.png")
        with Image.open(path) as img:
            pictures.append(np.asarray(img.convert("L")).astype(int))
    marked, bare = pictures
    assert marked.shape == bare.shape
    changed = np.abs(marked - bare) > 40  # antialiasing leaves smaller differences
    # three dotted lines about 300 px tall and a star: well over 500 pixels
    assert changed.sum() > 500


# JS: the slider set to a frame; the time line and the count of near-black canvas pixels
# (the pins' 8 x 8 squares: the runs draw in their colours, the canvas is white)
PINS_AT_FRAME = """
const s = document.getElementById('player-slider');
s.value = arguments[0];
s.dispatchEvent(new Event('input'));
const c = document.getElementById('player-canvas');
const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
let dark = 0;
for (let i = 0; i < d.length; i += 4) {
  if (d[i] < 40 && d[i + 1] < 40 && d[i + 2] < 40) dark += 1;
}
const runs = JSON.parse(document.getElementById('player-data').textContent).scenes[0].runs;
return [document.getElementById('player-time').textContent, dark, runs.length];
"""


def test_the_player_lets_the_released_pin_go(released: Path):
    # frames at 30 per second: frame 12 is 0.4 s (both pins held), 18 is 0.6 s (the right
    # pin let go at 0.5 s): each panel (the truth's, drawn in black, and each run's) loses
    # one 8 x 8 pin square
    from tests.reports.browser import chromium

    with chromium() as driver:
        driver.get((released / "index.html").resolve().as_uri())
        before_text, before, panels = driver.execute_script(PINS_AT_FRAME, 12)
        after_text, after, _ = driver.execute_script(PINS_AT_FRAME, 18)
    assert before_text == "t = 0.40 s"
    assert after_text == "t = 0.60 s (pin 20 released at 0.5 s)"
    assert panels == 4  # the truth, verlet shake, pymunk, mujoco (mujoco-flex is n/a)
    # a square off the pixel grid is antialiased: its edge pixels are not all dark
    assert before - after == pytest.approx(panels * 64, rel=0.15)


def test_mujoco_releases_the_pin_and_follows_the_truth(released: Path):
    # MuJoCo applies the release (a bob held by a connect equality, let go): its cell ran
    # and stays far closer to the DAE truth than first-order pymunk (RK4 at 1/240 s:
    # measured 4.5e-5 m over the 1 s, pymunk 3.9e-2 m; a factor 10 is the margin)
    results = load_results(released)
    cells = {c.engine: c for c in results.group("release")}
    assert cells["mujoco"].status == "ok", cells["mujoco"].status
    error = {e: cells[e].value("max_position_error") for e in ("mujoco", "pymunk")}
    assert error["mujoco"] < error["pymunk"] / 10
    # its front against its own undisturbed run (the same held build, the release never
    # happening; the run without a timeline is built with a pin instead and differs by
    # 2.9e-3 m before the release, beyond the 1 mm threshold): within one sample of the
    # truth's at every particle (measured: the same sample at each)
    mujoco, dae = (cells[e].series["front_arrival"] for e in ("mujoco", "dae"))
    np.testing.assert_array_equal(np.isnan(mujoco), np.isnan(dae))
    assert np.nanmax(np.abs(mujoco - dae)) <= cells["mujoco"].dt + 1e-12


def test_a_release_in_a_group_of_another_name_has_its_own_figure(released: Path):
    # specs/release.toml repeats the rope's verlet run in a group named "my-rope": the
    # figure follows the released pin, not the group's name
    assert (released / "figures" / "my-rope-release.png").is_file()
    for page in ("report.md", "index.html"):
        assert "figures/my-rope-release.png" in (released / page).read_text()
