"""Time series derived from stored trajectories: tip path, error, energy and strain vs time.

All arrays are downsampled to at most ``MAX_POINTS`` samples (plots and the player do
not need more); a run that blew up keeps its samples up to the blow-up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from experiments import metrics as em
from reports.load import CellData, CellRecord, Results
from reports.tables import scenario_of
from verlet import Model

MAX_POINTS = 1500
FLOOR = 1e-16  # log-scale floor for errors that are exactly zero (round-off level)


@dataclass(frozen=True)
class Series:
    """Derived series of one run, all shape (k,) sampled at ``times`` [s] unless noted.

    tip: shape (k, 2) [m], the tip particle in the plane shown (x, vertical).
    error: distance of the farthest particle from the truth [m], or None without truth.
    energy: |E - E0| / (E0 - V_min), or None without a model.
    strain: max |length - rest| / rest over constraints, or None without constraints.
    """

    label: str
    times: np.ndarray
    tip: np.ndarray
    error: np.ndarray | None
    energy: np.ndarray | None
    strain: np.ndarray | None
    blew_up_at: float | None


def stride(k: int, limit: int = MAX_POINTS) -> int:
    return max(1, -(-k // limit))


def tip_index(model: Model | None, n: int) -> int:
    """The free particle farthest along the constraints from a pin (the chain's end, the
    hanging rope's middle, the cloth's bottom corner); the last particle without a model."""
    if model is None or not model.pinned.any() or model.constraint_count == 0:
        return n - 1
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    graph = coo_matrix((model.rest, (model.i, model.j)), shape=(n, n))
    dist = dijkstra(graph, directed=False, indices=np.flatnonzero(model.pinned), min_only=True)
    dist = np.where(np.isfinite(dist), dist, -1.0)
    return int(np.flatnonzero(dist >= dist.max() - 1e-9)[-1])


def plane(positions: np.ndarray) -> np.ndarray:
    """The (horizontal, vertical) coordinates of positions (..., d): (x, y) or (x, z) in 3-D."""
    return positions[..., [0, 1]] if positions.shape[-1] == 2 else positions[..., [0, 2]]


def model_of(cell: CellRecord) -> Model | None:
    scen = scenario_of(cell)
    return None if scen is None else scen.model


def series_of(results: Results, cell: CellRecord, truth: CellData | None = None) -> Series | None:
    """The derived series of ``cell``, or None when it has no readable trajectory."""
    data = results.data(cell)
    if data is None or len(data.times) == 0:
        return None
    model = model_of(cell)
    k = len(data.times)
    s = stride(k)
    times = data.times[::s]
    pos = data.positions[::s]
    if model is not None and model.particle_count != pos.shape[1]:
        model = None
    tip = plane(pos[:, tip_index(model, pos.shape[1])])
    error = None
    if truth is not None and len(truth.times) and truth.positions.shape[1:] == pos.shape[1:]:
        keep = times <= truth.times[-1] + 1e-9
        ref = em.sample_at(truth.times, truth.positions, times[keep])
        error = np.full(times.shape, np.nan)
        error[keep] = em.distances(pos[keep], ref).max(axis=1)
    energy = None
    if model is not None:
        vel = em.velocities_or_differences(data.times, data.positions, data.velocities)[::s]
        with np.errstate(all="ignore"):
            e = em.energy(model, pos, vel)
            _, scale = em.energy_range(model)
            e0 = float(em.energy(model, data.positions[0], _first(data)))
            energy = np.abs(e - e0) / scale if scale > 0 else None
    strain = None
    if model is not None and model.constraint_count:
        with np.errstate(all="ignore"):
            strain = model.strain(pos).max(axis=1)
    return Series(cell.label, times, tip, error, energy, strain, data.blew_up_at)


def _first(data: CellData) -> np.ndarray:
    if data.velocities is not None:
        return data.velocities[0]
    return em.velocities_or_differences(data.times, data.positions, None)[0]
