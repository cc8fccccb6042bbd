"""Inequality distances (kinds ``max`` and ``min``) in the DAE truth: an active set with
inelastic impacts.

A limit k joins particles i and j with bound l0 and side s (+1 for ``max``, -1 for
``min``, `verlet.limits.SIDES`); its gap g = -s (|r| - l0) [m], r = x_j - x_i, is >= 0
while it holds. At any time a limit is either

- inactive: it exerts nothing, and its gap is >= 0; or
- active: it is held as an equality, and its multiplier, signed to push where the limit
  pushes, mu = -s lambda >= 0 (lambda as `reference.dae_system` signs it: the force
  lambda r on j and -lambda r on i; for a ``min`` limit mu >= 0 pushes the two apart, for
  a ``max`` one it pulls them together).

Between changes the model is the smooth DAE of `reference.dae_system` with the equalities
and the active limits as its rigid constraints. A change is an event of the integration:
an inactive limit's gap reaches 0 (an engagement), or an active limit's multiplier reaches
0 (a release; the rope goes slack, the sliding particle leaves the sphere). The
integration (`reference.dae_engine`) looks for them after every DOP853 step, at four points
of the step's dense output, and locates the first by scipy's brentq on it.

At an engagement the impact is inelastic (as a position projection's, which removes the
approach velocity): the velocity jumps to the nearest one in the mass metric that keeps
the equalities and does not approach any limit at its bound,

    minimise (v' - v)^T M (v' - v) / 2  subject to  J_eq v' = 0,  J_c v' >= 0,

with J_c the rows of the limits at their bound signed so that J_c v' is their gap rate
(times |r|). Its dual is a mixed complementarity problem in the impulses p (free on the
equalities, >= 0 on the limits): A p + J v = w, w_eq = 0, w_c >= 0, p_c w_c = 0, with
A = J W J^T, and v' = v + W J^T p. With A positive definite this is the bound-constrained
least-squares problem min |U p + U^-T b|, U^T U = A, solved exactly by scipy's lsq_linear
(method bvls). Which limits at their bound stay active afterwards is the same problem at
the acceleration level (b = J a_free + |u|^2 rows, the multipliers for p): the active ones
are those whose multiplier is positive; the others separate.

Not mapped, refused per model with the reason (`limits_reason`): a compliant limit (a
one-sided spring, whose force is not smooth at its bound either) and limits beside area /
volume constraints (their rows are the dense solve of reference.dae_area, the limits' the
banded one here). Shapes: n particles, d = 2 or 3, c limits in a problem.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, solve_triangular
from scipy.optimize import brentq, lsq_linear

from reference import dae_system
from reference.dae_system import DaeSystem, DependentConstraints
from reference.topology import equalities
from verlet import Model

# Bump when the active-set scheme or what its solutions store changes (the truth cache key
# of a model with limits).
VERSION = 2
# A limit counts as at its bound within this fraction of its length (the root of a gap is
# located to about 1e-15 of the step, so a limit at its bound has |g| / l0 ~ 1e-14).
AT_BOUND = 1e-9
# Multipliers and gap rates below this fraction of the problem's scale are zero: the
# complementarity solve's rounding (measured: 1e-16 to 1e-14 of its largest entry).
ZERO = 1e-10
# A watched value (a gap [m] or a multiplier) counts as crossed once it is below this
# fraction of its scale: the value of a limit that just changed starts at its rounding.
CROSSED = 1e-12
# A limit at its bound that leaves an impact separating slower than this fraction of the
# state's largest speed stays held (its separation velocity projected out): without it
# three limits at their bounds of the 3-D ragdoll let go at 1.668 s traded impacts for
# ever, each impulse (1e-6 m/s) pushing another apart at 5e-8 m/s, to re-engage 4e-7 to
# 2e-6 s later. The velocity this removes moves a particle by under 1e-6 m/s times the
# time until it would have re-engaged.
RESTING = 1e-6
# Events, each within CHATTER [s] of the one before, before the truth gives up: a cycle of
# engagements and releases that never settles (not met on the catalogue's models with
# RESTING: 1 to 3 there).
EVENTS_AT_ONCE = 50
CHATTER = 1e-6


def limits_reason(model: Model) -> str | None:
    """Why this DAE cannot hold ``model``'s inequality constraints, or None."""
    if not model.has_limits:
        return None
    sides = model.sides
    soft = np.flatnonzero((sides != 0) & (model.compliance > 0))
    if soft.size:
        k = int(soft[0])
        return (
            f"constraint {k} is a compliant {model.kinds[k]} limit (compliance "
            f"{model.compliance[k]:g} m/N): a one-sided spring is not mapped, only rigid limits"
        )
    if model.areas:
        return "limits beside area / volume constraints are not mapped (the areas' dense rows)"
    gap = gaps(model, model.positions, np.flatnonzero(sides != 0))
    bad = np.flatnonzero(gap < -AT_BOUND * model.rest[sides != 0])
    if bad.size:
        k = int(np.flatnonzero(sides != 0)[bad[0]])
        apart = float(np.linalg.norm(model.positions[model.j[k]] - model.positions[model.i[k]]))
        return (
            f"constraint {k} ({model.kinds[k]} {model.rest[k]:g} m) is violated at t = 0 "
            f"(distance {apart:.6g} m)"
        )
    return None


def gaps(model: Model, x: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Gaps -s (|r| - l0) [m], shape (c,), of the constraints ``limits`` (c,) at x (n, d)."""
    r = x[model.j[limits]] - x[model.i[limits]]
    length = np.sqrt(np.einsum("kd,kd->k", r, r))
    return -model.sides[limits] * (length - model.rest[limits])


def held(model: Model, active: np.ndarray) -> Model:
    """``model`` with its equalities and the limits ``active`` (bool, shape (m,)), the
    limits held as equalities (kind ``equal``), in the model's order; no timeline."""
    return equalities(model, active)


@dataclass(frozen=True)
class ActiveSet:
    """One smooth stretch: the limits held (bool, shape (m,) over the model's
    constraints), the DAE they and the equalities make, and where each active limit
    sits among its rigid constraints (``rows``, shape (c,), for its multiplier)."""

    active: np.ndarray
    system: DaeSystem
    rows: np.ndarray


def _acting(model: Model) -> np.ndarray:
    """bool (m,): the rigid constraints on a free particle, those `dae_system.build` keeps."""
    free = ~model.pinned
    return (free[model.i] | free[model.j]) & (model.compliance == 0.0)


def _signs(model: Model, keep: np.ndarray) -> np.ndarray:
    """shape (q,): 1 for an equality of ``keep`` (q,), -s for a limit, so that a row signed
    by it gives the limit's gap rate (times |r|)."""
    return np.where(model.sides[keep] == 0, 1.0, -model.sides[keep])


def active_set(model: Model, active: np.ndarray) -> ActiveSet:
    """The `ActiveSet` of ``model`` with the limits ``active`` (bool, shape (m,))."""
    system = dae_system.build(held(model, active))
    keep = (model.sides == 0) | active
    acting = _acting(model)
    # build keeps the rigid constraints on a free particle, in order: a limit's row is the
    # count of kept ones before it
    kept = keep & acting
    rows = np.cumsum(kept)[active & acting] - 1
    return ActiveSet(np.array(active), system, rows.astype(np.int64))


def multipliers(model: Model, now: ActiveSet, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Signed multipliers mu = -s lambda [N/m], shape (c,), of the active limits at x, v
    (n, d) [m, m/s]: >= 0 while each pushes where its limit may."""
    lam = dae_system.multipliers(now.system, x, v)
    active = np.flatnonzero(now.active)
    return -model.sides[active] * lam[now.rows]


def _rows(model: Model, x: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """The rows J, shape (q, n d), of the constraints ``keep`` (q,) at x (n, d): r at j
    and -r at i, a limit's signed by -s so that its J v is its gap rate times |r|."""
    n, d = x.shape
    i, j = model.i[keep], model.j[keep]
    r = (x[j] - x[i]) * _signs(model, keep)[:, None]
    J = np.zeros((keep.size, n, d))
    rows = np.arange(keep.size)
    J[rows, j] += r
    J[rows, i] -= r
    return J.reshape(keep.size, n * d)


def _complementarity(A: np.ndarray, b: np.ndarray, bounded: np.ndarray) -> np.ndarray:
    """p, shape (q,), with A p + b = w, w = 0 where not ``bounded`` (q,) and, where
    bounded, p >= 0, w >= 0, p w = 0; A (q, q) symmetric positive definite. Solved as
    min |U p + U^-T b| over those bounds (U^T U = A) by lsq_linear's bvls."""
    try:
        U, _ = cho_factor(A, lower=False)
    except np.linalg.LinAlgError as exc:
        raise DependentConstraints("the constraints at their bounds are dependent") from exc
    U = np.triu(U)
    target = -solve_triangular(U, b, trans="T", lower=False)
    lower = np.where(bounded, 0.0, -np.inf)
    if not np.any(bounded):
        return solve_triangular(U, target, lower=False)
    sol = lsq_linear(U, target, bounds=(lower, np.full(b.size, np.inf)), method="bvls", tol=1e-15)
    return np.where(bounded, np.maximum(sol.x, 0.0), sol.x)


def _problem(
    model: Model, x: np.ndarray, candidates: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The rigid equalities acting on free particles and the limits ``candidates`` (bool,
    (m,)): their indices (q,), J (q, n d), A = J W J^T (q, q) and which are limits (q,)."""
    keep = np.flatnonzero(_acting(model) & ((model.sides == 0) | candidates))
    J = _rows(model, x, keep)
    w = np.repeat(model.inverse_masses, x.shape[1])
    A = (J * w) @ J.T
    return keep, J, A, model.sides[keep] != 0


def impact(model: Model, x: np.ndarray, v: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """Velocities (n, d) [m/s] after the inelastic impact at x, v (n, d) of the limits
    ``candidates`` (bool, (m,), those at their bound) with the equalities kept."""
    keep, J, A, bounded = _problem(model, x, candidates)
    if keep.size == 0:
        return v
    n, d = x.shape
    p = _complementarity(A, J @ v.ravel(), bounded)
    w = np.repeat(model.inverse_masses, d)
    return v + (w * (J.T @ p)).reshape(n, d)


def settle(
    model: Model, system: DaeSystem, x: np.ndarray, v: np.ndarray, candidates: np.ndarray
) -> np.ndarray:
    """Which of the limits ``candidates`` (bool, (m,): at their bound, not approaching)
    stay held at x, v (n, d): those whose multiplier in the acceleration-level
    complementarity problem is positive; ``system``: the model's DAE of any active set
    (its forces without multipliers are the same for all). Returns bool, shape (m,)."""
    out = np.zeros(model.constraint_count, bool)
    if not np.any(candidates):
        return out
    keep, J, A, bounded = _problem(model, x, candidates)
    free_accel = dae_system.free_accelerations(system, x, v)
    u = v[model.j[keep]] - v[model.i[keep]]
    b = J @ free_accel.ravel() + _signs(model, keep) * np.einsum("kd,kd->k", u, u)
    p = _complementarity(A, b, bounded)
    scale = max(float(np.max(np.abs(p))), 1e-300)
    out[keep[bounded & (p > ZERO * scale)]] = True
    return out


def at_bound(
    model: Model, x: np.ndarray, v: np.ndarray, slack: float = ZERO
) -> tuple[np.ndarray, np.ndarray]:
    """The limits at their bound at x (n, d) (bool, (m,)), and of those the ones
    approaching it at v (n, d) (gap rate below -``slack`` of the state's largest speed)."""
    limits = np.flatnonzero(model.sides != 0)
    gap = gaps(model, x, limits)
    bound = np.zeros(model.constraint_count, bool)
    bound[limits[np.abs(gap) <= AT_BOUND * model.rest[limits]]] = True
    approaching = np.zeros_like(bound)
    if np.any(bound):
        k = np.flatnonzero(bound)
        r = x[model.j[k]] - x[model.i[k]]
        u = v[model.j[k]] - v[model.i[k]]
        rate = -model.sides[k] * np.einsum("kd,kd->k", r, u) / model.rest[k]
        speed = max(float(np.max(np.abs(v))), 1e-300)
        approaching[k[rate < -slack * speed]] = True
    return bound, approaching


Stop = Callable[[float, float, Callable[[float], np.ndarray]], "float | None"]


def watch(model: Model, now: ActiveSet, y0: np.ndarray) -> Stop:
    """The event test of one smooth stretch, started from the state y0 (2 n d,): a
    function of a DOP853 step (t0, t1 [s], its dense output) giving the first time in it at
    which an inactive limit's gap or an active limit's multiplier crosses below 0 (by
    CROSSED of its scale), or None. Each is looked at at four points of the step and
    located by brentq between the last two."""
    inactive = np.flatnonzero((model.sides != 0) & ~now.active)
    rest = model.rest[inactive]
    x0, v0 = now.system.unpack(y0)
    mu0 = multipliers(model, now, x0, v0)
    weight = float(np.max(np.where(model.pinned, 0.0, model.masses), initial=0.0))
    tension = weight * float(np.linalg.norm(model.gravity)) / float(np.min(model.rest))
    scale = np.concatenate([rest, np.full(mu0.size, max(tension, *np.abs(mu0), 1e-300))])

    def values(y: np.ndarray) -> np.ndarray:
        x, v = now.system.unpack(y)
        return np.concatenate([gaps(model, x, inactive), multipliers(model, now, x, v)]) / scale

    def stop(t0: float, t1: float, dense: Callable[[float], np.ndarray]) -> float | None:
        if scale.size == 0:
            return None
        before = t0
        for t in t0 + (t1 - t0) * np.array([0.25, 0.5, 0.75, 1.0]):
            crossed = np.flatnonzero(values(dense(float(t))) < -CROSSED)
            if crossed.size:
                start = values(dense(before)) + CROSSED
                roots = [
                    brentq(
                        lambda s, c=c: values(dense(s))[c] + CROSSED,
                        before,
                        float(t),
                        xtol=1e-15,
                        rtol=4 * np.finfo(float).eps,
                    )
                    if start[c] > 0
                    else before
                    for c in crossed
                ]
                return float(min(roots))
            before = float(t)
        return None

    return stop


def change(
    model: Model, system: DaeSystem, x: np.ndarray, v: np.ndarray, active: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The limits held after an event (or at the start) at x, v (n, d), the limits
    ``active`` (bool, (m,)) held before it: the impact of those at their bound that
    approach it, then `settle` (``system`` as there). Returns the new active set (bool,
    (m,)), the velocities after the impact (n, d) [m/s] and every limit at its bound (bool,
    (m,)), onto which the caller projects the positions."""
    bound, approaching = at_bound(model, x, v)
    bound |= active
    if np.any(approaching):
        v = impact(model, x, v, bound)
    _, apart = at_bound(model, x, -v, RESTING)  # at the bound, moving apart after the impact
    return settle(model, system, x, v, bound & ~apart), v, bound
