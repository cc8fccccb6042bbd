"""`simulate`: the reference Verlet solver's one entry point."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from verlet.model import Model
from verlet.trajectory import Trajectory

METHODS = ("jakobsen", "shake", "xpbd")
INTEGRATORS = ("verlet", "euler", "symplectic-euler")
STARTS = ("taylor", "tutorial")
SOLVERS = ("gauss-seidel", "direct")
ORDERINGS = ("sequential", "colored")
DEFAULT_ITERATIONS = {"jakobsen": 10, "xpbd": 10, "shake": 1000}


class SolverSettingError(ValueError):
    """A solver setting has a bad value. The message names the setting and the value."""


@dataclass(frozen=True)
class SolverSettings:
    """Validated settings of one `simulate` call.

    method: constraint projection, one of METHODS.
    integrator: ``verlet`` (position Verlet) or an explicit-velocity baseline.
    iterations: sweeps per substep (jakobsen, xpbd); the sweep cap for shake.
    tolerance: shake's bound on max |r^2 - L^2| / (2 L^2), dimensionless.
    substeps: substeps of h = dt / substeps per step.
    damping: the tutorial's velocity factor per substep (1.0 = none); it equals the
        decay rate -ln(damping) / h [1/s].
    record_every: keep every k-th step.
    start: ``taylor`` (x1 = x0 + v0 h + a h^2 / 2, projected: second order) or
        ``tutorial`` (previous = position: first order, ignores v0).
    solver: for shake, ``gauss-seidel`` sweeps or ``direct`` (Newton with a tridiagonal
        solve per iteration, chains only; ``iterations`` caps the Newton iterations).
    ordering: constraint order of the sweeps, ``sequential`` (the model's) or
        ``colored`` (grouped so that no two neighbours share a particle: no sequential
        dependency, a different but equally valid Gauss-Seidel).
    """

    method: str = "shake"
    integrator: str = "verlet"
    iterations: int = 10
    tolerance: float = 1e-10
    substeps: int = 1
    damping: float = 1.0
    record_every: int = 1
    start: str = "taylor"
    solver: str = "gauss-seidel"
    ordering: str = "sequential"

    def __post_init__(self) -> None:
        def fail(name: str, value: object, rule: str) -> None:
            raise SolverSettingError(f"{name}: {value!r} {rule}")

        if self.method not in METHODS:
            fail("method", self.method, f"is not one of {', '.join(METHODS)}")
        if self.integrator not in INTEGRATORS:
            fail("integrator", self.integrator, f"is not one of {', '.join(INTEGRATORS)}")
        if self.start not in STARTS:
            fail("start", self.start, f"is not one of {', '.join(STARTS)}")
        if self.solver not in SOLVERS:
            fail("solver", self.solver, f"is not one of {', '.join(SOLVERS)}")
        if self.ordering not in ORDERINGS:
            fail("ordering", self.ordering, f"is not one of {', '.join(ORDERINGS)}")
        if self.solver == "direct" and self.method != "shake":
            fail("solver", self.solver, f"applies to method shake only, not {self.method!r}")
        for name in ("iterations", "substeps", "record_every"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                fail(name, value, "must be an integer >= 1")
        if not (isinstance(self.tolerance, (int, float)) and 0 < self.tolerance < 1):
            fail("tolerance", self.tolerance, "must be a number in (0, 1)")
        if not (isinstance(self.damping, (int, float)) and 0 < self.damping <= 1):
            fail("damping", self.damping, "must be a factor in (0, 1]")


def simulate(
    model: Model,
    dt: float,
    steps: int,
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
) -> Trajectory:
    """Simulate ``model`` for ``steps`` steps of ``dt`` [s] with the reference solver.

    ``iterations`` defaults to DEFAULT_ITERATIONS[method]. ``previous_positions``
    (shape (n, d) [m]) continues a Verlet run from the state (model.positions,
    previous_positions) instead of starting from the model's velocities; swapping the
    two reverses time. Returns a Trajectory of steps // record_every + 1 samples (fewer
    if the state turned non-finite, or a direct SHAKE solve did not converge within
    ``iterations``, with ``blew_up_at`` set); ``info`` holds
    ``iterations_used`` (shape (steps,), largest sweep count of each step).
    """
    # numba compiles on first use, not on import
    from verlet import kernels, projections
    from verlet import ordering as ordering_mod

    if iterations is None:
        iterations = DEFAULT_ITERATIONS.get(method, 10)
    cfg = SolverSettings(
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
    dt = float(dt)
    if not (np.isfinite(dt) and dt > 0):
        raise SolverSettingError(f"dt: {dt!r} must be a finite time step > 0 [s]")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
        raise SolverSettingError(f"steps: {steps!r} must be an integer >= 0")
    steps = int(steps)
    h = dt / cfg.substeps
    w = np.ascontiguousarray(model.inverse_masses)
    acc = np.where(w[:, None] > 0, model.gravity[None, :] + model.wind[None, :] * w[:, None], 0.0)
    x0 = np.ascontiguousarray(model.positions, dtype=np.float64)
    if previous_positions is not None:
        x_prev = np.ascontiguousarray(previous_positions, dtype=np.float64)
        if x_prev.shape != x0.shape:
            raise SolverSettingError(
                f"previous_positions: shape {x_prev.shape} disagrees with positions {x0.shape}"
            )
        taylor = False
    else:
        x_prev = x0.copy()
        taylor = cfg.start == "taylor"
    v0 = np.where(w[:, None] > 0, model.velocities, 0.0)
    if cfg.integrator == "verlet":
        vel_factor = cfg.damping * np.exp(-model.drag * h)
    else:
        vel_factor = cfg.damping
    k = steps // cfg.record_every + 1
    n, d = x0.shape
    out_pos = np.empty((k, n, d))
    out_vel = np.empty((k, n, d))
    out_iters = np.zeros(max(steps, 1), dtype=np.int64)
    ci, cj, rest, comp = model.i, model.j, model.rest, model.compliance
    method_code = METHODS.index(cfg.method)
    if cfg.solver == "direct":
        path = ordering_mod.chain_order(ci, cj, n)
        if path is None:
            raise SolverSettingError(
                "solver: 'direct' needs constraints forming chains (no particle with more "
                "than two constraints, no loops)"
            )
        key = {(int(a), int(b)): c for c, (a, b) in enumerate(zip(ci, cj, strict=True))}
        key.update({(int(b), int(a)): c for c, (a, b) in enumerate(zip(ci, cj, strict=True))})
        perm = np.array([key[(int(a), int(b))] for a, b in zip(*path, strict=True)], np.int64)
        ci, cj, rest, comp = path[0], path[1], rest[perm], comp[perm]
        method_code = projections.SHAKE_DIRECT
    elif cfg.ordering == "colored":
        perm, _ = ordering_mod.color_order(ci, cj, n)
        ci, cj, rest, comp = ci[perm], cj[perm], rest[perm], comp[perm]
    args = (
        x0,
        x_prev,
        np.ascontiguousarray(v0),
        w,
        np.ascontiguousarray(acc),
        np.ascontiguousarray(ci),
        np.ascontiguousarray(cj),
        np.ascontiguousarray(rest),
        np.ascontiguousarray(comp),
        h,
        cfg.substeps,
        steps,
        cfg.record_every,
        method_code,
        INTEGRATORS.index(cfg.integrator),
        cfg.iterations,
        cfg.tolerance,
        vel_factor,
        taylor,
        model.drag,
    )
    # A zero-step call first, so that compiling (or loading the cache) is not timed.
    kernels.run_trajectory(
        *args[:11], 0, *args[12:], out_pos[:1].copy(), out_vel[:1].copy(), out_iters.copy()
    )
    t0 = time.perf_counter()
    written, blown = kernels.run_trajectory(*args, out_pos, out_vel, out_iters)
    wall = time.perf_counter() - t0
    times = np.arange(written) * dt * cfg.record_every
    used = out_iters[: steps if blown < 0 else blown]
    settings = {"engine": "verlet", "dt": dt, "steps": steps, **asdict(cfg)}
    if previous_positions is not None:
        settings["start"] = "continued"
    return Trajectory(
        times=times,
        positions=out_pos[:written],
        velocities=out_vel[:written],
        wall_seconds=wall,
        settings=settings,
        blew_up_at=None if blown < 0 else blown * dt,
        info={
            "iterations_used": used,
            "converged": bool(cfg.method != "shake" or np.all(used <= cfg.iterations)),
        },
    )
