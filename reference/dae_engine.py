"""The DAE truth: any model of point masses and distance constraints, in 2-D or 3-D.

No engine under test computes it. The free particles move in Cartesian coordinates
under gravity, wind, drag and the springs of compliant constraints, with the rigid
constraints' Lagrange multipliers from the acceleration-level constraint (the index-1
formulation of ``reference.dae_system``, Baumgarte-free), integrated by scipy's DOP853
at tight tolerances. At every output time the state is projected back onto the
constraint manifold: positions by Gauss-Newton steps in the mass metric, then velocities
by v - M^-1 J^T (J M^-1 J^T)^-1 J v.

Two schedules (setting ``restart``):
- True (the default): integrate piecewise and restart each piece from the projected
  state at the first output RESTART_PERIOD (0.1 s) or more after the last restart, so
  the projection also bounds the drift of long runs; the outputs inside a piece are
  sampled by DOP853's dense output and projected; each piece's first step is the step
  size the previous piece reached.
- False: one solve_ivp over the whole run, sampled at the output times; the samples are
  projected but the integration carries its own drift on.

Measured on this machine against the exact chain ODE (rtol = atol = 1e-12 both): the
60-degree pendulum over 10 s at 1/240 s, restarted every 0.1 s 5.4e-12 m (5,200
evaluations; restarted at every output, as until version 4 of the equations, 4.9e-12 m
and 38,500), one solve 1.0e-10 m (4,600 evaluations), its integrated states off the
constraints by up to 3e-11 (relative) before projection; the 10-link chain over 1 s
6.7e-13 m restarted, 1.5e-12 m in one solve. A restart costs about 13 evaluations, so
restarting at every output is the expensive schedule where the integrator's own steps
are longer than dt.

On the standard suite's models (default parameters, dt 1/240 s, every step recorded;
this 2-core machine, CPU time): the hanging rope (21 particles, 10 s) 1.2 s and 25,000
evaluations (its own steps are about dt), the spherical pendulum (10 s) 0.4 s and 4,900,
the cloth (36 particles, 60 links, 2 s) 0.34 s and 7,400, the 3-D soft body (12
particles, a rigid volume, 2 s) 3.8 s and 15,400 (its volume row goes through numpy's
dense solve, reference.dae_area: 240 us an evaluation); constraint residual after
projection 1e-15 to 2e-15. The distance constraints' multipliers are one compiled call
(reference.dae_kernel); what is left is scipy's DOP853 stepping (about 100 us a step).

Gravity, wind (a force on every free particle) and drag (the acceleration -drag v on
every free particle) enter as ``verlet.Model`` defines them; pinned particles never move.
A model's timeline (``model.events``) cuts the run at the steps `verlet.timeline` names:
each piece is this DAE of the model the events leave, started from the state projected
onto its constraints (see `_solve`); the timeline is part of the cache key.
Solutions are kept in the truth cache (``reference.truth_cache``) like the exact
engine's.
"""

from __future__ import annotations

import time
from functools import partial
from typing import Any

import numpy as np
import scipy
from scipy.integrate import DOP853, solve_ivp

from reference import dae_area_kernel, dae_limits, dae_system, truth_cache
from reference.dae_system import DaeSystem, DependentConstraints
from reference.engine import EngineBase, Setting
from reference.kinematics import rigid_reason
from verlet import Event, Model, Trajectory, timeline

PROJECTION_ITERATIONS = 4  # Gauss-Newton steps at most: from a 1e-11 drift two reach rounding
PROJECTION_TOLERANCE = 1e-15  # relative |l^2 - l0^2| / (2 l0^2) at which the steps stop
# Dependent rigid constraints leave a pivot ratio of the rounding error (2e-16 on a taut
# straight string); measured: a chain of n links about 1 / n, the catalogue's least taut
# cloth (sag 0.001) 8e-4
DEPENDENT_PIVOT = 1e-10
# Evaluations DOP853 may spend on one output interval: a piece takes 13 to 50 here (one to a
# few steps of 12 stages). Constraints that approach dependence on the way (a released
# cloth corner folding flat: the pivot ratio 0.17 -> 2e-5 within 0.15 s) need ever smaller
# steps and never reach the next output; the truth stops there instead of for hours.
PIECE_EVALUATIONS = 20_000
# Longest stretch [s] the integration carries its own drift before it restarts from a
# projected output (the outputs between are sampled by DOP853's dense output and
# projected). Measured on the 60-degree pendulum over 10 s at 1/240 s against the exact
# ODE: restarting at every output 4.9e-12 m (38,500 evaluations); every 0.05 s 5.6e-12 m
# (6,400); every 0.1 s 5.4e-12 m (5,200); every 0.25 s 6.2e-12 m (4,700).
RESTART_PERIOD = 0.1
# what a run records beside its settings: how the model's forces were mapped
RECORD = {
    "truth": "dop853-dae",
    "integrator": "scipy.integrate DOP853, index-1 DAE, every output projected",
    "gravity_mapping": "exact: m g on every free particle",
    "wind_mapping": "exact: constant force on every free particle",
    "drag_mapping": "exact: acceleration -drag * v on every free particle",
    "damping_mapping": "none: the DAE has no numerical damping",
}


class DaeEngine(EngineBase):
    """DAE truth of point masses with rigid and compliant distance constraints.

    Settings: rtol, atol (DOP853), restart (integrate piecewise, each piece from a projected
    output), cache, record_every. The Trajectory's settings add ``truth``
    (``dop853-dae``) and ``cached``; on a cache hit ``wall_seconds`` is that of the
    original solve. info: ``energy`` shape (k,) [J] (kinetic + potential of gravity and
    wind + elastic energy of compliant constraints), ``energy_scale`` [J] (the largest
    kinetic energy of the samples), ``energy_drift`` max |E - E(0)| / energy_scale,
    ``drift`` (the largest relative constraint error |l^2 - l0^2| / (2 l0^2) of the
    integrated states before projection), ``residual`` (the same of the recorded,
    projected samples), ``nfev``, ``limit_events`` (engagements and releases of limits,
    `reference.dae_limits`), ``message`` (the solver's), ``cache_key``.
    """

    name = "dae"
    version = scipy.__version__
    events = True  # solved piecewise, the system rebuilt at each event step
    areas = True  # area / volume rows: a dense solve (reference.dae_area)
    limits = True  # an active set with inelastic impacts (reference.dae_limits)
    settings_spec = truth_cache.truth_settings(
        restart=Setting(
            "restart",
            "bool",
            True,
            "integrate piecewise, restarting from a projected output every 0.1 s (RESTART_PERIOD)",
        )
    )

    def _unsupported_reason(self, model: Model) -> str | None:
        reason = dae_limits.limits_reason(model)
        if reason is not None:
            return reason
        if model.has_limits:  # the equalities and the limits at their bound at t = 0
            bound = dae_limits.at_bound(model, model.positions, model.velocities)[0]
            model = dae_limits.held(model, bound)
        rigid = model.compliance == 0.0
        free = ~model.pinned
        rigid &= free[model.i] | free[model.j]
        i, j = model.i[rigid], model.j[rigid]
        parent = np.where(model.pinned[j], j, i)  # a pinned end counts as at rest
        child = np.where(model.pinned[j], i, j)
        reason = rigid_reason(model, parent, child, model.rest[rigid])
        if reason is not None:
            return reason
        if not np.any(rigid):
            return None
        system = dae_system.build(model)
        x = system.base
        ratio = dae_system.pivot_ratio(system, x[system.rj] - x[system.ri])
        if not ratio > DEPENDENT_PIVOT:
            return (
                "needs independent rigid constraints: J M^-1 J^T is singular at t = 0 "
                f"(smallest Cholesky pivot ratio {ratio:.3g}; a taut straight string?)"
            )
        return None

    def _simulate(
        self, model: Model, dt: float, steps: int, settings: dict[str, Any]
    ) -> Trajectory:
        params = {
            **truth_cache.run_params(dt, steps, settings),
            "restart": settings["restart"],
            "projection_iterations": PROJECTION_ITERATIONS,
            "projection_tolerance": PROJECTION_TOLERANCE,
            "equations": f"dae-{dae_system.EQUATIONS_VERSION}",
            # models with limits: their active-set scheme's version (its solutions store
            # their event count since 2); the other models' keys are as before
            **({"limits": f"active-set-{dae_limits.VERSION}"} if model.has_limits else {}),
        }
        key = truth_cache.truth_key(model, params)
        data, cached = truth_cache.solved(
            key, settings["cache"], lambda: _solve(model, dt, steps, settings)
        )
        used = self.record(dt, steps, settings, cached=cached, **RECORD)
        info = {
            "energy": data["energy"],
            "energy_scale": float(data["energy_scale"]),
            "energy_drift": float(data["energy_drift"]),
            "drift": float(data["drift"]),
            "residual": float(data["residual"]),
            "nfev": int(data["nfev"]),
            # solutions cached before the count was stored are of models without limits
            "limit_events": int(data["limit_events"]) if "limit_events" in data else 0,
            "message": str(data["message"]),
            "cache_key": key,
        }
        return truth_cache.trajectory_of(data, used, info)


def _piece(
    fun: Any,
    y: np.ndarray,
    times: np.ndarray,
    h: float | None,
    rtol: float,
    atol: float,
    stop: dae_limits.Stop | None = None,
) -> tuple[list[np.ndarray], int, float, str, tuple[float, np.ndarray] | None]:
    """DOP853 from (times[0], y) to times[-1] [s], its first step ``h`` [s] (None: scipy's
    guess), sampled at times[1:] (shape (k,)) by the solver's dense output, the last one
    its own end state. Returns the states reached (fewer than k when the solver failed, the
    constraints became dependent, an output interval took over PIECE_EVALUATIONS or
    ``stop`` fired), the evaluations, the step size it reached before its last step was cut
    to times[-1], why it stopped, and where ``stop`` (`reference.dae_limits.watch`) fired:
    (time [s], state), the outputs before that time sampled, or None."""
    t0, t1 = float(times[0]), float(times[-1])
    samples: list[np.ndarray] = []
    nfev, since = 0, 0  # evaluations in all, and at the last output reached
    try:
        solver = DOP853(
            fun, t0, y, t1, rtol=rtol, atol=atol, first_step=None if h is None else min(h, t1 - t0)
        )
        reached, message = solver.h_abs, "the solver reached the output time"
        while solver.status == "running":
            reached = solver.h_abs
            before = solver.t
            message = solver.step() or message
            nfev = solver.nfev
            dense = None
            if stop is not None and solver.status != "failed":
                dense = solver.dense_output()
                at = stop(before, solver.t, dense)
                if at is not None:
                    while len(samples) < times.size - 1 and times[len(samples) + 1] < at:
                        samples.append(dense(float(times[len(samples) + 1])))
                    return samples, nfev, reached, "an event", (at, dense(at))
            while len(samples) < times.size - 2 and times[len(samples) + 1] <= solver.t:
                dense = dense or solver.dense_output()
                samples.append(dense(float(times[len(samples) + 1])))
                since = nfev
            if solver.status == "running" and nfev - since > PIECE_EVALUATIONS:
                return (
                    samples,
                    nfev,
                    reached,
                    (
                        f"DOP853 spent over {PIECE_EVALUATIONS} evaluations after "
                        f"t = {float(times[len(samples)]):.6g} s (step {solver.h_abs:.2e} s): "
                        "the rigid constraints are nearly dependent there (a fold or a taut "
                        "line); no truth beyond"
                    ),
                    None,
                )
        nfev = solver.nfev
    except DependentConstraints as exc:  # the rigid constraints became dependent on the way
        return samples, nfev, 0.0, str(exc), None
    if solver.status == "finished":
        samples.append(solver.y)
    finite = [bool(np.all(np.isfinite(sample))) for sample in samples]
    kept = finite.index(False) if False in finite else len(samples)
    return samples[:kept], nfev, reached, message, None


def _restarts(times: np.ndarray) -> np.ndarray:
    """Indices into ``times`` (k,) of the outputs the integration restarts at: every
    output at least RESTART_PERIOD after the previous restart, and the last."""
    at, last = [], 0
    for k in range(1, times.size):
        if times[k] - times[last] >= RESTART_PERIOD * (1 - 1e-9) or k == times.size - 1:
            at.append(k)
            last = k
    return np.array(at, np.int64)


def _piecewise(
    system: DaeSystem, y: np.ndarray, times: np.ndarray, rtol: float, atol: float
) -> tuple[list[np.ndarray], int, float, str]:
    """Integrate from one restart output (`_restarts`) to the next, each piece started
    from the projected state, the outputs between sampled by the dense output and
    projected. Returns the projected states reached (the first is ``y``), evaluations,
    the largest drift before projection and the message of the last piece."""

    def fun(_t: float, state: np.ndarray) -> np.ndarray:
        return dae_system.rhs(system, state)

    states, nfev, drift, message, h, start = [y], 0, 0.0, "no steps", None, 0
    for end in _restarts(times):
        samples, used, h, message, _ = _piece(fun, y, times[start : end + 1], h, rtol, atol)
        nfev += used
        for sample in samples:
            x, v = system.unpack(sample)
            drift = max(drift, dae_system.residual(system, x))
            x, v, _ = dae_system.project(system, x, v, PROJECTION_ITERATIONS, PROJECTION_TOLERANCE)
            states.append(system.state(x, v))
        if len(samples) < end - start:
            break
        y, start = states[-1], end
    return states, nfev, drift, message


def _limited(
    model: Model,
    counted: list[float],
    system: DaeSystem,
    y: np.ndarray,
    times: np.ndarray,
    rtol: float,
    atol: float,
) -> tuple[list[np.ndarray], int, float, str]:
    """As `_piecewise`, for a model with limits (`reference.dae_limits`): each smooth
    stretch of one active set integrated as there, from its start (the run's, an event's
    or a restart output's) to the next restart output, and stopped at the first event;
    there the active set changes (an impact, a release) and the next stretch starts from
    the event's state projected onto the new set's constraints. ``system``: the DAE of the
    equalities alone; y (2 n d,) the start state on them. ``counted`` gets each event's
    time [s] (the run's over its timeline pieces); the message gives their number."""
    m = model.constraint_count
    x, v = system.unpack(y)
    active = np.zeros(m, bool)
    t, k, h = float(times[0]), 1, None
    states: list[np.ndarray] = []
    nfev, drift, message, at_once = 0, 0.0, "no steps", 0
    while True:  # a (re)start: settle the active set, project, then integrate a stretch
        active, v, bound = dae_limits.change(model, system, x, v, active)
        x = dae_system.project(
            dae_limits.active_set(model, bound).system, x, np.zeros_like(v), PROJECTION_ITERATIONS,
            PROJECTION_TOLERANCE,
        )[0]  # fmt: skip
        now = dae_limits.active_set(model, active)
        x, v, _ = dae_system.project(now.system, x, v, PROJECTION_ITERATIONS, PROJECTION_TOLERANCE)
        y = now.system.state(x, v)
        if not states:
            states.append(y)

        def fun(_t: float, state: np.ndarray, system: DaeSystem = now.system) -> np.ndarray:
            return dae_system.rhs(system, state)

        stop = dae_limits.watch(model, now, y)
        while k < times.size:
            end = k
            while end < times.size - 1 and times[end] - t < RESTART_PERIOD * (1 - 1e-9):
                end += 1
            grid = np.concatenate([[t], times[k : end + 1]])
            samples, used, h, message, stopped = _piece(fun, y, grid, h, rtol, atol, stop)
            nfev += used
            for sample in samples:
                xs, vs = now.system.unpack(sample)
                drift = max(drift, dae_system.residual(now.system, xs))
                xs, vs, _ = dae_system.project(
                    now.system, xs, vs, PROJECTION_ITERATIONS, PROJECTION_TOLERANCE
                )
                states.append(now.system.state(xs, vs))
            k += len(samples)
            if stopped is not None:
                break
            if len(samples) < grid.size - 1:
                return states, nfev, drift, message  # failed: the samples stop here
            t, y = float(times[k - 1]), states[-1]
        else:
            return states, nfev, drift, f"{message}; {len(counted)} limit events"
        at, y = stopped
        counted.append(float(at))
        at_once = at_once + 1 if at - t < dae_limits.CHATTER else 1
        if at_once > dae_limits.EVENTS_AT_ONCE:
            return (
                states,
                nfev,
                drift,
                (
                    f"{at_once} limit events at t = {at:.9g} s without settling (a cycle of "
                    "engagements and releases); no truth beyond"
                ),
            )
        t = float(at)
        x, v = now.system.unpack(y)


def _whole(
    system: DaeSystem, y: np.ndarray, times: np.ndarray, rtol: float, atol: float
) -> tuple[list[np.ndarray], int, float, str]:
    """One solve_ivp over the run sampled at ``times``, each sample projected; as
    `_piecewise` returns."""
    sol = solve_ivp(
        lambda _t, state: dae_system.rhs(system, state),
        (float(times[0]), float(times[-1])),
        y,
        method="DOP853",
        t_eval=times,
        rtol=rtol,
        atol=atol,
    )
    states, drift = [], 0.0
    for sample in sol.y.T:
        if not np.all(np.isfinite(sample)):
            break
        x, v = system.unpack(sample)
        drift = max(drift, dae_system.residual(system, x))
        x, v, _ = dae_system.project(system, x, v, PROJECTION_ITERATIONS, PROJECTION_TOLERANCE)
        states.append(system.state(x, v))
    return states, int(sol.nfev), drift, str(sol.message)


def _segments(
    model: Model, dt: float, steps: int, every: int
) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray, tuple[Event, ...]]]]:
    """The output times (k,) [s] and the run cut at its event steps: per piece the steps
    and times [s] it integrates over (its start, the outputs inside, its end: an output's
    time as the output grid has it) and the events applied at its start (every event so
    far, cumulative, as `verlet.timeline.model_after` takes them). Events after the last
    output change no output and are left out."""
    times = np.arange(steps // every + 1) * dt * every
    last = (steps // every) * every
    cuts: list[tuple[int, tuple[Event, ...]]] = [(0, ())]
    for k, group in timeline.schedule(model, dt, steps):
        if k > last:
            break
        applied = cuts[-1][1] + group
        cuts[-1:] = [(0, applied)] if k == 0 else [cuts[-1], (k, applied)]
    pieces = []
    for c, (k, events) in enumerate(cuts):
        end = cuts[c + 1][0] if c + 1 < len(cuts) else last
        grid = np.unique(np.concatenate([[k, end], np.arange(-(-k // every) * every, end, every)]))
        at = np.where(
            grid % every == 0, times[np.minimum(grid // every, times.size - 1)], grid * dt
        )
        pieces.append((grid, at, events))
    return times, pieces


def _solve(model: Model, dt: float, steps: int, settings: dict[str, Any]) -> dict[str, np.ndarray]:
    """Solve the model's DAE, sampled as verlet.simulate samples; the arrays to cache.

    A timeline cuts the run at its event steps (`verlet.timeline`): at each, the system
    is rebuilt for the model the events leave (a released pin a free mass at rest, a new
    pin fixed, a removed constraint gone) and the state is projected onto its
    constraints (a new pin's velocity jump along its constraints: the inelastic impulse
    of the mass metric); the sample at an event's time is the state after it. Energies
    are each sample's system's; the drift is the largest change within a piece."""
    every = settings["record_every"]
    times, pieces = _segments(model, dt, steps, every)
    if any(con.compliance == 0.0 for con in model.areas):
        dae_area_kernel.warm_up()  # before the clock; a compile done once across processes
    t0 = time.perf_counter()
    x, v = model.positions, model.velocities
    kept, nfev, drift, message = [], 0, 0.0, "no steps"
    counted: list[float] = []  # the limit events' times [s] (reference.dae_limits)
    change, scale, residual = 0.0, 0.0, 0.0
    for c, (grid, at, events) in enumerate(pieces):
        run: Any = _piecewise if settings["restart"] or grid.size < 2 else _whole
        now = timeline.model_after(model, events, x, v) if events else model
        if now.has_limits:  # the equalities here; the limits' active sets in _limited
            system = dae_system.build(dae_limits.held(now, np.zeros(now.constraint_count, bool)))
            run = partial(_limited, now, counted)
        else:
            system = dae_system.build(now)
        x, v, _ = dae_system.project(
            system,
            system.base,
            np.where(now.pinned[:, None], 0.0, now.velocities),
            PROJECTION_ITERATIONS,
            PROJECTION_TOLERANCE,
        )
        try:
            states, used, gap, message = run(
                system, system.state(x, v), at, settings["rtol"], settings["atol"]
            )
        except DependentConstraints as exc:  # one solve (restart False): none of it is kept
            states, used, gap, message = [system.state(x, v)], 0, 0.0, str(exc)
        nfev, drift = nfev + used, max(drift, gap)
        ys = np.array(states)
        n, d = system.base.shape
        pos = ys[:, : n * d].reshape(-1, n, d)
        vel = ys[:, n * d :].reshape(-1, n, d)
        energy = dae_system.energy(system, pos, vel)
        change = max(change, float(np.max(np.abs(energy - energy[0]))))
        kinetic = 0.5 * np.einsum("n,knd,knd->k", system.mass, vel, vel)
        scale = max(scale, float(kinetic.max()))
        residual = max(residual, max(dae_system.residual(system, p) for p in pos))
        last = c == len(pieces) - 1
        for q, k in enumerate(grid[: len(states)]):  # a piece's end is the next one's start
            if k % every == 0 and (last or q < grid.size - 1):
                kept.append((pos[q], vel[q], energy[q]))
        if len(states) < grid.size:
            break  # failed: the samples stop here
        x, v = pos[-1], vel[-1]
    wall = time.perf_counter() - t0
    k = len(kept)
    pos = np.array([s[0] for s in kept]).reshape(k, *model.positions.shape)
    vel = np.array([s[1] for s in kept]).reshape(k, *model.positions.shape)
    return {
        "times": times[:k],
        "positions": pos,
        "velocities": vel,
        "energy": np.array([s[2] for s in kept]),
        "energy_scale": np.float64(scale),
        "energy_drift": np.float64(change / scale if scale > 0 else np.nan),
        "drift": np.float64(drift),
        "residual": np.float64(residual),
        "wall_seconds": np.float64(wall),
        "failed_at": np.float64(np.nan if k == times.size else times[k]),
        "nfev": np.int64(nfev),
        "limit_events": np.int64(len(counted)),
        "message": np.array(message),
    }
