"""Scoring one run: every metric and every series the report draws, from the run's arrays.

Pure functions: arrays in, numbers and arrays out. No processes, no engines, no catalogue
look-ups and no engine names: what depends on the engine (a reversal run, a reference's own
error estimate, notes on how it was measured) is computed by the caller
(`experiments.execute`) and handed in.

Shapes: times (k,) [s]; positions, velocities (k, n, d) [m], [m/s]; the truth's arrays
likewise, on its own times. Series are downsampled to at most MAX_POINTS samples and player
frames to FRAME_RATE frames per simulated second (at most MAX_FRAMES), so a cell file holds
what a figure draws without the report touching the full trajectory.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from experiments import metrics as mt
from verlet import Model, timeline

MAX_POINTS = 1500  # samples of a figure's time series: more than a figure's pixel width
FRAME_RATE = 30.0  # player frames per simulated second
MAX_FRAMES = 300  # at most this many frames per run (a 100 s run: 3 frames per second)
SERIES = ("tip", "error", "energy", "strain")  # the series a cell may store, beside its times


@dataclass(frozen=True)
class Truth:
    """What a run is scored against. times (q,) [s], positions (q, n, d) [m] (None when
    there is no trajectory to compare with); shape (n, d) [m]: the settled state the run
    should end in (the hanging shape), or None; period [s]: the exact period of a single
    pendulum, or None."""

    times: np.ndarray | None = None
    positions: np.ndarray | None = None
    shape: np.ndarray | None = None
    period: float | None = None


@dataclass(frozen=True)
class Scored:
    """A scored run. metrics: name -> float or word (experiments.metrics.METRICS); series:
    ``times`` (s,) [s] plus the SERIES present, each (s,) except ``tip`` (s, 2) [m];
    frames: ``times`` (f,) [s] and ``positions`` (f, n, 2) [m] in the drawn plane (NaN past
    the end of the run); notes: how the metrics were computed."""

    metrics: dict[str, Any]
    series: dict[str, np.ndarray]
    frames: dict[str, np.ndarray]
    notes: dict[str, Any] = field(default_factory=dict)


def plane(positions: np.ndarray) -> np.ndarray:
    """The (horizontal, vertical) coordinates of positions (..., d): x, y, or x, z in 3-D."""
    return positions[..., [0, 1]] if positions.shape[-1] == 2 else positions[..., [0, 2]]


def tip_index(model: Model) -> int:
    """The particle a model's timeline releases first (where the motion starts); else the
    free particle farthest along the constraints from a pin (the chain's end, the hanging
    rope's middle, the cloth's bottom corner); the last particle without pins."""
    release = timeline.first_release(model)
    if release is not None:
        return int(release.index)
    n = model.particle_count
    if not model.pinned.any() or model.constraint_count == 0:
        return n - 1
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    graph = coo_matrix((model.rest, (model.i, model.j)), shape=(n, n))
    dist = dijkstra(graph, directed=False, indices=np.flatnonzero(model.pinned), min_only=True)
    dist = np.where(np.isfinite(dist), dist, -1.0)
    return int(np.flatnonzero(dist >= dist.max() - 1e-9)[-1])


def conserving_model(model: Model) -> Model | None:
    """The model whose energy (`experiments.metrics.energy`) a run of ``model`` conserves
    through its timeline, or None when an event changes the energy. A release keeps it
    when the released particle's mass counts from t = 0: pinned, it rests where it is
    (kinetic energy 0, potential constant), and a pin does no work, so nothing jumps when
    it lets go. A removed rigid constraint held no energy and did no work. A pin created
    mid-run stops a moving particle and the velocity along its constraints (an inelastic
    impulse that takes kinetic energy), and a removed compliant constraint takes its
    elastic energy: None. Otherwise `verlet.timeline.released_model` (the removed rigid
    constraints kept: they hold no energy)."""
    for e in model.events:
        if e.kind == "pin" or (e.kind == "remove" and model.compliance[e.index] > 0):
            return None
    return timeline.released_model(model)


def stride(k: int, limit: int = MAX_POINTS) -> int:
    return max(1, -(-k // limit))


def frame_times(duration: float) -> np.ndarray:
    """The player's frame times [s] for a run of ``duration`` [s]: FRAME_RATE per second,
    at most MAX_FRAMES, the same for every run of that duration."""
    count = int(min(MAX_FRAMES, max(2, round(duration * FRAME_RATE) + 1)))
    return np.linspace(0.0, duration, count)


def frames(times: np.ndarray, positions: np.ndarray, duration: float) -> dict[str, np.ndarray]:
    """Positions sampled at `frame_times`, in the drawn plane (f, n, 2) [m]; NaN where the
    run has no sample (past its end, or after it blew up)."""
    grid = frame_times(duration)
    out = np.full((len(grid), positions.shape[1], 2), np.nan)
    inside = grid <= (times[-1] + 1e-9 if len(times) else -1.0)
    if inside.any():
        out[inside] = plane(mt.sample_at(times, positions, grid[inside]))
    out[~np.isfinite(out).all(axis=(1, 2))] = np.nan
    return {"times": grid, "positions": out}


def _error_vs_truth(
    times: np.ndarray, pos: np.ndarray, truth: Truth
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(mask of samples within the truth's span (k,), the truth there (k', n, d) [m], the
    largest particle distance from it (k',) [m])."""
    if truth.times is None or truth.positions is None or not len(truth.times):
        return None
    if truth.positions.shape[1:] != pos.shape[1:]:
        return None
    keep = times <= truth.times[-1] + 1e-9
    ref = mt.sample_at(truth.times, truth.positions, times[keep])
    return keep, ref, mt.distances(pos[keep], ref).max(axis=1)


def score(
    model: Model,
    times: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray | None,
    *,
    walls: list[float],
    blew_up_at: float | None,
    duration: float,
    size: float,
    truth: Truth | None = None,
    extra: Mapping[str, float] | None = None,
) -> Scored:
    """Every metric, series and frame of one run (see the module docstring).

    walls: wall time [s] of each timing repeat; blew_up_at [s] or None; duration [s]
    asked for; size [m]: the system's size (scale of predictability_horizon); truth: what
    the run is scored against (None for a truth itself); extra: metrics computed by the
    caller (reversal_error, reference_error_estimate), stored as given.
    """
    pos = positions
    vel = mt.velocities_or_differences(times, pos, velocities)
    simulated = blew_up_at if blew_up_at is not None else duration
    # a constraint removed mid-run strains no more
    strain, pierce = mt.strains(model, pos, timeline.present(model, times) if len(pos) else None)
    out: dict[str, Any] = {
        "wall_per_sim_second": mt.wall_per_sim_second(walls, simulated),
        "realtime_factor": mt.realtime_factor(walls, simulated),
        "blew_up_at": float("nan") if blew_up_at is None else float(blew_up_at),
    }
    if strain is not None:  # none without a rigid equality (a soft body's edges are springs)
        out["max_strain"] = float(np.max(strain))
    elif model.constraint_count == 0:  # nothing to strain (a projectile): exactly 0
        out["max_strain"] = 0.0
    if pierce is not None:
        out["limit_pierce"] = pierce
    if blew_up_at is not None and len(times) <= 1:  # failed at its first step: no record
        out["max_strain"] = float("inf")
    notes: dict[str, Any] = {
        "velocities": "recorded" if velocities is not None else "central differences of positions"
    }
    s = stride(len(times))
    series: dict[str, np.ndarray] = {
        "times": times[::s],
        "tip": plane(pos[::s, tip_index(model)]),
    }
    if strain is not None:
        series["strain"] = strain[::s]
    gain = 0.0
    kept = conserving_model(model)
    if model.has_limits:
        notes["energy"] = (
            "the model has limits: one that engages is an inelastic impact, which takes "
            "kinetic energy in the truth too (reference.dae_limits): no energy metrics"
        )
    elif kept is None:
        notes["energy"] = (
            "the model's timeline pins a moving particle or removes a compliant constraint: "
            "no energy metrics (a new pin stops its particle and the velocity along its "
            "constraints, a removed spring takes its elastic energy away)"
        )
    elif len(times):
        assert kept is not None
        v_min, scale = mt.energy_range(kept)
        falls = model.pinned.any() and not kept.pinned.any()  # every pin let go
        if model.events:
            notes["energy"] = (
                "the timeline keeps the energy: a released particle's mass counts from "
                "t = 0 (a pin does no work, its particle rests until released) and a "
                "removed rigid constraint held none"
            )
        if falls:
            # nothing holds the body after its last pin lets go: its potential has no
            # floor, so the scale is the energy range it had while pinned
            _, scale = mt.energy_range(model)
            notes["energy"] += (
                "; every pin is released, so the energy is scaled by the range E(0) - V_min "
                "the model had while pinned (a falling body's has no floor)"
            )
        with np.errstate(all="ignore"):
            e = mt.energy(kept, pos, vel)
        if scale > 0:
            out["energy_error_max"] = mt.energy_error_max(e, scale)
            out["energy_drift"] = mt.energy_drift(times, e, scale)
            gain = float(np.max(e - e[0]) / scale)
            if duration >= 1.0 and not falls:  # the energy left above a floor it lacks
                out["energy_left_1s"] = mt.energy_left(times, e, v_min, scale)
            series["energy"] = np.abs(e[::s] - e[0]) / scale
        else:
            notes["energy"] = "energy range E(0) - V_min is not positive: no energy metrics"
    blown = blew_up_at is not None or not bool(np.all(np.isfinite(pos)))
    out["stability"] = mt.stability(blown, gain, out.get("max_strain", 0.0))
    if truth is not None:
        compared = _error_vs_truth(times, pos, truth)
        if compared is not None and compared[2].size:
            keep, ref, err = compared
            out["max_position_error"] = float(np.max(err))
            out["rms_position_error"] = mt.rms_position_error(pos[keep], ref)
            out["final_position_error"] = mt.final_position_error(pos[keep][-1], ref[-1])
            out["predictability_horizon"] = mt.predictability_horizon(times[keep], err, size)
            if blew_up_at is not None or not bool(np.all(np.isfinite(pos))):
                # a run that did not reach its end did not follow the truth over it: its
                # samples before the blow-up (only t = 0 when it failed at the first step)
                # would read as accurate
                for key in ("max_position_error", "rms_position_error", "final_position_error"):
                    out[key] = float("inf")
            full = np.full(len(times), np.nan)
            full[keep] = err
            series["error"] = full[::s]
            release = timeline.first_release(model)
            if release is not None:  # accuracy just before it and just after
                out.update(mt.release_errors(times, full, release.time))
        if truth.shape is not None and len(pos):
            out["final_position_error"] = mt.final_position_error(pos[-1], truth.shape)
            notes["final_position_error"] = "vs the exact settled shape"
        if truth.period is not None:
            x = pos[:, -1, 0] - model.positions[0, 0]
            out["period_error"] = mt.period_error(times, x, truth.period)
    out.update(extra or {})
    return Scored(out, series, frames(times, pos, duration), notes)
