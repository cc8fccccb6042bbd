"""Metrics: pure functions of sampled trajectories, each listed with its unit in METRICS.

Shapes: times (k,) [s]; positions, velocities (k, n, d) [m], [m/s]; a truth sampled at
the same times has the positions' shape. Energies are in joules and, where relative,
divided by the energy range E(0) - V_min so the zero of the potential does not matter.

The energy range rule: V includes gravity and the constant wind force (its potential is
-F . x). V_min = sum over free particles k of max over pins p of
(-f_k . x_p - |f_k| d(p, k)), f_k the constant force on k and d the shortest path along
the constraints: the exact minimum for a chain hanging from one pin (the straight-down
rest state), a lower bound otherwise. A model with no pinned particle uses V_min = V(0),
so the range is the kinetic energy at t = 0; one whose timeline releases every pin is
scaled by the range it had while pinned (`experiments.scoring`: a falling body has no
floor).

The stability rule (`stability`): ``exploded`` when the run blew up (non-finite state or
the engine's own failure signal), or the energy rose above E(0) by more than 0.5 of the
range, or a constraint reached 10x its rest length; else ``stretched`` when max_strain
> 1 %; else ``stable``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from verlet import Model
from verlet.area import measure

STRETCHED_STRAIN = 0.01
EXPLODED_ENERGY_GAIN = 0.5
EXPLODED_STRAIN = 9.0
HORIZON_FRACTION = 0.01

# name -> (unit, description). Units: "m", "s", "1" (dimensionless), "1/s", "s/s", and
# "category" for a metric whose value is a word (metrics.csv puts it in its own column).
METRICS: dict[str, tuple[str, str]] = {
    "max_position_error": ("m", "largest particle distance from the truth over all samples"),
    "rms_position_error": ("m", "root mean square particle distance from the truth"),
    "final_position_error": ("m", "largest particle distance from the truth at the end"),
    "period_error": ("1", "(period - true period) / true period, from upward zero crossings"),
    "energy_error_max": ("1", "max |E(t) - E(0)| / (E(0) - V_min)"),
    "energy_drift": ("1/s", "least-squares slope of (E - E0) / (E0 - V_min) per second"),
    "energy_left_1s": ("1", "(E(1 s) - V_min) / (E(0) - V_min): the energy range left"),
    "max_strain": (
        "1",
        "max |length - rest| / rest over the rigid equality constraints and samples; a "
        "compliant one stretches by design, a limit is limit_pierce",
    ),
    "limit_pierce": (
        "1",
        "a model with limits (kinds max / min): the largest distance past a bound, over the "
        "bound, over the limits and samples (0: every limit held)",
    ),
    "predictability_horizon": (
        "s",
        "first time the position error exceeds 1 % of the system size (the end if never)",
    ),
    "reversal_error": ("m", "run T forward, reverse, run T back: largest distance from start"),
    "stability": ("category", "stable / stretched (max_strain > 1 %) / exploded (see the rule)"),
    "wall_per_sim_second": ("s/s", "wall time of stepping per simulated second (median)"),
    "realtime_factor": ("1", "simulated seconds per wall second of stepping (median)"),
    "blew_up_at": ("s", "time of the first non-finite or engine-flagged state (NaN if none)"),
    "observed_order": ("1", "least-squares slope of log max_position_error vs log dt"),
    "reference_error_estimate": (
        "m",
        "converged reference: 4/3 max |x(h) - x(h/2)| (its own error, second order)",
    ),
    "converged_ratio": (
        "1",
        "converged reference: reference_error_estimate / best other engine's max error",
    ),
    "float32_floor": (
        "m",
        "a float32 engine (Newton): how far its rounding twin (the run translated by 0.123 x "
        "the model's size) ends from it, the floor under its position errors",
    ),
    "truth_distance": (
        "m",
        "converged reference: largest particle distance to the DAE truth it cross-checks",
    ),
    "release_error_before": (
        "m",
        "a released pin: max position error in the 0.1 s before the release",
    ),
    "release_error_after": (
        "m",
        "a released pin: max position error in the 0.1 s from the release on",
    ),
    "release_error_ratio": (
        "1",
        "release_error_after / release_error_before (1: as accurate after as before)",
    ),
}
RELEASE_WINDOW = 0.1  # [s]: the released pin's acceptance window, "the first 0.1 s after release"


def release_errors(
    times: np.ndarray, error: np.ndarray, at: float, window: float = RELEASE_WINDOW
) -> dict[str, float]:
    """The release_error_* metrics of a run whose pin lets go at ``at`` [s]: the largest of
    ``error`` (k,) [m] (the particle distance from the truth at ``times`` (k,) [s]) over
    at - window <= t < at and over at <= t <= at + window (the sample at ``at`` shows the
    state after the release, verlet.timeline), and their ratio; NaN where a window holds
    no sample (or no finite error), the ratio NaN where the error before is 0."""
    slack = 1e-9 * max(1.0, abs(at))  # times on the step grid, rounded

    def worst(keep: np.ndarray) -> float:
        values = error[keep & np.isfinite(error)]
        return float(np.max(values)) if values.size else float("nan")

    before = worst((times >= at - window - slack) & (times < at - slack))
    after = worst((times >= at - slack) & (times <= at + window + slack))
    ratio = after / before if before > 0 else float("nan")
    return {
        "release_error_before": before,
        "release_error_after": after,
        "release_error_ratio": ratio,
    }


def sample_at(times: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """``values`` (k, ...) sampled at times ``at`` (q,): exact where the times agree to
    1e-9 s, linear interpolation otherwise (no extrapolation past the last sample)."""
    times = np.asarray(times, float)
    at = np.asarray(at, float)
    idx = np.clip(np.searchsorted(times, at - 1e-9), 0, len(times) - 1)
    if np.all(np.abs(times[idx] - at) <= 1e-9):
        return values[idx]
    flat = values.reshape(len(times), -1)
    out = np.stack([np.interp(at, times, col) for col in flat.T], axis=1)
    return out.reshape((len(at), *values.shape[1:]))


def distances(positions: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Particle distances from the truth, shape (k, n) [m]."""
    return np.linalg.norm(positions - truth, axis=-1)


def max_position_error(positions: np.ndarray, truth: np.ndarray) -> float:
    return float(np.max(distances(positions, truth)))


def rms_position_error(positions: np.ndarray, truth: np.ndarray) -> float:
    return float(np.sqrt(np.mean(distances(positions, truth) ** 2)))


def final_position_error(final: np.ndarray, truth_final: np.ndarray) -> float:
    """final, truth_final: shape (n, d) [m]."""
    return float(np.max(np.linalg.norm(final - truth_final, axis=-1)))


def upward_crossings(times: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Times [s] where x passes zero going up, linearly interpolated, shape (c,)."""
    neg = np.signbit(x)
    up = np.flatnonzero(neg[:-1] & ~neg[1:])
    return times[up] - x[up] * (times[up + 1] - times[up]) / (x[up + 1] - x[up])


def period(times: np.ndarray, x: np.ndarray) -> float:
    """Mean period [s] of x from its upward zero crossings; NaN with fewer than two."""
    t = upward_crossings(times, x)
    return float((t[-1] - t[0]) / (t.size - 1)) if t.size >= 2 else float("nan")


def period_error(times: np.ndarray, x: np.ndarray, true_period: float) -> float:
    """(period - true_period) / true_period, dimensionless."""
    return (period(times, x) - true_period) / true_period


def velocities_or_differences(
    times: np.ndarray, positions: np.ndarray, velocities: np.ndarray | None
) -> np.ndarray:
    """The recorded velocities, or central differences of the positions when there are none."""
    if velocities is not None:
        return velocities
    if len(times) < 2:
        return np.zeros_like(positions)
    return np.gradient(positions, times, axis=0)


def energy(model: Model, positions: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """Kinetic + gravitational + wind potential energy [J], shape (k,), plus the elastic
    energy of compliant constraints where the model has any: (l - l0)^2 / (2 compliance)
    per distance (a max / min one only beyond its bound: a one-sided spring), and
    (A - A0)^2 / (2 compliance) per area / volume (the DAE's total)."""
    free = ~model.pinned
    wind = -np.einsum("...nd,d->...", positions[..., free, :], model.wind)
    total = model.energy(positions, velocities) + wind
    soft = model.compliance > 0
    if np.any(soft):  # only then: every rigid model's energy stays bit for bit
        seg = positions[..., model.j[soft], :] - positions[..., model.i[soft], :]
        stretch = np.linalg.norm(seg, axis=-1) - model.rest[soft]
        side = model.sides[soft]  # a one-sided spring (max / min) holds energy on its side only
        stretch = np.where(side == 0, stretch, np.maximum(side * stretch, 0.0))
        total = total + np.sum(0.5 * stretch**2 / model.compliance[soft], axis=-1)
    for con in model.areas:
        if con.compliance > 0:
            gap = measure(positions, con.indices) - con.target
            total = total + 0.5 * gap**2 / con.compliance
    return total


def energy_floor(model: Model) -> float:
    """V_min [J] by the rule in the module docstring."""
    free = ~model.pinned
    pins = np.flatnonzero(model.pinned)
    zero_v = np.zeros_like(model.positions)
    if pins.size == 0:
        return float(energy(model, model.positions, zero_v))
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    n = model.particle_count
    graph = coo_matrix((model.rest, (model.i, model.j)), shape=(n, n))
    dist = dijkstra(graph, directed=False, indices=pins)  # (pins, n)
    m = np.where(free, model.masses, 0.0)
    force = m[:, None] * model.gravity[None, :] + np.where(free[:, None], model.wind, 0.0)
    reach = -np.einsum("kd,pd->pk", force, model.positions[pins])
    bound = reach - np.linalg.norm(force, axis=1)[None, :] * dist
    bound = np.where(np.isfinite(dist), bound, -np.inf).max(axis=0)
    return float(np.sum(bound[free]))


def energy_range(model: Model) -> tuple[float, float]:
    """(V_min, E(0) - V_min) [J] of the model's initial state."""
    v_min = energy_floor(model)
    e0 = float(energy(model, model.positions, model.velocities))
    return v_min, e0 - v_min


def energy_error_max(e: np.ndarray, scale: float) -> float:
    return float(np.max(np.abs(e - e[0])) / scale)


def energy_drift(times: np.ndarray, e: np.ndarray, scale: float) -> float:
    """Fitted slope of (E - E0) / scale per simulated second [1/s]."""
    if len(times) < 2:
        return float("nan")
    return float(np.polyfit(times, (e - e[0]) / scale, 1)[0])


def energy_left(
    times: np.ndarray, e: np.ndarray, v_min: float, scale: float, at: float = 1.0
) -> float:
    """(E(at) - V_min) / scale, E linearly interpolated; NaN if the run ended before ``at``."""
    if len(times) == 0 or times[-1] < at - 1e-9:
        return float("nan")
    return float((np.interp(at, times, e) - v_min) / scale)


def strains(
    model: Model, positions: np.ndarray, present: np.ndarray | None = None
) -> tuple[np.ndarray | None, float | None]:
    """Per sample (k,) the largest strain of the rigid equalities at ``positions`` (k, n,
    d), None without one (a compliant constraint stretches by design), and the largest
    pierce of a rigid limit past its bound over the bound (`verlet.Model.strain`), None
    without limits. present: (k, m) bool, the constraints in place at each sample (a
    removed one strains no more); all when None."""
    rigid = model.compliance == 0.0
    limits = rigid & (model.sides != 0)
    if not np.any(rigid) or not len(positions):
        return None, None
    each = model.strain(positions)
    if present is not None:
        each = np.where(present, each, 0.0)
    strain = each[:, rigid & ~limits].max(axis=1) if np.any(rigid & ~limits) else None
    pierce = float(np.max(each[:, limits])) if np.any(limits) else None
    return strain, pierce


def max_strain(model: Model, positions: np.ndarray) -> float:
    """max_strain (`METRICS`) of ``positions`` (k, n, d): 0 without any constraint, NaN
    where every one is compliant or a limit."""
    if model.constraint_count == 0 or len(positions) == 0:
        return 0.0
    strain, _ = strains(model, positions)
    return float("nan") if strain is None else float(np.max(strain))


def predictability_horizon(
    times: np.ndarray, error: np.ndarray, size: float, fraction: float = HORIZON_FRACTION
) -> float:
    """First time [s] the error (k,) exceeds fraction * size [m]; the last time if never."""
    over = np.flatnonzero(error > fraction * size)
    return float(times[over[0]] if over.size else times[-1])


def reversal_error(start: np.ndarray, back: np.ndarray) -> float:
    """Largest particle distance [m] between the start (n, d) and the state run back to it."""
    return float(np.max(np.linalg.norm(back - start, axis=-1)))


def stability(blew_up: bool, energy_gain: float, strain: float) -> str:
    """The verdict by the rule in the module docstring. energy_gain: max (E - E0) / range."""
    if blew_up or not np.isfinite(energy_gain) or not np.isfinite(strain):
        return "exploded"
    if energy_gain > EXPLODED_ENERGY_GAIN or strain > EXPLODED_STRAIN:
        return "exploded"
    if strain > STRETCHED_STRAIN:
        return "stretched"
    return "stable"


def wall_per_sim_second(walls: Sequence[float], simulated: float) -> float:
    """Median wall time of the repeats [s] per simulated second."""
    return float(np.median(walls) / simulated) if simulated > 0 else float("nan")


def realtime_factor(walls: Sequence[float], simulated: float) -> float:
    med = float(np.median(walls))
    return simulated / med if med > 0 else float("inf")


def observed_order(dts: Sequence[float], errors: Sequence[float]) -> float:
    """Least-squares slope of log(error) against log(dt); NaN with < 2 usable points."""
    dt = np.asarray(dts, float)
    err = np.asarray(errors, float)
    ok = np.isfinite(err) & (err > 0) & np.isfinite(dt) & (dt > 0)
    if np.count_nonzero(ok) < 2 or np.unique(dt[ok]).size < 2:
        return float("nan")
    return float(np.polyfit(np.log(dt[ok]), np.log(err[ok]), 1)[0])
