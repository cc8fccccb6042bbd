"""Named codes of the kernels' choices, and the records that carry a problem into them.

The settings are strings (``"shake"``, ``"symplectic-euler"``); the kernels compare
integers. Each kind has an `IntEnum` whose member names are the setting strings in upper
case with ``_`` for ``-``: `code` reads a setting, `names` lists a kind's settings.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple, TypeVar

import numpy as np


class Method(IntEnum):
    """Constraint projection. SHAKE_DIRECT is SHAKE with ``solver="direct"`` on chains
    (a tridiagonal Newton matrix), SHAKE_DENSE the same on any other topology (dense)."""

    JAKOBSEN = 0
    SHAKE = 1
    XPBD = 2
    SHAKE_DIRECT = 3
    SHAKE_DENSE = 4


class Integrator(IntEnum):
    """Time integrator: position Verlet, an explicit-velocity baseline, or Yoshida's
    fourth-order triple jump of the RATTLE step (explicit velocity, shake only)."""

    VERLET = 0
    EULER = 1
    SYMPLECTIC_EULER = 2
    YOSHIDA4 = 3


class Start(IntEnum):
    """First step of a run from the model's velocities."""

    TAYLOR = 0
    TUTORIAL = 1


class Solver(IntEnum):
    """How SHAKE's equations are solved: Gauss-Seidel sweeps or Newton (all at once)."""

    GAUSS_SEIDEL = 0
    DIRECT = 1


class Ordering(IntEnum):
    """Constraint order of the Gauss-Seidel sweeps."""

    SEQUENTIAL = 0
    COLORED = 1


Kind = TypeVar("Kind", bound=IntEnum)


def names(kind: type[IntEnum]) -> tuple[str, ...]:
    """The setting strings of a kind, in code order: names(Start) == ("taylor", "tutorial")."""
    return tuple(member.name.lower().replace("_", "-") for member in kind)


def code(kind: type[Kind], name: str) -> Kind:
    """The member of ``kind`` for the setting string ``name`` (a KeyError if none)."""
    return kind[name.upper().replace("-", "_")]


class State(NamedTuple):
    """The state a kernel advances in place, float64, each shape (n, d).

    x: positions [m]. x_prev: the previous substep's positions [m] (Verlet's velocity).
    v: velocities [m/s] (the explicit integrators' state; Verlet reads it at a Taylor start).
    """

    x: np.ndarray
    x_prev: np.ndarray
    v: np.ndarray


class Springs(NamedTuple):
    """The compliant constraints of a jakobsen or shake run, as explicit spring forces
    (s springs): -(l - rest) / compliance along the bond, one-sided for an inequality.

    si, sj: shape (s,) int64, the particles joined. rest: shape (s,) [m]. stiffness:
    shape (s,) [N/m], 1 / compliance. side: shape (s,) int64, as `Problem.side` (a ``max``
    spring only pulls, when longer than rest; a ``min`` one only pushes, when shorter).
    """

    si: np.ndarray
    sj: np.ndarray
    rest: np.ndarray
    stiffness: np.ndarray
    side: np.ndarray


class Problem(NamedTuple):
    """The arrays of the problem, fixed during a kernel call (m constraints, n particles).

    w: shape (n,) inverse masses [1/kg]. acc: shape (n, d) constant acceleration of each
    particle [m/s^2] (zero when pinned). ci, cj: shape (m,) int64, the particles joined,
    in the order of the sweeps. rest: shape (m,) [m]. compliance: shape (m,) [m/N].
    side: shape (m,) int64, 0 for an equality, +1 (max) / -1 (min) for an inequality
    (`verlet.limits`). The constraints are those the projection holds; springs: the
    compliant constraints that act as forces instead (`Springs`; none for xpbd, whose
    projection takes the compliance).
    """

    w: np.ndarray
    acc: np.ndarray
    ci: np.ndarray
    cj: np.ndarray
    rest: np.ndarray
    compliance: np.ndarray
    side: np.ndarray
    springs: Springs


class Params(NamedTuple):
    """The scalar settings of a kernel call.

    h: substep [s]. substeps: per outer step. method, integrator: `Method`, `Integrator`
    codes. iterations: sweeps (shake: the cap). tolerance: shake's relative bound.
    vel_factor: the velocity factor per substep. drag: linear drag rate [1/s].
    """

    h: float
    substeps: int
    method: int
    integrator: int
    iterations: int
    tolerance: float
    vel_factor: float
    drag: float
