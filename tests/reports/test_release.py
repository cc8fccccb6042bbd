"""The release group's report: the front data each cell stored and its figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from reports import write_report
from reports.load import load_results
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
    assert "figures/release.png" in (released / "report.md").read_text()
    assert "figures/release.png" in (released / "index.html").read_text()


def test_the_engines_that_cannot_release_are_named_with_why(released: Path):
    text = (released / "report.md").read_text()
    assert "mujoco-flex: applies no events during a run: a pinned point is on the world" in text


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
