"""Whole-trajectory kernels: one numba call runs every step of a simulation.

State arrays are float64, positions shape (n, d) [m]. ``acc`` (shape (n, d) [m/s^2]) is
the constant acceleration of each particle (gravity plus wind / mass, zero when pinned).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from verlet.projections import (
    JAKOBSEN,
    SHAKE,
    SHAKE_DIRECT,
    constraint_accelerations,
    project_jakobsen,
    project_shake,
    project_shake_direct,
    project_velocities,
    project_xpbd,
)

VERLET = 0
EULER = 1
SYMPLECTIC_EULER = 2


@njit(cache=True, error_model="numpy")
def _project(method, x, x_old, w, ci, cj, rest, compliance, lam, h, iterations, tolerance):
    if method == JAKOBSEN:
        return project_jakobsen(x, w, ci, cj, rest, iterations)
    if method == SHAKE:
        return project_shake(x, x_old, w, ci, cj, rest, tolerance, iterations)
    if method == SHAKE_DIRECT:
        # lam doubles as the (4 + d, m) Newton scratch for the direct solve
        return project_shake_direct(x, x_old, w, ci, cj, rest, tolerance, iterations, lam)
    lam[0, :] = 0.0
    return project_xpbd(x, w, ci, cj, rest, compliance, lam[0], h, iterations)


@njit(cache=True, error_model="numpy")
def _all_finite(x):
    for v in x.ravel():
        if not np.isfinite(v):
            return False
    return True


@njit(cache=True, error_model="numpy")
def run_trajectory(
    x0,
    x_prev0,
    v0,
    w,
    acc,
    ci,
    cj,
    rest,
    compliance,
    h,
    substeps,
    steps,
    record_every,
    method,
    integrator,
    iterations,
    tolerance,
    vel_factor,
    start_taylor,
    drag,
    out_pos,
    out_vel,
    out_iters,
):
    """Run ``steps`` outer steps of ``substeps`` substeps of length h [s].

    Verlet: x_next = x + f (x - x_prev) + acc h^2, f = vel_factor (the caller passes
    damping times the drag decay exp(-drag h), exact per step for the free velocity, as
    pymunk's per-second damping is). The forcing is not rescaled by the drag, so static
    equilibria (the sag of compliant constraints) are exact; the terminal velocity is the
    recurrence's fixed point acc h / (1 - f), within drag h / 2 relative of acc / drag.
    With ``start_taylor`` the first substep is x1 = x0 + v0 h + (acc - drag v0) h^2 / 2;
    otherwise ``x_prev0`` is taken as the previous position (the tutorial's start when
    x_prev0 = x0, or a continuation). Euler and symplectic Euler keep v explicitly; for
    them vel_factor is the damping alone and drag enters the acceleration. Symplectic
    Euler (v += a h, x += v h, project) takes v from the position correction,
    v += (x_projected - x_predicted) / h, as position-based dynamics does. Explicit Euler
    (x += v h with the old v, v += a h, project) is the textbook explicit Euler of the
    constrained equations of motion: a includes the constraint forces of the current
    state (`constraint_accelerations`), and v is projected onto the constraints' tangent
    space at the new positions to stop drift.

    Samples are written every ``record_every`` outer steps into out_pos / out_vel
    (shape (k, n, d)); Verlet velocities are central differences (x_{s+1} - x_{s-1}) / 2h.
    out_iters (shape (steps,)) gets the largest projection sweep count of each step.
    Returns (samples written, first failed outer step or -1): a step fails when its state
    is non-finite or when a direct SHAKE solve did not converge within ``iterations``
    Newton iterations (quadratic convergence that stalls means the constraint equations
    have no solution near the prediction: the run has left the method's stability
    region, and what would follow is not a simulation).
    """
    n, d = x0.shape
    x = x0.copy()
    xp = x_prev0.copy()
    xn = np.empty_like(x)
    v = v0.copy()
    lam = np.zeros((4 + d, ci.shape[0]))  # multipliers / the direct solve's scratch
    a_tot = np.empty_like(x)
    cap = max(iterations, 1000)
    record_stride = substeps * record_every
    total = steps * substeps
    h2 = h * h
    out_pos[0] = x
    out_vel[0] = v
    k = 1
    # Without the Taylor start, sample 0's velocity is the central difference too.
    pending = 0 if (integrator == VERLET and not start_taylor) else -1
    blown = -1
    step_iters = 0
    failed = False
    # One look-ahead substep past the end gives the last sample its central velocity.
    for s in range(total + 1):
        if integrator == VERLET:
            if s == 0 and start_taylor:
                for p in range(n):
                    for q in range(d):
                        xn[p, q] = x[p, q] + v[p, q] * h + 0.5 * h2 * (acc[p, q] - drag * v[p, q])
            else:
                for p in range(n):
                    for q in range(d):
                        xn[p, q] = x[p, q] + vel_factor * (x[p, q] - xp[p, q]) + acc[p, q] * h2
        else:
            if integrator == EULER:
                constraint_accelerations(x, v, acc, w, ci, cj, tolerance, cap, a_tot)
            for p in range(n):
                for q in range(d):
                    if integrator == EULER:
                        xn[p, q] = x[p, q] + v[p, q] * h
                        v[p, q] = vel_factor * (v[p, q] + h * (a_tot[p, q] - drag * v[p, q]))
                    else:
                        v[p, q] = vel_factor * (v[p, q] + h * (acc[p, q] - drag * v[p, q]))
                        xn[p, q] = x[p, q] + v[p, q] * h
            xp[:] = xn
        used = _project(method, xn, x, w, ci, cj, rest, compliance, lam, h, iterations, tolerance)
        if used > step_iters:
            step_iters = used
        if method == SHAKE_DIRECT and used > iterations:
            failed = True
        if integrator == SYMPLECTIC_EULER:
            for p in range(n):
                for q in range(d):
                    v[p, q] += (xn[p, q] - xp[p, q]) / h
        elif integrator == EULER:
            project_velocities(xn, v, w, ci, cj, tolerance, cap)
        # Verlet central velocity of the pending sample at substep s (= x_{s+1} - x_{s-1}).
        if pending >= 0 and integrator == VERLET:
            for p in range(n):
                for q in range(d):
                    out_vel[pending, p, q] = (xn[p, q] - xp[p, q]) / (2.0 * h)
            pending = -1
        xp[:] = x
        x[:] = xn
        if s == total:
            break
        if (s + 1) % substeps == 0:
            outer = (s + 1) // substeps
            out_iters[outer - 1] = step_iters
            step_iters = 0
            if failed or not _all_finite(x):
                blown = outer
                break
            if (s + 1) % record_stride == 0:
                out_pos[k] = x
                if integrator == VERLET:
                    pending = k
                else:
                    out_vel[k] = v
                k += 1
    if pending >= 0:
        # The look-ahead failed (blew up): fall back to the backward difference.
        for p in range(n):
            for q in range(d):
                out_vel[pending, p, q] = (x[p, q] - xp[p, q]) / h
    return k, blown
