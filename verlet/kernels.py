"""Trajectory kernels: one numba call runs every step of a simulation (or of a stretch).

State arrays are float64, positions shape (n, d) [m]; the records `State`, `Problem` and
`Params` (verlet.codes) carry them in. ``acc`` (shape (n, d) [m/s^2]) is the constant
acceleration of each particle (gravity plus wind / mass, zero when pinned); the
springs (`Problem.springs`, `verlet.springs`) add their forces over mass at the current
positions.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from verlet.codes import Integrator, Method
from verlet.copies import copy_rows
from verlet.projections import (
    constraint_accelerations,
    project_jakobsen,
    project_shake,
    project_shake_dense,
    project_shake_direct,
    project_velocities,
    project_xpbd,
)
from verlet.springs import spring_accelerations


@njit(cache=True, error_model="numpy")
def _project(method, x, x_old, problem, lam, h, iterations, tolerance):
    w, ci, cj, rest, side = problem.w, problem.ci, problem.cj, problem.rest, problem.side
    if method == Method.JAKOBSEN:
        return project_jakobsen(x, w, ci, cj, rest, side, iterations)
    if method == Method.SHAKE:
        return project_shake(x, x_old, w, ci, cj, rest, side, tolerance, iterations)
    if method == Method.SHAKE_DIRECT:
        # lam doubles as the (4 + d, m) Newton scratch for the direct solve
        return project_shake_direct(x, x_old, w, ci, cj, rest, tolerance, iterations, lam)
    if method == Method.SHAKE_DENSE:
        return project_shake_dense(x, x_old, w, ci, cj, rest, tolerance, iterations, lam)
    lam[0, :] = 0.0
    return project_xpbd(x, w, ci, cj, rest, side, problem.compliance, lam[0], h, iterations)


# Yoshida's triple jump (Phys. Lett. A 150 (1990) 262): substeps w1 h, w0 h, w1 h of a
# symmetric second-order step make a fourth-order one (w0 + 2 w1 = 1, w0^3 + 2 w1^3 = 0).
_W1 = 1.0 / (2.0 - 2.0 ** (1.0 / 3.0))
_W0 = -(2.0 ** (1.0 / 3.0)) / (2.0 - 2.0 ** (1.0 / 3.0))


@njit(cache=True, error_model="numpy")
def _all_finite(x):
    for v in x.ravel():
        if not np.isfinite(v):
            return False
    return True


@njit(cache=True, error_model="numpy")
def run_trajectory(
    state,
    problem,
    params,
    steps,
    record_every,
    start_taylor,
    look_ahead,
    out_pos,
    out_vel,
    out_iters,
):
    """Run ``steps`` outer steps of ``params.substeps`` substeps of length h [s], advancing
    ``state`` (a `State`) in place to the end of the last step done.

    The acceleration a(x) is ``acc`` plus the springs' (`verlet.springs`: the compliant
    constraints of jakobsen and shake) at the positions it acts from; without springs it
    is ``acc``. Verlet: x_next = x + f (x - x_prev) + a(x) h^2, f = vel_factor (the caller passes
    damping times the drag decay exp(-drag h), exact per step for the free velocity, as
    pymunk's per-second damping is). The forcing is not rescaled by the drag, so static
    equilibria (the sag of compliant constraints) are exact; the terminal velocity is the
    recurrence's fixed point acc h / (1 - f), within drag h / 2 relative of acc / drag.
    With ``start_taylor`` the first substep is x1 = x + v h + (acc - drag v) h^2 / 2;
    otherwise ``state.x_prev`` is the previous position (the tutorial's start when it
    equals x, or a continuation). Euler and symplectic Euler keep v explicitly; for
    them vel_factor is the damping alone and drag enters the acceleration. Symplectic
    Euler (v += a h, x += v h, project) takes v from the position correction,
    v += (x_projected - x_predicted) / h, as position-based dynamics does. Explicit Euler
    (x += v h with the old v, v += a h, project) is the textbook explicit Euler of the
    constrained equations of motion: a includes the constraint forces of the current
    state (`constraint_accelerations`), and v is projected onto the constraints' tangent
    space at the new positions to stop drift, both by direct (dense) linear solves.
    Yoshida4 (SHAKE only) runs three RATTLE stages of hs = w1 h, w0 h, w1 h per substep:
    v += (hs / 2) a(xs); xn = xs + hs v (xs the stage's start, kept in x_prev), projected
    by SHAKE along the bonds of xs; v = (xn - xs) / hs + (hs / 2) a(xn), projected onto the
    tangent space at xn as explicit Euler's. Fourth order and symplectic without damping
    and drag; with them, their factor vel_factor = damping exp(-drag h) per substep is a
    first-order split (drag does not enter the acceleration).

    Samples are written every ``record_every`` outer steps into out_pos / out_vel
    (shape (k, n, d)); Verlet velocities are central differences (x_{s+1} - x_{s-1}) / 2h,
    the last sample's from one look-ahead substep that is not kept in ``state`` (without
    ``look_ahead``: a backward difference). out_iters (shape (steps,)) gets the largest
    projection sweep count of each step. Returns (samples written, first failed outer
    step or -1): a step fails when its state is non-finite, when a direct SHAKE solve
    did not converge within ``iterations`` Newton iterations (quadratic convergence that
    stalls means the constraint equations have no solution near the prediction: the run
    has left the method's stability region, and what would follow is not a simulation),
    or when explicit Euler's (or Yoshida4's) linear solves leave a constraint condition
    off by more than the tolerance (redundant constraints that contradict: no constrained
    motion exists).
    """
    x, xp, v = state.x, state.x_prev, state.v
    acc = problem.acc
    h, substeps, method = params.h, params.substeps, params.method
    integrator, iterations, tolerance = params.integrator, params.iterations, params.tolerance
    vel_factor, drag = params.vel_factor, params.drag
    w, ci, cj = problem.w, problem.ci, problem.cj
    n, d = x.shape
    xn = np.empty_like(x)
    lam = np.zeros((4 + d, ci.shape[0]))  # multipliers / the direct solve's scratch
    a_tot = np.empty_like(x)
    springs = problem.springs
    forces = springs.si.shape[0] > 0
    a_now = np.empty_like(x)  # a(x): acc, plus the springs' where there are any
    copy_rows(a_now, acc)
    record_stride = substeps * record_every
    total = steps * substeps
    h2 = h * h
    verlet = integrator == Integrator.VERLET
    yoshida = integrator == Integrator.YOSHIDA4
    stages = 3 if yoshida else 1
    copy_rows(out_pos[0], x)
    copy_rows(out_vel[0], v)
    k = 1
    # Without the Taylor start, sample 0's velocity is the central difference too.
    pending = 0 if (verlet and not start_taylor) else -1
    blown = -1
    step_iters = 0
    failed = False
    # One look-ahead substep past the end gives the last sample its central velocity.
    for s in range(total + 1):
        if s == total and not (look_ahead and pending >= 0):
            break
        if yoshida:
            copy_rows(xp, x)  # each stage's start
        for stage in range(stages):
            hs = h * (_W0 if stage == 1 else _W1) if yoshida else h
            if forces:
                spring_accelerations(xp if yoshida else x, acc, w, springs, a_now)
            if verlet:
                if s == 0 and start_taylor:
                    for p in range(n):
                        for q in range(d):
                            xn[p, q] = (
                                x[p, q] + v[p, q] * h + 0.5 * h2 * (a_now[p, q] - drag * v[p, q])
                            )
                else:
                    for p in range(n):
                        for q in range(d):
                            xn[p, q] = (
                                x[p, q] + vel_factor * (x[p, q] - xp[p, q]) + a_now[p, q] * h2
                            )
            elif yoshida:  # RATTLE's kick and drift
                for p in range(n):
                    for q in range(d):
                        v[p, q] += 0.5 * hs * a_now[p, q]
                        xn[p, q] = xp[p, q] + hs * v[p, q]
            else:
                if integrator == Integrator.EULER:
                    if not constraint_accelerations(x, v, a_now, w, ci, cj, tolerance, a_tot):
                        failed = True
                for p in range(n):
                    for q in range(d):
                        if integrator == Integrator.EULER:
                            xn[p, q] = x[p, q] + v[p, q] * h
                            v[p, q] = vel_factor * (v[p, q] + h * (a_tot[p, q] - drag * v[p, q]))
                        else:
                            v[p, q] = vel_factor * (v[p, q] + h * (a_now[p, q] - drag * v[p, q]))
                            xn[p, q] = x[p, q] + v[p, q] * h
                copy_rows(xp, xn)
            used = _project(
                method, xn, xp if yoshida else x, problem, lam, hs, iterations, tolerance
            )
            if used > step_iters:
                step_iters = used
            if (method == Method.SHAKE_DIRECT or method == Method.SHAKE_DENSE) and (
                used > iterations
            ):
                failed = True
            if integrator == Integrator.SYMPLECTIC_EULER:
                for p in range(n):
                    for q in range(d):
                        v[p, q] += (xn[p, q] - xp[p, q]) / h
            elif integrator == Integrator.EULER or yoshida:
                if yoshida:  # RATTLE's second kick, then the tangent projection
                    if forces:
                        spring_accelerations(xn, acc, w, springs, a_now)
                    for p in range(n):
                        for q in range(d):
                            v[p, q] = (xn[p, q] - xp[p, q]) / hs + 0.5 * hs * a_now[p, q]
                    copy_rows(xp, xn)
                if not project_velocities(xn, v, w, ci, cj, tolerance):
                    failed = True
        if yoshida:  # damping and drag: one velocity factor per substep
            for p in range(n):
                for q in range(d):
                    v[p, q] *= vel_factor
        # Verlet central velocity of the pending sample at substep s (= x_{s+1} - x_{s-1}).
        if pending >= 0 and verlet:
            for p in range(n):
                for q in range(d):
                    out_vel[pending, p, q] = (xn[p, q] - xp[p, q]) / (2.0 * h)
            pending = -1
        if s == total:
            break  # the look-ahead substep: state stays at the end of the last step
        copy_rows(xp, x)
        copy_rows(x, xn)
        if (s + 1) % substeps == 0:
            outer = (s + 1) // substeps
            out_iters[outer - 1] = step_iters
            step_iters = 0
            if failed or not _all_finite(x):
                blown = outer
                break
            if (s + 1) % record_stride == 0:
                copy_rows(out_pos[k], x)
                if verlet:
                    pending = k
                else:
                    copy_rows(out_vel[k], v)
                k += 1
    if pending >= 0:
        # No look-ahead (or the state blew up): the backward difference.
        for p in range(n):
            for q in range(d):
                out_vel[pending, p, q] = (x[p, q] - xp[p, q]) / h
    return k, blown
