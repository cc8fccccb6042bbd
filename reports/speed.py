"""The report's speed section: the tables of a ``bench.json`` in the results folder.

``verlet-bench bench --out RESULTS_DIR`` writes it there; the report then shows this
machine's figures (projection kernels, wall time per simulated second, cost at equal
accuracy, the goals) as the bench printed them. No file, or one that cannot be read, gives
a line saying so instead.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from experiments.bench_text import report

BENCH_FILE = "bench.json"


@dataclass(frozen=True)
class Speed:
    """text: the bench's printed tables (None when there are none); note: where they come
    from, or why they are missing."""

    text: str | None
    note: str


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
    return Speed(text, f"From {BENCH_FILE}, written by `{command}`.")
