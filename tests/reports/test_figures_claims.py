"""Figures and claims on the fixture results: consistent colours, drawn lines, no empty
figures, and claim verdicts that follow the physics the fixture's runs obey."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from reports import claims, figures, sweep_figures
from reports.load import CellRecord, Results, load_results
from reports.naming import fmt
from reports.views import all_views


@pytest.fixture(scope="module")
def results(fixture_report: Path) -> Results:
    return load_results(fixture_report)


def test_each_label_has_its_own_colour(results: Results):
    colours = [figures.colour(label) for label in results.labels]
    assert len(set(colours)) == len(colours), dict(zip(results.labels, colours, strict=True))


def test_page_swatches_and_player_use_the_figure_palette(fixture_report: Path):
    text = (fixture_report / "index.html").read_text()
    rows = re.findall(r'background:(#[0-9a-f]{6})"></span>([^<]+)<', text)
    for colour, label in rows:  # a row varying dt or a setting: its engine's colour
        assert figures.colour(label.split(", ")[0]) == colour, label
    assert any(", " in label for _, label in rows)  # such rows are among them
    data = json.loads(re.search(r'id="player-data"[^>]*>(.*?)</script>', text, re.S).group(1))
    for scene in data["scenes"]:
        for run in scene["runs"]:
            assert run["colour"] == figures.colour(run["label"])


def rgb(hex_colour: str) -> np.ndarray:
    return np.array([int(hex_colour[k : k + 2], 16) for k in (1, 3, 5)])


@pytest.mark.parametrize("label", ["verlet shake", "verlet jakobsen"], ids=["shake", "jakobsen"])
def test_scenario_figure_draws_each_engine_in_its_colour(fixture_report: Path, label: str):
    with Image.open(fixture_report / "figures" / "scenario_headline-pendulum.png") as img:
        px = np.asarray(img.convert("RGB")).reshape(-1, 3).astype(int)
    near = np.abs(px - rgb(figures.colour(label))).max(axis=1) <= 12  # antialiasing margin
    assert near.sum() > 500  # lines across four panels, not just the legend swatch


def test_no_figure_without_its_group(tmp_path: Path, results: Results):
    empty = Results(root=tmp_path, manifest={}, cells=(), problems=())
    assert all_views(empty) == []
    for name in (
        "integrators",
        "damping",
        "energy",
        "small_steps",
        "pendulum_challenge",
        "release",
    ):
        assert getattr(sweep_figures, name)(empty, tmp_path / f"{name}.png") is None
        assert not (tmp_path / f"{name}.png").exists()


def test_observed_orders_match_theory(results: Results):
    fits = claims.order_fits(results, "dt-ladder")
    # shake with the Stormer start is second order; jakobsen and xpbd (rigid: identical)
    # are first order (DESIGN.md measured 0.93); margins cover the pre-asymptotic ladder
    assert fits["verlet shake"][0] == pytest.approx(2.0, abs=0.1)
    assert fits["verlet jakobsen"][0] == pytest.approx(1.0, abs=0.2)


def by_name(results: Results) -> dict[str, claims.Claim]:
    out = {check.__name__: check(results) for check in claims.CHECKS}
    assert len(out) == 8
    return out


def test_order_claim_holds_only_for_shake(results: Results):
    c = by_name(results)["second_order"]
    assert c.kind == "partly" and c.verdict.startswith("holds only with verlet shake")
    assert c.figure == claims.ORDER_FIGURE


def test_reversibility_claim_separates_shake(results: Results):
    c = by_name(results)["reversible"]
    # shake is symmetric: its reversal error is round-off; the Jakobsen sweep is not
    assert c.kind == "partly" and "holds only with verlet shake" in c.verdict


def test_energy_claim_holds_only_without_constraints_or_with_shake(results: Results):
    c = by_name(results)["conserves_energy"]
    # position Verlet is exact for constant acceleration: the projectile is round-off
    assert "round-off for projectile" in c.verdict
    assert "verlet jakobsen (pendulum) lose energy" in c.verdict


def test_damping_claim_depends_on_the_frame_rate(results: Results):
    cells = {
        (c.dt, float(c.settings["damping"])): c.value("energy_left_1s")
        for c in results.group("damping")
        if not c.is_truth
    }
    # light damping theory: the factor f per step is a rate -ln(f)/dt, energy decays
    # ~ exp(-rate t), so E(1 s) / E(0) ~ f^(1/dt); 20 % margin for the large amplitude
    assert cells[(1 / 60, 0.99)] == pytest.approx(0.99**60, rel=0.2)
    assert cells[(1 / 240, 0.99)] == pytest.approx(0.99**240, rel=0.2)
    c = by_name(results)["damping_words"]
    assert c.kind == "partly" and "dt = 1/60" in c.verdict


def test_missing_groups_are_not_measured(tmp_path: Path):
    empty = Results(root=tmp_path, manifest={}, cells=(), problems=())
    for c in by_name(empty).values():
        assert c.kind == "missing" and c.verdict == "not measured"
    measured, unmeasured = claims.tutorial_claims(empty)
    assert measured == [] and len(unmeasured) == 8
    assert all("a group named '" in line for line in unmeasured)


# The field's claims (specs/small_steps.toml): Macklin's small steps, Muller's challenge.


@pytest.fixture(scope="module")
def steps(small_steps_report: Path) -> Results:
    return load_results(small_steps_report)


def arms_of(results: Results) -> dict[str, claims.Arms]:
    return {a.label: a for a in claims.small_step_arms(results)}


def with_metrics(results: Results, change: dict[str, dict[str, float]]) -> Results:
    """``results`` with the metrics of the cells keyed in ``change`` overridden."""
    cells = tuple(
        replace(c, metrics={**c.metrics, **change[c.key]}) if c.key in change else c
        for c in results.cells
    )
    return replace(results, cells=cells)


def test_one_substep_of_one_iteration_is_one_cell_in_both_arms(steps: Results):
    # n = 1 is the same simulation in both arms: the same configuration, run once
    for a in arms_of(steps).values():
        assert a.substeps[1] is a.iterations[1]
        assert sorted(a.substeps) == sorted(a.iterations) == [1, 2, 10, 20, 40]


@pytest.mark.parametrize("arm", ["substeps", "iterations"])
def test_xpbd_is_jakobsen_on_rigid_links(steps: Results, arm: str):
    # XPBD with zero compliance takes PBD's step, dlambda = -C / (w_i + w_j) (Macklin,
    # Muller, Chentanez 2016, eq. 18 with alpha = 0): the same run to rounding
    arms = arms_of(steps)
    jak, xpbd = getattr(arms["verlet jakobsen"], arm), getattr(arms["verlet xpbd"], arm)
    for n in jak:
        for metric in ("max_position_error", "max_strain"):
            assert xpbd[n].value(metric) == pytest.approx(jak[n].value(metric), rel=1e-9)


def log_slope(ns: list[int], values: list[float]) -> float:
    return float(np.polyfit(np.log(ns), np.log(values), 1)[0])


def test_substep_strain_falls_as_the_square_of_n(steps: Results):
    # a substep's prediction leaves each link by O(h^2) (the velocity is tangent to first
    # order; gravity and the centripetal term act over h^2), and one sweep removes a share
    # of it that does not depend on h: strain ~ (dt / n)^2. Measured -1.98 over n = 10..40;
    # the margin covers the pre-asymptotic ladder
    a = arms_of(steps)["verlet jakobsen"]
    ns = [n for n in sorted(a.substeps) if n >= 10]
    assert log_slope(ns, [a.substeps[n].value("max_strain") for n in ns]) == pytest.approx(
        -2.0, abs=0.15
    )


def test_substep_error_falls_as_n(steps: Results):
    # one Jakobsen sweep per substep is first order in h (DESIGN.md: order 0.93 in dt), so
    # the error falls as 1 / n; measured -0.93 over n = 10..40
    a = arms_of(steps)["verlet jakobsen"]
    ns = [n for n in sorted(a.substeps) if n >= 10]
    errors = [a.substeps[n].value("max_position_error") for n in ns]
    assert log_slope(ns, errors) == pytest.approx(-1.0, abs=0.2)


def test_iterations_leave_the_error_of_the_step(steps: Results):
    # more sweeps only converge the projection: the O(dt) error of the one step stays,
    # the error at 40 iterations is within 20 % of the error at 2 (measured 4 %)
    a = arms_of(steps)["verlet jakobsen"].iterations
    assert a[40].value("max_position_error") == pytest.approx(
        a[2].value("max_position_error"), rel=0.2
    )


def test_small_steps_verdict_follows_the_cells(steps: Results):
    # make every n x 1 run 1000x better than any 1 x m run: the claim holds; then make one
    # of them (n = 2) 1000x worse on error: the verdict names it
    arms = arms_of(steps).values()
    better = {
        c.key: {
            "max_position_error": 1e-3 * c.value("max_position_error"),
            "max_strain": 1e-3 * c.value("max_strain"),
        }
        for a in arms
        for n, c in a.substeps.items()
        if n > 1
    }
    good = claims.small_steps(with_metrics(steps, better))
    assert good.kind == "holds" and good.figure == claims.SMALL_STEPS
    worse = dict(better)
    for a in arms:
        cell = a.substeps[2]
        worse[cell.key] = {**better[cell.key], "max_position_error": 1e3}
    bad = claims.small_steps(with_metrics(steps, worse))
    assert bad.kind == "fails"
    assert "verlet jakobsen not on error at n = 2" in bad.verdict
    assert "strain" not in bad.verdict


def test_step_costs_are_the_fit_of_both_arms(steps: Results):
    # walls laid exactly on c + s (n - 1) and c + i (n - 1): the fit returns c, s and i
    a = arms_of(steps)["verlet jakobsen"]
    c, s, i = 1e-4, 3e-5, 2e-5
    walls = {k: {"wall_per_sim_second": c + s * (n - 1)} for n, k in keys(a.substeps)}
    walls |= {k: {"wall_per_sim_second": c + i * (n - 1)} for n, k in keys(a.iterations)}
    fit = claims.step_costs(arms_of(with_metrics(steps, walls))["verlet jakobsen"])
    assert fit == pytest.approx((c, s, i), rel=1e-9)


def keys(arm: dict[int, CellRecord]) -> list[tuple[int, str]]:
    return [(n, cell.key) for n, cell in arm.items()]


def test_small_steps_compares_at_equal_wall_time(steps: Results):
    # sweeps made nearly free (1e-9 s against 1e-4 s a substep): each n x 1 run meets the
    # best 1 x m run of the ladder, and 1 x 40's strain (converged sweeps) is below the
    # substeps' until n = 40
    a = arms_of(steps)["verlet jakobsen"]
    walls = {k: {"wall_per_sim_second": 1e-3 + 1e-4 * (n - 1)} for n, k in keys(a.substeps)}
    walls |= {k: {"wall_per_sim_second": 1e-3 + 1e-9 * (n - 1)} for n, k in keys(a.iterations)}
    changed = with_metrics(steps, walls)
    b = arms_of(changed)["verlet jakobsen"]
    for n in [n for n in b.substeps if n > 1]:  # n = 1 is the run both arms share
        assert claims.budget_rival(b, n, "max_strain").key == a.iterations[40].key, n
    verdict = claims.small_steps(changed).verdict
    assert re.search(r"verlet jakobsen not on strain at n = 2, 10, 20(?!, 40)", verdict), verdict


def challenge_cells(results: Results) -> dict[str, CellRecord]:
    return {
        claims.challenge_name(c): c
        for c in results.group(claims.CHALLENGE)
        if not c.is_truth and c.failure is None
    }


def test_xpbd_substeps_lose_energy_where_shake_keeps_it(steps: Results):
    cells = challenge_cells(steps)
    xpbd, shake = cells["verlet xpbd x 50 substeps"], cells["verlet shake-direct x 50 substeps"]
    # the projection removes the velocity along the links: position-based steps dissipate
    assert xpbd.value("energy_drift") < 0
    # SHAKE is symplectic: an O(h^2) bounded energy error at h = 1/3000 s (measured 3.7e-5,
    # against 0.40 for XPBD, which an independent substep loop of Muller's reproduced:
    # -0.41); a hundredth is a wide margin
    assert shake.value("energy_error_max") < 0.01 * xpbd.value("energy_error_max")


def test_challenge_verdict_follows_the_cells(steps: Results):
    cells = challenge_cells(steps)
    xpbd = cells["verlet xpbd x 50 substeps"]
    best = {
        xpbd.key: {
            "predictability_horizon": 10.0,
            "max_position_error": 1e-12,
            "energy_error_max": 1e-15,
        }
    }
    c = claims.pendulum_challenge(with_metrics(steps, best))
    assert c.kind == "holds" and c.figure == claims.CHALLENGE
    rk4 = cells["mujoco rk4"]
    tie = {**best, rk4.key: {"energy_error_max": 1e-16}}  # RK4 better on energy only
    c = claims.pendulum_challenge(with_metrics(steps, tie))
    assert c.kind == "partly" and c.verdict.endswith("(behind mujoco rk4 on energy error)")


def test_challenge_evidence_quotes_the_stored_metrics(steps: Results):
    c = claims.pendulum_challenge(steps)
    for name, cell in challenge_cells(steps).items():
        if cell.status == "ok":
            horizon = fmt(cell.value("predictability_horizon"))
            assert f"{name}: horizon {horizon} s" in c.evidence


def without(results: Results, group: str, leave_out) -> Results:
    """``results`` without the cells of ``group`` that ``leave_out`` picks."""
    kept = tuple(c for c in results.cells if not (group in c.groups and leave_out(c)))
    return replace(results, cells=kept)


# the arms specs/small_steps.toml runs: n = 1, 2, 10, 20, 40 substeps x 1 iteration and
# 1 step x n iterations, verlet jakobsen and xpbd, on the 5-link chain
ARM_LEFT_OUT = {
    "substeps": (
        lambda c: int(c.settings.get("substeps", 1)) > 1,
        "n substeps x 1 iteration (verlet, method = {m}, iterations = 1, substeps = 2, 10, 20, 40)",
    ),
    "iterations": (
        lambda c: int(c.settings.get("substeps", 1)) == 1 and c.iterations > 1,
        "1 step x n iterations (verlet, method = {m}, substeps = 1, iterations = 2, 10, 20, 40)",
    ),
}


@pytest.mark.parametrize("arm", list(ARM_LEFT_OUT), ids=["no-substep-arm", "no-iteration-arm"])
def test_a_small_steps_group_without_an_arm_names_the_runs_it_lacks(steps: Results, arm: str):
    leave_out, words = ARM_LEFT_OUT[arm]
    results = without(steps, claims.SMALL_STEPS, leave_out)
    c = claims.small_steps(results)
    assert c.kind == "incomplete" and c.verdict == "not measured"
    assert "the 'small-steps' group lacks the runs the verdict needs" in c.evidence
    for method in ("jakobsen", "xpbd"):
        assert f"links 5, mass 0.1) verlet {method}: {words.format(m=method)}" in c.evidence
    # a row of the claims table (the spec meant to measure it), not the unmeasured line,
    # which the page reduces to one sentence when no claim is measured
    rows, unmeasured = claims.tutorial_claims(results)
    assert any(words.format(m="xpbd") in r.evidence for r in rows)
    assert not any(words.format(m="xpbd") in line for line in unmeasured)


def test_a_small_steps_verdict_names_the_label_it_could_not_judge(steps: Results):
    # xpbd's n x 1 arm left out: the verdict stands on jakobsen's arms, and says so
    leave_out, words = ARM_LEFT_OUT["substeps"]
    c = claims.small_steps(
        without(steps, claims.SMALL_STEPS, lambda c: "xpbd" in c.label and leave_out(c))
    )
    assert c.kind not in ("missing", "incomplete")
    assert "not measured, for want of runs: chain (angle 90" in c.evidence
    assert f"verlet xpbd: {words.format(m='xpbd')}" in c.evidence
    assert "verlet jakobsen: n substeps" not in c.evidence


@pytest.mark.parametrize(
    "left_out, needed",
    [
        (
            "verlet xpbd",
            "a position-based run (verlet, method = xpbd, iterations = 1, substeps = 50",
        ),
        ("classical", "a classical run (verlet, method = shake, solver = direct; or mujoco"),
    ],
    ids=["no-xpbd", "no-classical"],
)
def test_a_challenge_without_one_side_names_the_run_it_lacks(
    steps: Results, left_out: str, needed: str
):
    def pick(c: CellRecord) -> bool:
        xpbd = c.settings.get("method") == "xpbd"
        return xpbd if left_out == "verlet xpbd" else not xpbd and not c.is_truth

    c = claims.pendulum_challenge(without(steps, claims.CHALLENGE, pick))
    assert c.kind == "incomplete"
    assert "chain (angle 90, link_length 0.3, links 3, mass 1), dt = 1/60 s: " + needed in (
        c.evidence
    )


def test_an_integrators_group_without_euler_names_the_runs_it_lacks(results: Results):
    # specs/claims.toml: verlet shake at dt = 1/240, 1/30, 1/15 s under three integrators
    c = claims.stable_vs_euler(
        without(results, "integrators", lambda c: c.settings.get("integrator") == "euler")
    )
    assert c.kind == "incomplete"
    assert (
        "pendulum (amplitude 60, length 1, mass 1): verlet, method = shake, integrator = "
        "euler, at dt = 1/15, 1/30, 1/240 s" in c.evidence
    )


# specs/claims.toml's groups with some runs left out, and the runs each claim then names
TUTORIAL_LEFT_OUT = {
    "second_order": (
        "dt-ladder",
        lambda c: c.dt < 1 / 100,  # 1/60 s only: no ladder (and no order rows, below)
        "pendulum (amplitude 60, length 1, mass 1): verlet, method = shake at 3 or more dt "
        "(it ran at 1/60 s)",
    ),
    "iterations_words": (
        "iterations",
        lambda c: c.iterations >= claims.STIFF_ITERATIONS,
        "chain (angle 90, link_length 0.1, links 5, mass 0.1): verlet, method = xpbd, "
        "iterations = 10",
    ),
    "damping_words": (
        "damping",
        lambda c: c.settings.get("damping") == 0.95,
        "pendulum (amplitude 60, length 1, mass 1): verlet, method = shake, damping = 0.99, "
        "0.95, at dt = 1/60, 1/240 s",
    ),
}


@pytest.mark.parametrize("check", list(TUTORIAL_LEFT_OUT))
def test_a_tutorial_group_lacking_runs_names_them(results: Results, check: str):
    group, leave_out, needed = TUTORIAL_LEFT_OUT[check]
    partial = replace(without(results, group, leave_out), derived=())
    c = getattr(claims, check)(partial)
    assert c.kind == "incomplete" and f"the '{group}' group lacks the runs" in c.evidence
    assert needed in c.evidence


def test_field_claims_are_rows_and_the_tutorials_not_measured(small_steps_report: Path):
    measured, unmeasured = claims.tutorial_claims(load_results(small_steps_report))
    assert [c.figure for c in measured] == [claims.SMALL_STEPS, claims.CHALLENGE]
    assert len(unmeasured) == 6  # the tutorial's six: their groups are not in this spec
    text = (small_steps_report / "index.html").read_text()
    for c in measured:
        assert c.verdict.replace("'", "&#x27;") in text
        assert f"figures/{c.figure}.png" in text


@pytest.mark.parametrize("name", [claims.SMALL_STEPS, claims.CHALLENGE])
def test_field_claim_figures_draw_each_label(small_steps_report: Path, name: str):
    with Image.open(small_steps_report / "figures" / f"{name}.png") as img:
        px = np.asarray(img.convert("RGB")).reshape(-1, 3).astype(int)
    label = "verlet jakobsen" if name == claims.SMALL_STEPS else "mujoco rk4"
    near = np.abs(px - rgb(figures.colour(label))).max(axis=1) <= 12  # antialiasing margin
    assert near.sum() > 300  # lines in the panels, not only the legend swatch


def test_a_map_leaves_the_pairs_never_run_blank(small_steps_report: Path):
    # the arms are n x 1 and 1 x n: the map of iterations x substeps has no n x m run, and
    # none of the fixture's runs failed, so no cell may wear the "failed" colour
    path = small_steps_report / "figures" / "small-steps-map-iterations-substeps.png"
    with Image.open(path) as img:
        px = np.asarray(img.convert("RGB")).reshape(-1, 3).astype(int)
    failed = np.abs(px - rgb(sweep_figures.STABILITY_COLOURS["failed"])).max(axis=1) <= 6
    assert failed.sum() < 2000  # the legend's swatch alone (734 px); a map cell is ~7000
    stable = np.abs(px - rgb(sweep_figures.STABILITY_COLOURS["stable"])).max(axis=1) <= 6
    assert stable.sum() > 2000  # the arms' cells are drawn
