"""A plain-numpy reference stepper: the compiled kernels' oracle.

One Python loop per substep, one per constraint, as the tutorial and the papers write
them: the Verlet update with its Taylor start, the Euler integrators, Jakobsen's
relaxation, the SHAKE sweep, the XPBD update, Gauss-Seidel in the model's or a greedy
colour order, SHAKE's equations solved by a dense Newton iteration (the direct solve),
and Yoshida's triple jump of RATTLE; jakobsen's and shake's compliant constraints as
spring forces in the acceleration (the rigid ones projected). The explicit Euler's
constraint accelerations and the velocity projections are the same exact linear solves
as the kernels', by LU (the kernels' by least squares). Small models only.
"""

from __future__ import annotations

import numpy as np

import verlet


def colour_order(ci: np.ndarray, cj: np.ndarray) -> np.ndarray:
    """Constraints grouped by greedy edge colour (first colour free at both ends)."""
    used: dict[int, set[int]] = {}
    colours = []
    for a, b in zip(ci.tolist(), cj.tolist(), strict=True):
        k = min(set(range(len(ci) + 1)) - used.get(a, set()) - used.get(b, set()))
        colours.append(k)
        used.setdefault(a, set()).add(k)
        used.setdefault(b, set()).add(k)
    return np.argsort(colours, kind="stable")


def jakobsen(x, w, ci, cj, rest, iterations):
    for _ in range(iterations):
        for a, b, L in zip(ci, cj, rest, strict=True):
            if w[a] + w[b] == 0:
                continue
            delta = x[b] - x[a]
            dist = np.sqrt(delta @ delta)
            x[a] += w[a] * delta * (dist - L) / (dist * (w[a] + w[b]))
            x[b] -= w[b] * delta * (dist - L) / (dist * (w[a] + w[b]))


def shake_sweeps(x, x_old, w, ci, cj, rest, tolerance, iterations):
    """At most ``iterations`` correcting sweeps (the cap counts sweeps that correct)."""
    for _ in range(iterations):
        corrected = False
        for a, b, L in zip(ci, cj, rest, strict=True):
            s, r = x[b] - x[a], x_old[b] - x_old[a]
            ss, sr = np.sum(s * s), np.sum(s * r)
            if w[a] + w[b] == 0 or abs(ss - L * L) < tolerance * 2 * L * L:
                continue
            g = (L * L - ss) / (2 * (w[a] + w[b]) * sr)
            x[a] -= r * g * w[a]  # the kernel's order of the products
            x[b] += r * g * w[b]
            corrected = True
        if not corrected:
            return


def xpbd(x, w, ci, cj, rest, compliance, h, iterations):
    lam = np.zeros(len(ci))
    for _ in range(iterations):
        for c, (a, b) in enumerate(zip(ci, cj, strict=True)):
            alpha = compliance[c] / h**2
            delta = x[b] - x[a]
            dist = np.sqrt(delta @ delta)
            dlam = (rest[c] - dist - alpha * lam[c]) / (w[a] + w[b] + alpha)
            lam[c] += dlam
            x[a] -= w[a] * delta * dlam / dist
            x[b] += w[b] * delta * dlam / dist


def spring_acceleration(x, acc, w, springs):
    """acc plus W times the forces -(l - rest) k along each spring's bond (one-sided for
    an inequality); springs: (si, sj, rest, k, side) arrays."""
    out = acc.copy()
    for a, b, L, k, side in zip(*springs, strict=True):
        delta = x[b] - x[a]
        dist = np.sqrt(delta @ delta)
        if side != 0 and side * (dist - L) < 0:
            continue
        force = k * (dist - L) / dist * delta  # on a, toward b when stretched
        out[a] += w[a] * force
        out[b] -= w[b] * force
    return out


def bond_jacobian(x, ci, cj):
    """J (m, n d): row c is d|x_j - x_i|^2 / 2 / dx, i.e. -r_c at i and +r_c at j."""
    n, d = x.shape
    jac = np.zeros((len(ci), n, d))
    for c, (a, b) in enumerate(zip(ci, cj, strict=True)):
        jac[c, a], jac[c, b] = x[a] - x[b], x[b] - x[a]
    return jac.reshape(len(ci), n * d)


def shake_newton(x, x_old, w, ci, cj, rest, tolerance):
    """SHAKE's equations |x_j - x_i|^2 = L^2, x = x_pred + W J(x_old)^T lam, by Newton."""
    n, d = x.shape
    move = np.repeat(w, d)[:, None] * bond_jacobian(x_old, ci, cj).T  # (n d, m)
    x_pred, lam = x.reshape(-1).copy(), np.zeros(len(ci))
    for _ in range(100):
        x[:] = (x_pred + move @ lam).reshape(n, d)
        seg = x[cj] - x[ci]
        g = rest**2 - np.einsum("cd,cd->c", seg, seg)
        if np.max(np.abs(g) / (2 * rest**2)) < tolerance:
            return
        lam += np.linalg.solve(2 * bond_jacobian(x, ci, cj) @ move, g)
    raise AssertionError("the oracle's Newton iteration did not converge")


def tangent_solve(x, u, w, ci, cj, target):
    """u + W J^T mu with J (u + W J^T mu) + target = 0: the exact linear solve."""
    n, d = x.shape
    jac = bond_jacobian(x, ci, cj)
    wj = np.repeat(w, d)[:, None] * jac.T
    mu = np.linalg.solve(jac @ wj, -(target + jac @ u.reshape(-1)))
    return u + (wj @ mu).reshape(n, d)


def reference_run(model: verlet.Model, dt: float, steps: int, **kw) -> tuple[np.ndarray, ...]:
    """(positions, velocities), shape (steps + 1, n, d) each, of `verlet.simulate`'s run
    with the settings ``kw`` (record_every 1, no previous_positions)."""
    method, integrator = kw.get("method", "shake"), kw.get("integrator", "verlet")
    iterations = kw.get("iterations", verlet.DEFAULT_ITERATIONS[method])
    tolerance, substeps = kw.get("tolerance", 1e-10), kw.get("substeps", 1)
    damping, taylor = kw.get("damping", 1.0), kw.get("start", "taylor") == "taylor"
    direct = kw.get("solver", "gauss-seidel") == "direct"
    h, drag, w = dt / substeps, model.drag, model.inverse_masses
    ci, cj, rest, comp = model.i, model.j, model.rest, model.compliance
    springs = tuple(a[:0] for a in (ci, cj, rest, comp, model.sides))
    if method != "xpbd":  # compliant constraints are springs, the rigid ones projected
        soft = comp > 0
        springs = (ci[soft], cj[soft], rest[soft], 1 / comp[soft], model.sides[soft])
        ci, cj, rest, comp = ci[~soft], cj[~soft], rest[~soft], comp[~soft]
    if kw.get("ordering", "sequential") == "colored" and not direct:
        perm = colour_order(ci, cj)
        ci, cj, rest, comp = ci[perm], cj[perm], rest[perm], comp[perm]
    free = (w > 0)[:, None]
    acc0 = np.where(free, model.gravity + model.wind * w[:, None], 0.0)

    def acc(x: np.ndarray) -> np.ndarray:
        return spring_acceleration(x, acc0, w, springs)

    f = damping * np.exp(-drag * h) if integrator in ("verlet", "yoshida4") else damping
    zero = np.zeros(len(ci))
    x, v = model.positions.copy(), np.where(free, model.velocities, 0.0)
    xs, vs, x_prev = [x.copy()], [v.copy()], x.copy()

    def project(xn: np.ndarray, x_old: np.ndarray, h: float) -> None:
        if direct:
            shake_newton(xn, x_old, w, ci, cj, rest, tolerance)
        elif method == "shake":
            shake_sweeps(xn, x_old, w, ci, cj, rest, tolerance, iterations)
        elif method == "jakobsen":
            jakobsen(xn, w, ci, cj, rest, iterations)
        else:
            xpbd(xn, w, ci, cj, rest, comp, h, iterations)

    # Yoshida's weights from his conditions w0 + 2 w1 = 1, w0^3 + 2 w1^3 = 0
    w1 = 1 / (2 - 2 ** (1 / 3))
    jumps = (w1 * h, (1 - 2 * w1) * h, w1 * h)
    for s in range(steps * substeps + 1):  # one look-ahead substep for the last velocity
        if integrator == "yoshida4":  # RATTLE per jump: kick, drift, SHAKE, kick, tangent
            xn = x
            for hs in jumps:
                start, v = xn, v + hs / 2 * acc(xn)
                xn = start + hs * v
                project(xn, start, hs)
                v = tangent_solve(xn, (xn - start) / hs + hs / 2 * acc(xn), w, ci, cj, zero)
            v = f * v
        elif integrator == "verlet":
            xn = x + v * h + 0.5 * h * h * (acc(x) - drag * v) if s == 0 and taylor else None
            xn = x + f * (x - x_prev) + acc(x) * h * h if xn is None else xn
        elif integrator == "euler":
            a = tangent_solve(x, acc(x), w, ci, cj, np.sum((v[cj] - v[ci]) ** 2, axis=1))
            xn, v = x + v * h, f * (v + h * (a - drag * v))
        else:
            v = f * (v + h * (acc(x) - drag * v))
            xn = x + v * h
        predicted = xn.copy()
        if integrator != "yoshida4":
            project(xn, x, h)
        if integrator == "symplectic-euler":
            v = v + (xn - predicted) / h
        elif integrator == "euler":
            v = tangent_solve(xn, v, w, ci, cj, zero)
        if integrator == "verlet" and (s > 0 or not taylor) and s % substeps == 0:
            vs[s // substeps] = (xn - x_prev) / (2 * h)  # central difference
        x_prev, x = x, xn
        if (s + 1) % substeps == 0 and s < steps * substeps:
            xs.append(x.copy())
            vs.append(v.copy())
    return np.array(xs), np.array(vs)
