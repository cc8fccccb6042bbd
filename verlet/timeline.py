"""When a model's events happen in a run of steps of dt, and the model they leave.

An event at time t [s] applies before the first step whose start time is at or after t:
step k = ceil(t / dt), the start time k dt, counted to 1e-9 of a step so that a time on
the step grid (t = 0.5 s at dt = 1/240 s) is the step it names (120, not 121) despite
rounding. The run's state at k dt is the state after the event: a sample recorded at
that step shows it. An event at or after the last step's end never happens in the run.
Every engine and the truth apply an event at this same time k dt.
"""

from __future__ import annotations

import math

import numpy as np

from verlet.model import Event, Model

GRID_SLACK = 1e-9  # of a step: a time this close above a step's start is that step


def event_step(time: float, dt: float) -> int:
    """The step k (k >= 0) an event at ``time`` [s] applies before, for steps of ``dt`` [s]."""
    return max(0, math.ceil(time / dt - GRID_SLACK))


def schedule(model: Model, dt: float, steps: int) -> list[tuple[int, tuple[Event, ...]]]:
    """The model's events that happen in a run of ``steps`` steps of ``dt`` [s], grouped by
    the step they apply before (increasing, each step < steps), in timeline order."""
    out: dict[int, list[Event]] = {}
    for e in model.events:
        k = event_step(e.time, dt)
        if k < steps:
            out.setdefault(k, []).append(e)
    return [(k, tuple(group)) for k, group in out.items()]


def model_after(
    model: Model, events: tuple[Event, ...], positions: np.ndarray, velocities: np.ndarray
) -> Model:
    """``model`` as ``events`` (every event applied so far, in timeline order: their
    indices are the original model's) leave it, in the state ``positions``,
    ``velocities`` (n, d) [m, m/s], with no timeline: a released particle has its mass, a
    pinned one mass inf and velocity 0, a removed constraint is gone (the others keep
    their order). A particle released now was pinned, so the state gives it velocity 0.
    A pin's velocity jump along its constraints is not resolved here (the caller's
    constraint solve does it). Area / volume constraints are kept, with their targets."""
    masses = np.array(model.masses)
    keep = np.ones(model.constraint_count, bool)
    vel = np.array(velocities, np.float64)
    for e in events:
        if e.kind == "remove":
            keep[e.index] = False
        else:
            masses[e.index] = np.inf if e.kind == "pin" else e.mass
    vel[np.isinf(masses)] = 0.0
    return Model(
        positions=positions,
        velocities=vel,
        masses=masses,
        i=model.i[keep],
        j=model.j[keep],
        rest=model.rest[keep],
        compliance=model.compliance[keep],
        kinds=model.kinds[keep],
        gravity=model.gravity,
        wind=model.wind,
        drag=model.drag,
        name=model.name,
        areas=model.areas,  # targets given: held as at t = 0
    )


def first_release(model: Model) -> Event | None:
    """The model's first release event (in timeline order), or None."""
    return next((e for e in model.events if e.kind == "release"), None)


def released_model(model: Model) -> Model:
    """``model`` as its releases leave it at t = 0, with no timeline: every particle the
    timeline releases has its release mass from the start (an engine that builds a
    released pin as a body held at the pin until the event builds this model), the other
    events ignored; ``model`` itself when it has no timeline."""
    releases = tuple(e for e in model.events if e.kind == "release")
    if not model.events:
        return model
    return model_after(model, releases, model.positions, model.velocities)


def present(model: Model, times: np.ndarray) -> np.ndarray:
    """shape (k, m) bool: which constraints act in the samples at ``times`` (k,) [s]; a
    sample at or after a removal's time (the event step's start, within GRID_SLACK of a
    step of at most 1 s) no longer has the removed constraint."""
    out = np.ones((times.shape[0], model.constraint_count), bool)
    for e in model.events:
        if e.kind == "remove":
            out[times >= e.time - GRID_SLACK, e.index] = False
    return out
