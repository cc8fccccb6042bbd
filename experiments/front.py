"""How the disturbance of a released pin travels: the data of the report's release figure.

Pure functions of arrays, computed when a cell is scored (the report only draws them):

- `arrivals`: each particle's distance along the constraints from the released pin [m]
  and the first time after the release [s] at which the run puts it farther than
  THRESHOLD from where the same engine puts it without the release (NaN: never);
- `transverse_arrivals`: when a transverse wave from the released pin would reach each
  particle, the integral of ds / c(s) with c = sqrt(T / mu), T the static tension of the
  rope hanging between both pins (`reference.closed_forms.hanging_shape`) and mu its mass
  per length; NaN where the model is no rope between two pins;
- `rigid_arrivals`: the theory of rigid links. The release leaves positions and velocities
  as they are and changes every particle's acceleration at once, by the jump
  delta a = a_after - a_before of the constrained equations of motion
  (`reference.dae_system.accelerations` of the model before and after the release, at the
  state of the release). The gap to the undisturbed path then grows as |delta a| t^2 / 2
  + O(t^3), so it reaches THRESHOLD at t = sqrt(2 THRESHOLD / |delta a|).

The transverse wave is the theory of a taut string of stretchable links; the model's links
are rigid (inextensible), and a rigid rope's tension changes everywhere at once when a pin
lets go, so the measured front runs far ahead of that wave; the figure shows both theories
beside the runs.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from reference import dae_system
from reference.closed_forms import hanging_shape, rope_path
from verlet import Model
from verlet.timeline import first_release, model_after

THRESHOLD = 1e-3  # [m]: a disturbance this large is well above the engines' rounding
SERIES = ("front_distance", "front_arrival", "front_theory", "front_rigid")  # each (n,)


def released_pin(model: Model) -> tuple[int, float] | None:
    """(particle, time [s]) of the model's first release event, or None."""
    e = first_release(model)
    return None if e is None else (e.index, e.time)


def undisturbed(model: Model, end: float) -> Model:
    """``model`` whose timeline never happens in a run that ends at ``end`` [s]: every
    event moved 1 s past the end. The undisturbed motion is this model's run, not the run
    of the model without a timeline: an engine that builds a released pin as a body held
    at the pin until the event (MuJoCo's connect equality, pybullet's point-to-point)
    builds this one as it builds the released run, the one without events as a pin (the
    two differ before the release by the engines' own errors, up to 3 mm on the hanging
    rope); the engines that change nothing until an event run both alike."""
    later = tuple(dataclasses.replace(e, time=end + 1.0) for e in model.events)
    return dataclasses.replace(model, events=later)


def distances_along(model: Model, start: int) -> np.ndarray:
    """shape (n,) [m]: the shortest distance along the constraints (rest lengths) from
    particle ``start`` to each particle (inf where none leads)."""
    n = model.particle_count
    graph = coo_matrix((model.rest, (model.i, model.j)), shape=(n, n))
    return dijkstra(graph, directed=False, indices=start)


def arrivals(
    model: Model,
    times: np.ndarray,
    positions: np.ndarray,
    undisturbed: np.ndarray,
    threshold: float = THRESHOLD,
) -> np.ndarray:
    """shape (n,) [s]: for each particle the first time after the release at which
    ``positions`` (k, n, d) [m] is more than ``threshold`` [m] from ``undisturbed`` (the
    same run without the timeline, sampled at the same ``times`` (k,) [s]), counted from
    the release; NaN where it never is (or the model releases nothing)."""
    pin = released_pin(model)
    n = model.particle_count
    if pin is None:
        return np.full(n, np.nan)
    k = min(len(times), len(undisturbed))
    after = times[:k] >= pin[1] - 1e-9
    gap = np.linalg.norm(positions[:k] - undisturbed[:k], axis=-1)[after]  # (k', n)
    if not gap.shape[0]:
        return np.full(n, np.nan)
    moved = gap > threshold
    first = times[:k][after][np.argmax(moved, axis=0)]
    return np.where(moved.any(axis=0), first - pin[1], np.nan)


def static_tensions(model: Model, path: np.ndarray, shape: np.ndarray) -> np.ndarray:
    """shape (n - 1,) [N]: the tension of each link along ``path`` (particle indices from
    pin to pin) of the rope at rest in ``shape`` (n, d) [m], the least-squares solution of
    every free particle's balance t_(k+1) u_(k+1) - t_k u_k + f_k = 0 (f = m g + wind)."""
    seg = np.diff(shape[path], axis=0)
    u = seg / np.linalg.norm(seg, axis=1)[:, None]
    free = path[1:-1]
    links, d = seg.shape[0], shape.shape[1]
    a = np.zeros((free.size * d, links))
    for q in range(free.size):  # bob q sits between links q and q + 1
        a[q * d : (q + 1) * d, q] = -u[q]
        a[q * d : (q + 1) * d, q + 1] = u[q + 1]
    forces = model.masses[free, None] * model.gravity[None, :] + model.wind[None, :]
    tension, *_ = np.linalg.lstsq(a, -forces.ravel(), rcond=None)
    return tension


def transverse_arrivals(model: Model) -> np.ndarray:
    """shape (n,) [s]: when a transverse wave from the released pin reaches each particle,
    sum of rest / sqrt(T / mu) over the links between (see the module docstring); NaN
    where the model is no planar rope of rigid links between two pins."""
    pin = released_pin(model)
    n = model.particle_count
    plain = dataclasses.replace(model, events=())
    try:
        if pin is None:
            raise ValueError("nothing released")
        path = rope_path(plain)
        shape = hanging_shape(plain)
    except ValueError:
        return np.full(n, np.nan)
    if path[-1] != pin[0]:
        path = path[::-1]  # from the other pin to the released one
    masses = np.array(model.masses)
    masses[pin[0]] = first_release(model).mass
    tension = static_tensions(model, path, shape)
    ends = np.stack([masses[path[:-1]], masses[path[1:]]], axis=1)
    share = np.where(np.isfinite(ends), ends, np.nan)
    rest = np.linalg.norm(np.diff(shape[path], axis=0), axis=1)  # the rest lengths
    mu = np.nanmean(share, axis=1) / rest  # [kg/m], the link's particles' mean mass
    speed = np.sqrt(np.abs(tension) / mu)
    steps = np.concatenate([[0.0], np.cumsum((rest / speed)[::-1])])  # from the released end
    out = np.empty(n)
    out[path[::-1]] = steps
    return out


def acceleration_jump(model: Model, positions: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """shape (n, d) [m/s^2]: the jump of every particle's acceleration when the model's
    first release happens in the state ``positions``, ``velocities`` (n, d) [m, m/s] (the
    released particle at rest): the constrained accelerations of the model after the
    release minus those of the model before it (`reference.dae_system`)."""
    pin = released_pin(model)
    assert pin is not None
    release = first_release(model)
    plain = dataclasses.replace(model, events=())
    before = model_after(plain, (), positions, velocities)
    after = model_after(plain, (release,), positions, velocities)
    x, v = np.asarray(before.positions), np.array(before.velocities)
    v[pin[0]] = 0.0
    accelerations = [dae_system.accelerations(dae_system.build(m), x, v) for m in (before, after)]
    return accelerations[1] - accelerations[0]


def rigid_arrivals(
    model: Model,
    positions: np.ndarray,
    velocities: np.ndarray,
    threshold: float = THRESHOLD,
) -> np.ndarray:
    """shape (n,) [s]: sqrt(2 threshold / |delta a|), the time after the release at which
    the gap to the undisturbed path reaches ``threshold`` [m] to lowest order in t, with
    delta a the `acceleration_jump` in the state of the release ``positions``,
    ``velocities`` (n, d); inf where the release changes no acceleration (the other pin),
    NaN where the constraints are dependent in that state."""
    try:
        jump = np.linalg.norm(acceleration_jump(model, positions, velocities), axis=1)
    except dae_system.DependentConstraints:
        return np.full(model.particle_count, np.nan)
    with np.errstate(divide="ignore"):
        return np.sqrt(2.0 * threshold / jump)


def series(
    model: Model,
    times: np.ndarray,
    positions: np.ndarray,
    undisturbed: np.ndarray,
    undisturbed_velocities: np.ndarray,
) -> dict[str, np.ndarray]:
    """The cell's front series (SERIES, each (n,)): distance along the rope from the
    released pin [m], the measured arrival [s after the release], the transverse wave's
    [s] and the rigid links' (`rigid_arrivals` in the undisturbed run's state at the
    release's sample, velocities (k, n, d) [m/s] beside the positions); empty when the
    model releases nothing."""
    pin = released_pin(model)
    if pin is None:
        return {}
    n = model.particle_count
    k = min(len(times), len(undisturbed))
    at = np.flatnonzero(times[:k] >= pin[1] - 1e-9)
    rigid = (
        rigid_arrivals(model, undisturbed[at[0]], undisturbed_velocities[at[0]])
        if at.size
        else np.full(n, np.nan)
    )
    return {
        "front_distance": distances_along(model, pin[0]),
        "front_arrival": arrivals(model, times, positions, undisturbed),
        "front_theory": transverse_arrivals(model),
        "front_rigid": rigid,
    }
