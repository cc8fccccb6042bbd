"""Constraint projections: numba kernels over flat float64 arrays.

Every function here moves the predicted positions ``x`` (shape (n, d) [m]) so that the
distance constraints ``|x[j] - x[i]| = rest`` hold better, splitting each correction by
inverse mass ``w`` (shape (n,) [1/kg]); pinned particles (w = 0) never move.
``side`` (shape (m,) int64, `verlet.limits`) makes a constraint an inequality: +1 acts
only when it is longer than ``rest``, -1 only when shorter, 0 always (an equality).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from verlet.copies import copy_rows


@njit(cache=True, error_model="numpy")
def project_jakobsen(x, w, ci, cj, rest, side, iterations):
    """The tutorial's relaxation: Gauss-Seidel sweeps along the *current* bond; an
    inequality is projected only when violated (the tutorial's stick constraint).

    Returns the number of sweeps done (always ``iterations``).
    """
    d = x.shape[1]
    m = ci.shape[0]
    for _ in range(iterations):
        for c in range(m):
            a = ci[c]
            b = cj[c]
            wa = w[a]
            wb = w[b]
            ws = wa + wb
            if ws == 0.0:
                continue
            dist2 = 0.0
            for k in range(d):
                dk = x[b, k] - x[a, k]
                dist2 += dk * dk
            dist = np.sqrt(dist2)
            if dist == 0.0:
                continue
            if side[c] != 0 and side[c] * (dist - rest[c]) < 0.0:
                continue  # an inequality that holds: the tutorial's stick, only if violated
            diff = (dist - rest[c]) / (dist * ws)
            for k in range(d):
                dk = (x[b, k] - x[a, k]) * diff
                x[a, k] += dk * wa
                x[b, k] -= dk * wb
    return iterations


@njit(cache=True, error_model="numpy")
def shake_residual(x, ci, cj, rest):
    """max over constraints of |r^2 - L^2| / (2 L^2), dimensionless."""
    d = x.shape[1]
    worst = 0.0
    for c in range(ci.shape[0]):
        r2 = 0.0
        for k in range(d):
            dk = x[cj[c], k] - x[ci[c], k]
            r2 += dk * dk
        L2 = rest[c] * rest[c]
        e = abs(r2 - L2) / (2.0 * L2)
        if e > worst:
            worst = e
    return worst


@njit(cache=True, error_model="numpy")
def project_shake(x, x_old, w, ci, cj, rest, side, tolerance, max_iterations):
    """SHAKE (Ryckaert, Ciccotti, Berendsen 1977): corrections along the bond of the
    previous step ``x_old`` (shape (n, d)), Gauss-Seidel until the relative error
    max |r^2 - L^2| / (2 L^2) < tolerance or ``max_iterations`` sweeps; an inequality
    that holds is left alone (active-set Gauss-Seidel: projected only when violated).

    A sweep that finds every constraint within tolerance changes nothing and ends the
    loop, so on return every constraint holds to the tolerance. Returns the number of
    correcting sweeps (``max_iterations + 1`` flags no convergence).
    """
    d = x.shape[1]
    m = ci.shape[0]
    for it in range(max_iterations + 1):
        corrected = False
        for c in range(m):
            a = ci[c]
            b = cj[c]
            wa = w[a]
            wb = w[b]
            ws = wa + wb
            if ws == 0.0:
                continue
            r2 = 0.0
            sr = 0.0
            for k in range(d):
                sk = x[b, k] - x[a, k]
                r2 += sk * sk
                sr += sk * (x_old[b, k] - x_old[a, k])
            L2 = rest[c] * rest[c]
            if abs(r2 - L2) < tolerance * 2.0 * L2 or sr == 0.0:
                continue
            if side[c] != 0 and side[c] * (r2 - L2) < 0.0:
                continue  # an inequality that holds
            if it == max_iterations:
                return max_iterations + 1
            corrected = True
            g = (L2 - r2) / (2.0 * ws * sr)
            for k in range(d):
                rk = (x_old[b, k] - x_old[a, k]) * g
                x[a, k] -= rk * wa
                x[b, k] += rk * wb
        if not corrected:
            return it
    return max_iterations + 1


@njit(cache=True, error_model="numpy")
def project_xpbd(x, w, ci, cj, rest, side, compliance, lam, h, iterations):
    """XPBD (Macklin, Muller, Chentanez 2016) with accumulated multipliers ``lam``
    (shape (m,) [N s^2], reset by the caller each substep); compliance [m/N]. An
    inequality's multiplier is clamped to its sign, side * lam <= 0: a ``max`` link
    only pulls, a ``min`` one only pushes."""
    d = x.shape[1]
    m = ci.shape[0]
    inv_h2 = 1.0 / (h * h)
    for _ in range(iterations):
        for c in range(m):
            a = ci[c]
            b = cj[c]
            wa = w[a]
            wb = w[b]
            alpha = compliance[c] * inv_h2
            denom = wa + wb + alpha
            if denom == 0.0:
                continue
            dist2 = 0.0
            for k in range(d):
                dk = x[b, k] - x[a, k]
                dist2 += dk * dk
            dist = np.sqrt(dist2)
            if dist == 0.0:
                continue
            C = dist - rest[c]
            dlam = (-C - alpha * lam[c]) / denom
            if side[c] != 0 and side[c] * (lam[c] + dlam) > 0.0:
                dlam = -lam[c]  # the clamp: the multiplier's total back to 0
            lam[c] += dlam
            s = dlam / dist
            for k in range(d):
                nk = (x[b, k] - x[a, k]) * s
                x[a, k] -= nk * wa
                x[b, k] += nk * wb
    return iterations


@njit(cache=True, error_model="numpy")
def _dot(a, b):
    """sum a[c] b[c] in index order (np.dot goes through BLAS: slower to compile, and its
    rounding differs from a loop's)."""
    acc = 0.0
    for c in range(a.shape[0]):
        acc += a[c] * b[c]
    return acc


@njit(cache=True, error_model="numpy")
def _bond_operator(x, w, ci, cj, mu, du, out):
    """out = J W J^T mu for the bond conditions' Jacobian J (rows r_c = x[j] - x[i] on
    particle j, -r_c on i) and W the inverse masses; du (shape (n, d)) is scratch and
    holds W J^T mu afterwards."""
    du[:] = 0.0
    for c in range(ci.shape[0]):
        a, b = ci[c], cj[c]
        for k in range(x.shape[1]):
            rk = x[b, k] - x[a, k]
            du[a, k] -= w[a] * rk * mu[c]
            du[b, k] += w[b] * rk * mu[c]
    for c in range(ci.shape[0]):
        a, b = ci[c], cj[c]
        acc = 0.0
        for k in range(x.shape[1]):
            acc += (x[b, k] - x[a, k]) * (du[b, k] - du[a, k])
        out[c] = acc


@njit(cache=True, error_model="numpy")
def solve_bond_rates(x, u, w, ci, cj, target, bound):
    """Solve the linear bond conditions r_c . (u[j] - u[i]) + target[c] = 0, r_c =
    x[j] - x[i], for u + W J^T mu (corrections along the bonds, split by inverse mass):
    (J W J^T) mu = -(target + J u), J the (m, n d) Jacobian of the bond conditions, by
    conjugate gradients from mu = 0 (J W J^T is symmetric positive semi-definite; for
    redundant constraints it is singular, the iterates stay in its range and u is the
    same for every solution). CG ends at a relative residual of 1e-15 or after 4 m + 20
    iterations (in exact arithmetic it ends within m), and the conditions are checked.

    u: shape (n, d), a velocity or acceleration field, changed in place. O(m) per
    iteration. Returns whether every condition of a particle that can move holds
    afterwards to |residual| / |r_c| <= ``bound`` (False: contradicting redundant
    constraints, no u satisfies them all).
    """
    n, d = x.shape
    m = ci.shape[0]
    rhs = np.empty(m)
    for c in range(m):
        a, b = ci[c], cj[c]
        res = target[c]
        for k in range(d):
            res += (x[b, k] - x[a, k]) * (u[b, k] - u[a, k])
        rhs[c] = -res
    if m:
        mu = np.zeros(m)
        r = rhs.copy()
        p = r.copy()
        ap = np.empty(m)
        du = np.empty((n, d))
        rr = _dot(r, r)
        for _ in range(4 * m + 20):
            if rr <= 1e-30 * max(_dot(rhs, rhs), 1e-300):
                break
            _bond_operator(x, w, ci, cj, p, du, ap)
            pap = _dot(p, ap)
            if pap <= 0.0:
                break
            alpha = rr / pap
            mu += alpha * p
            r -= alpha * ap
            rr_new = _dot(r, r)
            p = r + (rr_new / rr) * p
            rr = rr_new
        _bond_operator(x, w, ci, cj, mu, du, ap)
        u += du
    held = True
    for c in range(m):
        a = ci[c]
        b = cj[c]
        r2 = 0.0
        res = target[c]
        for k in range(d):
            rk = x[b, k] - x[a, k]
            r2 += rk * rk
            res += rk * (u[b, k] - u[a, k])
        if w[a] + w[b] > 0.0 and abs(res) > bound * np.sqrt(r2):
            held = False
    return held


@njit(cache=True, error_model="numpy")
def project_velocities(x, v, w, ci, cj, tolerance):
    """Remove the velocity components that stretch constraints: n . (v[j] - v[i]) = 0
    along each current bond n, by `solve_bond_rates`, to |n . dv| <= ``tolerance`` times
    the largest speed. v: shape (n, d) [m/s], in place. Returns whether that holds."""
    vmax = 0.0
    for p in range(v.shape[0]):
        vmax = max(vmax, np.sqrt(np.sum(v[p] * v[p])))
    target = np.zeros(ci.shape[0])
    return solve_bond_rates(x, v, w, ci, cj, target, tolerance * max(vmax, 1e-300))


@njit(cache=True, error_model="numpy")
def constraint_accelerations(x, v, acc, w, ci, cj, tolerance, out):
    """Accelerations [m/s^2] of the constrained system at the state (x, v): the external
    ``acc`` (shape (n, d)) plus the constraint forces that keep every rigid distance,
    i.e. (x_j - x_i) . (a_j - a_i) + |v_j - v_i|^2 = 0, solved by `solve_bond_rates`.
    Written into ``out`` (shape (n, d)). Returns whether each residual / L is within
    tolerance * (1 + max |acc|).
    """
    d = x.shape[1]
    m = ci.shape[0]
    copy_rows(out, acc)
    target = np.empty(m)
    for c in range(m):
        vv = 0.0
        for k in range(d):
            dv = v[cj[c], k] - v[ci[c], k]
            vv += dv * dv
        target[c] = vv
    bound = tolerance * (1.0 + np.abs(acc).max()) if acc.size else tolerance
    return solve_bond_rates(x, out, w, ci, cj, target, bound)


@njit(cache=True, error_model="numpy")
def _move_along_bonds(x, w, ci, cj, lam, scale, bonds):
    """x[i] -= scale lam_c w_i r_c, x[j] += scale lam_c w_j r_c for every constraint c,
    r_c = bonds[:, c] (shape (d, m), the previous step's bonds): SHAKE's correction for
    the multipliers lam (shape (m,))."""
    d = x.shape[1]
    for c in range(ci.shape[0]):
        g = lam[c] * scale
        for k in range(d):
            rk = bonds[k, c] * g
            x[ci[c], k] -= rk * w[ci[c]]
            x[cj[c], k] += rk * w[cj[c]]


@njit(cache=True, error_model="numpy")
def _bond_residuals(x, w, ci, cj, rest, out):
    """out[c] = L_c^2 - |x_j - x_i|^2 for every constraint; returns the largest relative
    error |r^2 - L^2| / (2 L^2) over the constraints that can move."""
    d = x.shape[1]
    worst = 0.0
    for c in range(ci.shape[0]):
        a = ci[c]
        b = cj[c]
        r2 = 0.0
        for k in range(d):
            sk = x[b, k] - x[a, k]
            r2 += sk * sk
        L2 = rest[c] * rest[c]
        out[c] = L2 - r2
        if w[a] + w[b] > 0.0:
            worst = max(worst, abs(out[c]) / (2.0 * L2))
    return worst


@njit(cache=True, error_model="numpy")
def _newton_start(x, x_old, w, ci, cj, rest, bonds, residuals):
    """The direct solves' start: ``bonds`` (shape (d, m)) gets the previous step's bond
    vectors x_old[j] - x_old[i], ``residuals`` (shape (m,)) the prediction's L^2 - r^2;
    returns the largest relative residual (`_bond_residuals`)."""
    d = x.shape[1]
    for c in range(ci.shape[0]):
        for k in range(d):
            bonds[k, c] = x_old[cj[c], k] - x_old[ci[c], k]
    return _bond_residuals(x, w, ci, cj, rest, residuals)


@njit(cache=True, error_model="numpy")
def _damped_step(x, w, ci, cj, rest, step, residuals, bonds, worst):
    """Damped Newton: move x along the bonds by the multipliers ``step`` (shape (m,)),
    halving it until the largest residual falls below ``worst`` (the matrix of a nearly
    straight chain is ill-conditioned, cond ~ m^2, and a full step can overshoot through
    the quadratic term). ``residuals`` (shape (m,)) gets the accepted point's. Returns its
    largest relative residual, or -1.0 (x unchanged) when 30 halvings did not help."""
    alpha = 1.0
    for _ in range(30):
        _move_along_bonds(x, w, ci, cj, step, alpha, bonds)
        trial = _bond_residuals(x, w, ci, cj, rest, residuals)
        if trial < worst:
            return trial
        _move_along_bonds(x, w, ci, cj, step, -alpha, bonds)  # undo, retry with half
        alpha *= 0.5
    return -1.0


@njit(cache=True, error_model="numpy")
def project_shake_direct(x, x_old, w, ci, cj, rest, tolerance, max_iterations, work):
    """SHAKE solved by Newton's method on all constraints at once, for chains.

    The constraints must be ordered and oriented along the chain: constraint c + 1 is
    coupled to c only when cj[c] == ci[c + 1] (otherwise the chain breaks there), so the
    Newton matrix of g_c = |x_j - x_i|^2 - L_c^2 in the multipliers is tridiagonal and
    each iteration is one O(m) Thomas solve. Corrections are along the previous step's
    bonds (x_old), split by inverse mass, as in `project_shake`. work: shape (4 + d, m)
    scratch (rows 1-3: the eliminated upper diagonal, the trial residuals and the
    right-hand side; row 0 is spare; the last d rows keep the previous bonds). Returns
    the Newton iterations used (max_iterations + 1: not converged).
    """
    d = x.shape[1]
    m = ci.shape[0]
    if work.shape[0] < 4 + d or work.shape[1] < m:
        raise ValueError("work: project_shake_direct needs scratch of shape (4 + d, m)")
    upper = work[1]  # the eliminated upper diagonal (c' of the Thomas algorithm)
    lower = work[2]
    rhs = work[3]
    bonds = work[4:]
    worst = _newton_start(x, x_old, w, ci, cj, rest, bonds, rhs)
    for it in range(max_iterations + 1):
        if worst < tolerance:
            return it
        if it == max_iterations:
            break
        # Jacobian rows: d s_c / d lam_c = (w_a + w_b) r_c, d s_c / d lam_(c+1) =
        # -w_b r_(c+1), d s_c / d lam_(c-1) = -w_a r_(c-1), all dotted with 2 s_c.
        # Each row is assembled and eliminated at once (Thomas forward sweep in its c'/d'
        # form, one reciprocal per row), so the assembly's independent loads overlap the
        # sweep's dependency chain; back substitution is then one multiply-add per row.
        cprev = 0.0
        dprev = 0.0
        for c in range(m):
            a = ci[c]
            b = cj[c]
            sr = 0.0
            su = 0.0
            sl = 0.0
            up = c + 1 < m and b == ci[c + 1]
            down = c > 0 and a == cj[c - 1]
            for k in range(d):
                sk = x[b, k] - x[a, k]
                sr += sk * bonds[k, c]
                if up:
                    su += sk * bonds[k, c + 1]
                if down:
                    sl += sk * bonds[k, c - 1]
            ws = w[a] + w[b]
            if ws == 0.0 or sr == 0.0:
                dg, uc, lc, r = 1.0, 0.0, 0.0, 0.0
            else:
                dg = 2.0 * ws * sr
                uc = -2.0 * w[b] * su
                lc = -2.0 * w[a] * sl
                r = rhs[c]
            inv = 1.0 / (dg - lc * cprev)
            cprev = uc * inv
            dprev = (r - lc * dprev) * inv
            upper[c] = cprev
            rhs[c] = dprev
        # back substitution: one fused multiply-add per constraint on the chain
        for c in range(m - 2, -1, -1):
            rhs[c] -= upper[c] * rhs[c + 1]
        # The accepted trial's residuals (written into the free `lower` row) are the
        # next iteration's right-hand side.
        worst = _damped_step(x, w, ci, cj, rest, rhs, lower, bonds, worst)
        if worst < 0.0:  # no step along this direction helps: the next would be the same
            break
        rhs, lower = lower, rhs
    return max_iterations + 1


@njit(cache=True, error_model="numpy")
def _dense_solve(a):
    """Solve the m x m system held as the augmented matrix ``a`` (shape (m, m + 1)) in
    place: Gaussian elimination with partial pivoting, the solution left in column m.
    Returns False (``a`` spoilt) when a pivot is below 1e-13 of the matrix's largest
    entry: singular to rounding (dependent constraints), whichever way rounding fell."""
    m = a.shape[0]
    scale = 0.0
    for r in range(m):
        for c in range(m):
            scale = max(scale, abs(a[r, c]))
    floor = 1e-13 * scale
    for k in range(m):
        p = k
        big = abs(a[k, k])
        for r in range(k + 1, m):
            if abs(a[r, k]) > big:
                big = abs(a[r, k])
                p = r
        if big <= floor:
            return False
        if p != k:
            for c in range(k, m + 1):
                t = a[k, c]
                a[k, c] = a[p, c]
                a[p, c] = t
        inv = 1.0 / a[k, k]
        for r in range(k + 1, m):
            f = a[r, k] * inv
            if f != 0.0:
                for c in range(k + 1, m + 1):
                    a[r, c] -= f * a[k, c]
    for k in range(m - 1, -1, -1):
        s = a[k, m]
        for c in range(k + 1, m):
            s -= a[k, c] * a[c, m]
        a[k, m] = s / a[k, k]
    return True


@njit(cache=True, error_model="numpy")
def project_shake_dense(x, x_old, w, ci, cj, rest, tolerance, max_iterations, work):
    """SHAKE solved by Newton's method on all constraints at once, for any topology
    (nets, trees, loops): `project_shake_direct`'s iteration with the Newton matrix
    assembled dense (m x m) and solved by Gaussian elimination, O(m^3) per iteration,
    for models of a few hundred constraints. Row c of the matrix, the derivative of
    g_c = |x_j - x_i|^2 in the multiplier of constraint e, is 2 s_c . r_e times the signed
    inverse masses of the particles c and e share. work: shape (4 + d, m) scratch as
    `project_shake_direct`'s. Returns the Newton iterations used (max_iterations + 1:
    not converged, or a singular matrix: dependent constraints)."""
    d = x.shape[1]
    m = ci.shape[0]
    if work.shape[0] < 4 + d or work.shape[1] < m:
        raise ValueError("work: project_shake_dense needs scratch of shape (4 + d, m)")
    lower = work[2]
    rhs = work[3]
    bonds = work[4:]
    mat = np.empty((m, m + 1))
    worst = _newton_start(x, x_old, w, ci, cj, rest, bonds, rhs)
    for it in range(max_iterations + 1):
        if worst < tolerance:
            return it
        if it == max_iterations:
            break
        for c in range(m):
            a = ci[c]
            b = cj[c]
            sr = 0.0
            for k in range(d):
                sr += (x[b, k] - x[a, k]) * bonds[k, c]
            for e in range(m):
                mat[c, e] = 0.0
            if w[a] + w[b] == 0.0 or sr == 0.0:
                mat[c, c] = 1.0  # a constraint nothing can move: its multiplier stays 0
                mat[c, m] = 0.0
                continue
            mat[c, m] = rhs[c]
            for e in range(m):
                p = ci[e]
                q = cj[e]
                coef = 0.0  # d s_c / d lam_e = coef r_e, s_c = x_b - x_a
                if b == q:
                    coef += w[q]
                elif b == p:
                    coef -= w[p]
                if a == q:
                    coef -= w[q]
                elif a == p:
                    coef += w[p]
                if coef != 0.0:
                    dot = 0.0
                    for k in range(d):
                        dot += (x[b, k] - x[a, k]) * bonds[k, e]
                    mat[c, e] = 2.0 * coef * dot
        if not _dense_solve(mat):
            break
        for c in range(m):
            rhs[c] = mat[c, m]
        worst = _damped_step(x, w, ci, cj, rest, rhs, lower, bonds, worst)
        if worst < 0.0:
            break
        rhs, lower = lower, rhs
    return max_iterations + 1
