"""`Stepper`: a state of the reference solver that a caller advances step by step.

Between steps the caller may pin a particle, move a pin, release one, remove a constraint
or change the wind; the model's own timeline (``model.events``) is applied the same way
at the steps `verlet.timeline` names, by splitting the kernel calls there (the kernels
never see an event). `simulate` is one `Stepper.run`, so a run and a stepped run are the
same arithmetic.
"""

from __future__ import annotations

import time
from dataclasses import asdict

import numpy as np

from verlet import area, area_kernel, kernels, limits, springs, timeline
from verlet import ordering as ordering_mod
from verlet.codes import Integrator, Method, Params, Problem, Springs, State, code
from verlet.kernel_cache import compile_lock
from verlet.model import Model, ModelError, with_constraints
from verlet.settings import (
    DEFAULT_ITERATIONS,
    SolverSettingError,
    SolverSettings,
    check_steps,
    check_time_step,
)
from verlet.trajectory import Trajectory


class SolverFailure(RuntimeError):
    """A step left the solver's reach: a non-finite state, a direct solve that stalled,
    or explicit Euler's constraint conditions that no motion meets."""


DENSE_MAX = 400  # constraints: above it a dense Newton solve costs more than sweeps


def compliance_mapping(model: Model, method: str) -> str:
    """How ``method`` treats ``model``'s compliant distance constraints, as the
    trajectory's settings record it: ``none`` (every one rigid), ``xpbd`` (the
    projection's compliance, alpha = c / h^2) or ``spring forces`` (jakobsen and shake:
    explicit springs -(l - rest) / c in the acceleration, `verlet.springs`)."""
    if not np.any(model.compliance > 0):
        return "none"
    return "xpbd" if method == "xpbd" else "spring forces"


def _projected(model: Model, method: str) -> Model:
    """The model of the constraints the projection holds: all of ``model``'s for xpbd
    (its projection takes the compliance), the rigid ones for jakobsen and shake (the
    compliant ones are springs, `springs.springs_of`); ``model`` itself when that is
    every constraint."""
    if compliance_mapping(model, method) != "spring forces":
        return model
    return with_constraints(model, model.compliance == 0.0)


def _constraint_order(model: Model, cfg: SolverSettings) -> tuple[tuple[np.ndarray, ...], bool]:
    """((ci, cj, rest, compliance, side) of the projected constraints (`_projected`) in
    the sweeps' order, dense); for the direct solve oriented along the chains where the
    constraints form chains, else in the model's order with ``dense`` True
    (SolverSettingError above DENSE_MAX constraints, and for inequality constraints the
    settings cannot hold, `verlet.limits.settings_reason`; a one-sided spring is no
    projection and any integrator takes it)."""
    model = _projected(model, cfg.method)
    ci, cj, rest, comp, side = model.i, model.j, model.rest, model.compliance, model.sides
    n = model.particle_count
    reason = limits.settings_reason(model.has_limits, cfg.solver, cfg.integrator)
    if reason is not None:
        raise SolverSettingError(reason)
    if cfg.solver == "direct":
        path = ordering_mod.chain_order(ci, cj, n)
        if path is None:
            if model.constraint_count > DENSE_MAX:
                raise SolverSettingError(
                    f"solver: 'direct' on constraints that do not form chains solves a dense "
                    f"m x m system per Newton iteration; m = {model.constraint_count} is "
                    f"above {DENSE_MAX}: use 'gauss-seidel'"
                )
            return (ci, cj, rest, comp, side), True
        key = {(int(a), int(b)): c for c, (a, b) in enumerate(zip(ci, cj, strict=True))}
        key.update({(int(b), int(a)): c for c, (a, b) in enumerate(zip(ci, cj, strict=True))})
        perm = np.array([key[(int(a), int(b))] for a, b in zip(*path, strict=True)], np.int64)
        return (path[0], path[1], rest[perm], comp[perm], side[perm]), False
    if cfg.ordering == "colored":
        perm, _ = ordering_mod.color_order(ci, cj, n)
        return (ci[perm], cj[perm], rest[perm], comp[perm], side[perm]), False
    return (ci, cj, rest, comp, side), False


def _solver_settings(
    method: str = "shake", iterations: int | None = None, **settings: object
) -> SolverSettings:
    """`SolverSettings` from `simulate`'s keywords; ``iterations`` None: the method's default."""
    default = DEFAULT_ITERATIONS.get(method, 10) if iterations is None else iterations
    return SolverSettings(method=method, iterations=default, **settings)  # type: ignore[arg-type]


def _areas_rule(model: Model, cfg: SolverSettings) -> None:
    """SolverSettingError if ``model`` has area / volume constraints and ``cfg`` is not
    what their kernel (verlet.area_kernel) runs: position Verlet with Gauss-Seidel sweeps."""
    if not model.areas:
        return
    if cfg.integrator != "verlet":
        raise SolverSettingError(
            f"integrator: {cfg.integrator!r} does not project area / volume constraints "
            "(the model has them); use 'verlet'"
        )
    if cfg.solver != "gauss-seidel":
        raise SolverSettingError(
            f"solver: {cfg.solver!r} does not project area / volume constraints "
            "(the model has them); use 'gauss-seidel'"
        )
    if cfg.method == "xpbd":
        return
    # jakobsen and shake project area constraints rigid (compliant distances are springs)
    soft = [k for k, a in enumerate(model.areas) if a.compliance > 0]
    if soft:
        what = "area" if model.dim == 2 else "volume"
        raise SolverSettingError(
            f"method: {cfg.method!r} holds {what} constraints rigid; {what} constraint "
            f"{soft[0]} has compliance {model.areas[soft[0]].compliance}: use 'xpbd'"
        )


def _springs_rule(model: Model, cfg: SolverSettings, dt: float) -> None:
    """SolverSettingError if a jakobsen or shake run's spring forces (the compliant
    constraints, `verlet.springs`) would be beyond their explicit stability limit at the
    substep dt / substeps: h > `springs.spring_step_limit`, from an upper bound on the
    springs' angular frequencies (tight on chains and rings: measured, such runs blow up
    from 1.01 to 1.1 times the limit). The inverse masses are the largest the model's
    timeline gives each particle (a pin it releases counts with its release mass)."""
    if compliance_mapping(model, cfg.method) != "spring forces":
        return
    soft = springs.springs_of(model.i, model.j, model.rest, model.compliance, model.sides)
    w = np.array(model.inverse_masses)
    for e in model.events:
        if e.kind == "release" and e.mass is not None:
            w[e.index] = max(w[e.index], 1.0 / e.mass)
    limit = springs.spring_step_limit(soft, w, cfg.integrator)
    if dt / cfg.substeps > limit:
        per = f" / {cfg.substeps} substeps" if cfg.substeps > 1 else ""
        raise SolverSettingError(
            f"dt: {dt:g} s{per} is beyond the stability limit of the spring forces "
            f"{cfg.method!r} makes of the compliant constraints: substep <= {limit:.4g} s "
            f"({springs.STABLE_OMEGA_H[cfg.integrator]:g} / omega_max, omega_max <= "
            f"{springs.omega_bound(soft, w):.4g} rad/s); take "
            f"substeps >= {int(np.ceil(dt / limit))} or method 'xpbd'"
        )


def check_settings(model: Model, dt: float | None = None, **settings: object) -> None:
    """SolverSettingError if `simulate` would refuse ``settings`` (its keywords, without
    ``previous_positions``) on ``model``: the cross-field rules of `SolverSettings`, the
    area constraints' rule, the direct solve's limits on this model's constraints,
    inequality constraints the settings cannot hold, and with ``dt`` [s] the spring
    forces' stability limit (`_springs_rule`). Runs nothing."""
    cfg = _solver_settings(**settings)  # type: ignore[arg-type]
    _areas_rule(model, cfg)
    _constraint_order(model, cfg)  # raises above DENSE_MAX, and for limits it cannot hold
    if dt is not None:
        _springs_rule(model, cfg, check_time_step(dt))


class Stepper:
    """The reference solver's state for ``model``, advanced by steps of ``dt`` [s].

    Takes `simulate`'s settings. ``step(k)`` advances k steps; ``run(k)`` also records
    them as a `Trajectory`. Between calls: ``pin`` (place or move a pin), ``release``
    (give a pinned particle a mass and a velocity), ``remove_constraint``, ``wind`` (set
    the force [N] on every free particle). A pin is placed, not driven: it sits where it
    is put, at rest. The model's timeline (``model.events``) is applied by ``step`` and
    ``run`` at the steps `verlet.timeline.event_step` names (a release at rest, with the
    event's mass).
    ``positions`` (shape (n, d) [m]), ``previous_positions`` (the previous substep's,
    Verlet's second state) and ``velocities`` [m/s] read the state at ``time`` [s].
    """

    def __init__(
        self,
        model: Model,
        dt: float,
        *,
        method: str = "shake",
        iterations: int | None = None,
        tolerance: float = 1e-10,
        substeps: int = 1,
        damping: float = 1.0,
        record_every: int = 1,
        integrator: str = "verlet",
        start: str = "taylor",
        solver: str = "gauss-seidel",
        ordering: str = "sequential",
        previous_positions: np.ndarray | None = None,
    ) -> None:
        if not isinstance(model, Model):
            raise SolverSettingError(f"model: {type(model).__name__} is not a verlet.Model")
        self.settings = _solver_settings(
            method=method,
            integrator=integrator,
            iterations=iterations,
            tolerance=tolerance,
            substeps=substeps,
            damping=damping,
            record_every=record_every,
            start=start,
            solver=solver,
            ordering=ordering,
        )
        cfg = self.settings
        _areas_rule(model, cfg)
        self.model = model
        self.dt = check_time_step(dt)
        _springs_rule(model, cfg, self.dt)
        # area / volume constraints: their own kernel, compiled only for such models
        self._shapes = area.packed(model.areas) if model.areas else None
        self.steps_done = 0
        self.blew_up_at: float | None = None
        h = self.dt / cfg.substeps
        x0 = np.array(model.positions, dtype=np.float64)
        if previous_positions is not None:
            try:
                x_prev = np.array(previous_positions, dtype=np.float64)
            except (TypeError, ValueError):
                raise SolverSettingError(
                    f"previous_positions: {previous_positions!r} is not an array of numbers"
                ) from None
            if x_prev.shape != x0.shape:
                raise SolverSettingError(
                    f"previous_positions: shape {x_prev.shape} disagrees with positions {x0.shape}"
                )
            self._taylor = False
        else:
            x_prev = x0.copy()
            self._taylor = cfg.start == "taylor"
        self.masses = np.array(model.masses)
        self._gravity = model.gravity.copy()
        self._wind = model.wind.copy()
        w = np.array(model.inverse_masses)
        self._problem = Problem(w, np.empty_like(x0), *self._constraints(model))
        self._refresh_acc()
        v0 = np.where(w[:, None] > 0, model.velocities, 0.0)
        self._state = State(x0, x_prev, np.ascontiguousarray(v0))
        integ = code(Integrator, cfg.integrator)
        self._params = Params(
            h=h,
            substeps=cfg.substeps,
            method=int(self._method_code(model)),
            integrator=int(integ),
            iterations=cfg.iterations,
            tolerance=float(cfg.tolerance),
            vel_factor=cfg.damping * np.exp(-model.drag * h)
            if integ in (Integrator.VERLET, Integrator.YOSHIDA4)
            else float(cfg.damping),
            drag=model.drag,
        )
        self._continued = previous_positions is not None
        self._present = np.ones(model.constraint_count, bool)  # not removed (model order)
        self._plan = timeline.schedule(model, self.dt, np.iinfo(np.int64).max)
        self._applied = 0  # groups of the plan applied so far

    def _constraints(self, model: Model) -> tuple[np.ndarray | Springs, ...]:
        """(ci, cj, rest, compliance, side, springs): the projected constraints of
        ``model`` in the sweeps' order and its springs (`Problem`), as writable copies:
        the model's arrays are read-only and the reordered ones are not, and numba
        compiles the kernel (~30 s) once per flavour of its arguments."""
        (ci, cj, rest, comp, side), _ = _constraint_order(model, self.settings)
        if compliance_mapping(model, self.settings.method) == "spring forces":
            soft = springs.springs_of(model.i, model.j, model.rest, model.compliance, model.sides)
        else:
            soft = springs.no_springs()
        return (
            np.array(ci, np.int64),
            np.array(cj, np.int64),
            np.array(rest, np.float64),
            np.array(comp, np.float64),
            np.array(side, np.int64),
            soft,
        )

    def _method_code(self, model: Model) -> Method:
        """The kernel's projection for ``model``'s constraints (direct: chain or dense)."""
        if self.settings.solver == "direct":
            _, dense = _constraint_order(model, self.settings)
            return Method.SHAKE_DENSE if dense else Method.SHAKE_DIRECT
        return code(Method, self.settings.method)

    # ------------------------------------------------------------------ the state

    @property
    def time(self) -> float:
        """Simulated time of the state [s]."""
        return self.steps_done * self.dt

    @property
    def positions(self) -> np.ndarray:
        """shape (n, d) [m], a copy."""
        return self._state.x.copy()

    @property
    def previous_positions(self) -> np.ndarray:
        """shape (n, d) [m], a copy: the previous substep's positions (Verlet's state)."""
        return self._state.x_prev.copy()

    @property
    def velocities(self) -> np.ndarray:
        """shape (n, d) [m/s]: as `simulate` samples them (Verlet: the central difference
        over one look-ahead substep that is not kept)."""
        n, d = self._state.x.shape
        out_pos, out_vel = np.empty((1, n, d)), np.empty((1, n, d))
        scratch = State(*(a.copy() for a in self._state))
        self._run_kernel(scratch, 0, 1, self._taylor, True, out_pos, out_vel, np.zeros(1, np.int64))
        return out_vel[0]

    def _run_kernel(self, state: State, *args: object) -> tuple[int, int]:
        """`kernels.run_trajectory` on ``state`` with this problem and params, or
        `area_kernel.run_area_trajectory` for a model with area constraints; ``args``:
        steps, record_every, start_taylor, look_ahead, out_pos, out_vel, out_iters."""
        if self._shapes is None:
            with compile_lock(kernels.run_trajectory):
                return kernels.run_trajectory(state, self._problem, self._params, *args)
        kernel = area_kernel.run_area_trajectory
        with compile_lock(kernel):
            return kernel(state, self._problem, self._params, self._shapes, *args)

    @property
    def wind(self) -> np.ndarray:
        """shape (d,) [N], the constant force on every free particle, a copy."""
        return self._wind.copy()

    @wind.setter
    def wind(self, value: np.ndarray) -> None:
        try:
            wind = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise ModelError(f"wind: {value!r} is not an array of numbers") from None
        if wind.shape != self._wind.shape or not np.all(np.isfinite(wind)):
            raise ModelError(f"wind: {value!r} must be {self._wind.shape[0]} finite numbers [N]")
        self._wind = wind
        self._refresh_acc()

    def _refresh_acc(self) -> None:
        w = self._problem.w
        self._problem.acc[:] = np.where(
            w[:, None] > 0, self._gravity[None, :] + self._wind[None, :] * w[:, None], 0.0
        )

    def _particle(self, particle: object) -> int:
        n = self._state.x.shape[0]
        if isinstance(particle, bool) or not isinstance(particle, (int, np.integer)):
            raise ModelError(f"particle: {particle!r} is not an integer index")
        if not 0 <= particle < n:
            raise ModelError(f"particle: {particle} is out of range 0..{n - 1}")
        return int(particle)

    def _vector(self, name: str, value: object) -> np.ndarray:
        d = self._state.x.shape[1]
        try:
            vec = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise ModelError(f"{name}: {value!r} is not an array of numbers") from None
        if vec.shape != (d,) or not np.all(np.isfinite(vec)):
            raise ModelError(f"{name}: {value!r} must be {d} finite numbers")
        return vec

    def pin(self, particle: int, position: np.ndarray | None = None) -> None:
        """Pin ``particle`` (inverse mass 0, at rest) at ``position`` (shape (d,) [m];
        where it is when omitted). On a pinned particle this moves the pin."""
        p = self._particle(particle)
        x, xp, v = self._state
        where = x[p].copy() if position is None else self._vector("position", position)
        x[p] = where
        xp[p] = where
        v[p] = 0.0
        self.masses[p] = np.inf
        self._problem.w[p] = 0.0
        self._refresh_acc()

    def release(self, particle: int, mass: float, velocity: np.ndarray | None = None) -> None:
        """Give ``particle`` the mass ``mass`` [kg] and the velocity ``velocity`` (shape
        (d,) [m/s], zero when omitted). Its next substep is the Taylor start
        x + v h + (a - drag v) h^2 / 2, a its acceleration there (the springs' pull
        included), so a particle nothing pulls on follows the free-fall parabola from
        here. The springs' stability limit is checked at the start only: a light mass
        released onto a stiff spring can exceed it."""
        p = self._particle(particle)
        if isinstance(mass, bool) or not isinstance(mass, (int, float, np.number)):
            raise ModelError(f"mass: {mass!r} is not a number [kg]")
        if not (np.isfinite(mass) and mass > 0):
            raise ModelError(f"mass: {mass!r} must be a finite mass > 0 [kg]")
        vel = np.zeros(self._state.x.shape[1]) if velocity is None else velocity
        vel = self._vector("velocity", vel)
        self.masses[p] = float(mass)
        self._problem.w[p] = 1.0 / float(mass)
        self._refresh_acc()
        x, xp, v = self._state
        a = self._problem.acc[p]
        if self._problem.springs.si.size:  # the springs pull on it from this substep on
            pulled = np.empty_like(x)
            springs.spring_accelerations(
                x, self._problem.acc, self._problem.w, self._problem.springs, pulled
            )
            a = pulled[p]
        h, f, drag = self._params.h, self._params.vel_factor, self._params.drag
        # solve x + f (x - xp) + a h^2 = x + v h + (a - drag v) h^2 / 2 for xp
        xp[p] = x[p] - (vel * h + (a - drag * vel) * h * h / 2 - a * h * h) / f
        v[p] = vel

    def remove_constraint(self, constraint: int) -> None:
        """Stop constraint ``constraint`` (its index in the model) from acting; the
        others keep their sweep order (a direct solve reorders them along the chains that
        are left)."""
        m = self.model.constraint_count
        if isinstance(constraint, bool) or not isinstance(constraint, (int, np.integer)):
            raise ModelError(f"constraint: {constraint!r} is not an integer index")
        if not 0 <= constraint < m:
            raise ModelError(f"constraint: {constraint} is out of range 0..{m - 1}")
        if not self._present[constraint]:
            raise ModelError(f"constraint: {constraint} was removed already")
        self._present[constraint] = False
        left = with_constraints(self.model, self._present)
        ci, cj, rest, comp, side, soft = self._constraints(left)
        self._problem = self._problem._replace(
            ci=ci, cj=cj, rest=rest, compliance=comp, side=side, springs=soft
        )
        self._params = self._params._replace(method=int(self._method_code(left)))

    def _apply_due(self) -> None:
        """Apply the model's events due before the next step (`verlet.timeline`).

        Verlet restarts from the state then: every particle's next step is the Taylor
        start from its velocity as `velocities` reads it before the events (0 where
        pinned, so a released pin starts at rest). Releasing one particle alone with a
        Taylor step while its neighbours take Verlet's full step from their previous
        positions would give the released end a wrong first acceleration (measured: 3.1
        m/s^2 off on a 2-link V at every dt, a first-order error after the release)."""
        due = []
        while self._applied < len(self._plan) and self._plan[self._applied][0] <= self.steps_done:
            due.extend(self._plan[self._applied][1])
            self._applied += 1
        if not due:
            return
        verlet = self.settings.integrator == "verlet"
        v = self.velocities if verlet else None
        for e in due:
            if e.kind == "release":
                self.release(e.index, e.mass)  # at rest where it was pinned
            elif e.kind == "pin":
                self.pin(e.index)
            else:
                self.remove_constraint(e.index)
        if verlet:
            v[self._problem.w == 0.0] = 0.0
            self._state.v[:] = v
            self._taylor = True

    def _next_event(self, end: int) -> int:
        """The step of the next event group not applied yet, or ``end`` if none is before."""
        if self._applied < len(self._plan):
            return min(end, self._plan[self._applied][0])
        return end

    # ------------------------------------------------------------------ stepping

    def _kernel(self, steps: int, record_every: int, look_ahead: bool) -> tuple:
        """One kernel call of ``steps`` steps (no event inside); as `_advance` returns."""
        n, d = self._state.x.shape
        k = steps // record_every + 1
        out_pos, out_vel = np.empty((k, n, d)), np.empty((k, n, d))
        out_iters = np.zeros(max(steps, 1), dtype=np.int64)
        # A zero-step call first, so that compiling (or loading the cache) is not timed.
        self._run_kernel(
            self._state, 0, record_every, self._taylor, False, out_pos[:1].copy(),
            out_vel[:1].copy(), out_iters.copy(),
        )  # fmt: skip
        t0 = time.perf_counter()
        written, blown = self._run_kernel(
            self._state, steps, record_every, self._taylor, look_ahead, out_pos, out_vel, out_iters
        )
        wall = time.perf_counter() - t0
        start = self.time
        if steps:
            self._taylor = False
        if blown >= 0:
            self.steps_done += blown
            self.blew_up_at = self.time
        else:
            self.steps_done += steps
        used = out_iters[: steps if blown < 0 else blown]
        return start, out_pos[:written], out_vel[:written], used, wall

    def _advance(self, steps: int, record_every: int, look_ahead: bool) -> tuple:
        """Advance ``steps`` steps, recording every ``record_every``-th from the present
        step, applying the model's events on the way: (start time [s], positions and
        velocities (k, n, d), iterations used (steps done,), wall seconds). Between events
        one kernel call records; a stretch that starts off the record grid (after an
        event) first steps to it unrecorded, and one that ends off it steps on
        unrecorded. A sample at an event's step is the state after the event; its
        velocities are those the Taylor restart starts from (0 where pinned)."""
        if self.blew_up_at is not None:
            raise SolverFailure(f"the state failed at t = {self.blew_up_at} s; it cannot go on")
        steps = check_steps(steps)
        origin, end = self.steps_done, self.steps_done + steps
        start = self.time
        pos, vel, used, wall = [], [], [], 0.0
        self._apply_due()
        while True:
            stop = self._next_event(end)
            lead = -(self.steps_done - origin) % record_every
            if lead and self.steps_done + lead <= stop:
                *_, u, w = self._kernel(lead, lead, False)  # to the record grid, unrecorded
                used.append(u)
                wall += w
            on_grid = (self.steps_done - origin) % record_every == 0
            if self.blew_up_at is None and on_grid and self.steps_done <= stop:
                span = (stop - self.steps_done) // record_every * record_every
                _, p, v, u, w = self._kernel(span, record_every, look_ahead or stop < end)
                drop = stop < end and self.steps_done == stop and self.blew_up_at is None
                pos.append(p[:-1] if drop else p)  # the next stretch records it after its event
                vel.append(v[:-1] if drop else v)
                used.append(u)
                wall += w
            if self.blew_up_at is None and self.steps_done < stop:
                *_, u, w = self._kernel(stop - self.steps_done, stop - self.steps_done, False)
                used.append(u)
                wall += w
            if self.blew_up_at is not None or self.steps_done >= end:
                break
            self._apply_due()
        return start, np.concatenate(pos), np.concatenate(vel), np.concatenate(used), wall

    def step(self, steps: int = 1) -> None:
        """Advance ``steps`` steps of ``dt``; SolverFailure if the state fails (then
        ``blew_up_at`` is set and the state is the failed one)."""
        steps = check_steps(steps)
        self._advance(steps, max(steps, 1), False)
        if self.blew_up_at is not None:
            raise SolverFailure(f"{self.failure} at t = {self.blew_up_at} s")

    @property
    def failure(self) -> str:
        """Why a failed state failed, as far as the solver can tell (the kernel stops at
        the first failed step, see `run_trajectory`)."""
        if self.settings.solver == "direct":
            return (
                "the direct solve did not converge: dependent constraints (a singular "
                "Newton matrix: a redundant constraint, or a taut straight row between "
                "pins) or a step beyond the method's stability"
            )
        if self.settings.integrator in ("euler", "yoshida4"):
            return (
                "the state turned non-finite, or the constraints' linear solve could not "
                "meet them (dependent constraints)"
            )
        return "the state turned non-finite"

    def run(self, steps: int) -> Trajectory:
        """Advance ``steps`` steps of ``dt``, recorded every ``record_every`` steps from
        the present state, as `simulate` returns them (a failure ends the record)."""
        cfg = self.settings
        start, pos, vel, used, wall = self._advance(steps, cfg.record_every, True)
        settings = {"engine": "verlet", "dt": self.dt, "steps": int(steps), **asdict(cfg)}
        settings["compliance_mapping"] = compliance_mapping(self.model, cfg.method)
        if self._continued:
            settings["start"] = "continued"
        return Trajectory(
            times=start + np.arange(pos.shape[0]) * self.dt * cfg.record_every,
            positions=pos,
            velocities=vel,
            wall_seconds=wall,
            settings=settings,
            blew_up_at=self.blew_up_at,
            info={
                **({"failure": self.failure} if self.blew_up_at is not None else {}),
                "iterations_used": used,
                "converged": bool(cfg.method != "shake" or np.all(used <= cfg.iterations)),
            },
        )
