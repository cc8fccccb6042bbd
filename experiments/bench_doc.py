"""docs/BENCH.md from a bench result: `verlet-bench bench --markdown bench.json >
docs/BENCH.md` prints `markdown` of the file's result, so the page is never edited by hand.

The page is a fixed header (the commands), the method in words with every figure taken
from the run's own ``config`` (repeats, grid, budget, limits, goals), the run's tables
(`experiments.bench_text.tables`, drawn as Markdown) and goal verdicts, and a fixed
description of the JSON fields.
"""

from __future__ import annotations

from typing import Any

from experiments.bench_stats import SPREAD_PERCENTILES
from experiments.bench_text import (
    Table,
    cloth_words,
    deeper_lines,
    goal_lines,
    goal_rule,
    machine_lines,
    per_size,
    search_words,
    tables,
)

COMMANDS = """\
```
verlet-bench bench                      # the full run
verlet-bench bench --quick              # 10 and 100 links, a coarse grid: under 2 minutes
verlet-bench bench --json out.json      # or --out FOLDER for FOLDER/bench.json (default: ./)
verlet-bench bench --repeats 15         # more repeats per timing table (at least 5)
verlet-bench bench --markdown bench.json > docs/BENCH.md   # this page, from a run's JSON
```"""

JSON_FIELDS = """\
## JSON fields

- `machine`: `cpu`, `cpu_mhz`, `platform`, `versions` (python, numpy, scipy, numba, pymunk,
  pybullet, mujoco, verlet-bench), `load_average` and `load_average_end` (1, 5, 15 min),
  `created` (UTC), `git_commit`, `git_dirty`.
- `config`: the `BenchConfig` used (repeats, kernel repeats, dt, duration, tilt, sizes,
  grids, limits, budget, reference substeps).
- `verlet_first_call_seconds`: the process's first verlet call beyond a second one (numba
  compile or cache load).
- A ratio (`ratio_*`, `cheapest_peer_ratio`, a goal's `ratio`) is a spread: `median`,
  `low` and `high` (the 10th and 90th percentiles), `min`, `max` and `repeats` (every
  per-repeat ratio).
- `kernels`: `floor` (`kernel`, `constraints`, `sweeps`, `ns_per_constraint_iteration`: a
  spread of every floor sample) and `rows[]`: `label`, `kernel`, `ordering`,
  `constraints`, `iterations_per_projection`, `ns_per_constraint_iteration` (median),
  `ns_repeats`, `floor_ns_repeats` (the floor sample taken just before each), the ratios
  `ratio_to_floor`, `ratio_to_sequential`, `projection_ratio_to_jakobsen`, and
  `ns_per_constraint_projection`.
- `speed[]`: `links`, `label`, `engine`, `settings`, then `wall_per_sim_second` (the
  stepping, median) and `wall_repeats`, `readout_per_sim_second` and `readout_repeats`,
  `setup_seconds` and `setup_repeats`, `ratio_to_verlet`, `max_strain`, `blew_up_at` [s] or
  null, `state`; or `unsupported` (the engine's reason).
- `accuracy[]`: `links`, `truths` (per truth kind: `source`, `link_inertia`, and beyond the
  exact engine's reach `self_convergence` [m] and `self_convergence_ok`), `best_verlet`,
  `cheapest_peer_ratio` (null when no peer qualified), and `engines[]`: `name`, `engine`,
  `truth`, `boundaries[]` (per setting variant: `settings`, `fails_hz`, `qualifies_hz`,
  `ended`), `tried[]` (every configuration run: `label`, `settings`, `hz`, `wall_once`
  (the stepping of that run per simulated second; for a qualifying one the least of
  `wall_runs`), `max_strain`, `max_error` [m], `blew_up_at`, `ok`), then `found`
  (the qualifying entry), `selection` (each candidate timed interleaved: `label`,
  `wall_per_sim_second`, the median), the timing fields of `speed[]` and
  `ratio_to_best_verlet`; or `stopped` and `closest` (the nearest miss); or `unsupported`.
- `goals[]`: `name`, `goal`, `at_least` (true: the ratio must be at least the goal),
  `ratio`, `verdict` (`goal met`, `not met`, `inside the noise`, `not measurable`), and
  where no peer qualified `dearest_failed_peer` and `dearest_failed_ratio`.
- `wall_seconds` (the whole bench), `command`; `rederived` where derived fields of a
  stored run were recomputed afterwards from its own records (and what).
"""

CLOTH_FIELDS = """\
- `cloth[]`: per net size, `side` (particles per side), `particles`, `constraints`, and the
  fields of `accuracy[]` (`truths`: the DAE's, or the sparse reference's with
  `self_check`, `self_convergence` [m], `self_convergence_ok` and `reference_seconds`);
  an engine stopped by the probe has `stopped` and `too_slow` (`label`, `probe_steps`,
  `call_seconds`, `step_seconds` per step, `estimated_run_seconds`). `cloth_seconds`: the
  cloth's wall time.
"""


def method(result: dict[str, Any]) -> list[str]:
    """The method in words, every figure from the run's ``config`` and ``goals``."""
    cfg = result["config"]
    low, high = SPREAD_PERCENTILES
    dt = f"1/{round(1 / cfg['dt'])} s"
    peer_goals = [g for g in result["goals"] if g["at_least"]]
    floor_goal = next((g["goal"] for g in result["goals"] if not g["at_least"]), None)
    return [
        "## How it measures",
        "",
        "Everything runs on one rope: `n` links of 1/n m and 1/n kg (1 m, 1 kg in all), pinned "
        f"at one end and released from rest tilted {cfg['tilt']:g} degrees from straight down, "
        f"dt = {dt}, {cfg['duration']:g} simulated s per run. Each timing table is measured "
        f"{cfg['repeats']} times (`--repeats`"
        + "".join(
            f"; {r} at {n} links"
            for n, r in per_size(cfg, "link_repeats", "speed_sizes", "accuracy_sizes")
        )
        + "), and every repeat runs every configuration of the table in turn, so a busy "
        "phase of the shared machine slows all rows alike"
        + (
            f"; one sample of a configuration is the least of its run made again until the "
            f"calls add up to {cfg['min_sample']:g} s (timeit's rule: a slow moment of the "
            "machine only lengthens a run; a 2 ms run is the least of tens)"
            if cfg.get("min_sample")
            else ""
        )
        + ". Every "
        "ratio is formed within each repeat first and given as the median of those "
        f"per-repeat ratios with their spread, the {low:g}th to {high:g}th percentile. A goal "
        "is met only when the whole spread is on its side, not met when the whole spread is "
        "on the other side, and inside the noise otherwise.",
        "",
        "**Timed region.** The same for every engine: its stepping alone, in its native loop: "
        "MuJoCo's `mujoco.rollout` (energy off), pymunk's `space.step` loop, pybullet's "
        "`stepSimulation` loop, verlet's one compiled call (which writes its record as it "
        "steps). The readout of the positions (pymunk's batch body read, pybullet's "
        "getLinkStates call, MuJoCo's positions from the recorded joint state) is its own "
        "column, and so is the setup: the rest of the run's call (building the world, "
        "MuJoCo's model compile, the conversion of the record), in seconds per run.",
        "",
        f"**1. Projection kernels.** The real projection problem of a {cfg['kernel_links']}-link "
        "rope (its state after 60 substeps of h = 1/3840 s and the Verlet prediction of the "
        "next substep) is projected again and again inside one compiled loop (the state reset "
        f"each time), about {cfg['kernel_seconds'] * 1000:g} ms per sample, "
        f"{cfg['kernel_sweeps']} sweeps per projection (direct SHAKE: Newton to 1e-10). The "
        "floor is this machine's, measured in the same run: one planar distance projection "
        "per link down the chain (`experiments/bench_floor.py`), the dependent load, "
        "square root, divide and store chain that a sequential distance projection "
        "(jakobsen's, xpbd's) cannot beat. Two kinds of kernel can fall below it: the "
        "coloured orderings, which break the dependency, and SHAKE's, whose correction "
        "along the previous step's bond needs no square root. Floor and kernel "
        f"samples alternate, {cfg['kernel_repeats']} of each per kernel, and `x floor` is "
        "each kernel sample over the floor sample just before it"
        + (f"; the goal is at most {floor_goal:g}x." if floor_goal is not None else "."),
        "",
        "**2. Wall seconds per simulated second** of every engine at one common setting: no "
        "substeps, 10 iterations where an engine iterates. Equal settings are not equal "
        "accuracy: `strain` (max |length - rest| / rest over the run) and `state` say what "
        "each configuration delivered.",
        "",
        "**3. Cost at equal accuracy.** The same search for every engine, verlet included "
        "(`experiments/bench_search.py`): "
        + search_words(cfg)
        + (
            f". A qualifying run is run {cfg['confirm_runs']} times during the search and costed "
            "by the least"
            if "confirm_runs" in cfg
            else ""
        )
        + (
            f" (a run whose stepping takes over {cfg['confirm_below']:g} s, once: it averages "
            "over the machine's busy moments itself); a run is not started when the cost "
            "its variant's last run predicts would spend past the budget"
            if "confirm_below" in cfg
            else ""
        )
        + ". Rates above 1/240 s run as substeps of an outer step between 1/240 and 1/480 "
        "s; a variant stops early when a failing run that went the whole way already cost "
        "more than the cheapest qualifying run found. A configuration qualifies when it "
        f"keeps the max strain below {cfg['strain_limit']:.0%} and the largest particle "
        f"distance from the truth over the run below {cfg['error_limit'] * 100:g} cm; the "
        "truth is interpolated to each run's own sample times (cubic Hermite through the "
        "truth's positions and velocities at 1/240 s; its check, the spline through every "
        "second sample at the others, is shown). The cheapest measured qualifying run of "
        "each engine"
        + (
            f", with every variant's cheapest qualifying run within {cfg['near']:g}x of its "
            "cost (the search costs runs one after another, so a slow minute of the machine "
            "can reorder them), is then timed together with the others; each engine keeps "
            "its candidate of least median stepping, divided by the cheapest qualifying "
            "verlet one"
            if "near" in cfg
            else " is then timed together with the others and divided by the cheapest "
            "qualifying verlet one"
        )
        + "; the cheapest peer's ratio is taken repeat by repeat "
        "(whichever peer is cheapest in that repeat). "
        f"The truth up to {cfg['exact_max_links']} links is the exact engine (DOP853; for "
        "pybullet-p2p the rigid-link chain of its sphere inertia); beyond, verlet direct "
        f"SHAKE at dt/{cfg['reference_substeps']}, whose self-convergence against half that "
        "step is shown and must lie 10x below the error limit."
        + "".join(f" Goal: {g['name']}." for g in peer_goals),
        "",
        *cloth_method(result),
    ]


def cloth_method(result: dict[str, Any]) -> list[str]:
    """The cloth's paragraph (none for a result from before the cloth was benched)."""
    if "cloth" not in result:
        return []
    cfg = result["config"]
    sizes = ", ".join(f"{n}x{n}" for n in cfg["cloth_sizes"])
    return [
        f"**4. The cloth at equal accuracy.** The planar net ({sizes} particles, 1 m square, "
        "1 kg in all, its two top corners pinned, its top row a V, wind "
        f"{cfg['cloth_wind']:g} m/s^2 along x) by the same code path and search as the rope, "
        "for every engine that takes a net (verlet's direct SHAKE is its dense solve, up to "
        "400 constraints; Gauss-Seidel SHAKE is searched over the same tolerances, its "
        "sweeps capped; MuJoCo's and pybullet's closing constraints add their solver "
        f"iterations and erp to the search), {cfg['cloth_duration']:g} s per run, "
        f"{cfg['cloth_budget']:g} s budget per engine and size, {cfg['cloth_repeats']} "
        "timing repeats. Each search starts with a one-step probe in a child process stopped "
        "at the budget: an engine whose single run would cost more than the budget (its "
        "setup and readout once, its stepping scaled to the run), or whose setup and one "
        "step do not finish within it, is reported with that measured figure instead of "
        "searched. "
        "Accuracy target: the rope's (the net's links are rigid like the rope's; at 100x100, "
        "as on the 1000-link rope, 1 cm is a link or more, and the 1 % strain limit holds "
        "the local shape). The "
        + cloth_words(cfg)
        + f". The cloth took {result.get('cloth_seconds', float('nan')):.0f} s of this run.",
        "",
    ]


def md_table(table: Table) -> list[str]:
    """A `Table` as a Markdown table (figures right-aligned), its notes above, its
    ``after`` lines below."""

    def row(cells: tuple[str, ...]) -> str:
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

    width = len(table.header)
    last = width - 1 if table.last_is_note else 0
    rule = "|" + "|".join("---" if c in (0, last) else "--:" for c in range(width)) + "|"
    notes = [*(f"- {n}" for n in table.notes), ""] if table.notes else []
    after = ["", *table.after] if table.after else []
    return (
        [f"### {table.title}", "", *notes, row(table.header), rule]
        + [row(r) for r in table.rows]
        + after
        + [""]
    )


def markdown(result: dict[str, Any]) -> str:
    """docs/BENCH.md for the bench result ``result`` (a bench.json's content)."""
    command = result.get("command", "verlet-bench bench")
    out = [
        "# The bench: `verlet-bench bench`",
        "",
        "<!-- Generated: `verlet-bench bench --markdown bench.json > docs/BENCH.md` from the "
        "bench.json of the run shown; change experiments/bench_doc.py, not this file. -->",
        "",
        COMMANDS,
        "",
        *method(result),
        "## This run",
        "",
        f"`{command}`: " + " ".join(machine_lines(result)),
        "",
    ]
    if "rederived" in result:
        out += [f"Rederived: {result['rederived']}.", ""]
    for table in tables(result):
        out += md_table(table)
    deeper = deeper_lines(result)
    if deeper:
        out += ["### Deeper chains", "", deeper[0][0].upper() + deeper[0][1:], ""]
        out += [*(f"- {d}" for d in deeper[1:]), ""]
    out += ["### Goals", "", goal_rule() + ".", ""]
    out += [f"- {line.strip()}" for line in goal_lines(result)]
    fields = JSON_FIELDS + (CLOTH_FIELDS if "cloth" in result else "")
    return "\n".join([*out, "", fields])
