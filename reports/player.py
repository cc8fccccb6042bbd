"""The trajectory player's data: the frames each run stored (experiments.scoring, on a grid
that depends only on the run's duration), rounded, ready to embed in the page as JSON.
The page plays them in real time by default (reports/assets/player.js: the simulated time
advances with the wall clock times the chosen speed, each frame shown at its stored time)."""

from __future__ import annotations

from typing import Any

import numpy as np

from experiments.scoring import FRAME_RATE, MAX_FRAMES
from reports.figures import colour, representatives
from reports.tables import Table

DECIMALS = 3  # millimetres


def _frames(positions: np.ndarray) -> list[list[float] | None]:
    """Stored frames (f, n, 2) [m], flattened (x0, y0, x1, ...); None where not finite."""
    flat = np.round(positions, DECIMALS).reshape(len(positions), -1)
    return [row.tolist() if np.all(np.isfinite(row)) else None for row in flat]


def frames_note(times: np.ndarray) -> str:
    """What the player says about a scene's frames ``times`` (f,) [s]: '' when they come at
    the stored FRAME_RATE, else how many frames per simulated second the MAX_FRAMES cap left
    (real-time playback then holds each frame longer)."""
    span = float(times[-1] - times[0]) if len(times) >= 2 else 0.0
    if span <= 0:
        return ""
    rate = (len(times) - 1) / span
    if rate >= FRAME_RATE * 0.99:  # the grid rounds the count: within 1 % is the full rate
        return ""
    return (
        f"{len(times)} frames over {span:.3g} s: the runs store at most {MAX_FRAMES} frames, "
        f"so this scene has {rate:.3g} frames per simulated second, fewer than the "
        f"{FRAME_RATE:g} real time needs; each frame is held {1000 / rate:.0f} ms at 1x."
    )


def scene(table: Table) -> dict[str, Any] | None:
    """One table's player data (its truth and one run per engine + variant, with the
    frames the worker stored), or None when no run has frames."""
    cells = representatives(table)
    if table.truth_cell is not None:
        cells = [table.truth_cell, *cells]
    runs = [c for c in cells if "positions" in c.frames and len(c.frames["times"]) >= 2]
    if not runs:
        return None
    grid = runs[0].frames["times"]
    runs = [c for c in runs if c.frames["times"].shape == grid.shape]
    calm = [c.frames["positions"] for c in runs if c.blew_up_at is None] or [
        runs[0].frames["positions"][:1]
    ]
    pts = np.concatenate([p.reshape(-1, 2) for p in calm])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if not len(pts):
        return None
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    head = runs[0]
    out_runs = []
    for c in runs:
        label = "truth" if c is table.truth_cell else c.label
        note = f"exploded at t = {c.blew_up_at:.3g} s" if c.blew_up_at is not None else ""
        out_runs.append(
            {
                "label": label,
                "colour": colour(label),
                "note": note,
                "frames": _frames(c.frames["positions"]),
            }
        )
    return {
        "title": f"{table.group}: {table.title}",
        "scenario": table.scenario,
        "slug": table.slug,
        "times": np.round(grid, 4).tolist(),
        "note": frames_note(grid),
        "bounds": [float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])],
        "bonds": head.bonds.tolist(),
        "pinned": list(head.pinned),
        "releases": [[t, p] for t, p in head.releases],  # pins let go: not drawn after
        "runs": out_runs,
    }


def player_data(tables: list[Table]) -> dict[str, Any]:
    """A scene per table that has frames; a scenario instance shown once per duration."""
    scenes = []
    seen: set[tuple[str, str, float | None]] = set()
    for t in tables:
        ident = (t.scenario, t.params_key, t.duration)
        if ident in seen:
            continue
        s = scene(t)
        if s is not None:
            seen.add(ident)
            scenes.append(s)
    return {"scenes": scenes}
