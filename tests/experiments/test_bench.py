"""`verlet-bench bench`: the --quick run's table and JSON, ratios from the same run, the
physics its verdicts rest on, and its usage errors. Timings are never asserted: the
machine is shared and noisy; the command reports the speed goals, the tests do not."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

from experiments import bench
from verlet_bench.cli import main

SPEED_LABELS = [r.label for r in bench.speed_runs()]
KERNEL_LABELS = [row[0] for row in bench.kernel_rows(10)]
SEARCH_NAMES = [s.name for s in bench.SEARCHES]


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    """One `bench --quick` run: (printed text, parsed JSON)."""
    path = tmp_path_factory.mktemp("bench") / "quick.json"
    out = io.StringIO()
    with pytest.MonkeyPatch.context() as mp:
        # the same private truth cache as the other experiments tests
        mp.setenv("VERLET_BENCH_CACHE", str(tmp_path_factory.getbasetemp() / "truth"))
        with contextlib.redirect_stdout(out):
            status = main(["bench", "--quick", "--quiet", "--json", str(path)])
    assert status == 0
    return out.getvalue(), json.loads(path.read_text())


def speed_rows(result, links):
    return {r["label"]: r for r in result["speed"] if r["links"] == links}


@pytest.mark.slow
def test_quick_json_has_every_row_and_the_machine(quick):
    _, result = quick
    assert [k["label"] for k in result["kernels"]] == KERNEL_LABELS
    for n in (10, 100):  # --quick: 10 and 100 links
        assert list(speed_rows(result, n)) == SPEED_LABELS
    assert [a["links"] for a in result["accuracy"]] == [100]
    assert [e["name"] for e in result["accuracy"][0]["engines"]] == SEARCH_NAMES
    machine = result["machine"]
    assert machine["cpu"] and len(machine["load_average"]) == 3
    for package in ("numpy", "numba", "pymunk", "pybullet", "mujoco"):
        assert machine["versions"][package]
    assert result["config"]["repeats"] >= 5
    for row in result["speed"]:
        assert len(row["wall_repeats"]) == result["config"]["repeats"]
        assert all(w > 0 and np.isfinite(w) for w in row["wall_repeats"])


@pytest.mark.slow
def test_quick_ratios_come_from_the_same_repeats(quick):
    _, result = quick
    for n in (10, 100):
        rows = speed_rows(result, n)
        ref = np.asarray(rows["verlet jakobsen"]["wall_repeats"])
        for row in rows.values():
            expect = np.median(np.asarray(row["wall_repeats"]) / ref)
            assert row["ratio_to_verlet"] == pytest.approx(expect, rel=1e-12)
            assert row["wall_per_sim_second"] == pytest.approx(np.median(row["wall_repeats"]))
    seq = np.asarray(result["kernels"][0]["ns_repeats"])
    for k in result["kernels"]:
        expect = np.median(np.asarray(k["ns_repeats"]) / seq)
        assert k["ratio_to_sequential"] == pytest.approx(expect, rel=1e-12)
        assert k["ratio_to_floor"] == pytest.approx(
            k["ns_per_constraint_iteration"] / bench.LATENCY_FLOOR_NS
        )
    acc = result["accuracy"][0]
    timed = {e["name"]: e for e in acc["engines"] if "found" in e}
    best = np.asarray(timed[acc["best_verlet"]]["wall_repeats"])
    assert timed[acc["best_verlet"]]["ratio_to_best_verlet"] == 1.0
    for e in timed.values():
        expect = np.median(np.asarray(e["wall_repeats"]) / best)
        assert e["ratio_to_best_verlet"] == pytest.approx(expect, rel=1e-12)
    peers = [e["ratio_to_best_verlet"] for e in timed.values() if e["engine"] != "verlet"]
    assert acc["cheapest_peer_ratio"] == min(peers)
    assert result["goals"]["verlet_10x_cheaper_at_100_links"]["ratio"] == min(peers)


@pytest.mark.slow
def test_quick_table_prints_the_json_figures(quick):
    text, result = quick
    lines = text.splitlines()
    for row in result["speed"]:
        # one aligned line per row: label, links, the median, the ratio
        label = row["label"]
        line = next(
            ln
            for ln in lines
            if ln.startswith(label) and ln[len(label) :].split()[0] == str(row["links"])
        )
        assert f"{row['wall_per_sim_second']:.4g}" in line
        assert f"{row['ratio_to_verlet']:.2f}" in line
    for k in result["kernels"]:
        line = next(ln for ln in lines if ln.startswith(k["label"] + "  "))
        assert f"{k['ns_per_constraint_iteration']:.1f}" in line
    for name in ("direct within 2x of floor", "verlet 10x cheaper at 100 links"):
        assert any(name in ln for ln in lines)


@pytest.mark.slow
def test_quick_verdicts_follow_the_physics(quick):
    _, result = quick
    direct = next(k for k in result["kernels"] if k["kernel"] == "shake-direct")
    # Newton converges quadratically from a one-substep prediction (measured 2 iterations)
    assert 1 <= direct["iterations_per_projection"] <= 5
    for k in result["kernels"]:
        if k["kernel"] != "shake-direct":
            assert k["iterations_per_projection"] == 10  # fixed sweeps, none skipped
    for n in (10, 100):
        rows = speed_rows(result, n)
        for label in ("pybullet multibody", "mujoco euler", "mujoco rk4"):
            # reduced coordinates hold the link lengths by construction: rounding only
            assert rows[label]["max_strain"] < 1e-12
    engines = {e["name"]: e for e in result["accuracy"][0]["engines"]}
    tried = engines["verlet shake direct"]["tried"]
    # Stormer-SHAKE is explicit in the transverse waves: 100 links need h < ~1/330 s, so
    # 1/240 fails and 1/480 (the next candidate) holds the direct solve's 1e-10 tolerance
    assert tried[0]["label"].endswith("dt=1/240") and not tried[0]["ok"]
    assert tried[1]["label"].endswith("dt=1/480") and tried[1]["ok"]
    assert tried[1]["max_strain"] < 1e-9
    limits = result["config"]
    for e in engines.values():
        assert [t["ok"] for t in e["tried"]].count(True) == ("found" in e)
        if "found" in e:  # the search stops at the first that qualifies
            assert e["tried"][-1]["ok"]
            assert e["found"]["max_strain"] < limits["strain_limit"]
            assert e["found"]["max_error"] < limits["error_limit"]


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
