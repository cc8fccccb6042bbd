"""The record every engine returns: sampled times, positions and velocities."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A simulated run, sampled every ``record_every`` steps from t = 0.

    Attributes:
        times: shape (k,) [s]; times[0] = 0.
        positions: shape (k, n, d) [m], in the model's own axes.
        velocities: shape (k, n, d) [m/s], or None where the engine has none.
        wall_seconds: wall-clock time of the stepping loop alone [s] (setup excluded).
        settings: every setting actually used, the engine name and version included.
        blew_up_at: time [s] of the first non-finite (or engine-flagged) state, else None.
            The arrays stop at the last good sample before it.
        info: engine-specific diagnostics (e.g. ``shake`` iteration counts).
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None
    wall_seconds: float
    settings: dict[str, Any] = field(default_factory=dict)
    blew_up_at: float | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        k = self.times.shape[0]
        if self.positions.shape[0] != k:
            raise ValueError(f"positions: {self.positions.shape[0]} samples, times has {k}")
        if self.velocities is not None and self.velocities.shape != self.positions.shape:
            raise ValueError(
                f"velocities: shape {self.velocities.shape} != positions {self.positions.shape}"
            )

    @property
    def exploded(self) -> bool:
        return self.blew_up_at is not None

    @property
    def duration(self) -> float:
        """Simulated time covered by the samples [s]."""
        return float(self.times[-1]) if self.times.size else 0.0
