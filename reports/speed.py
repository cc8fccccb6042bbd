"""The report's speed section: the tables of a ``bench.json`` in the results folder.

``verlet-bench bench --out RESULTS_DIR`` writes it there; the report then shows this
machine's figures (projection kernels, wall time per simulated second, cost at equal
accuracy, the goals) as tables (`experiments.bench_text.tables`, the ones the bench
prints), and two figures: the cost per simulated second against the rope's links (verlet's
floor marked), and each engine's cheapest qualifying cost against links, with the fitted
exponent. No file, or one that cannot be read, gives a line saying so instead.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from experiments.bench_stats import exponent
from experiments.bench_text import Table, goal_lines, goal_rule, machine_lines, tables

BENCH_FILE = "bench.json"
SCALING = "speed-scaling"  # the scaling figure's name (figures/speed-scaling.png)
COSTS = "speed-links"  # the cost-against-links figure's name (figures/speed-links.png)
Points = tuple[tuple[int, float], ...]  # (links, s per simulated second), by links
# the bench's row names -> the report's labels (their colours); "coloured" rows are dashed
PALETTE_NAMES = {
    "verlet shake direct": "verlet shake-direct",
    "verlet shake gauss-seidel": "verlet shake",
    "pybullet multibody": "pybullet",
    "mujoco": "mujoco euler",
}


@dataclass(frozen=True)
class Speed:
    """The speed section. note: where the figures come from, or why they are missing;
    tables: the bench's tables (empty when there is no readable bench.json); machine:
    lines on the machine and the run; goals: one line per goal, goal_rule: how a verdict
    is read. scaling: engine -> (links, cost) at equal accuracy, criterion: its rule as
    text; costs: bench row label -> (links, stepping s per simulated second) of the speed
    table; floor: the floor kernel's cost per simulated second and link [s/s] at the speed
    table's iterations and dt (None when the bench has no floor), floor_text: how."""

    note: str
    tables: tuple[Table, ...] = ()
    machine: tuple[str, ...] = ()
    goals: tuple[str, ...] = ()
    goal_rule: str = ""
    scaling: Mapping[str, Points] = field(default_factory=dict)
    criterion: str = ""
    costs: Mapping[str, Points] = field(default_factory=dict)
    floor: float | None = None
    floor_text: str = ""


def load_speed(root: Path) -> Speed:
    """The speed section of the results folder ``root``."""
    path = root / BENCH_FILE
    hint = f"`verlet-bench bench --out {root}` adds this machine's speed tables"
    if not path.exists():
        return Speed(f"No {BENCH_FILE} in this folder: {hint}.")
    try:
        result = json.loads(path.read_text())
        shown = tuple(tables(result))
        machine = tuple(machine_lines(result))
        goals = tuple(g.strip() for g in goal_lines(result))
    except (OSError, ValueError, KeyError, TypeError, IndexError, AttributeError) as err:
        return Speed(f"{BENCH_FILE} could not be read ({type(err).__name__}: {err}); {hint}.")
    command = result.get("command", "verlet-bench bench")
    try:
        scaling, criterion = scaling_points(result)
    except (KeyError, TypeError, ValueError):
        scaling, criterion = {}, ""
    try:
        costs = cost_points(result)
        floor, floor_text = floor_cost(result)
    except (KeyError, TypeError, ValueError):
        costs, floor, floor_text = {}, None, ""
    return Speed(
        f"From {BENCH_FILE}, written by `{command}`.",
        shown,
        machine,
        goals,
        goal_rule(),
        scaling,
        criterion,
        costs,
        floor,
        floor_text,
    )


def cost_points(result: Mapping[str, Any]) -> dict[str, Points]:
    """bench row label -> ((links, stepping wall s per simulated second), ...) of the speed
    table, by links; unsupported rows and missing figures left out."""
    points: dict[str, list[tuple[int, float]]] = {}
    for r in result.get("speed", []):
        cost = r.get("wall_per_sim_second")
        if "unsupported" in r or cost is None or not np.isfinite(cost) or cost <= 0:
            continue
        points.setdefault(str(r["label"]), []).append((int(r["links"]), float(cost)))
    return {k: tuple(sorted(v)) for k, v in points.items()}


def floor_cost(result: Mapping[str, Any]) -> tuple[float | None, str]:
    """The floor kernel's median ns per constraint-iteration as wall s per simulated
    second and link, at the iterations of the speed table's verlet jakobsen rows and the
    bench's dt (a rope of n links has n constraints: the floor at n links is n times
    this); (None, "") when the bench has no floor."""
    floor = result.get("kernels", {}).get("floor")
    if not floor:
        return None, ""
    ns = float(floor["ns_per_constraint_iteration"]["median"])
    dt = float(result["config"]["dt"])
    its = [
        int(r["settings"]["iterations"])
        for r in result.get("speed", [])
        if r.get("label") == "verlet jakobsen" and "iterations" in r.get("settings", {})
    ]
    if not its:
        return None, ""
    cost = ns * 1e-9 * its[0] / dt
    text = f"floor: {ns:.3g} ns per constraint-iteration × {its[0]} iterations × 1/dt"
    return cost, text


def scaling_points(
    result: Mapping[str, Any],
) -> tuple[dict[str, Points], str]:
    """engine label -> ((links, stepping s per simulated second of its cheapest qualifying
    configuration), ...) over the bench's equal-accuracy sizes, sizes where it found none
    left out; and the qualification rule as text."""
    points: dict[str, list[tuple[int, float]]] = {}
    for size in result.get("accuracy", []):
        for e in size.get("engines", []):
            cost = e.get("wall_per_sim_second")
            if e.get("found") and cost is not None and np.isfinite(cost) and cost > 0:
                points.setdefault(str(e["name"]), []).append((int(size["links"]), float(cost)))
    cfg = result.get("config", {})
    rule = (
        f"max strain < {cfg['strain_limit']:g}, max position error < {cfg['error_limit']:g} m"
        if "strain_limit" in cfg and "error_limit" in cfg
        else ""
    )
    return {k: tuple(sorted(v)) for k, v in points.items()}, rule


def scaling_figure(speed: Speed, path: Path) -> Path | None:
    """Cost per simulated second at equal accuracy against links, log-log, one line per
    engine with its fitted exponent in the legend; None when no engine has two sizes."""
    import matplotlib.pyplot as plt

    from reports.figures import colour, layout, save_png

    lines = {k: v for k, v in speed.scaling.items() if v}
    if not any(exponent(v) is not None for v in lines.values()):
        return None
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for label, pts in sorted(lines.items()):
        slope = exponent(pts)
        name = f"{label}: n^{slope:.2f}" if slope is not None else f"{label} (one size)"
        style = "o--" if label.endswith(" coloured") else "o-"
        ax.plot(*zip(*pts, strict=True), style, color=colour(cost_label(label)), lw=1.8, label=name)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("links of the rope")
    ax.set_ylabel("stepping wall time per simulated second [s/s]")
    ax.set_title(f"cost at equal accuracy ({speed.criterion or 'qualifying runs'})", fontsize=9)
    layout(fig, _legend_under(fig, ax), title=True)
    return save_png(fig, path)


def _legend_under(fig: Any, ax: Any) -> int:
    """The axes' labelled lines as a legend under the figure (never over the data), two
    or three columns; its number of rows (for `reports.figures.layout`)."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return 0
    ncol = 3 if len(handles) > 8 else 2
    fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=7, frameon=False)
    return -(-len(handles) // ncol)


def cost_label(label: str) -> str:
    """The report's palette label of a bench row name."""
    return PALETTE_NAMES.get(label.removesuffix(" coloured"), label.removesuffix(" coloured"))


def costs_figure(speed: Speed, path: Path) -> Path | None:
    """Stepping wall time per simulated second against the rope's links, log-log, one line
    per bench row (coloured kernels dashed), verlet's floor as a grey line; None when the
    bench has no costs."""
    import matplotlib.pyplot as plt

    from reports.figures import colour, layout, save_png

    if not speed.costs:
        return None
    fig, ax = plt.subplots(figsize=(7.6, 4.6))
    for label, pts in sorted(speed.costs.items()):
        style = "o--" if label.endswith(" coloured") else "o-"
        ax.plot(
            *zip(*pts, strict=True), style, color=colour(cost_label(label)), lw=1.6, label=label
        )
    links = sorted({n for pts in speed.costs.values() for n, _ in pts})
    if speed.floor is not None:
        x = np.array([links[0], links[-1]] if len(links) > 1 else links * 2, float)
        ax.plot(
            x,
            speed.floor * x,
            color="0.35",
            ls=":",
            lw=2,
            marker="_",
            ms=12,
            label=speed.floor_text,
            zorder=10,
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xticks(links, [str(n) for n in links])
    ax.set_xlabel("links of the rope")
    ax.set_ylabel("stepping wall time\nper simulated second [s/s]")
    ax.set_title("cost per simulated second on this machine (table 2)", fontsize=9)
    layout(fig, _legend_under(fig, ax), title=True)
    return save_png(fig, path)
