"""Small shared helpers of the engine tests."""

from __future__ import annotations

import numpy as np

import verlet


def pendulum(amplitude_deg: float, length: float = 1.0, mass: float = 1.0) -> verlet.Model:
    """A planar point-mass pendulum released from rest at ``amplitude_deg`` from down."""
    return verlet.chain([np.radians(amplitude_deg)], length, mass, name="pendulum")


def period_from_crossings(times: np.ndarray, x: np.ndarray) -> float:
    """Mean period [s] of a signal from its upward zero crossings (linear interpolation).

    times: shape (k,) [s]; x: shape (k,), e.g. the bob's horizontal position [m].
    """
    s = np.signbit(x)
    up = np.flatnonzero(s[:-1] & ~s[1:])
    t = times[up] - x[up] * (times[up + 1] - times[up]) / (x[up + 1] - x[up])
    if t.size < 2:
        raise ValueError("fewer than two upward zero crossings")
    return float((t[-1] - t[0]) / (t.size - 1))
