"""`verlet-bench bench`: its arithmetic (same-repeat ratios, the cheapest qualifying
configuration, the nearest miss, the goals, the JSON and the tables) on a synthetic result
whose figures follow by hand (tests/experiments/bench_result.py); one tiny real kernel
measurement; the physics the verdicts rest on; the usage errors. Timings are never
asserted: the machine is shared and noisy."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from experiments import bench
from experiments.bench_text import report
from tests.experiments import bench_result as syn
from verlet_bench.cli import main

# the same-repeat ratios and medians below are exact up to float rounding of the inputs
REL = 1e-12


@pytest.fixture(scope="module")
def result() -> dict:
    return syn.result()


@pytest.fixture(scope="module")
def text(result) -> list[str]:
    return report(result).splitlines()


def by(rows, key, value):
    return next(r for r in rows if r[key] == value)


# ---------------------------------------------------------------- kernels


def test_kernel_ratios_are_medians_of_same_repeat_ratios(result):
    kernels = result["kernels"]
    assert [k["label"] for k in kernels] == [row[0] for row in bench.kernel_rows(10)]
    ref = by(kernels, "label", "jakobsen sequential")
    assert ref["ratio_to_sequential"] == 1.0
    assert ref["ratio_to_floor"] == pytest.approx(30 / 23.5, rel=REL)
    other = by(kernels, "label", "xpbd coloured")
    assert other["ns_per_constraint_iteration"] == 50.0
    # median of [1.5, 3, 2.5, 1, 2], not the ratio of medians 50 / 30
    assert other["ratio_to_sequential"] == pytest.approx(2.0, rel=REL)
    assert other["ns_per_constraint_projection"] == pytest.approx(500.0, rel=REL)
    assert other["projection_ratio_to_jakobsen"] == pytest.approx(2.0, rel=REL)
    direct = by(kernels, "kernel", "shake-direct")
    assert direct["ratio_to_floor"] == 2.0  # 47 / 23.5
    assert direct["ratio_to_sequential"] == pytest.approx(2.35, rel=REL)  # 47 / 20
    assert direct["ns_per_constraint_projection"] == pytest.approx(141.0, rel=REL)  # 47 x 3
    # per repeat: 3 iterations / 10 jakobsen sweeps of the same repeat: 0.3 x 2.35
    assert direct["projection_ratio_to_jakobsen"] == pytest.approx(0.705, rel=REL)


def test_a_real_kernel_measurement_gives_finite_figures():
    cfg = replace(bench.QUICK, kernel_links=10, kernel_seconds=0.002)
    rows = bench.measure_kernels(cfg, lambda _: None)
    assert [r["label"] for r in rows] == [row[0] for row in bench.kernel_rows(cfg.kernel_sweeps)]
    for r in rows:
        assert len(r["ns_repeats"]) == cfg.repeats
        assert all(np.isfinite(x) and x > 0 for x in r["ns_repeats"])
        if r["kernel"] == "shake-direct":
            # Newton converges quadratically from a one-substep prediction (measured 2)
            assert 1 <= r["iterations_per_projection"] <= 5
        else:
            assert r["iterations_per_projection"] == cfg.kernel_sweeps  # none skipped


# ---------------------------------------------------------------- wall time per sim second


def test_speed_ratios_are_medians_of_same_repeat_ratios(result):
    rows = {r["label"]: r for r in result["speed"]}
    assert list(rows) == [r.label for r in bench.speed_runs()]
    assert rows["verlet jakobsen"]["ratio_to_verlet"] == 1.0
    other = rows["pymunk"]
    assert other["wall_per_sim_second"] == pytest.approx(0.4, rel=REL)
    # median of [3, 2, 5, 1, 4]; the ratio of medians would be 0.4 / 0.15
    assert other["ratio_to_verlet"] == pytest.approx(3.0, rel=REL)
    assert other["wall_repeats"] == syn.SPEED_OTHER
    assert "wall_per_sim_second" not in rows[syn.UNSUPPORTED]


@pytest.mark.parametrize(
    "strain, blew_up_at, expect",
    [
        (0.001, None, "ok"),
        (0.02, None, "stretched"),
        (10.0, None, "exploded"),
        (0.0, 0.5, "blew up at 0.5 s"),
    ],
    ids=["ok", "stretched", "exploded", "blew-up"],
)
def test_a_row_state_follows_strain_and_blow_up(strain, blew_up_at, expect):
    assert bench.state(blew_up_at, strain, limit=0.01) == expect


def test_wall_per_sim_second_counts_only_the_time_reached():
    times = np.arange(3) * 0.25
    traj = bench.verlet.Trajectory(times, np.zeros((3, 2, 2)), None, 0.2, blew_up_at=0.5)
    assert bench.wall_per_sim_second(traj, 0.25, 8) == pytest.approx(0.4)  # 0.2 s / 0.5 s
    whole = replace(traj, blew_up_at=None)
    assert bench.wall_per_sim_second(whole, 0.25, 8) == pytest.approx(0.1)  # 0.2 s / 2 s


# ---------------------------------------------------------------- cost at equal accuracy


def test_search_candidates_run_cheapest_first():
    cfg = bench.QUICK
    pymunk = next(s for s in bench.SEARCHES if s.name == "pymunk")
    runs = pymunk.candidates(cfg)
    cost = [r.kwargs["substeps"] * (r.kwargs["iterations"] + 10) for r in runs]
    assert cost == sorted(cost)
    assert len(runs) == len(cfg.substeps_grid) * len(cfg.iterations_grid)
    assert runs[0].label == "pymunk dt=1/240 it=10"
    rk4 = next(s for s in bench.SEARCHES if s.name == "mujoco rk4")
    assert [r.kwargs["substeps"] for r in rk4.candidates(cfg)] == list(cfg.substeps_grid)


def test_the_search_stops_at_the_first_qualifying_candidate():
    calls: list[str] = []
    s = next(s for s in bench.SEARCHES if s.name == "pymunk")
    out = bench.search_one(s, syn.CFG, syn.MODEL, syn.TRUTH, syn.stand_in(syn.PYMUNK, calls))
    assert calls == list(syn.PYMUNK)  # costs 20, 40, 60: nothing after the third
    assert out["found"]["label"] == "pymunk dt=1/240 it=50"
    assert [t["ok"] for t in out["tried"]] == [False, False, True]
    first = out["tried"][0]  # strain 2 % > 1 %; error 1.1 cm > 1 cm
    assert first["max_strain"] == pytest.approx(0.02, rel=1e-9)
    assert first["max_error"] == pytest.approx(0.011, rel=1e-9)
    assert out["tried"][1]["wall_once"] == 0.9  # 0.9 s over the whole simulated second
    assert "stopped" not in out and "closest" not in out


def test_a_candidate_that_blew_up_never_qualifies():
    blew = {"mujoco rk4 dt=1/240": syn.Outcome(0.0, 0.0, wall=0.2, blew_up_at=0.5)}
    out = syn.search("mujoco rk4", blew)
    first = out["tried"][0]
    assert not first["ok"] and first["blew_up_at"] == 0.5
    assert first["wall_once"] == pytest.approx(0.4)  # 0.2 s over the 0.5 s reached


def test_without_a_qualifying_candidate_the_nearest_miss_is_kept():
    out = syn.search("mujoco rk4", syn.RK4_MISSES)
    assert out["stopped"] == "none found in the searched grid"
    assert "found" not in out and len(out["tried"]) == len(syn.RK4_MISSES)
    # the smallest worst ratio to a limit, 1.5 (strain 1.5 %), beats the least strain
    # (dt=1/480, error ratio 3) and the least error (dt=1/1920, strain ratio 1.55)
    assert out["closest"]["label"] == "mujoco rk4 dt=1/960"


def test_a_spent_budget_stops_the_search_before_any_run():
    out = syn.search("pymunk", syn.PYMUNK, replace(syn.CFG, search_budget=-1.0))
    assert out["stopped"] == "search budget of -1 s spent"
    assert out["tried"] == [] and "closest" not in out


def test_accuracy_ratios_are_against_the_cheapest_verlet(result):
    acc = result["accuracy"][0]
    assert acc["links"] == 100
    assert acc["truths"] == {"point": {"source": "exact"}}  # positions are not written
    engines = {e["name"]: e for e in acc["engines"]}
    assert all("run" not in e for e in engines.values())
    # shake direct's median 0.03 beats jakobsen coloured's 0.045
    assert acc["best_verlet"] == "verlet shake direct"
    assert engines["verlet shake direct"]["ratio_to_best_verlet"] == 1.0
    # same-repeat ratios [0.5, 1.5, 2, 1.25, 1.5] and [15, 10, 20, 12.5, 10]
    assert engines["verlet jakobsen coloured"]["ratio_to_best_verlet"] == pytest.approx(1.5)
    assert engines["pymunk"]["ratio_to_best_verlet"] == pytest.approx(12.5)
    assert "ratio_to_best_verlet" not in engines["mujoco rk4"]  # none found, never timed
    assert acc["cheapest_peer_ratio"] == pytest.approx(12.5)
    assert result["accuracy"][1]["cheapest_peer_ratio"] is None  # no peer qualified


def test_goals_follow_the_ratios(result):
    g = result["goals"]
    assert g["direct_within_2x_of_floor"] == {"ratio": 2.0, "met": True}  # <= 2 is met
    seq = g["direct_within_2x_of_sequential_sweep"]
    assert seq["ratio"] == pytest.approx(2.35) and seq["met"] is False
    at100 = g["verlet_10x_cheaper_at_100_links"]
    assert at100["ratio"] == pytest.approx(12.5) and at100["met"] is True
    at1000 = g["verlet_10x_cheaper_at_1000_links"]
    assert at1000["ratio"] is None and at1000["met"] is None
    # the dearest failed peer run: rk4 at dt=1/3840, 2.0 s against the best verlet's 0.03
    assert at1000["dearest_failed_peer"] == "mujoco rk4 dt=1/3840"
    assert at1000["dearest_failed_ratio"] == pytest.approx(2.0 / 0.03)


# ---------------------------------------------------------------- JSON and tables


def test_the_result_survives_json(result):
    back = json.loads(json.dumps(result))
    assert report(back) == report(result)


def line_of(text: list[str], label: str, after: str = "") -> str:
    """The table line that starts with ``label`` followed by ``after`` (the next cell)."""
    return next(ln for ln in text if ln.startswith(label + "  ") and after in ln[len(label) :])


def test_the_kernel_table_prints_the_figures(text):
    ref = line_of(text, "jakobsen sequential").split()
    assert ref[2:] == ["30.0", "1.28", "1.00", "10.00", "300", "1.00"]  # 30/23.5 = 1.28
    direct = line_of(text, "shake direct (per newton it.)").split()
    assert direct[5:10] == ["47.0", "2.00", "2.35", "3.00", "141"]
    assert direct[10] in ("0.70", "0.71")  # 0.705, rounded either way in binary
    assert any("x floor" in ln and "x jak10" in ln for ln in text)


def test_the_speed_table_prints_the_figures(text):
    assert line_of(text, "pymunk", "10").split()[1:] == ["10", "0.4", "3.00", "10", "exploded"]
    assert line_of(text, "verlet xpbd ", "10").split()[-1] == "stretched"
    assert line_of(text, "mujoco euler").endswith("blew up at 0.5 s")
    assert line_of(text, syn.UNSUPPORTED).split()[2:] == ["10", "n/a", "n/a", "-", "unsupported"]


def test_the_accuracy_table_prints_found_and_missed(text):
    start = text.index(next(ln for ln in text if ln.startswith("   100 links, truth")))
    block = text[start : text.index(next(ln for ln in text if ln.startswith("   1000 links")))]
    pymunk = line_of(block, "pymunk").split()
    assert pymunk[1:] == ["dt=1/240", "it=50", "0.001", "0.005", "0.4", "12.5", "3", "tried"]
    rk4 = line_of(block, "mujoco rk4")
    assert rk4.split()[2:6] == ["none", "found", "0.015", "0.008"]  # the nearest miss's
    assert rk4.endswith("none found in the searched grid; nearest dt=1/960")
    # the last line before the blank one that separates the sizes
    assert block[-2].endswith("best verlet: verlet shake direct; cheapest peer / best verlet: 12.5")


def test_the_goal_lines_say_met_or_not(text):
    goals = text[text.index("GOALS (ratios from this run)") :]
    assert "   direct within 2x of floor: 2 -> met" in goals
    assert "   direct within 2x of sequential sweep: 2.35 -> NOT met" in goals
    assert "   verlet 10x cheaper at 100 links: 12.5 -> met" in goals
    assert any("1000 links: - -> not measurable" in ln for ln in goals)
    assert any("mujoco rk4 dt=1/3840, failed at 66.7x" in ln for ln in goals)


# ---------------------------------------------------------------- physics of the verdicts


@pytest.mark.parametrize("label", ["pybullet multibody", "mujoco euler", "mujoco rk4"])
def test_reduced_coordinates_hold_the_link_lengths(label):
    run = next(r for r in bench.speed_runs() if r.label == label)
    model = bench.rope(10)
    traj = bench.simulate(run, model, bench.QUICK.dt, bench.QUICK.steps)
    # joint coordinates keep every link length by construction: rounding only
    assert model.strain(traj.positions).max() < 1e-12


def test_direct_shake_on_100_links_needs_half_the_bench_dt():
    # Stormer-SHAKE is explicit in the transverse waves: 100 links need h < ~1/330 s, so
    # 1/240 fails and 1/480 holds the direct solve's 1e-10 tolerance
    model, cfg = bench.rope(100), bench.QUICK
    strains = {}
    for substeps in (1, 2):
        traj = bench.simulate(
            bench.make_run("verlet", "direct", substeps=substeps, **bench.DIRECT),
            model,
            cfg.dt,
            cfg.steps,
        )
        strain = float(model.strain(traj.positions).max())
        strains[substeps] = bench.state(traj.blew_up_at, strain, cfg.strain_limit), strain
    assert strains[1][0] != "ok"
    assert strains[2][0] == "ok" and strains[2][1] < 1e-9


# ---------------------------------------------------------------- usage errors


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--repeats", "3"], "--repeats: '3' must be at least 5"),
        (["--repeats", "five"], "--repeats: 'five' is not an integer"),
        (["--json", "."], "--json: '.' is a folder, not a file"),
    ],
    ids=["too-few-repeats", "repeats-not-integer", "json-is-a-folder"],
)
def test_bad_options_give_one_line(argv, message, capsys):
    assert main(["bench", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"verlet-bench: error: {message}")
    assert "\n" not in err
