"""`verlet-bench bench`: its arithmetic (same-repeat ratios with their spreads, the verdict
words, the cheapest qualifying configuration, the nearest miss, the goals, the JSON, the
tables and docs/BENCH.md's Markdown) on a synthetic result whose figures follow by hand
(tests/experiments/bench_result.py); one tiny real kernel measurement; the floor kernel's
physics; the physics the verdicts rest on; the usage errors. Timings are never asserted:
the machine is shared and noisy."""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import verlet
from experiments import bench, bench_reference, bench_runs, bench_search
from experiments.bench_config import QUICK, BenchConfig, cloth_config
from experiments.bench_doc import markdown
from experiments.bench_floor import floor_sweeps
from experiments.bench_stats import MET, NOISE, NOT_MET, UNMEASURED, ratio_spread, spread, verdict
from experiments.bench_text import deeper_lines, report
from tests.experiments import bench_result as syn
from verlet.projections import project_jakobsen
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


# ---------------------------------------------------------------- spreads and verdicts


def test_a_spread_is_the_percentiles_of_the_per_repeat_values():
    # numpy's linear rule on 5 sorted values: p10 = s0 + 0.4 (s1 - s0), p90 = s3 + 0.6 (s4 - s3)
    out = spread([5.0, 1.0, 3.0, 2.0, 4.0])
    assert (out["median"], out["min"], out["max"]) == (3.0, 1.0, 5.0)
    assert out["low"] == pytest.approx(1.4, rel=REL) and out["high"] == pytest.approx(4.6, rel=REL)
    assert out["repeats"] == [5.0, 1.0, 3.0, 2.0, 4.0]


def test_a_ratio_spread_divides_repeat_by_repeat():
    # [3, 2, 5, 1, 4]: median 3, while the ratio of the medians would be 0.4 / 0.15
    out = ratio_spread(syn.SPEED_OTHER, syn.SPEED_REF)
    assert out["median"] == pytest.approx(3.0, rel=REL)
    with pytest.raises(ValueError, match=r"\(5,\) repeats against \(4,\)"):
        ratio_spread([1.0] * 5, [1.0] * 4)


def test_a_run_of_no_time_is_left_out_of_a_spread():
    out = ratio_spread([1.0, 2.0, 3.0], [1.0, 0.0, 1.0])  # 2 / 0 is no ratio
    assert out["median"] == 2.0 and out["repeats"][1] == float("inf")


@pytest.mark.parametrize(
    "low, high, goal, at_least, word",
    [
        (10.0, 15.0, 10.0, True, MET),  # the whole spread at or above the goal
        (9.4, 15.0, 10.0, True, NOISE),
        (5.0, 9.9, 10.0, True, NOT_MET),
        (0.5, 1.1, 1.1, False, MET),  # the whole spread at or below the goal
        (1.0, 1.12, 1.1, False, NOISE),
        (1.2, 2.8, 1.1, False, NOT_MET),
        (float("nan"), float("nan"), 10.0, True, UNMEASURED),
    ],
    ids=["above", "straddles", "below", "at-most-met", "at-most-noise", "at-most-not", "empty"],
)
def test_the_verdict_follows_the_whole_spread(low, high, goal, at_least, word):
    ratio = {"median": (low + high) / 2, "low": low, "high": high}
    assert verdict(ratio, goal, at_least) == word


# ---------------------------------------------------------------- kernels


def test_kernel_ratios_are_medians_of_same_repeat_ratios(result):
    kernels = result["kernels"]["rows"]
    assert [k["label"] for k in kernels] == [row[0] for row in bench.kernel_rows(10)]
    ref = by(kernels, "label", "jakobsen sequential")
    assert ref["ratio_to_sequential"]["median"] == 1.0
    # to the floor sample before each: [1, 1, 1, 1, 1.2]
    floor = ref["ratio_to_floor"]
    assert (floor["median"], floor["low"]) == (1.0, 1.0)
    assert floor["high"] == pytest.approx(1.12, rel=REL)
    other = by(kernels, "label", "xpbd sequential")
    assert other["ns_per_constraint_iteration"] == 50.0
    # median of [1.5, 3, 2.5, 1, 2], not the ratio of medians 50 / 30
    assert other["ratio_to_sequential"]["median"] == pytest.approx(2.0, rel=REL)
    low_high = (other["ratio_to_floor"]["low"], other["ratio_to_floor"]["high"])
    assert other["ratio_to_floor"]["median"] == pytest.approx(2.4, rel=REL)
    assert low_high == pytest.approx((1.2, 2.8), rel=REL)
    assert other["ns_per_constraint_projection"] == pytest.approx(500.0, rel=REL)
    assert other["projection_ratio_to_jakobsen"]["median"] == pytest.approx(2.0, rel=REL)
    direct = by(kernels, "kernel", "shake-direct")
    d_floor = direct["ratio_to_floor"]
    assert (d_floor["median"], d_floor["low"], d_floor["high"]) == pytest.approx((2.35, 1.9, 2.5))
    assert direct["ratio_to_sequential"]["median"] == pytest.approx(2.35, rel=REL)  # 47 / 20
    assert direct["ns_per_constraint_projection"] == pytest.approx(141.0, rel=REL)  # 47 x 3
    # per repeat: 3 iterations / 10 jakobsen sweeps of the same repeat: 0.3 x 2.35
    assert direct["projection_ratio_to_jakobsen"]["median"] == pytest.approx(0.705, rel=REL)


def test_the_floor_kernel_is_a_sequential_projection_down_the_chain():
    # the floor must do a projection's whole work, or it would be no floor: on a chain in
    # index order it is project_jakobsen, operation for operation (bit for bit)
    model = bench.rope(20)
    rng = np.random.default_rng(7)
    x0 = model.positions + rng.normal(0.0, 0.01, model.positions.shape)
    x0[0] = model.positions[0]  # the pin
    a, b = x0.copy(), x0.copy()
    # writable copies, the kernels' usual argument types (read-only ones compile anew)
    w, i, j, rest = (a.copy() for a in (model.inverse_masses, model.i, model.j, model.rest))
    assert floor_sweeps(a, w, rest.copy(), 30) == 30
    project_jakobsen(b, w, i, j, rest, np.zeros(i.shape[0], np.int64), 30)
    np.testing.assert_array_equal(a, b)
    # Gauss-Seidel sweeps converge on a chain: 30 of them take a 1e-2 m jitter of 5 cm
    # links far below its start (measured 1e-6; a tenth of the start is the bound)
    assert model.strain(a[None]).max() < 0.1 * model.strain(x0[None]).max()
    assert np.array_equal(a[0], model.positions[0])  # the pinned end never moves


def test_a_real_kernel_measurement_gives_finite_figures():
    cfg = replace(QUICK, kernel_links=10, kernel_seconds=0.002, kernel_repeats=5)
    out = bench.measure_kernels(cfg, lambda _: None)
    rows = out["rows"]
    assert [r["label"] for r in rows] == [row[0] for row in bench.kernel_rows(cfg.kernel_sweeps)]
    floor = out["floor"]["ns_per_constraint_iteration"]
    assert len(floor["repeats"]) == cfg.kernel_repeats * len(rows)  # one before each kernel
    assert np.isfinite(floor["median"]) and floor["median"] > 0
    for r in rows:
        assert len(r["ns_repeats"]) == len(r["floor_ns_repeats"]) == cfg.kernel_repeats
        assert all(np.isfinite(x) and x > 0 for x in r["ns_repeats"])
        assert r["ratio_to_floor"]["low"] <= r["ratio_to_floor"]["median"]
        assert r["ratio_to_floor"]["median"] <= r["ratio_to_floor"]["high"]
        if r["kernel"] == "shake-direct":
            # Newton converges quadratically from a one-substep prediction (measured 2)
            assert 1 <= r["iterations_per_projection"] <= 5
        else:
            assert r["iterations_per_projection"] == cfg.kernel_sweeps  # none skipped


# ---------------------------------------------------------------- wall time per sim second


def test_speed_ratios_are_medians_of_same_repeat_ratios(result):
    rows = {r["label"]: r for r in result["speed"]}
    assert list(rows) == [r.label for r in bench.speed_runs()]
    assert rows["verlet jakobsen"]["ratio_to_verlet"]["median"] == 1.0
    other = rows["pymunk"]
    assert other["wall_per_sim_second"] == pytest.approx(0.4, rel=REL)
    # median of [3, 2, 5, 1, 4]; the ratio of medians would be 0.4 / 0.15
    ratio = other["ratio_to_verlet"]
    assert (ratio["median"], ratio["low"], ratio["high"]) == pytest.approx((3.0, 1.4, 4.6))
    assert other["wall_repeats"] == syn.SPEED_OTHER
    # the readout and the setup are their own columns, outside the ratio
    assert other["readout_per_sim_second"] == 0.05 and other["setup_seconds"] == 0.02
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
    assert bench_runs.wall_per_sim_second(traj, 0.25, 8) == pytest.approx(0.4)  # 0.2 s / 0.5 s
    whole = replace(traj, blew_up_at=None)
    assert bench_runs.wall_per_sim_second(whole, 0.25, 8) == pytest.approx(0.1)  # 0.2 s / 2 s


def test_the_timed_region_is_the_adapters_stepping_alone():
    times = np.arange(3) * 0.25
    info = {"step_seconds": 0.15, "readout_seconds": 0.05}
    traj = bench.verlet.Trajectory(times, np.zeros((3, 2, 2)), None, 0.2, info=info)
    assert bench_runs.split_seconds(traj) == (0.15, 0.05)
    assert bench_runs.wall_per_sim_second(traj, 0.25, 8) == pytest.approx(0.075)  # 0.15 s / 2 s
    # verlet's compiled call has no split: all of it is stepping, no readout
    plain = replace(traj, info={})
    assert bench_runs.split_seconds(plain) == (0.2, 0.0)


@pytest.mark.parametrize(
    "label", ["pymunk", "pybullet multibody", "pybullet-p2p", "mujoco euler", "newton-xpbd"]
)
def test_the_peers_time_their_readout_apart(label):
    run = next(r for r in bench.speed_runs() if r.label == label)
    into = bench.new_timings()
    traj = bench.timed(run, bench.rope(10), QUICK.dt, 24, into)
    step, readout = bench_runs.split_seconds(traj)
    # both parts were timed; the stepping is no more than the engine's own timed loop
    assert step > 0 and readout > 0 and step <= traj.wall_seconds
    assert into["step"] == [step / (24 * QUICK.dt)]
    assert into["setup"][0] >= 0


def test_a_timing_sample_is_the_least_of_its_runs_over_its_wall_time(monkeypatch):
    # each stand-in run takes 2 ms of real time and reports 3, 1 or 2 ms of stepping (in
    # turn) over the whole 0.1 s: a 20 ms sample is about 10 runs (sleep overshoots:
    # fewer, not more), one figure per sample, the least of its runs' (the 1 ms one)
    calls = []

    def simulate(run, model, dt, steps):
        calls.append(run.label)
        time.sleep(0.002)
        times = np.arange(steps + 1) * dt
        wall = (3e-3, 1e-3, 2e-3)[(len(calls) - 1) % 3]
        return verlet.Trajectory(times, np.zeros((steps + 1, 2, 2)), None, wall)

    monkeypatch.setattr(bench_runs, "simulate", simulate)
    into = bench.new_timings()
    run = bench.speed_runs()[0]
    bench.timed(run, syn.MODEL, 0.01, 10, into, min_sample=0.02)
    assert 2 <= len(calls) <= 10
    assert into["step"] == [pytest.approx(1e-3 / 0.1)] and len(into["setup"]) == 1
    n = len(calls)
    bench.timed(run, syn.MODEL, 0.01, 10, into)  # no min_sample: one run, as it came
    assert len(calls) == n + 1 and len(into["step"]) == 2


# ---------------------------------------------------------------- cost at equal accuracy


def test_newton_is_searched_like_every_peer():
    # iterations from 1 (and VBD's spring stiffness), the step bisected like the others;
    # the rounding twin is the report's evidence, not part of a timed run
    by_name = {s.name: s for s in bench_search.SEARCHES}
    assert by_name["newton-xpbd"].axes == ("iterations",)
    assert by_name["newton-vbd"].axes == ("rigid_compliance", "iterations")
    for name in ("newton-xpbd", "newton-vbd"):
        assert ("rounding_twin", False) in by_name[name].base
    assert bench.machine()["newton_device"] in ("cpu", "cuda:0")


def pybullet_search() -> bench_search.Search:
    return next(s for s in bench_search.SEARCHES if s.name == "pybullet multibody")


@pytest.mark.parametrize(
    "hz, substeps, outer_hz",
    [(120, 1, 120), (311, 1, 311), (700, 2, 350), (1000, 4, 250)],
    ids=["coarser", "between", "two-substeps", "four-substeps"],
)
def test_a_rate_above_the_bench_dt_runs_as_substeps_of_a_recorded_step(hz, substeps, outer_hz):
    run = pybullet_search().run((), hz, QUICK)
    assert (run.kwargs["substeps"], run.hz) == (substeps, outer_hz)
    assert run.label == f"pybullet multibody dt=1/{substeps * outer_hz}"
    # the record stays between 1/480 and 1/240 s (or the run's own coarser step)
    assert bench_runs.outer(run, QUICK) == (1 / outer_hz, outer_hz)


def test_every_engine_searches_its_settings_from_one_iteration():
    variants = {s.name: s.variants(QUICK) for s in bench_search.SEARCHES}
    assert variants["pymunk"] == [(("iterations", it),) for it in QUICK.iterations_grid]
    assert QUICK.iterations_grid[0] == 1 and bench.BenchConfig().iterations_grid[0] == 1
    assert [dict(v)["integrator"] for v in variants["mujoco"]] == ["euler", "implicitfast", "rk4"]
    assert [dict(v)["tolerance"] for v in variants["verlet shake direct"]] == [1e-4, 1e-10]
    assert variants["pybullet multibody"] == [()]


def test_mujoco_searches_its_pin_builds_on_the_cloth_only():
    # the bench rope hangs from one pin (nothing to hold either way); the cloth hangs
    # from two, which MuJoCo builds as the world or as bobs held by connect equalities
    assert np.count_nonzero(bench_runs.rope(10).pinned) == 1
    net = bench_runs.net(10)
    assert np.count_nonzero(net.pinned) == 2
    (rope_search,) = [s for s in bench_search.SEARCHES if s.name == "mujoco"]
    (net_search,) = [s for s in bench_search.NET_SEARCHES if s.name == "mujoco"]
    assert "pins" not in rope_search.axes
    pins = {dict(v)["pins"] for v in net_search.variants(QUICK)}
    assert pins == {"world", "connect"}
    for value in sorted(pins):
        run = net_search.run((("integrator", "rk4"), ("pins", value)), 240, QUICK)
        assert run.label.endswith(f" rk4 pins={value}")
        traj = bench_runs.simulate(run, net, 1 / 240, 2)
        assert traj is not None and traj.settings["pins"] == value


@pytest.mark.parametrize(
    "threshold, tried_first",
    [(300, [240, 480]), (100, [240, 120, 60])],
    ids=["finer-than-240", "coarser-than-240"],
)
def test_the_boundary_is_bisected_on_either_side_of_the_bench_dt(threshold, tried_first):
    calls: list[str] = []
    ok = syn.Outcome(0.0, 0.001)
    out = syn.search("pybullet multibody", syn.from_rate(threshold, ok), calls=calls)
    rates = [t["hz"] for t in out["tried"]]
    assert rates[: len(tried_first)] == tried_first  # doubling or halving from 1/240 s
    assert all(t["ok"] == (t["hz"] >= threshold) for t in out["tried"])
    # the cheapest qualifying rate is within the resolution of the boundary
    found = out["found"]["hz"]
    assert threshold <= found <= threshold * syn.CFG.resolution
    (b,) = out["boundaries"]
    assert b["fails_hz"] < threshold <= b["qualifies_hz"] == found
    assert b["qualifies_hz"] / b["fails_hz"] <= syn.CFG.resolution
    assert len(rates) == len(set(rates))  # no rate tried twice
    # a qualifying run is run confirm_runs times, a failing one once
    assert len(calls) == len(rates) + (syn.CFG.confirm_runs - 1) * sum(
        t["ok"] for t in out["tried"]
    )
    assert out["found"]["wall_runs"] == [out["found"]["hz"] * 1e-6] * syn.CFG.confirm_runs


def test_a_search_seeded_from_the_size_before_finds_the_same_boundary_in_fewer_runs():
    # the boundary at 1/1500 s; from 1/240 s the search doubles five times before it
    # bisects, from a seed at 1/1400 s (the size before's boundary scaled) once
    ok = syn.Outcome(0.0, 0.001)
    rule = syn.from_rate(1500, ok)
    s = next(s for s in bench.SEARCHES if s.name == "pybullet multibody")
    cold = bench.search_one(s, syn.CFG, syn.MODEL, syn.TRUTH, syn.stand_in(rule, []))
    seeded = bench.search_one(
        s, syn.CFG, syn.MODEL, syn.TRUTH, syn.stand_in(rule, []), start={(): 1400}
    )
    for out in (cold, seeded):  # the boundary within the resolution, from either start
        assert 1500 <= out["found"]["hz"] <= 1500 * syn.CFG.resolution
    assert seeded["tried"][0]["hz"] == 1400
    assert len(seeded["tried"]) < len(cold["tried"])
    # the next size's seed: this boundary times the ratio of the sizes, within the grid
    (b,) = cold["boundaries"]
    assert bench.seeds([b], 0.5, syn.CFG) == {(): round(b["qualifies_hz"] * 0.5)}
    assert bench.seeds([b], 1e6, syn.CFG) == {(): syn.CFG.max_hz}
    assert bench.seeds([{"settings": {}, "qualifies_hz": None, "fails_hz": None}], 2, syn.CFG) == {}


def test_the_candidates_are_each_variants_boundary_near_the_cheapest():
    # pymunk_rule: 10 iterations qualify from 1/240 s (4.8 ms), 1 iteration from 1/480 s
    # (5.28 ms, within 2x), so both boundaries are candidates, each its variant's cheapest
    out = syn.search("pymunk", syn.pymunk_rule)
    cands = out["candidates"]
    assert out["found"]["label"] in cands
    assert {"pymunk dt=1/240 it=10", "pymunk dt=1/480 it=1"} <= set(cands)
    walls = {t["label"]: t["wall_once"] for t in out["tried"]}
    assert all(walls[k] <= syn.CFG.near * out["found"]["wall_once"] for k in cands)
    # the variant whose boundary costs more than near x the cheapest is left out
    far = [k for k, w in walls.items() if w > syn.CFG.near * out["found"]["wall_once"]]
    assert not set(far) & set(cands)


def test_the_bench_keeps_the_candidate_of_least_interleaved_median():
    # the search measured 1/240 s cheapest; timed interleaved, 1/480 s is: it is kept
    out = syn.search("pymunk", syn.pymunk_rule)
    cands = {("pymunk", k): run for k, run in out.pop("candidates").items()}
    each = {key: bench.new_timings() for key in cands}
    for (_, label), t in each.items():
        t["step"] += [1.0, 1.1, 0.9] if label.endswith("it=1") else [2.0, 2.0, 2.0]
    kept = bench.choose(out, cands, each)
    assert out["found"]["label"] == out["run"].label and out["found"]["label"].endswith("it=1")
    assert kept["step"] == [1.0, 1.1, 0.9]
    assert {s["label"]: s["wall_per_sim_second"] for s in out["selection"]}[
        out["found"]["label"]
    ] == pytest.approx(1.0)


def test_the_cheapest_measured_variant_wins_and_a_hopeless_one_stops():
    out = syn.search("pymunk", syn.pymunk_rule)
    # 10 iterations at 1/240 s (4.8 ms) beat 1 iteration at 1/480 s (5.28 ms)
    assert out["found"]["label"] == "pymunk dt=1/240 it=10"
    assert out["found"]["wall_once"] == pytest.approx(240 * 20e-6)
    one = next(b for b in out["boundaries"] if b["settings"] == {"iterations": 1})
    # bisecting 1 iteration between 1/240 and 1/480: 1/339 and 1/403 fail cheaper than
    # 4.8 ms; 1/440 fails at 4.84 ms, dearer than the best: finer can only cost more
    assert one["ended"] == "dearer than the cheapest found"
    one_rates = [t["hz"] for t in out["tried"] if t["settings"]["iterations"] == 1]
    assert one_rates == [240, 480, 339, 403, 440]


def test_the_variants_share_the_budget_by_cost():
    # nothing qualifies; a step costs 1 us with 1 iteration and 8 us with 10: after both
    # ran at 1/240 s, the pending run of least estimated cost goes first, so 1 iteration
    # goes up to CFG's finest rate before 10 iterations run again (their 1/480 s would
    # cost 3.84 ms, more than 1 iteration's 1/1920 s, 1.92 ms)
    def rule(hz, settings):
        return syn.Outcome(0.5, 0.5, wall=hz * (1 if settings["iterations"] == 1 else 8) * 1e-6)

    calls: list[str] = []
    syn.search("pymunk", rule, calls=calls)
    order = [(240, 1), (240, 10), (480, 1), (960, 1), (1920, 1), (480, 10), (960, 10), (1920, 10)]
    assert calls == [f"pymunk dt=1/{hz} it={it}" for hz, it in order]


def test_a_run_that_blew_up_never_qualifies_and_stops_nothing():
    def rule(hz, _settings):
        if hz < 960:  # blows up half-way, costing much per simulated second reached
            return syn.Outcome(0.0, 0.0, wall=0.2, blew_up_at=0.5)
        return syn.Outcome(0.0, 0.001, wall=hz * 1e-6)

    out = syn.search("pybullet multibody", rule)
    first = out["tried"][0]
    assert not first["ok"] and first["blew_up_at"] == 0.5
    assert first["wall_once"] == pytest.approx(0.4)  # 0.2 s over the 0.5 s reached
    assert 960 <= out["found"]["hz"] <= 960 * syn.CFG.resolution


def test_without_a_qualifying_run_the_nearest_miss_is_kept():
    out = syn.search("pybullet multibody", syn.pybullet_rule)
    assert out["stopped"] == "no variant qualifies within the searched rates"
    assert [t["hz"] for t in out["tried"]] == [240, 480, 960, 1920]  # up to CFG.max_hz
    assert out["boundaries"][0]["ended"] == "fails up to 1/1920 s"
    # the smallest worst ratio to a limit, 1.5 (strain 1.5 %), beats the least strain
    # (1/480, error ratio 3) and the least error (1/1920, strain ratio 1.55)
    assert out["closest"]["label"] == "pybullet multibody dt=1/960"
    first = out["tried"][0]  # strain 5 % > 1 %; error 3 cm > 1 cm
    assert first["max_strain"] == pytest.approx(0.05, rel=1e-9)
    assert first["max_error"] == pytest.approx(0.03, rel=1e-9)


def test_the_nearest_miss_went_the_whole_way():
    # 1/240 s blows up half-way with tiny strain and error up to then: no nearest miss
    misses = {240: (0.0, 0.001), 480: (0.02, 0.02), 960: (0.03, 0.03), 1920: (0.04, 0.04)}

    def rule(hz, _settings):
        blew = 0.5 if hz == 240 else None
        return syn.Outcome(*misses[hz], blew_up_at=blew)

    out = syn.search("pybullet multibody", rule)
    assert out["closest"]["label"] == "pybullet multibody dt=1/480"


def test_the_dearest_failed_peer_run_went_the_whole_way():
    # a peer run that blew up at 0.01 s cost 5 s per simulated second reached, a whole
    # failing run 1 s: the whole one is what the peer paid without qualifying
    tried = [
        {"label": "p early", "wall_once": 5.0, "blew_up_at": 0.01},
        {"label": "p whole", "wall_once": 1.0, "blew_up_at": None},
    ]
    engines = [
        {"name": "v", "engine": "verlet", "wall_per_sim_second": 0.1, "tried": []},
        {"name": "p", "engine": "pymunk", "tried": tried},
    ]
    acc = {"links": 1000, "cheapest_peer_ratio": None, "best_verlet": "v", "engines": engines}
    (goal,) = bench.goals({"kernels": {"rows": []}, "accuracy": [acc]})
    assert goal["verdict"] == UNMEASURED
    assert goal["dearest_failed_peer"] == "p whole"
    assert goal["dearest_failed_ratio"] == pytest.approx(10.0)  # 1 s / 0.1 s


def test_a_spent_budget_stops_the_search_before_any_run():
    out = syn.search("pymunk", syn.pymunk_rule, replace(syn.CFG, search_budget=-1.0))
    assert out["stopped"] == "search budget of -1 s spent"
    assert out["tried"] == [] and "closest" not in out


def test_a_run_its_variant_predicts_past_the_budget_is_not_started():
    # nothing qualifies; a run's stepping costs hz ms by its own record, while the
    # stand-ins spend next to no real time: after 1/960 s (0.96 s) the variant predicts
    # 1.92 s for 1/1920 s, which a 1.5 s budget does not start and a 2 s one does
    def rule(hz, _settings):
        return syn.Outcome(0.5, 0.5, wall=hz * 1e-3)

    calls: list[str] = []
    out = syn.search("pybullet multibody", rule, replace(syn.CFG, search_budget=1.5), calls)
    assert [t["hz"] for t in out["tried"]] == [240, 480, 960]
    assert out["stopped"].startswith("search budget of 1.5 s spent")
    assert "the next run (pybullet multibody dt=1/1920) would take about 1.92 s" in out["stopped"]
    full = syn.search("pybullet multibody", rule, replace(syn.CFG, search_budget=2.0))
    assert [t["hz"] for t in full["tried"]] == [240, 480, 960, 1920]


@pytest.mark.parametrize(
    "wall, runs", [(1.0, syn.CFG.confirm_runs), (6.0, 1)], ids=["short-confirmed", "long-once"]
)
def test_a_qualifying_run_is_confirmed_only_when_it_is_short(wall, runs):
    # confirm_below (5 s of stepping): a longer run averages the machine's busy moments
    # itself, and a repeat of it would cost the budget another run
    calls: list[str] = []
    rule = syn.from_rate(240, syn.Outcome(0.0, 0.001))
    out = syn.search(
        "pybullet multibody", lambda hz, s: replace(rule(hz, s), wall=wall), calls=calls
    )
    assert out["found"]["wall_runs"] == [wall] * runs
    assert len(calls) == len(out["tried"]) + (runs - 1) * sum(t["ok"] for t in out["tried"])


def test_the_timing_repeats_of_a_listed_size_are_its_own():
    cfg = BenchConfig()
    assert cfg.repeats_at(1000) == dict(cfg.link_repeats)[1000] < cfg.repeats
    assert cfg.repeats_at(100) == cfg.repeats


def test_the_truth_is_interpolated_to_each_runs_own_times():
    # a cubic Hermite spline reproduces a free fall (a parabola) exactly: positions at
    # 1/311 s from samples at 1/240 s, to rounding
    g, t = np.array([0.0, -9.81]), np.arange(241) / 240
    x0, v0 = np.array([0.3, 1.0]), np.array([0.5, 2.0])
    pos = (x0 + v0 * t[:, None] + 0.5 * g * t[:, None] ** 2)[:, None, :]
    vel = (v0 + g * t[:, None])[:, None, :]
    at = bench_search.hermite(t, pos, vel)
    u = np.arange(312) / 311
    exact = (x0 + v0 * u[:, None] + 0.5 * g * u[:, None] ** 2)[:, None, :]
    np.testing.assert_allclose(at(u), exact, rtol=0, atol=1e-13)
    assert bench_search.interpolation_check(t, pos, vel) < 1e-13


def test_a_swinging_pendulums_interpolation_check_is_fourth_order():
    # a pendulum's small swing x = A sin(w t): the spline's error through every second
    # sample (spacing H) is at most H^4 |x''''| / 384 = H^4 A w^4 / 384 (cubic Hermite)
    w, amp = 2 * np.pi, 0.1
    for hz in (120, 240):
        t = np.arange(hz + 1) / hz
        pos = np.stack([amp * np.sin(w * t), np.zeros_like(t)], axis=-1)[:, None, :]
        vel = np.stack([amp * w * np.cos(w * t), np.zeros_like(t)], axis=-1)[:, None, :]
        bound = (2 / hz) ** 4 * amp * w**4 / 384
        assert bench_search.interpolation_check(t, pos, vel) <= bound


def test_accuracy_ratios_are_against_the_cheapest_verlet(result):
    acc = result["accuracy"][0]
    assert acc["links"] == 100
    assert acc["truths"] == {"point": {"source": "exact"}}  # positions are not written
    engines = {e["name"]: e for e in acc["engines"]}
    assert all("run" not in e for e in engines.values())
    # shake direct's median 0.03 beats jakobsen coloured's 0.045
    assert acc["best_verlet"] == "verlet shake direct"
    assert engines["verlet shake direct"]["ratio_to_best_verlet"]["median"] == 1.0
    # same-repeat ratios [0.5, 1.5, 2, 1.25, 1.5] and [15, 9, 20, 12.5, 10]
    assert engines["verlet jakobsen coloured"]["ratio_to_best_verlet"]["median"] == 1.5
    pymunk = engines["pymunk"]["ratio_to_best_verlet"]
    assert (pymunk["median"], pymunk["low"], pymunk["high"]) == pytest.approx((12.5, 9.4, 18.0))
    assert engines["pymunk"]["readout_per_sim_second"] == syn.ACCURACY_READOUT
    assert engines["pymunk"]["setup_seconds"] == syn.ACCURACY_SETUP
    assert "ratio_to_best_verlet" not in engines["pybullet multibody"]  # none found, never timed


def test_the_cheapest_peer_is_taken_repeat_by_repeat(result):
    cheapest = result["accuracy"][0]["cheapest_peer_ratio"]
    # [15, 9, 15, 11.25, 10]: median 11.25, where the least peer median is pymunk's 12.5
    assert cheapest["repeats"] == pytest.approx(syn.CHEAPEST_PEER, rel=REL)
    assert cheapest["median"] == pytest.approx(11.25, rel=REL)
    assert (cheapest["low"], cheapest["high"]) == pytest.approx((9.4, 15.0), rel=REL)
    assert result["accuracy"][1]["cheapest_peer_ratio"] is None  # no peer qualified


def test_goals_follow_the_spreads(result):
    g = {goal["name"]: goal for goal in result["goals"]}
    within = "within 1.1x of the floor"
    # [1, 1, 1, 1, 1.2]: spread 1 to 1.12 holds 1.1
    assert g[f"jakobsen sequential {within}"]["verdict"] == NOISE
    assert g[f"xpbd sequential {within}"]["verdict"] == NOT_MET  # 1.2 to 2.8
    assert g[f"jakobsen coloured {within}"]["verdict"] == MET  # 0.5 to 0.56
    assert g[f"shake direct (per newton it.) {within}"]["verdict"] == NOT_MET  # 1.9 to 2.5
    at100 = g["verlet 10x cheaper than every peer at 100 links"]
    assert at100["ratio"]["median"] == pytest.approx(11.25) and at100["verdict"] == NOISE
    at1000 = g["verlet 50x cheaper than every peer at 1000 links"]
    assert at1000["ratio"] is None and at1000["verdict"] == UNMEASURED
    # the dearest failed peer run: pybullet at 1/1920 s, 2.0 s against the best verlet's 0.03
    assert at1000["dearest_failed_peer"] == "pybullet multibody dt=1/1920"
    assert at1000["dearest_failed_ratio"] == pytest.approx(2.0 / 0.03)


# ---------------------------------------------------------------- JSON and tables


def test_deeper_chains_are_predicted_by_the_slope_of_the_two_largest_sizes():
    # cost 0.01 s at 100 links and 1 s at 1000: k = 2, so one 1 s run at 10,000 links
    # about 100 s; an engine found at one size only has no slope
    def size(links, costs):
        found = {"hz": 1}
        engines = [{"name": k, "found": found, "wall_per_sim_second": c} for k, c in costs.items()]
        return {"links": links, "engines": [*engines, {"name": "never", "stopped": "-"}]}

    result = {
        "config": {"duration": 1.0, "search_budget": 60.0, "link_budgets": [[1000, 200.0]]},
        "accuracy": [size(100, {"a": 0.01, "b": 2.0}), size(1000, {"a": 1.0})],
    }
    head, *rows = deeper_lines(result)
    assert "against the 200 s a search has at 1000" in head
    assert rows == ["a: k = 2.00, one run at 10000 links about 100 s"]
    assert deeper_lines({"config": result["config"], "accuracy": result["accuracy"][:1]}) == []


def test_the_result_survives_json(result):
    back = json.loads(json.dumps(result))
    assert report(back) == report(result)
    assert markdown(back) == markdown(result)


def line_of(text: list[str], label: str, after: str = "") -> str:
    """The table line that starts with ``label`` followed by ``after`` (the next cell)."""
    return next(ln for ln in text if ln.startswith(label + "  ") and after in ln[len(label) :])


def test_the_kernel_table_prints_the_figures(text):
    assert any(
        ln.startswith("   floor (this machine, this run): 25.0 (20.0-40.0) ns") for ln in text
    )
    ref = line_of(text, "jakobsen sequential").split()
    assert ref[2:5] == ["30.0", "1.00", "(1.00-1.12)"]  # to the floor: [1, 1, 1, 1, 1.2]
    assert ref[5:] == ["1.00", "(1.00-1.00)", "10.00", "300", "1.00", "(1.00-1.00)"]
    direct = line_of(text, "shake direct (per newton it.)").split()
    assert direct[5:9] == ["47.0", "2.35", "(1.90-2.50)", "2.35"]
    assert direct[10:12] == ["3.00", "141"]
    assert any("x floor" in ln and "x jak10" in ln for ln in text)


def test_the_speed_table_prints_the_figures(text):
    pymunk = line_of(text, "pymunk", "10").split()[1:]
    assert pymunk == ["10", "0.4", "0.05", "0.02", "3", "(1.4-4.6)", "10", "exploded"]
    assert line_of(text, "verlet xpbd ", "10").split()[-1] == "stretched"
    assert line_of(text, "mujoco euler").endswith("blew up at 0.5 s")
    unsupported = line_of(text, syn.UNSUPPORTED).split()[2:]
    assert unsupported == ["10", "n/a", "-", "-", "-", "-", "unsupported"]


def test_the_accuracy_table_prints_found_and_missed(text):
    start = text.index("3. COST AT EQUAL ACCURACY, 100 links")
    block = text[start : text.index("3. COST AT EQUAL ACCURACY, 1000 links")]
    pymunk = line_of(block, "pymunk").split()
    assert pymunk[1:7] == ["dt=1/240", "it=10", "0.001", "0.005", "0.36", "0.004"]
    # tried: 1/240, 1/120 and 3 bisections (10 iterations), 5 runs of 1 iteration
    assert pymunk[7:] == ["0.2", "12.5", "(9.4-18)", "10", "tried"]
    miss = line_of(block, "pybullet multibody")
    assert miss.split()[2:6] == ["none", "found", "0.015", "0.008"]  # the nearest miss's
    assert miss.endswith("no variant qualifies within the searched rates; nearest dt=1/960")
    # the last line before the blank one that separates the sizes
    assert block[-2].endswith("repeat by repeat: 11.2 (9.4-15)")


def test_the_goal_lines_say_met_not_met_or_inside_the_noise(text):
    goals = text[next(k for k, ln in enumerate(text) if ln.startswith("GOALS")) :]
    assert (
        "   jakobsen sequential within 1.1x of the floor (ratio <= 1.1): 1 (1-1.12) -> "
        "inside the noise"
    ) in goals
    assert any(ln.endswith("(1.9-2.5) -> not met") for ln in goals)
    assert any(ln.endswith("(0.5-0.56) -> goal met") for ln in goals)
    assert (
        "   verlet 10x cheaper than every peer at 100 links (ratio >= 10): 11.2 (9.4-15) -> "
        "inside the noise"
    ) in goals
    assert any("1000 links (ratio >= 50): - -> not measurable" in ln for ln in goals)
    assert any("pybullet multibody dt=1/1920, failed at 66.7x" in ln for ln in goals)


def test_the_markdown_page_holds_every_table_of_the_result(result):
    page = markdown(result).splitlines()
    rows = [ln for ln in page if ln.startswith("| ")]
    for table in bench_tables(result):
        header = "| " + " | ".join(table.header) + " |"
        at = page.index(header, page.index(f"### {table.title}"))
        width = len(table.header)
        # the rule, then one Markdown row per table row, every one as wide as the header
        assert page[at + 1].count("|") == width + 1
        for k, cells in enumerate(table.rows):
            assert page[at + 2 + k] == "| " + " | ".join(cells) + " |"
    assert len(rows) == sum(1 + len(t.rows) for t in bench_tables(result))
    text = "\n".join(page)
    # the method's figures come from the run's config, not from prose
    assert f"{syn.CFG.search_budget:g} s budget per engine" in text
    assert f"measured {syn.CFG.repeats} times" in text
    assert "- verlet 10x cheaper than every peer at 100 links (ratio >= 10): 11.2 (9.4-15)" in text
    assert page[0] == "# The bench: `verlet-bench bench`"


def test_docs_bench_md_is_the_page_of_docs_bench_json():
    # the page is never edited by hand: `verlet-bench bench --markdown docs/bench.json`
    docs = Path(__file__).resolve().parents[2] / "docs"
    result = json.loads((docs / "bench.json").read_text())
    assert (docs / "BENCH.md").read_text() == markdown(result)


def bench_tables(result):
    from experiments.bench_text import tables

    return tables(result)


def test_the_markdown_command_prints_the_page_of_a_bench_json(result, tmp_path, capsys):
    path = tmp_path / "bench.json"
    path.write_text(json.dumps(result))
    assert main(["bench", "--markdown", str(path)]) == 0
    assert capsys.readouterr().out == markdown(result)


# ---------------------------------------------------------------- physics of the verdicts


@pytest.mark.parametrize("label", ["pybullet multibody", "mujoco euler", "mujoco rk4"])
def test_reduced_coordinates_hold_the_link_lengths(label):
    run = next(r for r in bench.speed_runs() if r.label == label)
    model = bench.rope(10)
    traj = bench_runs.simulate(run, model, QUICK.dt, QUICK.steps)
    # joint coordinates keep every link length by construction: rounding only
    assert model.strain(traj.positions).max() < 1e-12


def test_direct_shake_on_100_links_needs_half_the_bench_dt():
    # Stormer-SHAKE is explicit in the transverse waves: 100 links need h < ~1/330 s, so
    # 1/240 fails and 1/480 holds the direct solve's 1e-10 tolerance
    model, cfg = bench.rope(100), QUICK
    strains = {}
    for substeps in (1, 2):
        traj = bench_runs.simulate(
            bench_runs.make_run("verlet", "direct", substeps=substeps, **bench_runs.DIRECT),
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
        (["--repeats", "1000"], "--repeats: '1000' must be at most 101"),
        (["--json", "."], "--json: '.' is a folder, not a file"),
        (["--markdown", "no-such.json"], "--markdown: 'no-such.json' is not a file"),
        # /proc takes no new file, even from root: refused before the run, not after it
        (["--json", "/proc/b.json"], "--json: '/proc' cannot take a file"),
    ],
    ids=[
        "too-few-repeats",
        "repeats-not-integer",
        "too-many-repeats",
        "json-is-a-folder",
        "markdown-missing",
        "json-folder-takes-no-file",
    ],
)
def test_bad_options_give_one_line(argv, message, capsys):
    assert main(["bench", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"verlet-bench: error: {message}")
    assert "\n" not in err


def test_an_interrupted_bench_says_it_wrote_nothing(tmp_path, monkeypatch, capsys):
    # the bench writes its JSON once, at the end: a Ctrl-C before that leaves no file and
    # says so (not the suite's "finished cells are kept")
    def interrupted(cfg, log):
        raise KeyboardInterrupt

    monkeypatch.setattr(bench, "run_bench", interrupted)
    out = tmp_path / "b.json"
    assert main(["bench", "--quick", "--quiet", "--json", str(out)]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "verlet-bench: interrupted; nothing written (the bench writes its JSON at the end of a run)"
    ]
    assert not out.exists()


@pytest.mark.parametrize(
    "content, message",
    [("{not json", "is not JSON"), ("[1, 2]", "not a JSON object"), ("{}", "no 'machine' field")],
    ids=["not-json", "not-an-object", "not-a-bench-json"],
)
def test_a_bad_markdown_source_gives_one_line(content, message, tmp_path, capsys):
    path = tmp_path / "bench.json"
    path.write_text(content)
    assert main(["bench", "--markdown", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"verlet-bench: error: --markdown: {str(path)!r} ") and message in err
    assert "\n" not in err


def test_a_bench_json_with_a_field_cut_gives_one_line(result, tmp_path, capsys):
    # every top-level field there, one inside lost (a hand edit, a file from another
    # version): a line naming the option and the field, not a traceback
    cut = json.loads(json.dumps(result))  # the module's result stays whole
    del cut["accuracy"][0]["best_verlet"]
    path = tmp_path / "bench.json"
    path.write_text(json.dumps(cut))
    assert main(["bench", "--markdown", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"verlet-bench: error: --markdown: {str(path)!r} is not a bench.json this version can "
        "read (KeyError: 'best_verlet')"
    )


def test_a_size_where_no_verlet_qualified_says_so(result):
    from experiments.bench_text import size_table

    acc = {**result["accuracy"][0], "best_verlet": None, "cheapest_peer_ratio": None}
    (after,) = size_table("t", (), "10 links", acc).after
    assert after == "best verlet: none qualified; cheapest peer / best verlet, repeat by repeat: -"


# ---------------------------------------------------------------- the cloth


def test_the_cloth_rows_are_in_the_text_and_the_markdown(result, text):
    (entry,) = result["cloth"]
    assert (entry["side"], entry["particles"], entry["constraints"]) == (10, 100, 180)
    engines = {e["name"]: e for e in entry["engines"]}
    assert entry["best_verlet"] == "verlet shake gauss-seidel coloured"
    # same-repeat ratios [20, 10, 25, 10, 20]: median 20, p10 10, p90 20 + 0.6 x 5 = 23
    flex = engines["mujoco-flex"]["ratio_to_best_verlet"]
    assert (flex["median"], flex["low"], flex["high"]) == pytest.approx((20.0, 10.0, 23.0))
    start = text.index("4. CLOTH AT EQUAL ACCURACY, 10x10 particles (180 constraints)")
    block = text[start:]
    assert any(ln == "   10x10, truth (point): dae" for ln in block)
    row = line_of(block, "mujoco-flex").split()
    assert row[1:5] == ["dt=1/480", "euler", "it=1", "0.001"]
    assert row[9:12] == ["20", "(10-23)", "30"]
    # the probe's verdict: one step measured at 100 s, so the run's 24 steps ~ 2.3e3 s
    slow = line_of(block, "pybullet-p2p")
    assert "would take about 2.3e+03 s, over the 3 s budget" in slow
    assert "100 s per step" in slow
    assert engines["pybullet-p2p"]["too_slow"]["step_seconds"] == syn.PROBE_STEP
    page = markdown(result)
    assert "### 4. CLOTH AT EQUAL ACCURACY, 10x10 particles (180 constraints)" in page
    assert "**4. The cloth at equal accuracy.**" in page and "`cloth[]`" in page
    assert "| mujoco-flex | dt=1/480 euler it=1 |" in page


def test_a_result_from_before_the_cloth_has_no_cloth_section(result):
    old = {k: v for k, v in result.items() if k not in ("cloth", "cloth_seconds")}
    assert "CLOTH" not in report(old) and "cloth" not in markdown(old)


def test_verlets_dense_direct_solve_is_unsupported_beyond_its_limit():
    # verlet refuses a dense Newton solve above DENSE_MAX = 400 constraints: 30x30 has 1740
    search = next(s for s in bench_search.NET_SEARCHES if s.name == "verlet shake direct")
    cfg = cloth_config(QUICK)
    out = bench_search.search_one(search, cfg, bench_runs.net(30), {"source": "none"})
    assert "m = 1740 is above 400" in out["unsupported"]
    assert out["tried"] == []
    small = bench_runs.unsupported_reason(search.run((), 240, cfg), bench_runs.net(10))
    assert small is None  # 180 constraints: the dense solve runs


def test_the_sparse_reference_is_verlets_direct_shake():
    # the same method (prediction, corrections along the previous bonds, Taylor start,
    # central velocities), only the Newton system solved sparse: both converge to 1e-12 of
    # the links' squared length, so they agree to rounding (measured 8e-15 m, 2e-13 m/s)
    model = bench_runs.net(5)
    ref = bench_reference.sparse_shake(model, 1 / 240, 24, 2)
    dense = bench.verlet.simulate(
        model, 1 / 240, 24, substeps=2, **{**bench_runs.DIRECT, "tolerance": 1e-12}
    )
    assert dense.blew_up_at is None
    np.testing.assert_allclose(ref.positions, dense.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ref.velocities, dense.velocities, rtol=0, atol=1e-10)


@pytest.fixture(scope="module")
def net5():
    """The 5x5 net and its two truths under the cloth configuration: the DAE's and (the
    DAE's reach set below 5) the sparse reference's."""
    cfg = cloth_config(QUICK)
    model = bench_runs.net(5)
    dae = bench_search.net_truth_of(cfg, model, 5)
    ref = bench_search.net_truth_of(replace(cfg, cloth_exact_max_side=4), model, 5)
    return cfg, model, dae, ref


def test_the_converged_references_self_check_is_below_the_limit(net5):
    cfg, _model, dae, ref = net5
    assert dae["source"] == "dae" and "self_convergence" not in dae
    s = cfg.cloth_reference_substeps
    assert ref["source"] == f"sparse shake dt=1/{240 * s}"
    assert ref["self_check"] == f"against dt=1/{240 * s // 2}"
    assert ref["self_convergence_ok"] and ref["self_convergence"] < cfg.error_limit / 10
    # second order: the gap to half the substeps is ~3x the reference's own error, so the
    # reference lies within that gap of the exact DAE (measured at dt/4: 3.2e-6 m against
    # 9.6e-6)
    t = np.arange(cfg.steps + 1) * cfg.dt
    gap = np.linalg.norm(ref["at"](t) - dae["at"](t), axis=-1).max()
    assert gap < ref["self_convergence"]


def test_the_cloth_search_finds_a_qualifying_verlet_against_the_dae(net5):
    cfg, model, dae, _ref = net5
    cfg = replace(cfg, search_budget=2.0)
    search = next(s for s in bench_search.NET_SEARCHES if s.name == "verlet jakobsen coloured")
    out = bench_search.search_one(search, cfg, model, dae)
    found = out["found"]
    assert out["truth"] == "dae" and found["ok"]
    # judged again here against the DAE: the found run keeps the net within the limits
    run = out["run"]
    traj = bench_runs.simulate(run, model, *bench_runs.outer(run, cfg))
    error = np.linalg.norm(traj.positions - dae["at"](traj.times), axis=-1).max()
    assert error < cfg.error_limit and model.strain(traj.positions).max() < cfg.strain_limit
    # and it is a boundary: the search tried runs on both sides of the limits (measured:
    # 1 iteration qualifies from about 1/572 s, 10 iterations from between 1/170 and 1/240
    # s). Which of the qualifying runs is the cheapest is a measured wall time, so its
    # rate is not asserted (on a loaded machine the 10-iteration one came out cheaper)
    assert any(not t["ok"] for t in out["tried"])
    assert sum(t["ok"] for t in out["tried"]) >= 2


def test_a_probe_that_does_not_finish_within_the_budget_is_stopped_and_reported():
    # the probe's child sleeps 30 s; it is stopped at the 0.5 s budget, and the search
    # reports the engine with that measured bound instead of searching it
    def slow(run, model, dt, steps):
        if model is syn.MODEL:  # the probe's child; not its 3x3 warm-up in this process
            time.sleep(30.0)

    cfg = replace(syn.CLOTH_CFG, search_budget=0.5)
    search = next(s for s in bench_search.NET_SEARCHES if s.name == "mujoco")
    out = bench_search.search_one(search, cfg, syn.MODEL, syn.TRUTH, slow)
    assert out["tried"] == [] and "found" not in out
    assert out["too_slow"]["call_seconds"] == 0.5 and out["too_slow"]["step_seconds"] is None
    assert "takes more than the 0.5 s budget" in out["stopped"]
