"""The converged reference of the bench's large cloths: Stormer-SHAKE with a sparse direct
Newton solve of all constraints at once (scipy's SuperLU).

Verlet's own direct SHAKE solves a net's Newton system dense (O(m^3), refused above
`verlet.stepper.DENSE_MAX` constraints) and its Gauss-Seidel SHAKE converges too slowly
on a net to be a reference (measured: a 10x10 net needs up to 12,000 sweeps per substep to
reach 1e-12; a 30x30 net did not finish 0.1 simulated seconds in 300 s). The Newton matrix
is sparse, though: constraint c couples only to the constraints that share a particle with
it. This module runs the same method as ``verlet.simulate(method="shake",
solver="direct")`` (the same prediction, corrections along the previous substep's bonds
split by inverse mass, the Taylor start, central-difference velocities) with that matrix
factored by SuperLU: 16 ms per factorization at 30x30 (1,740 constraints), 0.41 s at
100x100 (19,800), measured on this machine. The tests hold it to verlet's dense direct
solve on a small net.

The Newton matrix: with x_i -= lam_c w_i r_c and x_j += lam_c w_j r_c (r_c the bond of the
previous substep), the bond s_c = x_j - x_i moves by r_e G_ce per unit lam_e, where
G = E W E^T (E: the signed constraint-particle incidence, W the inverse masses), so
d g_c / d lam_e = 2 (s_c . r_e) G_ce for g_c = |s_c|^2 - L_c^2.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

import verlet

NEWTON_CAP = 20  # Newton iterations per substep; from a substep's prediction 2-4 reach 1e-12


class ReferenceFailure(RuntimeError):
    """The sparse Newton solve of a substep did not converge: the step is too coarse."""


def _pattern(model: verlet.Model) -> tuple[sp.csr_matrix, sp.csc_matrix, np.ndarray]:
    """(E (m, n) signed incidence, G = E W E^T in CSC, the column of each stored entry of G)."""
    m, n = model.constraint_count, model.particle_count
    rows = np.r_[np.arange(m), np.arange(m)]
    e = sp.csr_matrix((np.r_[-np.ones(m), np.ones(m)], (rows, np.r_[model.i, model.j])), (m, n))
    g = (e @ sp.diags(model.inverse_masses) @ e.T).tocsc()
    g.sort_indices()
    cols = np.repeat(np.arange(m), np.diff(g.indptr))
    return e, g, cols


def _project(
    x: np.ndarray,
    bonds: np.ndarray,
    model: verlet.Model,
    pattern: tuple[sp.csr_matrix, sp.csc_matrix, np.ndarray],
    tolerance: float,
) -> int:
    """SHAKE: move ``x`` (n, d) [m] along ``bonds`` (m, d) until every relative residual
    |s^2 - L^2| / (2 L^2) is below ``tolerance``; returns the Newton iterations used."""
    e, g, cols = pattern
    w = model.inverse_masses
    rest2 = model.rest**2
    movable = (w[model.i] + w[model.j]) > 0
    for it in range(NEWTON_CAP + 1):
        s = x[model.j] - x[model.i]
        res = np.einsum("kd,kd->k", s, s) - rest2
        if np.max(np.abs(res[movable]) / (2 * rest2[movable]), initial=0.0) < tolerance:
            return it
        if it == NEWTON_CAP:
            break
        vals = 2.0 * g.data * np.einsum("kd,kd->k", s[g.indices], bonds[cols])
        jac = sp.csc_matrix((vals, g.indices, g.indptr), shape=g.shape)
        lam = splu(jac, permc_spec="MMD_AT_PLUS_A").solve(-res)
        x += w[:, None] * (e.T @ (lam[:, None] * bonds))
    raise ReferenceFailure(
        f"reference: the sparse SHAKE solve did not reach {tolerance:g} in {NEWTON_CAP} "
        "Newton iterations (the substep is too coarse)"
    )


def sparse_shake(
    model: verlet.Model, dt: float, steps: int, substeps: int, tolerance: float = 1e-12
) -> verlet.Trajectory:
    """``steps`` steps of ``dt`` [s], each ``substeps`` Stormer-SHAKE substeps solved by
    sparse Newton to ``tolerance``; positions and velocities (shape (steps + 1, n, d)) at
    every step, the velocities central differences (x_{s+1} - x_{s-1}) / 2h as verlet's
    (the first the model's own). Raises ReferenceFailure when a solve does not converge."""
    t0 = time.perf_counter()
    h = dt / substeps
    w = model.inverse_masses
    free = (w > 0)[:, None]
    acc = np.where(free, model.gravity[None, :] + model.wind[None, :] * w[:, None], 0.0)
    pattern = _pattern(model)
    x = np.array(model.positions, dtype=np.float64)
    v0 = np.where(free, model.velocities, 0.0)
    positions = np.empty((steps + 1, *x.shape))
    velocities = np.empty_like(positions)
    positions[0], velocities[0] = x, v0
    x_prev = x.copy()
    iters = 0
    for s in range(steps * substeps + 1):  # one look-ahead substep for the last velocity
        if s == 0:
            x_next = x + v0 * h + 0.5 * acc * h * h
        else:
            x_next = 2.0 * x - x_prev + acc * h * h
        bonds = x[model.j] - x[model.i]
        iters = max(iters, _project(x_next, bonds, model, pattern, tolerance))
        if s > 0 and s % substeps == 0:
            velocities[s // substeps] = (x_next - x_prev) / (2.0 * h)
        if s == steps * substeps:
            break
        x_prev, x = x, x_next
        if (s + 1) % substeps == 0:
            positions[(s + 1) // substeps] = x
    times = np.arange(steps + 1) * dt
    info = {"newton_iterations_max": iters}
    return verlet.Trajectory(times, positions, velocities, time.perf_counter() - t0, info=info)
