"""What the pybullet adapters share: a private physics client, the axes mapping, the
world reset, the wind, the step loop's closures, the settings record, and the run of the
adapters that build a world of links (multibody and p2p rope) from their built world.

pybullet is 3-D with its gravity set freely (setGravity). A planar model's (x, y) goes
into pybullet's (x, z) plane (y = 0), so the model's gravity along -y is pybullet's -z; a
3-D model's (x, y, z) is pybullet's (x, y, z) as it is, with gravity the model's vector
(the 3-D scenarios' -z). Every readout maps back, so trajectories are in the model's axes.
"""

from __future__ import annotations

import atexit
import importlib.metadata
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet
from pybullet_utils import bullet_client

from reference.c_output import c_output_muted
from reference.engine import EngineBase, TreeEngine
from reference.stepping import Samples, full_state, step_loop, trajectory
from reference.topology import Tree
from verlet import Event, Model, Trajectory, timeline

VERSION = importlib.metadata.version("pybullet")

# Substeps are k calls of stepSimulation with fixedTimeStep = dt / k and numSubSteps = 0.
# pybullet's own numSubSteps = k runs Bullet's fixed-step accumulator, which drops a substep
# when k * (dt / k) rounds below dt (dt = 0.1, k = 11 does 10 on some steps); numSubSteps = 0
# and 1 both mean one plain step of fixedTimeStep (bit-identical).
SUBSTEPPING = "k stepSimulation calls of fixedTimeStep = dt / k (numSubSteps = 0)"


def to_engine(vectors: np.ndarray) -> np.ndarray:
    """Model vectors -> pybullet vectors (..., 3): planar (..., 2) into the x-z plane,
    3-D (..., 3) unchanged (a copy)."""
    v = np.asarray(vectors, dtype=float)
    if v.shape[-1] == 3:
        return v.copy()
    out = np.zeros((*v.shape[:-1], 3))
    out[..., 0] = v[..., 0]
    out[..., 2] = v[..., 1]
    return out


def from_engine(xyz: np.ndarray, dim: int = 2) -> np.ndarray:
    """pybullet vectors (..., 3) -> model vectors of dimension ``dim``: planar (..., 2)
    from (x, z), 3-D (..., 3) unchanged."""
    xyz = np.asarray(xyz, dtype=float)
    return xyz if dim == 3 else xyz[..., ::2]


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
            with c_output_muted(1):  # the server prints "argv[0]=" on connect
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

    def reset(
        self,
        h: float,
        iterations: int,
        gravity: np.ndarray,
        erp: float | None = None,
        *,
        deformable: bool = False,
    ):
        """Empty the world (a deformable one if ``deformable``); set fixedTimeStep h [s],
        numSubSteps 0, numSolverIterations, gravity (3,) [m/s^2] and, if given, the global
        erp. Returns the client."""
        c = self.api
        if deformable:
            c.resetSimulation(pybullet.RESET_USE_DEFORMABLE_WORLD)
        else:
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
    client,
    model: Model,
    targets: list[tuple[int, int]],
    drag_masses: np.ndarray | None = None,
) -> Callable[[np.ndarray], None] | None:
    """The ``push`` of `step_loop` for the model's wind (and, given ``drag_masses``, its
    drag), or None when there is nothing to push.

    targets: one (body, link) per row of the state ``read`` returns (link -1: the base).
    push(state) applies the wind (the model's constant force per particle [N], in engine
    axes) at each row's position (state[:, :3]) in WORLD_FRAME, so it adds no torque.
    drag_masses: shape (rows,) [kg], the particle mass of each row: the model's linear
    drag is then the force -m drag v of the row's velocity (state[:, 3:]) at the start of
    the substep, added to the wind (explicit, first order in the step like pybullet's
    own integrator).
    """
    wind = to_engine(model.wind)
    drag = model.drag if drag_masses is not None else 0.0
    if not np.any(wind != 0) and drag == 0:
        return None
    frame = pybullet.WORLD_FRAME
    apply = client.applyExternalForce
    if drag == 0:
        force = wind.tolist()

        def push(state: np.ndarray) -> None:
            for (body, link), at in zip(targets, state[:, :3].tolist(), strict=True):
                apply(body, link, force, at, frame)

        return push
    rate = -drag * np.asarray(drag_masses, float)[:, None]

    def push_with_drag(state: np.ndarray) -> None:
        forces = (wind + rate * state[:, 3:]).tolist()
        for (body, link), at, f in zip(targets, state[:, :3].tolist(), forces, strict=True):
            apply(body, link, f, at, frame)

    return push_with_drag


def run_world(
    client,
    model: Model,
    moving: np.ndarray,
    read: Callable[[], np.ndarray],
    dt: float,
    steps: int,
    settings: Mapping[str, Any],
    push: Callable[[np.ndarray], None] | None = None,
    events: Callable[[Event], None] | None = None,
) -> tuple[Samples, np.ndarray, np.ndarray]:
    """Step the client's world with the shared `step_loop` (settings ``substeps`` and
    ``record_every``); returns the samples and the positions, velocities (k, n, d) of
    every particle in the model's axes.

    moving: shape (k,) indices of the model particles that ``read`` returns, in its
    order; the others keep their t = 0 position and zero velocity. read() gives the
    engine-axes state, shape (k, 6): position [m] then velocity [m/s]. push(state)
    applies this substep's external forces (pybullet clears them after every
    stepSimulation), so with a push the state is read after every substep, inside the
    stepping (the forces need it); without one, advance only steps and the readout after
    each step is `step_loop`'s, timed apart (``step_seconds``, ``readout_seconds``).
    events(e): applies event e of the model's timeline (`BuiltWorld.events`); each is
    applied right after the step k its time names (`verlet.timeline.schedule`; k = 0:
    before the first step), inside the stepping, so the sample at step k shows the state
    it acts on; None without a timeline.
    """
    step, substeps = client.stepSimulation, settings["substeps"]
    plan = dict(timeline.schedule(model, dt, steps)) if events is not None else {}

    def apply(s: int) -> None:
        for e in plan.get(s, ()):
            events(e)

    apply(0)
    if push is None and events is not None:

        def advance(s: int) -> None:
            for _ in range(substeps):
                step()
            apply(s)

        samples = step_loop(advance, read, dt, steps, settings["record_every"])
    elif push is None:

        def advance(_s: int) -> None:
            for _ in range(substeps):
                step()

        samples = step_loop(advance, read, dt, steps, settings["record_every"])
    else:
        state = read()

        def advance(s: int) -> None:
            nonlocal state
            for _ in range(substeps):
                push(state)
                step()
                state = read()
            apply(s)

        samples = step_loop(advance, lambda: state, dt, steps, settings["record_every"])
    raw = samples.states
    d = model.dim
    pos, vel = full_state(model, moving, from_engine(raw[..., :3], d), from_engine(raw[..., 3:], d))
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

    def reset(
        self,
        dt: float,
        settings: Mapping[str, Any],
        gravity: np.ndarray,
        *,
        deformable: bool = False,
    ):
        """The client's world emptied for a run of steps dt [s] with the validated
        ``settings`` (`Client.reset`): fixedTimeStep dt / substeps, numSolverIterations
        from ``iterations``, the global erp from ``erp`` where the engine has that setting,
        gravity (3,) [m/s^2] in engine axes. Returns the client."""
        h = dt / settings["substeps"]
        erp = settings.get("erp")
        return self.client.reset(h, settings["iterations"], gravity, erp, deformable=deformable)


@dataclass(frozen=True)
class BuiltWorld:
    """What a links adapter (`LinksBase`) built in its client for one run.

    moving: shape (k,) the model particles ``read`` returns, in its order. read() gives
    their engine-axes state, shape (k, 6): position [m] then velocity [m/s]. targets:
    the (body, link) of each row, where the wind acts; wind_at: what a row is, for the
    record. mapping: how the model was mapped (settings record entries, before ``wind``);
    drag: how drag was mapped; info: the Trajectory's info. drag_masses: shape (k,) [kg]
    the particle mass of each row when the model's drag is applied as a force
    (`wind_push`), None when the adapter maps drag itself. events(e): applies one event
    of the model's timeline to the world now (`run_world` calls it at the event's step),
    None for a model without a timeline.
    """

    moving: np.ndarray
    read: Callable[[], np.ndarray]
    targets: list[tuple[int, int]]
    wind_at: str
    mapping: dict[str, Any]
    drag: str
    info: dict[str, Any]
    drag_masses: np.ndarray | None = None
    events: Callable[[Event], None] | None = None


class LinksBase(PybulletBase):
    """A pybullet adapter that builds the model's links as bodies: its run is the reset
    world (gravity in engine axes), the subclass's ``_build``, then `run_world` with the
    wind at each row of the state, and the settings record.
    """

    def _build(self, c, model: Model, settings: dict[str, Any]) -> BuiltWorld:
        """Create the model in the emptied client ``c`` with its t = 0 state."""
        raise NotImplementedError

    def _simulate(
        self, model: Model, dt: float, steps: int, settings: dict[str, Any]
    ) -> Trajectory:
        c = self.reset(dt, settings, to_engine(model.gravity))
        world = self._build(c, model, settings)
        push = wind_push(c, model, world.targets, world.drag_masses)
        samples, pos, vel = run_world(
            c, model, world.moving, world.read, dt, steps, settings, push, world.events
        )
        out = {
            **stepping_settings(self, dt, steps, settings),
            **world.mapping,
            "wind": (
                f"applyExternalForce at {world.wind_at} (WORLD_FRAME) every substep"
                if np.any(model.wind != 0)
                else "none"
            ),
            "drag": world.drag,
        }
        return trajectory(model, samples, pos, vel, out, world.info)


class PlanarTreeBase(LinksBase, TreeEngine):
    """A `LinksBase` adapter of planar trees hanging from one pinned particle: the
    subclass's ``_build_tree`` gets the model's `Tree`."""

    def _build_tree(self, c, model: Model, tree: Tree, settings: dict[str, Any]) -> BuiltWorld:
        """Create the model's tree in the emptied client ``c`` with its t = 0 state."""
        raise NotImplementedError

    def _build(self, c, model: Model, settings: dict[str, Any]) -> BuiltWorld:
        return self._build_tree(c, model, self.tree(model), settings)
