"""The trajectory player's data: the recorded motion of every engine per headline scenario,
resampled on a common time grid and rounded, ready to embed in the page as JSON."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from experiments import metrics as em
from reports.figures import colour
from reports.load import Results
from reports.series import model_of, plane
from reports.tables import Table

FRAMES = 90  # frames per scenario: smooth enough to follow, small enough to embed
DECIMALS = 3  # millimetres


def _frames(times: np.ndarray, pos: np.ndarray, grid: np.ndarray) -> list[list[float] | None]:
    """pos (k, n, d) sampled on ``grid`` (q,), flattened (x0, y0, x1, ...); None past the end."""
    inside = grid <= times[-1] + 1e-9
    out: list[list[float] | None] = [None] * len(grid)
    if inside.any():
        at = em.sample_at(times, pos, grid[inside])
        flat = np.round(plane(at), DECIMALS).reshape(int(inside.sum()), -1)
        for k, row in zip(np.flatnonzero(inside), flat, strict=True):
            out[int(k)] = row.tolist() if np.all(np.isfinite(row)) else None
    return out


def scene(results: Results, table: Table) -> dict[str, Any] | None:
    """One scenario's player data, or None when no engine has a trajectory."""
    cells = [r.cell for r in table.rows if r.cell is not None and r.cell.path is not None]
    if table.truth_cell is not None:
        cells = [table.truth_cell, *cells]
    runs = []
    for c in cells:
        data = results.data(c)
        if data is None or len(data.times) < 2:
            continue
        runs.append((c, data))
    if not runs:
        return None
    end = (
        max(float(d.times[-1]) for c, d in runs if c.blew_up_at is None)
        if any(c.blew_up_at is None for c, _ in runs)
        else max(float(d.times[-1]) for _, d in runs)
    )
    grid = np.linspace(0.0, end, FRAMES)
    calm = [d.positions for c, d in runs if c.blew_up_at is None] or [runs[0][1].positions[:1]]
    pts = plane(np.concatenate([p.reshape(-1, p.shape[-1]) for p in calm]))
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    model = model_of(runs[0][0])
    bonds = [] if model is None else np.stack([model.i, model.j], 1).tolist()
    pinned = [] if model is None else np.flatnonzero(model.pinned).tolist()
    out_runs = []
    for c, d in runs:
        label = "truth" if c is table.truth_cell else c.label
        note = f"exploded at t = {c.blew_up_at:.3g} s" if c.blew_up_at is not None else ""
        out_runs.append(
            {
                "label": label,
                "colour": colour(label),
                "note": note,
                "frames": _frames(d.times, d.positions, grid),
            }
        )
    return {
        "title": table.title,
        "scenario": table.scenario,
        "slug": table.slug,
        "times": np.round(grid, 4).tolist(),
        "bounds": [float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])],
        "bonds": bonds,
        "pinned": pinned,
        "runs": out_runs,
    }


def player_data(results: Results, tables: list[Table]) -> dict[str, Any]:
    """Every headline scenario's scene; scenes without trajectories are left out."""
    scenes = [s for t in tables if (s := scene(results, t)) is not None]
    for s in scenes:
        for r in s["runs"]:
            r["frames"] = [
                f if f is None or all(map(math.isfinite, f)) else None for f in r["frames"]
            ]
    return {"scenes": scenes}
