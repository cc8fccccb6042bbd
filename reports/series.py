"""The time series a cell stored (experiments.scoring), as one record per run to draw.

Nothing is computed here: the worker scored and downsampled the series when the cell ran.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reports.load import CellRecord

FLOOR = 1e-16  # log-scale floor for errors that are exactly zero (round-off level)


@dataclass(frozen=True)
class Series:
    """Stored series of one run, all shape (k,) sampled at ``times`` [s] unless noted.

    tip: shape (k, 2) [m], the tip particle in the plane shown (x, vertical).
    error: distance of the farthest particle from the run's truth [m], or None.
    energy: |E - E0| / (E0 - V_min), or None. strain: max |l - l0| / l0, or None.
    """

    label: str
    times: np.ndarray
    tip: np.ndarray
    error: np.ndarray | None
    energy: np.ndarray | None
    strain: np.ndarray | None
    blew_up_at: float | None


def series_of(cell: CellRecord, label: str | None = None) -> Series | None:
    """The stored series of ``cell``, or None when it has none."""
    if not cell.has_trajectory:
        return None
    s = cell.series
    return Series(
        label or cell.label,
        s["times"],
        s["tip"],
        s.get("error"),
        s.get("energy"),
        s.get("strain"),
        cell.blew_up_at,
    )
