"""What the pybullet adapters share: a private physics client, the plane mapping, the
world reset, the wind, the step loop's closures and the settings record.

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
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import numpy as np
import pybullet
from pybullet_utils import bullet_client

from reference.engine import EngineBase
from reference.stepping import Samples, full_state, step_loop
from reference.topology import Tree, tree_of
from verlet import Model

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


def planar_tree(model: Model) -> Tree | str:
    """The model's tree of links (`tree_of`), or why it is not a planar one."""
    if model.dim != 2:
        return f"needs a planar model (d = 2), got d = {model.dim}"
    return tree_of(model)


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


def run_world(
    client,
    model: Model,
    moving: np.ndarray,
    read: Callable[[], np.ndarray],
    dt: float,
    steps: int,
    substeps: int,
    record_every: int,
    push: Callable[[np.ndarray], None] | None = None,
) -> tuple[Samples, np.ndarray, np.ndarray]:
    """Step the client's world with the shared `step_loop`; returns the samples and the
    positions, velocities (k, n, d) of every particle in the model's axes.

    moving: shape (k,) indices of the model particles that ``read`` returns, in its
    order; the others keep their t = 0 position and zero velocity. read() gives the
    engine-axes state, shape (k, 6): position [m] then velocity [m/s]. push(state)
    applies this substep's external forces (pybullet clears them after every
    stepSimulation), so with a push the state is read after every substep.
    """
    step = client.stepSimulation
    state = read()

    def advance(_s: int) -> None:
        nonlocal state
        for _ in range(substeps):
            if push is not None:
                push(state)
                step()
                state = read()
            else:
                step()
        if push is None:
            state = read()

    samples = step_loop(advance, lambda: state, dt, steps, record_every)
    raw = samples.states
    pos, vel = full_state(model, moving, from_engine(raw[..., :3]), from_engine(raw[..., 3:]))
    return samples, pos, vel


def stepping_settings(
    engine: EngineBase, dt: float, steps: int, settings: Mapping[str, Any], **mapping: Any
) -> dict[str, Any]:
    """A run's settings record (`EngineBase.record`) with how it was stepped
    (SUBSTEPPING, fixedTimeStep = dt / substeps, numSubSteps 0, numSolverIterations),
    then the engine's ``mapping``."""
    return engine.record(
        dt,
        steps,
        settings,
        substepping=SUBSTEPPING,
        fixedTimeStep=dt / settings["substeps"],
        numSubSteps=0,
        numSolverIterations=settings["iterations"],
        **mapping,
    )


class PybulletBase(EngineBase):
    """What every pybullet adapter is: pybullet's version, and a private `Client`."""

    version = VERSION

    def __init__(self) -> None:
        self.client = Client()
