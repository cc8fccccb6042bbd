"""The compiled inner loop of the DAE truth (reference.dae_system): the multipliers of the
rigid distance constraints and the accelerations they give, in one call.

`reference.dae_system.accelerations` calls it once per right-hand-side evaluation of
DOP853: on the small systems of the catalogue numpy and LAPACK spend 40 to 75 us per
evaluation in call overhead alone, the arithmetic is a few microseconds. The system is
the one the module docstring of reference.dae_system states,

    (J W J^T) lambda = -(|v_j - v_i|^2 + r . (a_j - a_i)),  a += W J^T lambda,

assembled in LAPACK's upper banded storage of the reverse Cuthill-McKee order (the same
entries `dae_system._banded` writes) and solved by a banded Cholesky factorization
A = U^T U (the algorithm of LAPACK's dpbtrf / dpbtrs with uplo = 'U', unblocked), which
numba cannot call. Shapes: n particles, d, m rigid constraints, bandwidth u, p pairs.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from verlet.kernel_cache import compile_lock


@njit(cache=True, error_model="numpy")
def cholesky_solve(ab: np.ndarray, b: np.ndarray) -> bool:
    """Solve A x = b in place (b becomes x) for A symmetric positive definite in upper
    banded storage ab (u + 1, m), ab[u + i - j, j] = A[i, j], overwritten by its factor U.
    False when a pivot is not positive (A is not positive definite)."""
    u = ab.shape[0] - 1
    m = ab.shape[1]
    for j in range(m):
        s = ab[u, j]
        for k in range(max(0, j - u), j):
            s -= ab[u + k - j, j] ** 2
        if not s > 0.0:
            return False
        ujj = np.sqrt(s)
        ab[u, j] = ujj
        for i in range(j + 1, min(m, j + u + 1)):
            s = ab[u + j - i, i]
            for k in range(max(0, i - u), j):
                s -= ab[u + k - j, j] * ab[u + k - i, i]
            ab[u + j - i, i] = s / ujj
    for j in range(m):  # U^T y = b
        s = b[j]
        for k in range(max(0, j - u), j):
            s -= ab[u + k - j, j] * b[k]
        b[j] = s / ab[u, j]
    for j in range(m - 1, -1, -1):  # U x = y
        s = b[j]
        for i in range(j + 1, min(m, j + u + 1)):
            s -= ab[u + j - i, i] * b[i]
        b[j] = s / ab[u, j]
    return True


@njit(cache=True, error_model="numpy")
def rigid_accelerations(
    x: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    w: np.ndarray,
    ri: np.ndarray,
    rj: np.ndarray,
    position: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    weight: np.ndarray,
    band: int,
) -> bool:
    """Add W J^T lambda of the rigid constraints to the free accelerations a (n, d) in
    place [m/s^2], at positions x and velocities v (n, d). w (n,) inverse masses; ri, rj
    (m,) the constraints' particles (r = x[rj] - x[ri]); position (m,) each constraint's
    place in the banded order; rows, cols, weight (p,) the pairs of J W J^T's upper
    triangle and their S_kl (`dae_system.Gram`); band the bandwidth u. False (a left as it
    was) when J W J^T is not positive definite: the constraints are dependent there."""
    m = ri.shape[0]
    d = x.shape[1]
    r = np.empty((m, d))
    b = np.empty(m)
    for k in range(m):
        p, q = ri[k], rj[k]
        s = 0.0
        for c in range(d):
            r[k, c] = x[q, c] - x[p, c]
            du = v[q, c] - v[p, c]
            s += du * du + r[k, c] * (a[q, c] - a[p, c])
        b[position[k]] = -s
    ab = np.zeros((band + 1, m))
    for e in range(rows.shape[0]):
        k, q = rows[e], cols[e]
        s = 0.0
        for c in range(d):
            s += r[k, c] * r[q, c]
        ab[band + position[k] - position[q], position[q]] = weight[e] * s
    if not cholesky_solve(ab, b):
        return False
    for k in range(m):
        lam = b[position[k]]
        p, q = ri[k], rj[k]
        for c in range(d):
            a[q, c] += w[q] * lam * r[k, c]
            a[p, c] -= w[p] * lam * r[k, c]
    return True


def warm_up() -> None:
    """Compile (or load) the kernel outside any timed region; processes that start
    together compile it once (`verlet.kernel_cache.compile_lock`)."""
    x = np.array([[0.0, 0.0], [1.0, 0.0]])
    one = np.zeros(1, np.int64)
    with compile_lock(rigid_accelerations):
        rigid_accelerations(
            x,
            np.zeros_like(x),
            np.zeros_like(x),
            np.array([0.0, 1.0]),
            one,
            one + 1,
            one,
            one,
            one,
            np.ones(1),
            0,
        )
