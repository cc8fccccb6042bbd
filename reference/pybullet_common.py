"""What the two pybullet adapters share: a private physics client, the plane mapping, the
world reset, the wind, the stepping loop and the settings record.

pybullet is 3-D with gravity along -z. A planar model's (x, y) goes into pybullet's
(x, z) plane (y = 0), and every readout maps back, so trajectories are in the model's axes.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import importlib.metadata
import os
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet
from pybullet_utils import bullet_client

from reference.engine import EngineBase
from verlet import Model, Trajectory

VERSION = importlib.metadata.version("pybullet")

# Substeps are k calls of stepSimulation with fixedTimeStep = dt / k and numSubSteps = 0.
# pybullet's own numSubSteps = k runs Bullet's fixed-step accumulator, which drops a substep
# when k * (dt / k) rounds below dt (dt = 0.1, k = 11 does 10 on some steps); numSubSteps = 0
# and 1 both mean one plain step of fixedTimeStep (bit-identical).
SUBSTEPPING = "k stepSimulation calls of fixedTimeStep = dt / k (numSubSteps = 0)"


def to_engine(xy: np.ndarray) -> np.ndarray:
    """Planar model vectors (..., 2) -> pybullet vectors (..., 3) in the x-z plane."""
    xy = np.asarray(xy, dtype=float)
    out = np.zeros((*xy.shape[:-1], 3))
    out[..., 0] = xy[..., 0]
    out[..., 2] = xy[..., 1]
    return out


def from_engine(xyz: np.ndarray) -> np.ndarray:
    """pybullet vectors (..., 3) -> planar model vectors (..., 2): (x, z) -> (x, y)."""
    return np.asarray(xyz, dtype=float)[..., ::2]


def planar_reason(model: Model) -> str | None:
    """Why a model is not planar, or None."""
    if model.dim != 2:
        return f"needs a planar model (d = 2), got d = {model.dim}"
    return None


def link_kinematics(model: Model, parent: np.ndarray, child: np.ndarray) -> tuple[np.ndarray, ...]:
    """Absolute angle and angular velocity of planar links at t = 0.

    parent, child: shape (links,) particle indices. Returns theta (links,) [rad] from
    straight down, positive toward +x, and omega (links,) [rad/s] = (r x v_rel) / |r|^2.
    """
    r = model.positions[child] - model.positions[parent]
    v = model.velocities[child] - np.where(
        model.pinned[parent][:, None], 0.0, model.velocities[parent]
    )
    theta = np.arctan2(r[:, 0], -r[:, 1])
    omega = (r[:, 0] * v[:, 1] - r[:, 1] * v[:, 0]) / np.einsum("kd,kd->k", r, r)
    return theta, omega


@contextlib.contextmanager
def _c_stdout_muted() -> Iterator[None]:
    """Send the process's C-level stdout (file descriptor 1) to /dev/null meanwhile."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        ctypes.CDLL(None).fflush(None)  # drop what C stdio buffered while muted
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


class Client:
    """A private pybullet physics server (DIRECT mode), created on first use.

    Every engine instance owns one, so engines never share or disturb each other's
    world. ``reset`` clears the world and sets every parameter again, because
    resetSimulation keeps fixedTimeStep and numSubSteps but resets gravity and the
    solver iterations.
    """

    def __init__(self) -> None:
        self._client: bullet_client.BulletClient | None = None

    @property
    def api(self) -> bullet_client.BulletClient:
        """The pybullet module bound to this client's server."""
        if self._client is None:
            with _c_stdout_muted():  # the server prints "argv[0]=" on connect
                self._client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
            # BulletClient.__del__ fails at interpreter exit (pybullet is torn down
            # first); disconnecting while the module still exists avoids that noise.
            atexit.register(self.close)
        return self._client

    def close(self) -> None:
        """Disconnect the server (idempotent)."""
        client, self._client = self._client, None
        if client is not None and client._client >= 0:
            try:
                pybullet.disconnect(physicsClientId=client._client)
            except pybullet.error:
                pass
            client._client = -1

    def reset(self, h: float, iterations: int, gravity: np.ndarray, erp: float | None = None):
        """Empty the world; set fixedTimeStep h [s], numSubSteps 0, numSolverIterations,
        gravity (3,) [m/s^2] and, if given, the global erp. Returns the client."""
        c = self.api
        c.resetSimulation()
        params: dict[str, float | int] = {
            "fixedTimeStep": h,
            "numSubSteps": 0,
            "numSolverIterations": iterations,
        }
        if erp is not None:
            params["erp"] = erp
        c.setPhysicsEngineParameter(**params)
        c.setGravity(*map(float, gravity))
        return c


@dataclass(frozen=True)
class Run:
    """Samples of a stepped run in the model's axes.

    times (k,) [s], positions and velocities (k, n, d), wall_seconds of the loop alone,
    blew_up_at [s] or None.
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    wall_seconds: float
    blew_up_at: float | None


def wind_push(
    client, model: Model, targets: list[tuple[int, int]]
) -> Callable[[np.ndarray], None] | None:
    """The ``push`` of `step_loop` for the model's wind, or None when there is none.

    targets: one (body, link) per row of the state ``read`` returns (link -1: the base).
    push(state) applies the wind (the model's constant force per particle [N], in engine
    axes) at each row's position (state[:, :3]) in WORLD_FRAME, so it adds no torque.
    """
    wind = to_engine(model.wind)
    if not np.any(wind != 0):
        return None
    force = wind.tolist()
    frame = pybullet.WORLD_FRAME
    apply = client.applyExternalForce

    def push(state: np.ndarray) -> None:
        for (body, link), at in zip(targets, state[:, :3].tolist(), strict=True):
            apply(body, link, force, at, frame)

    return push


def step_loop(
    client,
    model: Model,
    moving: np.ndarray,
    read: Callable[[], np.ndarray],
    dt: float,
    steps: int,
    substeps: int,
    record_every: int,
    push: Callable[[np.ndarray], None] | None = None,
) -> Run:
    """Step the client's world and record the state.

    moving: shape (k,) indices of the model particles that ``read`` returns, in its
    order; the others keep their t = 0 position and zero velocity. read() gives the
    engine-axes state, shape (k, 6): position [m] then velocity [m/s]. push(state)
    applies this substep's external forces (pybullet clears them after every
    stepSimulation). The state is read after every step; the first non-finite one ends
    the run and sets blew_up_at.
    """
    k = steps // record_every + 1
    raw = np.empty((k, len(moving), 6))
    state = raw[0] = read()
    written, blown = 1, None
    step, finite = client.stepSimulation, np.isfinite
    t0 = time.perf_counter()
    for s in range(1, steps + 1):
        for _ in range(substeps):
            if push is not None:
                push(state)
                step()
                state = read()
            else:
                step()
        if push is None:
            state = read()
        if not finite(state).all():
            blown = s * dt
            break
        if s % record_every == 0:
            raw[written] = state
            written += 1
    wall = time.perf_counter() - t0
    n, d = model.positions.shape
    pos = np.empty((written, n, d))
    vel = np.zeros((written, n, d))
    pos[:] = model.positions
    pos[:, moving] = from_engine(raw[:written, :, :3])
    vel[:, moving] = from_engine(raw[:written, :, 3:])
    return Run(
        times=np.arange(written) * dt * record_every,
        positions=pos,
        velocities=vel,
        wall_seconds=wall,
        blew_up_at=blown,
    )


def stepping_settings(
    engine: EngineBase, dt: float, steps: int, settings: Mapping[str, Any]
) -> dict[str, Any]:
    """The head of a run's settings record: engine, version, dt [s], steps, every setting
    (validated, defaults filled), then how it was stepped (SUBSTEPPING, fixedTimeStep =
    dt / substeps, numSubSteps 0, numSolverIterations)."""
    return {
        "engine": engine.name,
        "version": engine.version,
        "dt": dt,
        "steps": steps,
        **settings,
        "substepping": SUBSTEPPING,
        "fixedTimeStep": dt / settings["substeps"],
        "numSubSteps": 0,
        "numSolverIterations": settings["iterations"],
    }


def trajectory(model: Model, run: Run, settings: dict, info: dict) -> Trajectory:
    """The Trajectory of a Run. info gains the largest t = 0 differences from the model
    [m, m/s] (nonzero when the model's state is not one of rigid links)."""
    info = {
        **info,
        "initial_position_error": float(np.abs(run.positions[0] - model.positions).max()),
        "initial_velocity_error": float(np.abs(run.velocities[0] - model.velocities).max()),
    }
    return Trajectory(
        times=run.times,
        positions=run.positions,
        velocities=run.velocities,
        wall_seconds=run.wall_seconds,
        settings=settings,
        blew_up_at=run.blew_up_at,
        info=info,
    )
