"""Equations of motion of a planar pendulum chain in generalized coordinates.

The coordinates are the absolute angles theta (rad) of the links from straight down
(positive swings toward +x); link j carries unit direction e_j = (sin theta_j, -cos theta_j)
and has length l_j. A particle's position is the root plus the sum of l_j e_j over the
links on its path from the root (the ancestor matrix A, shape (links, links):
A[a, b] = 1 when link b is on the path to the bob of link a).

With B = diag(l) A^T diag(m) A diag(l) the kinetic energy of point masses is
T = 1/2 sum_jk B_jk cos(theta_j - theta_k) w_j w_k, and Lagrange's equations give

    M(theta) alpha = -c(theta, w) + Q(theta) - drag * (B o cos) w,
    M_jk = B_jk cos(theta_j - theta_k) + I_j delta_jk,
    c_j = sum_k B_jk sin(theta_j - theta_k) w_k^2,
    Q_j = P_xj cos theta_j + P_yj sin theta_j,   P_j = l_j sum_i A_ij f_i,

where f_i = m_i g + wind is the constant force on each bob [N] and I_j the inertia of a
rigid bob about its own centre, carried rigidly by its link (0 for point masses). For a
serial chain B_jk = mu_max(j,k) l_j l_k with mu_k the mass beyond link k. Drag (the
acceleration -drag * v on every bob) acts on the translation only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

from reference.dae_kernel import cholesky_solve
from reference.topology import Tree
from verlet import Model
from verlet.kernel_cache import compile_lock

# Bump when the equations or their numerical treatment change: it is part of the cache key.
EQUATIONS_VERSION = 3


@dataclass(frozen=True)
class ChainSystem:
    """A model's links read as a pendulum chain (or tree) in absolute angles.

    root: shape (2,) [m], the pinned particle. order: shape (links,), the particle at
    the end of each link. ancestors: shape (links, links), 0/1 matrix A. lengths: shape
    (links,) [m]. masses: shape (links,) [kg] of the bobs. forces: shape (links, 2) [N],
    constant force on each bob (gravity plus wind). inertia: shape (links,) [kg m^2].
    drag: [1/s]. B: shape (links, links) [kg m^2]. P: shape (links, 2) [N m], the
    generalized-force coefficients (P_x, P_y) of the constant forces.
    """

    root: np.ndarray
    order: np.ndarray
    ancestors: np.ndarray
    lengths: np.ndarray
    masses: np.ndarray
    forces: np.ndarray
    inertia: np.ndarray
    drag: float
    B: np.ndarray
    P: np.ndarray

    @property
    def links(self) -> int:
        return int(self.lengths.shape[0])


def chain_system(model: Model, tree: Tree, link_inertia: float = 0.0) -> ChainSystem:
    """The planar (d = 2) ``model`` read along ``tree``; every bob gets ``link_inertia``."""
    nl = len(tree.order)
    A = np.zeros((nl, nl))
    for a in range(nl):
        if tree.parent_link[a] >= 0:
            A[a] = A[tree.parent_link[a]]
        A[a, a] = 1.0
    lengths = np.asarray(tree.lengths, dtype=np.float64)
    masses = model.masses[tree.order].astype(np.float64)
    forces = masses[:, None] * model.gravity[None, :] + model.wind[None, :]
    B = lengths[:, None] * (A.T @ (masses[:, None] * A)) * lengths[None, :]
    P = lengths[:, None] * (A.T @ forces)
    return ChainSystem(
        root=model.positions[tree.root].astype(np.float64),
        order=tree.order.copy(),
        ancestors=A,
        lengths=lengths,
        masses=masses,
        forces=forces,
        inertia=np.full(nl, float(link_inertia)),
        drag=float(model.drag),
        B=np.ascontiguousarray(B),
        P=np.ascontiguousarray(P),
    )


@njit(cache=True)
def rhs(
    t: float,
    y: np.ndarray,
    B: np.ndarray,
    inertia: np.ndarray,
    px: np.ndarray,
    py: np.ndarray,
    drag: float,
) -> np.ndarray:
    """d/dt of the state y = (theta, w), shape (2 links,) [rad, rad/s]."""
    n = inertia.shape[0]
    th = y[:n]
    w = y[n:]
    c = np.cos(th)
    s = np.sin(th)
    # M is symmetric positive definite (a mass matrix): its upper triangle in the banded
    # storage of `cholesky_solve` with bandwidth n - 1, ab[n - 1 + j - k, k] = M[j, k]
    ab = np.empty((n, n))
    out = np.empty(2 * n)
    for j in range(n):
        acc = px[j] * c[j] + py[j] * s[j]
        for k in range(n):
            cjk = c[j] * c[k] + s[j] * s[k]
            sjk = s[j] * c[k] - c[j] * s[k]
            bc = B[j, k] * cjk
            if j <= k:
                ab[n - 1 + j - k, k] = bc + (inertia[j] if j == k else 0.0)
            acc -= B[j, k] * sjk * w[k] * w[k] + drag * bc * w[k]
        out[j] = w[j]
        out[n + j] = acc
    if not cholesky_solve(ab, out[n:]):
        out[n:] = np.nan  # not positive definite: the integrator stops on it
    return out


def warm_up() -> None:
    """Compile (or load) the right-hand side kernel outside any timed region; processes
    that start together compile it once (`verlet.kernel_cache.compile_lock`)."""
    one = np.ones((1, 1))
    with compile_lock(rhs):
        rhs(0.0, np.zeros(2), one, np.zeros(1), np.zeros(1), -np.ones(1), 0.0)


def cartesian(
    system: ChainSystem, theta: np.ndarray, omega: np.ndarray, particles: int
) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities of every particle, shape (k, particles, 2) [m, m/s].

    theta, omega: shape (k, links). The root stays at its place with zero velocity.
    """
    k = theta.shape[0]
    l = system.lengths
    e = np.stack([np.sin(theta), -np.cos(theta)], axis=-1) * l[None, :, None]
    de = np.stack([np.cos(theta), np.sin(theta)], axis=-1) * (l[None, :] * omega)[..., None]
    pos = np.empty((k, particles, 2))
    vel = np.zeros((k, particles, 2))
    pos[:] = system.root
    pos[:, system.order] = system.root + np.einsum("ab,kbd->kad", system.ancestors, e)
    vel[:, system.order] = np.einsum("ab,kbd->kad", system.ancestors, de)
    return pos, vel


def energy(system: ChainSystem, theta: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Kinetic plus potential energy of gravity and wind [J], shape (k,).

    theta, omega: shape (k, links). Potential is -sum f_i . p_i in the model's axes, so
    without wind it equals ``Model.energy`` (plus the bobs' rotational energy).
    """
    de = np.stack([np.cos(theta), np.sin(theta)], axis=-1) * (system.lengths * omega)[..., None]
    v = np.einsum("ab,kbd->kad", system.ancestors, de)
    kin = 0.5 * np.einsum("a,kad,kad->k", system.masses, v, v)
    kin += 0.5 * np.einsum("j,kj->k", system.inertia, omega**2)
    return kin + potential(system, theta)


def potential(system: ChainSystem, theta: np.ndarray) -> np.ndarray:
    """Potential energy of gravity and wind [J] at angles theta, shape (k, links) -> (k,)."""
    base = -float(np.sum(system.forces @ system.root))
    px, py = system.P[:, 0], system.P[:, 1]
    return base - np.sin(theta) @ px + np.cos(theta) @ py


def potential_minimum(system: ChainSystem) -> float:
    """The least potential energy [J]: every link along its load P_j (straight down
    without wind), V_min = -sum f_i . root - sum_j |P_j|."""
    base = -float(np.sum(system.forces @ system.root))
    return base - float(np.linalg.norm(system.P, axis=1).sum())


@dataclass(frozen=True)
class Solution:
    """Sampled solution: theta, omega shape (k, links); ``failed_at`` the first sample
    time not reached [s] (None when all were); solver statistics."""

    theta: np.ndarray
    omega: np.ndarray
    failed_at: float | None
    nfev: int
    message: str


def integrate(
    system: ChainSystem,
    theta0: np.ndarray,
    omega0: np.ndarray,
    times: np.ndarray,
    rtol: float,
    atol: float,
) -> Solution:
    """Integrate from (theta0, omega0) with DOP853, sampled at ``times`` (shape (k,) [s])."""
    y0 = np.concatenate([theta0, omega0]).astype(np.float64)
    if times.size < 2:
        return Solution(y0[None, : system.links], y0[None, system.links :], None, 0, "no steps")
    args = (
        system.B,
        np.ascontiguousarray(system.inertia),
        np.ascontiguousarray(system.P[:, 0]),
        np.ascontiguousarray(system.P[:, 1]),
        system.drag,
    )
    sol = solve_ivp(
        rhs,
        (float(times[0]), float(times[-1])),
        y0,
        method="DOP853",
        t_eval=times,
        rtol=rtol,
        atol=atol,
        args=args,
    )
    y = sol.y.T
    good = np.all(np.isfinite(y), axis=1)
    k = int(np.argmin(good)) if not good.all() else y.shape[0]
    failed_at = None if k == times.size else float(times[k])
    n = system.links
    return Solution(y[:k, :n], y[:k, n:], failed_at, int(sol.nfev), str(sol.message))
