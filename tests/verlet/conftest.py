"""Shared truths for the solver tests: closed forms and a DOP853 pendulum."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import verlet

G = 9.81


def pendulum_motion(
    times: np.ndarray, amplitude_rad: float, length: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Bob positions [m] and velocities [m/s], shape (k, 2) each, of the exact pendulum
    released at rest (DOP853, rtol = atol = 1e-12)."""
    sol = solve_ivp(
        lambda t, y: [y[1], -G / length * np.sin(y[0])],
        (0.0, float(times[-1])),
        [amplitude_rad, 0.0],
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        t_eval=times,
    )
    th, om = sol.y
    positions = np.stack([length * np.sin(th), -length * np.cos(th)], axis=1)
    velocities = np.stack([length * om * np.cos(th), length * om * np.sin(th)], axis=1)
    return positions, velocities


def max_error(traj: verlet.Trajectory, amplitude_rad: float) -> float:
    """Largest bob position error [m] of a pendulum trajectory against the exact one."""
    ref = pendulum_motion(traj.times, amplitude_rad)[0]
    return float(np.linalg.norm(traj.positions[:, 1] - ref, axis=1).max())


def observed_order(errors: list[float], dts: list[float]) -> float:
    """The slope of log error against log dt: the method's observed order."""
    return float(np.polyfit(np.log(dts), np.log(errors), 1)[0])


def energy_range_fraction(model: verlet.Model, traj: verlet.Trajectory) -> np.ndarray:
    """(E(t) - E(0)) / (E(0) - V_min) for a chain hanging from its pivot, shape (k,)."""
    e = model.energy(traj.positions, traj.velocities)
    free = ~model.pinned
    depth = np.sum(model.masses[free] * G * np.cumsum(model.rest)[: free.sum()])
    v_min = -depth  # every bob straight below the pivot (pivot at y = 0)
    return (e - e[0]) / (e[0] - v_min)


@pytest.fixture(scope="session")
def pendulum60() -> verlet.Model:
    return verlet.chain([np.radians(60.0)], 1.0, 1.0, name="pendulum")


def overflowing_bond() -> verlet.Model:
    """Two particles a bond apart at 1e150 m, one at 1e300 m/s: any step overflows."""
    return verlet.Model(
        positions=[[0.0, 0.0], [1e150, 0.0]],
        masses=[1.0, 1.0],
        i=[0],
        j=[1],
        rest=[1.0],
        velocities=[[0.0, 0.0], [1e300, 0.0]],
    )


def cloth(sag: float = 0.0, compliance: str = "all") -> verlet.Model:
    """A 3x3 cloth for the oracle and the explicit Euler tests (shape (9, 2) [m]).

    compliance: ``all`` (1e-4 m/N on every constraint: XPBD's alpha = c / h^2 matters at
    h = 1/120 s), ``none`` (rigid), or ``vertical`` (the vertical links springs of 1e-2
    m/N for jakobsen and shake, the rows rigid: k = 100 N/m, omega <= 89 rad/s, inside
    the explicit springs' limit omega h < 2 at h = 1/120 s).
    """
    # a 3x3 net pinned at its top corners, in a wind; nudged off the square lattice,
    # whose straight rows make the constraints redundant; the top middle particle
    # lowered by ``sag`` [m] (its rest lengths follow)
    net = verlet.grid(3, 3, 0.1, 0.05, pinned=[0, 2], wind=(0.02, 0.0))
    vertical = np.abs(net.j - net.i) == 3  # particle p = 3 r + c: a link down a column
    comp = {"all": np.full(net.constraint_count, 1e-4), "none": np.zeros(net.constraint_count)}
    comp["vertical"] = np.where(vertical, 1e-2, 0.0)
    nudge = np.random.default_rng(5).normal(0.0, 0.01, net.positions.shape)
    positions = net.positions + nudge * ~net.pinned[:, None]
    positions[1, 1] -= sag
    return verlet.Model(
        positions=positions,
        masses=net.masses,
        i=net.i,
        j=net.j,
        compliance=comp[compliance],
        wind=net.wind,
    )
