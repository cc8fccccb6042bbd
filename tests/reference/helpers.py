"""Small shared helpers and models of the engine tests."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.interpolate import CubicHermiteSpline

import verlet
from reference.engine import validate_settings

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


def rounding(tr: verlet.Trajectory) -> float:
    """The relative rounding of the engine's state: float32's eps (1.2e-7) for a run
    that recorded ``precision`` float32, else 1e-12 (float64 with room for the axes'
    mapping)."""
    if tr.settings.get("precision") == "float32":
        return float(np.finfo(np.float32).eps)
    return 1e-12


def assert_first_sample_is_the_model(tr: verlet.Trajectory, model: verlet.Model) -> None:
    """The t = 0 sample of ``tr`` is ``model``'s state."""
    # the model mapped into the engine's axes and back: only rounding differs, one
    # rounding of each coordinate to the engine's precision
    eps = rounding(tr)
    size = max(1.0, float(np.abs(model.positions).max()))
    speed = max(1.0, float(np.abs(model.velocities).max()))
    np.testing.assert_allclose(tr.positions[0], model.positions, rtol=0, atol=eps * size)
    np.testing.assert_allclose(tr.velocities[0], model.velocities, rtol=0, atol=eps * speed)


def rope_tensions(model: verlet.Model, shape: np.ndarray) -> np.ndarray:
    """Tension [N] of each link, shape (m,), of a rope whose constraint k joins particles
    k and k + 1, hanging still in ``shape`` (n, 2) under gravity alone: the horizontal
    pull H is the same in every link, and each free particle's weight m g is what the
    vertical pulls H tan(phi) of its two links differ by."""
    steps = np.diff(shape, axis=0)
    slope = steps[:, 1] / steps[:, 0]
    weight = -model.masses[1:-1] * model.gravity[1]
    pull = float(np.median(weight / np.diff(slope)))
    return pull * np.linalg.norm(steps, axis=1) / np.abs(steps[:, 0])


# equality softness of the MuJoCo engines' tests: their defaults and MuJoCo's own
SOFTNESS = {
    "adapter-defaults": {},
    "mujoco-defaults": {"eq_timeconst": 0.02, "eq_impedance": 0.95},
}


def off_the_particles() -> verlet.Model:
    """A pendulum and a particle 2 on no constraint."""
    return verlet.Model(positions=[[0, 0], [0, -1], [1, 0]], masses=[np.inf, 1, 1], i=[0], j=[1])


def stretched_rod() -> verlet.Model:
    """A pendulum that starts 1.2 m from its pin on a 1 m rod."""
    return verlet.Model(positions=[[0, 0], [0, -1.2]], masses=[np.inf, 1], i=[0], j=[1], rest=[1.0])


def assert_spring_bobs(engine: Any, dim: int) -> None:
    """A 0.5 kg particle on a spring of compliance 0.01 m/N (k = 100 N/m, rest 1 m) below
    a pin, released 1.2 m down, bobs in ``engine`` about rest + m g / k with the period
    2 pi sqrt(m / k) (the closed form of a linear spring)."""
    mass, compliance = 0.5, 1e-2
    down = [[0.0, 0.0], [0.0, -1.2]] if dim == 2 else [[0.0, 0.0, 0.0], [0.0, 0.0, -1.2]]
    model = verlet.Model(
        positions=down, masses=[np.inf, mass], i=[0], j=[1], rest=[1.0], compliance=[compliance]
    )
    traj = engine.simulate(model, 1e-3, 4000)
    assert traj.settings["springs"].startswith("1 spatial tendons")
    height = traj.positions[:, 1, -1]
    rest = -(1.0 + mass * G * compliance)
    # RK4 at w dt = 0.014: measured period error 3.3e-10 relative; bound ~10x
    period = period_from_crossings(traj.times, height - rest)
    assert abs(period / (2 * np.pi * np.sqrt(mass * compliance)) - 1) < 3e-9
    # released at rest it turns at 1.2 m and at the mirror point about rest; a sample lies
    # within half a step of the top, A (1 - cos(w dt / 2)) <= 5e-6 m (measured 1.2e-9)
    assert abs(height.min() + 1.2) < 1e-9
    assert abs(height.max() - (2 * rest + 1.2)) < 1e-5
    assert np.abs(traj.positions[:, 1, :-1]).max() == 0.0  # straight down, no sideways push


def assert_free_spring_oscillates(engine: Any) -> None:
    """Two free particles (1 and 3 kg) on a spring (compliance 0.01 m/N, rest 0.5 m),
    released 0.1 m stretched and falling: their separation oscillates with the period
    2 pi sqrt(mu c) of the reduced mass mu = 0.75 kg, their centre falls freely."""
    masses, compliance = np.array([1.0, 3.0]), 1e-2
    model = verlet.Model(
        positions=[[0.0, 0.0, 1.0], [0.6, 0.0, 1.0]],
        masses=masses,
        i=[0],
        j=[1],
        rest=[0.5],
        compliance=[compliance],
    )
    traj = engine.simulate(model, 1e-3, 4000)
    gap = traj.positions[:, 1, 0] - traj.positions[:, 0, 0]
    mu = masses.prod() / masses.sum()
    # RK4 at w dt = 0.012: measured period error -6.8e-10 relative; bound ~4x
    period = period_from_crossings(traj.times, gap - 0.5)
    assert abs(period / (2 * np.pi * np.sqrt(mu * compliance)) - 1) < 3e-9
    centre = traj.positions[:, :, 2] @ masses / masses.sum()
    # no net force but gravity: the centre falls as g t^2 / 2, exactly under RK4 but for
    # round-off over the 78 m it falls (measured 4.1e-12 m)
    assert np.abs(centre - (1.0 - G * traj.times**2 / 2)).max() < 1e-10


def full_settings(engine: Any, **overrides: Any) -> dict[str, Any]:
    """``engine``'s complete settings with ``overrides``, as `simulate` fills them."""
    return validate_settings(engine.name, engine.settings_spec, overrides)
