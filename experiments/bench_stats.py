"""The bench's statistics: a cost ratio as the median of interleaved per-repeat ratios with
its spread, and the verdict words a goal gets from that spread.

Every timing of the bench is taken once per repeat, and every repeat runs all the
configurations it compares in turn, so a slow phase of a shared machine hits both sides of
a ratio alike. A ratio is therefore formed within each repeat first; its median says how
far apart two costs are, its 10th to 90th percentile how sure that is.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

# the spread of a ratio: these percentiles of its per-repeat values (numpy's linear rule)
SPREAD_PERCENTILES = (10.0, 90.0)
MET, NOT_MET, NOISE = "goal met", "not met", "inside the noise"
UNMEASURED = "not measurable"


def spread(values: Sequence[float]) -> dict[str, Any]:
    """Median, spread (``low``, ``high``: SPREAD_PERCENTILES), ``min``, ``max`` and every
    value (``repeats``) of per-repeat figures, shape (repeats,); non-finite values (a run
    that took no time) are left out, and an empty or all-non-finite input gives NaNs."""
    v = np.asarray(values, dtype=float)
    kept = v[np.isfinite(v)]
    if kept.size == 0:
        nan = float("nan")
        return {"median": nan, "low": nan, "high": nan, "min": nan, "max": nan, "repeats": []}
    low, high = np.percentile(kept, SPREAD_PERCENTILES)
    return {
        "median": float(np.median(kept)),
        "low": float(low),
        "high": float(high),
        "min": float(kept.min()),
        "max": float(kept.max()),
        "repeats": v.tolist(),
    }


def ratio_spread(rows: Sequence[float], reference: Sequence[float]) -> dict[str, Any]:
    """`spread` of rows[r] / reference[r], both shape (repeats,) and measured in the same
    repeats r (not the ratio of the medians)."""
    rows_a, ref_a = np.asarray(rows, dtype=float), np.asarray(reference, dtype=float)
    if rows_a.shape != ref_a.shape:
        raise ValueError(f"ratio_spread: {rows_a.shape} repeats against {ref_a.shape}")
    with np.errstate(divide="ignore", invalid="ignore"):
        return spread(rows_a / ref_a)


def least_per_repeat(series: Sequence[Sequence[float]]) -> list[float]:
    """The least value of each repeat over several same-repeat series, shape (k, repeats)
    -> (repeats,): the cheapest of k configurations repeat by repeat."""
    return np.min(np.asarray(series, dtype=float), axis=0).tolist()


def verdict(ratio: dict[str, Any], goal: float, at_least: bool) -> str:
    """MET when the whole spread [low, high] of ``ratio`` (a `spread`) is on the goal's
    side of ``goal`` (``at_least``: ratio >= goal; else ratio <= goal), NOT_MET when it is
    wholly on the other side, NOISE when the goal lies inside it; UNMEASURED for a spread
    of no finite values."""
    low, high = ratio["low"], ratio["high"]
    if not (np.isfinite(low) and np.isfinite(high)):
        return UNMEASURED
    good, bad = (low >= goal, high < goal) if at_least else (high <= goal, low > goal)
    return MET if good else NOT_MET if bad else NOISE


def exponent(points: Sequence[tuple[int, float]]) -> float | None:
    """The least-squares slope k of log cost against log size over ``points`` ((size,
    cost), ...): cost ~ size^k; None below two sizes."""
    if len({n for n, _ in points}) < 2:
        return None
    n, c = np.log([p[0] for p in points]), np.log([p[1] for p in points])
    return float(np.polyfit(n, c, 1)[0])
