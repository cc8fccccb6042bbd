"""Point masses with distance constraints as an index-1 DAE, in Cartesian coordinates.

The free particles (inverse mass w > 0) move under the constant force f = m g + wind,
the drag acceleration -drag v, the springs of the compliant constraints (force
-(l - l0) / compliance along the bond, no multiplier) and the multipliers lambda of the
rigid ones:

    a = W (f + f_springs + J^T lambda) - drag v,

with phi_k = (|x_j - x_i|^2 - l0_k^2) / 2 per rigid constraint k, its Jacobian J
(row k: r_k = x_j - x_i at particle j, -r_k at particle i) and the constraint held at the
acceleration level, J a = -Jdot v = -|v_j - v_i|^2 (Baumgarte-free). So lambda solves

    (J W J^T) lambda = -(|v_j - v_i|^2 + J a_free),   a_free = W (f + f_springs) - drag v,

a sparse matrix, symmetric positive definite when the rigid constraints are independent.
Its entries are S_kl (r_k . r_l) with S = E W E^T fixed by the topology (E the incidence
matrix, +1 at j and -1 at i); the constraints are reordered by reverse Cuthill-McKee once,
so the system is banded (bandwidth 1 on a chain, about the row width on a net). Every
evaluation of the right-hand side assembles and solves it in one compiled call
(`reference.dae_kernel`: a banded Cholesky, 7 to 21 us an evaluation on the catalogue's
models against 40 to 75 us of numpy and LAPACK call overhead); the projections at the
outputs use LAPACK's banded Cholesky (scipy.linalg.lapack dpbsv, dpbtrf and dpbtrs,
called directly).

Pinned particles (w = 0) never move; a constraint between two pinned particles is
dropped (it exerts nothing on the free ones). Shapes: n particles, d = 2 or 3, m rigid
and s compliant constraints kept.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import lapack
from scipy.sparse import csr_matrix, diags
from scipy.sparse.csgraph import reverse_cuthill_mckee

from reference import dae_area, dae_area_kernel, dae_kernel
from verlet import AreaConstraint, Model
from verlet.area import packed

# Bump when the equations or their numerical treatment change: it is part of the cache key.
EQUATIONS_VERSION = 5


class DependentConstraints(np.linalg.LinAlgError):
    """J W J^T is not positive definite: the rigid constraints are dependent here."""


@dataclass(frozen=True, eq=False)
class Gram:
    """The fixed structure of J W J^T in the banded order.

    rows, cols: shape (p,), the constraint pairs (k, l) of its upper triangle (in the
    banded order, rows <= cols) that share a free particle; weight: shape (p,) [1/kg],
    S_kl = sum of the shared particles' E_kp E_lp w_p; order: shape (m,), the banded
    order (constraint order[q] at position q), None when it is the constraints' own;
    band: the upper bandwidth u; at: the (row, column) of each pair in LAPACK's upper
    banded storage ab, shape (u + 1, m); position: shape (m,), each constraint's place in
    the banded order (the inverse of order).
    """

    rows: np.ndarray
    cols: np.ndarray
    weight: np.ndarray
    order: np.ndarray | None
    band: int
    at: tuple[np.ndarray, np.ndarray]
    position: np.ndarray


@dataclass(frozen=True, eq=False)
class DaeSystem:
    """A model read as the DAE of the module docstring.

    The state vector y, shape (2 n d,), holds every particle's position, then every
    velocity; a pinned particle's velocity and acceleration are 0, so it stays put.
    moving: shape (f,) the free particles. base: shape (n, d) [m], the t = 0 positions.
    w: shape (n,) [1/kg] inverse masses (0 pinned). mass: shape (n,) [kg], 0 for pinned.
    accel: shape (n, d) [m/s^2], W f (gravity plus wind over mass, 0 pinned). drag [1/s].
    wind: shape (d,) [N]. gravity: shape (d,) [m/s^2].
    ri, rj: shape (m,) the particles of the rigid constraints (bond r = x[rj] - x[ri]);
    ET: shape (n, m), dense for small systems, the transpose of their incidence E
    (scatters bond-wise vectors onto the particles: +q at rj, -q at ri); rest2: shape
    (m,) [m^2], rest lengths squared. gram: structure of J W J^T. si, sj, soft_ET: the
    same for the compliant constraints (s,); soft_rest: shape (s,) [m]; stiffness:
    shape (s,) [N/m], 1 / compliance. rigid_areas, soft_areas: the model's area / volume
    constraints that are rigid (rows of a dense solve) and compliant (forces), see
    reference.dae_area; empty for most models. area_rows: the rigid ones as the kernel's
    (corners, ptr) (`verlet.area.packed`).
    """

    moving: np.ndarray
    base: np.ndarray
    w: np.ndarray
    mass: np.ndarray
    accel: np.ndarray
    drag: float
    wind: np.ndarray
    gravity: np.ndarray
    ri: np.ndarray
    rj: np.ndarray
    ET: csr_matrix | np.ndarray
    rest2: np.ndarray
    gram: Gram
    si: np.ndarray
    sj: np.ndarray
    soft_ET: csr_matrix | np.ndarray
    soft_rest: np.ndarray
    stiffness: np.ndarray
    rigid_areas: tuple[AreaConstraint, ...] = ()
    soft_areas: tuple[AreaConstraint, ...] = ()
    area_rows: tuple[np.ndarray, np.ndarray] = field(
        default=(np.zeros((0, 3), np.int64), np.zeros(1, np.int64))
    )

    @property
    def dim(self) -> int:
        return int(self.base.shape[1])

    @property
    def rigid_count(self) -> int:
        return int(self.rest2.shape[0])

    def state(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The state vector (2 n d,) of positions and velocities x, v (n, d) [m, m/s];
        pinned particles get their t = 0 place and velocity 0."""
        pinned = self.w == 0.0
        x = np.where(pinned[:, None], self.base, x)
        v = np.where(pinned[:, None], 0.0, v)
        return np.concatenate([x.ravel(), v.ravel()])

    def unpack(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities (n, d) [m, m/s] of the state y (2 n d,): views."""
        n, d = self.base.shape
        return y[: n * d].reshape(n, d), y[n * d :].reshape(n, d)


def _incidence(i: np.ndarray, j: np.ndarray, n: int) -> csr_matrix:
    """E, shape (len(i), n): +1 at (k, j_k), -1 at (k, i_k)."""
    m = i.shape[0]
    rows = np.repeat(np.arange(m), 2)
    cols = np.stack([j, i], axis=1).ravel()
    vals = np.tile([1.0, -1.0], m)
    return csr_matrix((vals, (rows, cols)), shape=(m, n))


def _gram(E: csr_matrix, w: np.ndarray) -> Gram:
    """The structure of J W J^T for the incidence E (m, n) and inverse masses w (n,)."""
    m = E.shape[0]
    S = (E @ diags(w) @ E.T).tocsr()
    S.eliminate_zeros()
    order = reverse_cuthill_mckee(S, symmetric_mode=True) if m else np.zeros(0)
    order = order.astype(np.int64)
    position = np.empty(m, np.int64)
    position[order] = np.arange(m)
    coo = S.tocoo()
    keep = position[coo.row] <= position[coo.col]
    rows, cols, weight = coo.row[keep], coo.col[keep], coo.data[keep]
    band = int(np.max(position[cols] - position[rows])) if rows.size else 0
    at = (band + position[rows] - position[cols], position[cols])
    same = bool(np.array_equal(order, np.arange(m)))
    return Gram(
        rows.astype(np.int64),
        cols.astype(np.int64),
        np.ascontiguousarray(weight, np.float64),
        None if same else order,
        band,
        at,
        position,
    )


DENSE_SCATTER = 20_000  # n m up to which E^T is a dense array (a matmul beats scipy.sparse)


def _scatter(E: csr_matrix) -> csr_matrix | np.ndarray:
    """E^T (n, m): dense for small systems, where numpy's matmul costs less than the call
    overhead of scipy.sparse; sparse above DENSE_SCATTER entries."""
    return E.T.toarray() if E.shape[0] * E.shape[1] <= DENSE_SCATTER else E.T.tocsr()


def build(model: Model) -> DaeSystem:
    """The DAE of ``model`` (see the module docstring)."""
    n = model.particle_count
    w = np.asarray(model.inverse_masses, np.float64)
    free = w > 0
    ends = free[model.i] | free[model.j]  # constraints that act on a free particle
    rigid = ends & (model.compliance == 0.0)
    soft = ends & (model.compliance > 0.0)
    ri, rj, si, sj = model.i[rigid], model.j[rigid], model.i[soft], model.j[soft]
    E = _incidence(ri, rj, n)
    mass = np.where(free, model.masses, 0.0)
    accel = np.where(free[:, None], model.gravity[None, :] + w[:, None] * model.wind, 0.0)
    rigid_areas = tuple(a for a in model.areas if a.compliance == 0.0)
    return DaeSystem(
        moving=np.flatnonzero(free),
        base=np.array(model.positions, np.float64),
        w=w,
        mass=mass,
        accel=accel,
        drag=float(model.drag),
        wind=np.array(model.wind, np.float64),
        gravity=np.array(model.gravity, np.float64),
        ri=ri,
        rj=rj,
        ET=_scatter(E),
        rest2=np.asarray(model.rest[rigid], np.float64) ** 2,
        gram=_gram(E, w),
        si=si,
        sj=sj,
        soft_ET=_scatter(_incidence(si, sj, n)),
        soft_rest=np.asarray(model.rest[soft], np.float64),
        stiffness=1.0 / np.asarray(model.compliance[soft], np.float64),
        rigid_areas=rigid_areas,
        soft_areas=tuple(a for a in model.areas if a.compliance > 0.0),
        area_rows=packed(rigid_areas)[:2],
    )


def _banded(system: DaeSystem, r: np.ndarray) -> np.ndarray:
    """J W J^T at the bond vectors r (m, d) [m], in LAPACK's upper banded storage of the
    banded order, shape (u + 1, m)."""
    g = system.gram
    ab = np.zeros((g.band + 1, system.rigid_count))
    ab[g.at] = g.weight * np.einsum("kd,kd->k", r[g.rows], r[g.cols])
    return ab


def _check(info: int) -> None:
    if info > 0:
        raise DependentConstraints(f"J M^-1 J^T is not positive definite (minor {info})")
    if info < 0:  # a bad argument: a bug here, not in the model
        raise ValueError(f"LAPACK banded Cholesky: argument {-info} is invalid")


def pivot_ratio(system: DaeSystem, r: np.ndarray) -> float:
    """The smallest ratio of a Cholesky pivot of J W J^T to its diagonal entry at the
    bond vectors r (m, d) [m]: 1 for orthogonal bonds, about the rounding error (~1e-16)
    for dependent ones (e.g. a taut straight string between two pins), 0 if singular."""
    ab = _banded(system, r)
    chol, info = lapack.dpbtrf(ab, lower=0)
    if info != 0:
        return 0.0
    band = system.gram.band
    return float(np.min(chol[band] ** 2 / ab[band]))


def factor(system: DaeSystem, r: np.ndarray) -> np.ndarray:
    """Banded Cholesky factor of J W J^T at the bond vectors r (m, d) [m] (banded
    order). Raises DependentConstraints when it is not positive definite."""
    chol, info = lapack.dpbtrf(_banded(system, r), lower=0)
    _check(info)
    return chol


def _banded_order(system: DaeSystem, b: np.ndarray) -> np.ndarray:
    order = system.gram.order
    return b if order is None else b[order]


def _constraint_order(system: DaeSystem, x: np.ndarray) -> np.ndarray:
    order = system.gram.order
    if order is None:
        return x
    out = np.empty_like(x)
    out[order] = x
    return out


def solve(system: DaeSystem, chol: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(J W J^T)^-1 b, b shape (m,) in constraint order, with the factor from `factor`."""
    x, info = lapack.dpbtrs(chol, _banded_order(system, b), lower=0)
    _check(info)
    return _constraint_order(system, x)


def factor_solve(system: DaeSystem, r: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(J W J^T)^-1 b at the bond vectors r (m, d), b (m,): one LAPACK call (dpbsv)."""
    _, x, info = lapack.dpbsv(_banded(system, r), _banded_order(system, b), lower=0)
    _check(info)
    return _constraint_order(system, x)


def spring_forces(system: DaeSystem, x: np.ndarray) -> np.ndarray:
    """Forces [N], shape (n, d), of the compliant constraints at positions x (n, d):
    -(l - l0) / compliance along each bond, pulling its ends together when stretched."""
    if system.stiffness.size == 0:
        return np.zeros_like(x)
    r = x[system.sj] - x[system.si]
    length = np.sqrt(np.einsum("kd,kd->k", r, r))
    tension = system.stiffness * (length - system.soft_rest) / length
    return -(system.soft_ET @ (tension[:, None] * r))  # E^T: -t r on j, +t r on i


def free_accelerations(system: DaeSystem, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Accelerations [m/s^2], shape (n, d), at positions x and velocities v (n, d) without
    the rigid constraints' multipliers: W (f + springs + compliant areas) - drag v."""
    a = system.accel - system.drag * v
    if system.stiffness.size:
        a = a + system.w[:, None] * spring_forces(system, x)
    if system.soft_areas:
        a = a + system.w[:, None] * dae_area.area_forces(x, system.soft_areas)
    return a


def multipliers(system: DaeSystem, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The rigid distance constraints' multipliers lambda [N/m], shape (m,), at x, v
    (n, d): the force lambda r on particle j and -lambda r on i (r = x_j - x_i), from
    (J W J^T) lambda = -(|v_j - v_i|^2 + J a_free), as the compiled kernel solves it.
    Not for systems with rigid area rows."""
    if system.rigid_count == 0:
        return np.zeros(0)
    a = free_accelerations(system, x, v)
    r = x[system.rj] - x[system.ri]
    u = v[system.rj] - v[system.ri]
    b = np.einsum("kd,kd->k", u, u) + np.einsum("kd,kd->k", r, a[system.rj] - a[system.ri])
    return factor_solve(system, r, -b)


def accelerations(system: DaeSystem, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Accelerations [m/s^2], shape (n, d), at positions x and velocities v (n, d)."""
    a = free_accelerations(system, x, v)
    if system.rigid_areas:
        a = np.array(a, np.float64)  # the kernel adds the multipliers' part in place
        x, v = np.ascontiguousarray(x), np.ascontiguousarray(v)
        corners, ptr = system.area_rows
        if not dae_area_kernel.area_accelerations(
            x, v, a, system.w, system.ri, system.rj, corners, ptr
        ):
            raise DependentConstraints("J M^-1 J^T is not positive definite (a pivot <= 0)")
        return a
    if system.rigid_count == 0:
        return a
    a = np.array(a, np.float64)  # the kernel adds the multipliers' part in place
    g = system.gram
    args = (system.w, system.ri, system.rj, g.position, g.rows, g.cols, g.weight, g.band)
    x, v = np.ascontiguousarray(x), np.ascontiguousarray(v)
    if not dae_kernel.rigid_accelerations(x, v, a, *args):
        raise DependentConstraints("J M^-1 J^T is not positive definite (a pivot <= 0)")
    return a


def rhs(system: DaeSystem, y: np.ndarray) -> np.ndarray:
    """d/dt of the state y (2 n d,): (velocities, accelerations)."""
    x, v = system.unpack(y)
    return np.concatenate([v.ravel(), accelerations(system, x, v).ravel()])


def residual(system: DaeSystem, x: np.ndarray) -> float:
    """Largest relative constraint error max |l^2 - l0^2| / (2 l0^2) at positions x (and
    |A - A0| / |A0| of the rigid area constraints)."""
    if system.rigid_areas:
        ri, rj, rest2, rigid = system.ri, system.rj, system.rest2, system.rigid_areas
        phi = dae_area.residuals(x, ri, rj, rest2, rigid)
        return float(np.max(dae_area.relative(phi, rest2, rigid)))
    if system.rigid_count == 0:
        return 0.0
    r = x[system.rj] - x[system.ri]
    return float(np.max(np.abs(np.einsum("kd,kd->k", r, r) - system.rest2) / (2 * system.rest2)))


def project(
    system: DaeSystem, x: np.ndarray, v: np.ndarray, iterations: int, tolerance: float
) -> tuple[np.ndarray, np.ndarray, int]:
    """Positions and velocities (n, d) put back on the constraint manifold, and the
    Gauss-Newton iterations used.

    Positions: x <- x - W J^T (J W J^T)^-1 phi(x) (J at the current x, the mass metric),
    until `residual` <= tolerance or ``iterations`` steps; then velocities:
    v <- v - W J^T (J W J^T)^-1 J v at the projected x. With rigid area constraints: the
    same over their rows too, dense (reference.dae_area).
    """
    if system.rigid_areas:
        rows = (system.w, system.ri, system.rj, system.rest2, system.rigid_areas)
        return dae_area.project(x, v, *rows, iterations, tolerance)
    if system.rigid_count == 0:
        return x, v, 0
    x = x.copy()
    used = 0
    ri, rj = system.ri, system.rj
    while True:
        r = x[rj] - x[ri]
        phi = 0.5 * (np.einsum("kd,kd->k", r, r) - system.rest2)
        if used == iterations or float(np.max(np.abs(phi) / system.rest2)) <= tolerance:
            break
        lam = factor_solve(system, r, phi)
        x -= system.w[:, None] * (system.ET @ (lam[:, None] * r))
        used += 1
    u = v[rj] - v[ri]  # r is that of the projected x: the loop ends right after it
    lam = factor_solve(system, r, np.einsum("kd,kd->k", r, u))
    return x, v - system.w[:, None] * (system.ET @ (lam[:, None] * r)), used


def energy(system: DaeSystem, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Kinetic + potential (gravity, wind) + elastic energy [J] of samples x, v
    (k, n, d), shape (k,); the free particles' potential is -m g . x - wind . x."""
    free = system.mass > 0
    kin = 0.5 * np.einsum("n,knd,knd->k", system.mass, v, v)
    pot = -np.einsum("n,knd,d->k", system.mass, x, system.gravity)
    pot -= np.einsum("knd,d->k", x[:, free], system.wind)
    if system.stiffness.size:
        r = x[:, system.sj] - x[:, system.si]
        stretch = np.linalg.norm(r, axis=-1) - system.soft_rest
        pot += 0.5 * np.einsum("s,ks->k", system.stiffness, stretch**2)
    if system.soft_areas:
        pot += dae_area.area_energy(x, system.soft_areas)
    return kin + pot
