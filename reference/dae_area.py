"""Area (2-D) and volume (3-D) constraints in the DAE of reference.dae_system.

A rigid area constraint is one more holonomic row phi = A(x) - A0 beside the rigid
distances, held at the acceleration level: grad A . a = -v^T H v, with the quadratic term
2 A(v) for a ring (the shoelace of the velocities; A is bilinear) and
(1/3) sum_t [v_a . (v_b x x_c) + v_a . (x_b x v_c) + x_a . (v_b x v_c)] for a mesh (V is
trilinear). Its row touches every particle of the shape, so the banded structure of the
distances does not hold: a model with area rows solves the dense system J W J^T lambda =
b of all rigid rows (numpy's solve; m + q rows, small here). A compliant one is the force
-(A - A0) / compliance grad A. Shapes: n particles, d, positions x (n, d) [m].
"""

from __future__ import annotations

import numpy as np

from verlet.area import AreaConstraint, cross, gradient, measure


def area_forces(x: np.ndarray, soft: tuple[AreaConstraint, ...]) -> np.ndarray:
    """Forces [N], shape (n, d), of the compliant area constraints ``soft`` at x."""
    out = np.zeros_like(x)
    for con in soft:
        out -= (
            (float(measure(x, con.indices)) - con.target)
            / con.compliance
            * gradient(x, con.indices)
        )
    return out


def area_energy(x: np.ndarray, soft: tuple[AreaConstraint, ...]) -> np.ndarray:
    """Elastic energy [J] of the compliant area constraints at samples x (k, n, d), (k,)."""
    out = np.zeros(x.shape[0])
    for con in soft:
        out += 0.5 * (measure(x, con.indices) - con.target) ** 2 / con.compliance
    return out


def _quadratic(x: np.ndarray, v: np.ndarray, idx: np.ndarray) -> float:
    """v^T H v of the measure of ``idx``: its second time derivative at zero acceleration."""
    if idx.ndim == 1:
        return 2.0 * float(measure(v, idx))
    a, b, c = (idx[:, k] for k in range(3))
    xa, xb, xc, va, vb, vc = x[a], x[b], x[c], v[a], v[b], v[c]
    terms = (
        np.einsum("td,td->t", va, cross(vb, xc))
        + np.einsum("td,td->t", va, cross(xb, vc))
        + np.einsum("td,td->t", xa, cross(vb, vc))
    )
    return float(np.sum(terms)) / 3.0


def _rows(
    x: np.ndarray, ri: np.ndarray, rj: np.ndarray, rigid: tuple[AreaConstraint, ...]
) -> np.ndarray:
    """The Jacobian J, shape (m + q, n d), of the rigid distance rows (r at j, -r at i)
    and the rigid area rows (grad A) at x."""
    n, d = x.shape
    m = ri.shape[0]
    jac = np.zeros((m + len(rigid), n, d))
    r = x[rj] - x[ri]
    jac[np.arange(m), rj] += r
    jac[np.arange(m), ri] -= r
    for q, con in enumerate(rigid):
        jac[m + q] = gradient(x, con.indices)
    return jac.reshape(m + len(rigid), n * d)


def constrained_accelerations(
    x: np.ndarray,
    v: np.ndarray,
    a_free: np.ndarray,
    w: np.ndarray,
    ri: np.ndarray,
    rj: np.ndarray,
    rigid: tuple[AreaConstraint, ...],
) -> np.ndarray:
    """Accelerations [m/s^2] (n, d): a_free plus W J^T lambda with every rigid row held at
    the acceleration level (dense solve). w: (n,) inverse masses; ri, rj: rigid distances."""
    jac = _rows(x, ri, rj, rigid)
    u = v[rj] - v[ri]
    quad = np.concatenate(
        [np.einsum("kd,kd->k", u, u), [_quadratic(x, v, c.indices) for c in rigid]]
    )
    wd = np.repeat(w, x.shape[1])
    lam = np.linalg.solve((jac * wd) @ jac.T, -(quad + jac @ a_free.ravel()))
    return a_free + (wd * (jac.T @ lam)).reshape(x.shape)


def residuals(
    x: np.ndarray, ri: np.ndarray, rj: np.ndarray, rest2: np.ndarray, rigid: tuple
) -> np.ndarray:
    """phi of every rigid row (m + q,): (|r|^2 - l0^2) / 2 [m^2], then A - A0."""
    r = x[rj] - x[ri]
    dist = 0.5 * (np.einsum("kd,kd->k", r, r) - rest2)
    return np.concatenate([dist, [float(measure(x, c.indices)) - c.target for c in rigid]])


def relative(phi: np.ndarray, rest2: np.ndarray, rigid: tuple) -> np.ndarray:
    """phi (m + q,) as relative errors: |phi| / l0^2 and |A - A0| / |A0|."""
    scale = np.concatenate([rest2, [abs(c.target) for c in rigid]])
    return np.abs(phi) / scale


def project(
    x: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
    ri: np.ndarray,
    rj: np.ndarray,
    rest2: np.ndarray,
    rigid: tuple[AreaConstraint, ...],
    iterations: int,
    tolerance: float,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Positions and velocities (n, d) put back on every rigid row (Gauss-Newton in the
    mass metric, dense), and the iterations used; as `reference.dae_system.project`."""
    x = x.copy()
    wd = np.repeat(w, x.shape[1])
    used = 0
    while True:
        phi = residuals(x, ri, rj, rest2, rigid)
        jac = _rows(x, ri, rj, rigid)
        if used == iterations or float(np.max(relative(phi, rest2, rigid))) <= tolerance:
            break
        lam = np.linalg.solve((jac * wd) @ jac.T, phi)
        x -= (wd * (jac.T @ lam)).reshape(x.shape)
        used += 1
    lam = np.linalg.solve((jac * wd) @ jac.T, jac @ v.ravel())
    return x, v - (wd * (jac.T @ lam)).reshape(x.shape), used
