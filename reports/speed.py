"""The report's speed section: the tables of a ``bench.json`` in the results folder.

``verlet-bench bench --out RESULTS_DIR`` writes it there; the report then shows this
machine's figures (projection kernels, wall time per simulated second, cost at equal
accuracy, the goals) as the bench printed them, and the scaling figure: each engine's
cheapest qualifying cost against the rope's links, with the fitted exponent. No file, or
one that cannot be read, gives a line saying so instead.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from experiments.bench_text import report

BENCH_FILE = "bench.json"
SCALING = "speed-scaling"  # the scaling figure's name (figures/speed-scaling.png)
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
    """text: the bench's printed tables (None when there are none); note: where they come
    from, or why they are missing."""

    text: str | None
    note: str
    scaling: Mapping[str, Points] = field(default_factory=dict)
    criterion: str = ""


def load_speed(root: Path) -> Speed:
    """The speed section of the results folder ``root``."""
    path = root / BENCH_FILE
    hint = f"`verlet-bench bench --out {root}` adds this machine's speed tables"
    if not path.exists():
        return Speed(None, f"No {BENCH_FILE} in this folder: {hint}.")
    try:
        result = json.loads(path.read_text())
        text = report(result)
    except (OSError, ValueError, KeyError, TypeError, IndexError) as err:
        return Speed(None, f"{BENCH_FILE} could not be read ({type(err).__name__}: {err}); {hint}.")
    command = result.get("command", "verlet-bench bench")
    try:
        scaling, criterion = scaling_points(result)
    except (KeyError, TypeError, ValueError):
        scaling, criterion = {}, ""
    return Speed(text, f"From {BENCH_FILE}, written by `{command}`.", scaling, criterion)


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


def exponent(points: Points) -> float | None:
    """The least-squares slope of log cost against log links (None below two sizes)."""
    if len({n for n, _ in points}) < 2:
        return None
    n, c = np.log([p[0] for p in points]), np.log([p[1] for p in points])
    return float(np.polyfit(n, c, 1)[0])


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
        base = PALETTE_NAMES.get(label.removesuffix(" coloured"), label.removesuffix(" coloured"))
        style = "o--" if label.endswith(" coloured") else "o-"
        ax.plot(*zip(*pts, strict=True), style, color=colour(base), lw=1.8, label=name)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("links of the rope")
    ax.set_ylabel("stepping wall time per simulated second [s/s]")
    ax.set_title(f"cost at equal accuracy ({speed.criterion or 'qualifying runs'})", fontsize=9)
    ax.legend(fontsize=7, frameon=False)
    layout(fig, title=True)
    return save_png(fig, path)
