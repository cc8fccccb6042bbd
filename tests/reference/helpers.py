"""Small shared helpers and models of the engine tests."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.interpolate import CubicHermiteSpline

import verlet

G = 9.81  # [m/s^2] standard gravity, the default of verlet.Model and its builders


def hermite_period(times: np.ndarray, x: np.ndarray, v: np.ndarray) -> float:
    """Mean period [s] between upward zero crossings of x, located on the cubic Hermite
    interpolant of the samples x and their exact derivatives v (error O(h^4))."""
    spline = CubicHermiteSpline(times, x, v)
    roots = np.unique(np.round(spline.roots(extrapolate=False), 13))
    up = roots[spline(roots, 1) > 0]
    assert up.size >= 2, "fewer than two upward crossings"
    return float((up[-1] - up[0]) / (up.size - 1))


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


def chain10(angle: float | None = None) -> verlet.Model:
    """A planar chain of 10 links (0.1 m, 0.1 kg): straight at ``angle`` [rad] from down and
    at rest, or (None) at random angles and angular velocities (seed 7)."""
    rng = np.random.default_rng(7)
    if angle is not None:
        return verlet.chain([angle] * 10, 0.1, 0.1)
    return verlet.chain(rng.uniform(-2, 2, 10), 0.1, 0.1, angular_velocities=rng.uniform(-3, 3, 10))


def tree_y() -> verlet.Model:
    """A Y: root 0 -> 1, then 1 -> 2 and 1 -> 3, moving at t = 0."""
    pos = np.array([[0.0, 0.0], [0.3, -0.4], [0.3, -0.9], [0.7, -0.7]])
    vel = np.array([[0.0, 0.0], [0.8, 0.6], [0.8 + 1.0, 0.6], [0.8 + 0.6, 0.6 + 0.8]])
    return verlet.Model(
        positions=pos, velocities=vel, masses=[np.inf, 1.0, 0.5, 0.7], i=[0, 1, 1], j=[1, 2, 3]
    )


# planar trees pinned at one root and moving at t = 0: a pendulum off the origin, a chain, a Y
MOVING_TREES = {
    "pendulum": lambda: verlet.chain([0.7], 1.0, 1.0, pivot=(0.5, 2.0), angular_velocities=[1.5]),
    "chain10": chain10,
    "tree": tree_y,
}


def star(links: int, dim: int = 2) -> verlet.Model:
    """``links`` pendulums (0.1 m, 0.01 kg) hanging from one pin at the origin, each
    tilted its own way: links on the pin that no cut can share out among multibodies."""
    a = np.linspace(-1.0, 1.0, links)
    bobs = 0.1 * np.stack([np.sin(a), -np.cos(a)], axis=1)
    if dim == 3:
        bobs = np.insert(bobs, 1, 0.05 * np.cos(3 * a), axis=1)
    return verlet.Model(
        positions=np.vstack([np.zeros(dim), bobs]),
        masses=[np.inf] + [0.01] * links,
        i=np.zeros(links, dtype=int),
        j=np.arange(1, links + 1),
        rest=np.linalg.norm(bobs, axis=1),
        gravity=(0.0, -G) if dim == 2 else (0.0, 0.0, -G),
    )


def with_forces(base: verlet.Model, **forces: Any) -> verlet.Model:
    """``base``'s positions, masses and rods, at rest, under other external ``forces``
    (``wind`` [N], ``gravity`` [m/s^2]) and the model defaults otherwise."""
    return verlet.Model(positions=base.positions, masses=base.masses, i=base.i, j=base.j, **forces)


def assert_first_sample_is_the_model(tr: verlet.Trajectory, model: verlet.Model) -> None:
    """The t = 0 sample of ``tr`` is ``model``'s state."""
    # the model mapped into the engine's axes and back: only rounding differs
    np.testing.assert_allclose(tr.positions[0], model.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tr.velocities[0], model.velocities, rtol=0, atol=1e-12)
