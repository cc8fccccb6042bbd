"""The compiled accelerations of a DAE with area (2-D) or volume (3-D) rows
(reference.dae_area states the equations; `dae_area.constrained_accelerations` is the same
solve in numpy, kept for validation).

An area row touches every particle of its shape, so J W J^T of the rigid rows (the m rigid
distances, then the q areas) is dense: it is assembled whole, (m + q) x (m + q), and solved
by the DAE's Cholesky (`dae_kernel.cholesky_solve` at full bandwidth). numpy spends about
300 us per evaluation in call overhead on the catalogue's soft bodies; this call, a few.
Shapes: n particles, d, m rigid distances, q areas in `verlet.area.packed` form.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from reference.dae_kernel import cholesky_solve
from verlet.area import measure_gradient
from verlet.kernel_cache import compile_lock


@njit(cache=True, error_model="numpy")
def quadratic(x: np.ndarray, v: np.ndarray, corners: np.ndarray, start: int, stop: int) -> float:
    """v^T H v of the measure of the shape in rows start:stop of ``corners`` at x (n, d):
    its second time derivative at zero acceleration. A ring's area is bilinear, so that is
    2 A(v); a mesh's volume is trilinear, (1/3) sum over its triangles (a, b, c) of
    v_a . (v_b x x_c) + v_a . (x_b x v_c) + x_a . (v_b x v_c)."""
    out = 0.0
    if x.shape[1] == 2:
        for r in range(start, stop):
            a, b = corners[r, 0], corners[r, 1]
            out += v[a, 0] * v[b, 1] - v[b, 0] * v[a, 1]
        return out
    for r in range(start, stop):
        a, b, c = corners[r, 0], corners[r, 1], corners[r, 2]
        for k in range(3):
            k1, k2 = (k + 1) % 3, (k + 2) % 3
            vb_xc = v[b, k1] * x[c, k2] - v[b, k2] * x[c, k1]
            xb_vc = x[b, k1] * v[c, k2] - x[b, k2] * v[c, k1]
            vb_vc = v[b, k1] * v[c, k2] - v[b, k2] * v[c, k1]
            out += v[a, k] * (vb_xc + xb_vc) + x[a, k] * vb_vc
    return out / 3.0


@njit(cache=True, error_model="numpy")
def area_accelerations(
    x: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    w: np.ndarray,
    ri: np.ndarray,
    rj: np.ndarray,
    corners: np.ndarray,
    ptr: np.ndarray,
) -> bool:
    """Add W J^T lambda of every rigid row (distances ri, rj (m,); areas corners, ptr) to
    the free accelerations a (n, d) in place [m/s^2], each row held at the acceleration
    level: (J W J^T) lambda = -(v^T H v + J a). False (a left as it was) when J W J^T is
    not positive definite: the rows are dependent there."""
    n, d = x.shape
    m = ri.shape[0]
    rows = m + ptr.shape[0] - 1
    jac = np.zeros((rows, n, d))
    rhs = np.empty(rows)
    for c in range(m):
        p, q = ri[c], rj[c]
        s = 0.0
        for k in range(d):
            r = x[q, k] - x[p, k]
            jac[c, q, k] += r
            jac[c, p, k] -= r
            u = v[q, k] - v[p, k]
            s += u * u
        rhs[c] = s
    for s in range(ptr.shape[0] - 1):
        measure_gradient(x, corners, ptr[s], ptr[s + 1], jac[m + s])
        rhs[m + s] = quadratic(x, v, corners, ptr[s], ptr[s + 1])
    for c in range(rows):
        s = rhs[c]
        for p in range(n):
            for k in range(d):
                s += jac[c, p, k] * a[p, k]
        rhs[c] = -s
    band = rows - 1  # dense: the upper triangle, ab[band + i - j, j] = G[i, j] for i <= j
    ab = np.empty((rows, rows))
    for j in range(rows):
        for i in range(j + 1):
            g = 0.0
            for p in range(n):
                if w[p] != 0.0:
                    for k in range(d):
                        g += w[p] * jac[i, p, k] * jac[j, p, k]
            ab[band + i - j, j] = g
    if not cholesky_solve(ab, rhs):
        return False
    for p in range(n):
        for k in range(d):
            s = 0.0
            for c in range(rows):
                s += jac[c, p, k] * rhs[c]
            a[p, k] += w[p] * s
    return True


def warm_up() -> None:
    """Compile (or load) the kernel outside any timed region; processes that start
    together compile it once (`verlet.kernel_cache.compile_lock`)."""
    x = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    ring = np.array([[0, 1, -1], [1, 2, -1], [2, 0, -1]], np.int64)
    none = np.zeros(0, np.int64)
    with compile_lock(area_accelerations):
        area_accelerations(x, x, np.zeros_like(x), np.ones(3), none, none, ring, np.array([0, 3]))
