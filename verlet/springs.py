"""Compliant constraints as explicit spring forces, for the jakobsen and shake methods.

Those methods hold a constraint rigid by projection; a constraint of compliance c > 0
[m/N] is instead the spring of the DAE truth (reference.dae_system.spring_forces): the
force -(l - rest) / c along its bond, added to gravity, wind and drag in the acceleration
of every integrator (Jakobsen's ``AccumulateForces`` before ``SatisfyConstraints``; the
bonded springs of molecular dynamics' SHAKE / RATTLE). An inequality spring is
one-sided: a ``max`` link pulls only when longer than rest, a ``min`` one pushes only
when shorter (`verlet.limits`), the same side on which xpbd's clamped multiplier acts.

The explicit spring has a stability limit: position Verlet and symplectic Euler on a
linear oscillator of angular frequency omega are stable for omega h < 2. `omega_bound`
bounds the largest omega of the springs alone from above (Gershgorin), and
`spring_step_limit` turns it into the largest stable substep h.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from verlet.codes import Springs
from verlet.copies import copy_rows


@njit(cache=True, error_model="numpy")
def spring_accelerations(x, acc, w, springs, out):
    """out = acc + W f_springs(x): the accelerations [m/s^2] (shape (n, d)) of the
    constant ``acc`` (shape (n, d)) plus the springs' forces at positions x (shape
    (n, d) [m]) times the inverse masses w (shape (n,) [1/kg]); a pinned particle's stay
    ``acc``'s (zero)."""
    copy_rows(out, acc)
    si, sj, rest, stiffness, side = springs
    d = x.shape[1]
    for c in range(si.shape[0]):
        a = si[c]
        b = sj[c]
        dist2 = 0.0
        for k in range(d):
            dk = x[b, k] - x[a, k]
            dist2 += dk * dk
        dist = np.sqrt(dist2)
        if dist == 0.0:
            continue  # no direction to pull along
        stretch = dist - rest[c]
        if side[c] != 0 and side[c] * stretch < 0.0:
            continue  # a one-sided spring on its slack side
        t = stiffness[c] * stretch / dist  # tension over length [N/m]
        for k in range(d):
            fk = t * (x[b, k] - x[a, k])  # on a toward b when stretched
            out[a, k] += w[a] * fk
            out[b, k] -= w[b] * fk


def no_springs() -> Springs:
    """The empty `Springs` (xpbd, or a model without compliant constraints)."""
    return Springs(
        np.zeros(0, np.int64),
        np.zeros(0, np.int64),
        np.zeros(0, np.float64),
        np.zeros(0, np.float64),
        np.zeros(0, np.int64),
    )


def springs_of(
    ci: np.ndarray, cj: np.ndarray, rest: np.ndarray, compliance: np.ndarray, side: np.ndarray
) -> Springs:
    """The constraints (shape (m,) each) whose compliance [m/N] is > 0, as writable
    `Springs` in their given order (the kernels' argument types)."""
    soft = compliance > 0.0
    return Springs(
        np.array(ci[soft], np.int64),
        np.array(cj[soft], np.int64),
        np.array(rest[soft], np.float64),
        1.0 / np.array(compliance[soft], np.float64),
        np.array(side[soft], np.int64),
    )


def omega_bound(springs: Springs, w: np.ndarray) -> float:
    """An upper bound [rad/s] on the angular frequencies of the springs ``springs``
    acting alone on particles of inverse masses ``w`` (shape (n,) [1/kg]), about any
    configuration: each spring's Hessian is at most its stiffness k in every direction
    (k n n^T along the bond, k (1 - rest / l) < k across it), so the system's stiffness
    is at most the graph Laplacian of the k's times the identity, whose mass-weighted
    eigenvalues Gershgorin bounds by max over particles p of
    w_p sum_(e at p) k_e + sum_(e = (p, q)) k_e sqrt(w_p w_q). Exact for a long uniform
    chain (4 k / m). 0 without springs. Rigid constraints beside them only remove modes,
    apart from their own tension terms (T / L per rod, g / L-sized when hanging)."""
    if springs.si.shape[0] == 0:
        return 0.0
    a, b, k = springs.si, springs.sj, springs.stiffness
    row = np.zeros(w.shape[0])
    cross = k * np.sqrt(w[a] * w[b])
    np.add.at(row, a, w[a] * k + cross)
    np.add.at(row, b, w[b] * k + cross)
    return float(np.sqrt(np.max(row)))


# omega h below which a step is stable on x'' = -omega^2 x: 2 for the central difference
# (position Verlet, and symplectic Euler, the same map); 1.5734 for Yoshida's triple jump
# of it (where |trace| of the composed 2 x 2 map reaches 2, bisected). Explicit Euler
# grows by sqrt(1 + (omega h)^2) per step at every h: the Verlet bound is all it gets.
STABLE_OMEGA_H = {"verlet": 2.0, "symplectic-euler": 2.0, "euler": 2.0, "yoshida4": 1.5734}


def spring_step_limit(springs: Springs, w: np.ndarray, integrator: str = "verlet") -> float:
    """The substep h [s] below which ``integrator`` is stable for every spring mode,
    STABLE_OMEGA_H / `omega_bound` (inf without springs)."""
    omega = omega_bound(springs, w)
    return STABLE_OMEGA_H[integrator] / omega if omega > 0.0 else float("inf")
