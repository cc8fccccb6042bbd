"""The trajectory kernel of models with area / volume constraints (verlet.area).

A kernel of its own, so that `verlet.kernels.run_trajectory` (the kernel of every other
model, ~45 s of cold compile) does not grow: this one is compiled only when a model has
such constraints. Position Verlet only, Gauss-Seidel: each iteration is one sweep of the
distance constraints (the method's own projection) followed by one projection of every
area constraint (`project_areas`). Recording is `run_trajectory`'s (sample 0, every
``record_every`` outer steps, central velocities with a look-ahead substep). The
springs (`Problem.springs`: a jakobsen or shake run's compliant distances) add their
forces to the prediction's acceleration, as in `run_trajectory`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from verlet.area import project_areas
from verlet.codes import Method
from verlet.copies import copy_rows
from verlet.kernels import _all_finite
from verlet.projections import project_jakobsen, project_shake, project_xpbd
from verlet.springs import spring_accelerations


@njit(cache=True, error_model="numpy")
def _project_all(method, x, x_old, problem, shapes, lam, lam_area, h, iterations, tolerance):
    """Project the distance and area constraints of one substep; returns the sweeps used
    (shake: ``iterations + 1`` when it did not converge)."""
    w, ci, cj, rest, side = problem.w, problem.ci, problem.cj, problem.rest, problem.side
    corners, ptr, target, comp = shapes
    grad = np.empty_like(x)
    grad_old = np.empty_like(x)
    lam[:] = 0.0
    lam_area[:] = 0.0
    if method == Method.SHAKE:
        for it in range(iterations + 1):
            dist_left = project_shake(x, x_old, w, ci, cj, rest, side, tolerance, 1)
            worst = project_areas(
                x, x_old, w, corners, ptr, target, comp, lam_area, h, 2, grad, grad_old
            )
            if dist_left == 0 and worst < tolerance:
                return it
        return iterations + 1
    for _ in range(iterations):
        if method == Method.JAKOBSEN:
            project_jakobsen(x, w, ci, cj, rest, side, 1)
            project_areas(x, x_old, w, corners, ptr, target, comp, lam_area, h, 0, grad, grad_old)
        else:
            project_xpbd(x, w, ci, cj, rest, side, problem.compliance, lam, h, 1)
            project_areas(x, x_old, w, corners, ptr, target, comp, lam_area, h, 1, grad, grad_old)
    return iterations


@njit(cache=True, error_model="numpy")
def run_area_trajectory(
    state,
    problem,
    params,
    shapes,
    steps,
    record_every,
    start_taylor,
    look_ahead,
    out_pos,
    out_vel,
    out_iters,
):
    """`verlet.kernels.run_trajectory` for position Verlet with the area constraints
    ``shapes`` (`verlet.area.packed`: corners, ptr, target, compliance) projected with the
    distances (method jakobsen, shake or xpbd). Same arguments otherwise, same returns;
    a shake step that leaves distances or areas beyond ``tolerance`` (the area's relative
    error |A - A0| / |A0|) after ``iterations`` rounds goes on, as the Gauss-Seidel sweeps
    of `run_trajectory` do (its sweeps, iterations + 1, say so). The springs of
    ``problem.springs`` act in the prediction x + f (x - x_prev) + a(x) h^2."""
    x, xp, v = state.x, state.x_prev, state.v
    acc = problem.acc
    h, substeps, method = params.h, params.substeps, params.method
    iterations, tolerance = params.iterations, params.tolerance
    vel_factor, drag = params.vel_factor, params.drag
    w = problem.w
    n, d = x.shape
    xn = np.empty_like(x)
    lam = np.zeros(problem.ci.shape[0])
    lam_area = np.zeros(shapes[2].shape[0])
    record_stride = substeps * record_every
    total = steps * substeps
    h2 = h * h
    springs = problem.springs
    forces = springs.si.shape[0] > 0
    a_now = np.empty_like(x)  # a(x): acc, plus the springs' where there are any
    copy_rows(a_now, acc)
    copy_rows(out_pos[0], x)
    copy_rows(out_vel[0], v)
    k = 1
    pending = -1 if start_taylor else 0
    blown = -1
    step_iters = 0
    failed = False
    for s in range(total + 1):
        if s == total and not (look_ahead and pending >= 0):
            break
        if forces:
            spring_accelerations(x, acc, w, springs, a_now)
        if s == 0 and start_taylor:
            for p in range(n):
                for q in range(d):
                    xn[p, q] = x[p, q] + v[p, q] * h + 0.5 * h2 * (a_now[p, q] - drag * v[p, q])
        else:
            for p in range(n):
                for q in range(d):
                    xn[p, q] = x[p, q] + vel_factor * (x[p, q] - xp[p, q]) + a_now[p, q] * h2
        used = _project_all(method, xn, x, problem, shapes, lam, lam_area, h, iterations, tolerance)
        if used > step_iters:
            step_iters = used
        if pending >= 0:
            for p in range(n):
                for q in range(d):
                    out_vel[pending, p, q] = (xn[p, q] - xp[p, q]) / (2.0 * h)
            pending = -1
        if s == total:
            break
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
                pending = k
                k += 1
    if pending >= 0:
        for p in range(n):
            for q in range(d):
                out_vel[pending, p, q] = (x[p, q] - xp[p, q]) / h
    return k, blown
