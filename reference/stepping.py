"""The step loop every stepped engine shares, its blow-up rule, and the Trajectory it makes.

An adapter gives two closures: ``advance(s)`` performs step s (all its substeps) and
``read()`` returns the engine's state as an array (any shape, the same every time). The
loop records sample 0 before the clock starts, then the state after every
``record_every``-th step; the wall time of ``advance`` (the stepping) and of ``read`` (the
readout) are kept apart as well as the whole loop's. Blow-up rule: the run ends at the
first step whose state is not finite, or that ``advance`` flags (it returns the first bad
step and why); every sample from the bad step on is dropped and ``blew_up_at`` is that
step's time.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from verlet import Model, Trajectory

NON_FINITE = "non-finite state"

# advance(s) -> None, or (first bad step, why) when the engine itself flags a failure
Advance = Callable[[int], tuple[int, str] | None]


@dataclass(frozen=True)
class Samples:
    """What `step_loop` recorded.

    states: shape (k, *state) the engine states read, sample i after step i * record_every.
    times: shape (k,) [s]. wall_seconds: the loop alone. blew_up_at [s] and failure (why)
    are None for a run that went through. step_seconds, readout_seconds: the parts of the
    loop's wall time spent in ``advance`` and in ``read`` [s] (the rest is the loop's own
    bookkeeping: the finiteness test, storing the samples, the clock reads).
    """

    states: np.ndarray
    times: np.ndarray
    wall_seconds: float
    blew_up_at: float | None
    failure: str | None
    step_seconds: float = float("nan")
    readout_seconds: float = float("nan")


def step_loop(
    advance: Advance,
    read: Callable[[], np.ndarray],
    dt: float,
    steps: int,
    record_every: int,
    *,
    read_every_step: bool = True,
) -> Samples:
    """Run ``steps`` steps of dt [s] and record every ``record_every``-th state.

    read_every_step: read (and test for finiteness) after every step; False reads only
    the steps recorded, for engines that flag failures through ``advance``.
    """
    first = np.asarray(read())
    states = np.empty((steps // record_every + 1, *first.shape))
    states[0] = first
    written, bad, why = 1, None, None
    isfinite, clock = np.isfinite, time.perf_counter
    stepping = reading = 0.0
    t0 = clock()
    for s in range(1, steps + 1):
        ta = clock()
        flagged = advance(s)
        tb = clock()
        stepping += tb - ta
        if flagged is not None:
            bad, why = flagged
            break
        keep = s % record_every == 0
        if keep or read_every_step:
            state = read()
            reading += clock() - tb
            if not isfinite(state).all():
                bad, why = s, NON_FINITE
                break
            if keep:
                states[written] = state
                written += 1
    wall = clock() - t0
    if bad is not None:
        written = min(written, -(-bad // record_every))  # samples of steps before `bad`
    return Samples(
        states=states[:written],
        times=np.arange(written) * dt * record_every,
        wall_seconds=wall,
        blew_up_at=None if bad is None else bad * dt,
        failure=why,
        step_seconds=stepping,
        readout_seconds=reading,
    )


def full_state(
    model: Model, moving: np.ndarray | slice, positions: np.ndarray, velocities: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Samples of every particle, shape (k, n, d) [m, m/s], from those of the ``moving``
    ones (k, len(moving), d): the others keep their t = 0 position and zero velocity."""
    k = positions.shape[0]
    pos = np.empty((k, *model.positions.shape))
    vel = np.zeros((k, *model.positions.shape))
    pos[:] = model.positions
    pos[:, moving] = positions
    vel[:, moving] = velocities
    return pos, vel


def trajectory(
    model: Model,
    samples: Samples,
    positions: np.ndarray,
    velocities: np.ndarray,
    settings: dict[str, Any],
    info: dict[str, Any],
) -> Trajectory:
    """The Trajectory of a stepped run: positions, velocities (k, n, d) in the model's axes.

    info gains ``blow_up`` (why the run ended early, or None), ``step_seconds`` and
    ``readout_seconds`` (the samples' split of the loop's wall time [s], unless the engine
    put its own in ``info``) and the largest t = 0 differences from the model [m, m/s]
    (nonzero when the engine cannot hold its state).
    """
    split = {"step_seconds": samples.step_seconds, "readout_seconds": samples.readout_seconds}
    info = {**split, **info, "blow_up": samples.failure}
    if len(positions):  # an engine may flag its very first step (no sample kept)
        info["initial_position_error"] = float(np.abs(positions[0] - model.positions).max())
        info["initial_velocity_error"] = float(np.abs(velocities[0] - model.velocities).max())
    return Trajectory(
        times=samples.times,
        positions=positions,
        velocities=velocities,
        wall_seconds=samples.wall_seconds,
        settings=settings,
        blew_up_at=samples.blew_up_at,
        info=info,
    )
