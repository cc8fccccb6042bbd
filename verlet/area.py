"""Area (2-D) and volume (3-D) constraints: one scalar constraint per closed shape.

An `AreaConstraint` holds C(x) = A(x) - A0 at zero (rigid) or pulls towards it with the
force -(C / compliance) grad C (compliant, a pressure-like soft body). In 2-D the shape is
a closed ring of particles and A is the polygon's signed area (the shoelace formula,
positive counter-clockwise); in 3-D it is a closed triangle mesh and A is the enclosed
signed volume, the sum of the signed tetrahedra (origin, a, b, c) of its triangles
(positive when the triangles turn counter-clockwise seen from outside).

`measure` and `gradient` are numpy functions for validation, the truth and tests;
`measure_gradient` and `project_areas` are the solver's numba kernels (verlet.area_kernel
runs them), compiled only when a model has such constraints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit


@dataclass(frozen=True, eq=False)
class AreaConstraint:
    """One area (2-D) or volume (3-D) constraint of a `verlet.Model`.

    indices: 2-D: shape (k,) int, a closed ring of k >= 3 distinct particles (the last
        joins the first); 3-D: shape (t, 3) int, the t >= 4 triangles of a closed mesh.
    target: the area [m^2] or volume [m^3] held; None: its value at the model's t = 0
        positions (filled in by the Model).
    compliance: [m^4/J in 2-D, m^6/J in 3-D]: 0 rigid, > 0 compliant, with the energy
        (A - A0)^2 / (2 compliance) and the pressure -(A - A0) / compliance [N/m, Pa].
    """

    indices: np.ndarray
    target: float | None = None
    compliance: float = 0.0


_NEXT, _AFTER = np.array([1, 2, 0]), np.array([2, 0, 1])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of 3-vectors (..., 3): numpy's cross, without its per-call overhead (about
    3.5x of this on the 20 faces of an icosahedron, where the DAE calls it every
    evaluation)."""
    return a[..., _NEXT] * b[..., _AFTER] - a[..., _AFTER] * b[..., _NEXT]


def measure(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Signed area (indices (k,), positions (..., n, 2)) [m^2] or volume (indices (t, 3),
    positions (..., n, 3)) [m^3]; returns shape (...)."""
    idx = np.asarray(indices)
    if idx.ndim == 1:
        p = positions[..., idx, :]
        q = np.concatenate([p[..., 1:, :], p[..., :1, :]], axis=-2)
        return 0.5 * np.sum(p[..., 0] * q[..., 1] - q[..., 0] * p[..., 1], axis=-1)
    a, b, c = (positions[..., idx[:, k], :] for k in range(3))
    return np.sum(np.einsum("...d,...d->...", a, cross(b, c)), axis=-1) / 6.0


def gradient(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """d(measure)/d(positions), shape (n, d) for positions (n, d): zero off the shape.

    Ring: dA/dx_k = (y_{k+1} - y_{k-1}) / 2, dA/dy_k = (x_{k-1} - x_{k+1}) / 2.
    Mesh: dV/dx_a = (x_b x x_c) / 6 summed over the triangles (a, b, c) in each rotation.
    """
    idx = np.asarray(indices)
    out = np.zeros_like(positions, dtype=np.float64)
    if idx.ndim == 1:
        nxt = positions[np.concatenate([idx[1:], idx[:1]])]
        prv = positions[np.concatenate([idx[-1:], idx[:-1]])]
        out[idx, 0] = 0.5 * (nxt[:, 1] - prv[:, 1])  # a ring's particles are distinct
        out[idx, 1] = 0.5 * (prv[:, 0] - nxt[:, 0])
        return out
    for k in range(3):
        a, b, c = idx[:, k], idx[:, (k + 1) % 3], idx[:, (k + 2) % 3]
        np.add.at(out, a, cross(positions[b], positions[c]) / 6.0)
    return out


def check_areas(value: object, positions: np.ndarray, error: type[Exception]) -> tuple:
    """The model's ``areas`` (a sequence of `AreaConstraint`) checked against positions
    (n, d), each with its target filled in; raises ``error`` with one line naming the field
    (``areas: constraint k ...``) and the value."""
    if isinstance(value, AreaConstraint) or not isinstance(value, (list, tuple)):
        raise error(f"areas: {value!r} is not a list of verlet.AreaConstraint")
    n, d = positions.shape
    out = []
    for k, con in enumerate(value):
        where = f"areas: constraint {k}"
        if not isinstance(con, AreaConstraint):
            raise error(f"{where} is {con!r}, not a verlet.AreaConstraint")
        try:
            raw = np.array(con.indices)
        except (TypeError, ValueError):
            raw = np.array(None)
        if raw.dtype.kind == "f" and raw.size and np.all(raw == np.round(raw)):
            raw = raw.astype(np.int64)
        if raw.dtype.kind not in "iu":
            raise error(f"{where} has indices {con.indices!r}, not integer particle indices")
        idx = raw.astype(np.int64)
        if d == 2 and (idx.ndim != 1 or idx.size < 3):
            raise error(f"{where}: a planar area needs a ring of >= 3 indices, got {idx.shape}")
        if d == 3 and (idx.ndim != 2 or idx.shape[1] != 3 or idx.shape[0] < 4):
            raise error(f"{where}: a volume needs >= 4 triangles of shape (t, 3), got {idx.shape}")
        bad = np.flatnonzero((idx.ravel() < 0) | (idx.ravel() >= n))
        if bad.size:
            p = int(idx.ravel()[bad[0]])
            raise error(f"{where} refers to particle {p}, out of range 0..{n - 1}")
        if d == 2 and np.unique(idx).size != idx.size:
            raise error(f"{where}: the ring {idx.tolist()} repeats a particle")
        if d == 3 and np.any([np.unique(t).size != 3 for t in idx]):
            raise error(f"{where}: a triangle repeats a particle")
        if d == 3 and not _closed(idx):
            raise error(
                f"{where}: the triangles are not a closed, consistently oriented mesh "
                "(each edge must be met once in each direction)"
            )
        idx.setflags(write=False)
        initial = float(measure(positions, idx))
        if initial == 0:
            raise error(f"{where} encloses nothing at t = 0 (its measure is 0)")
        target = initial if con.target is None else con.target
        if not _real(target) or not math.isfinite(target) or target == 0:
            raise error(f"{where} has target {target!r}; must be a finite nonzero measure")
        comp = con.compliance
        if not _real(comp) or not (math.isfinite(comp) and comp >= 0):
            raise error(f"{where} has compliance {comp!r}; must be a finite number >= 0")
        out.append(AreaConstraint(idx, float(target), float(comp)))
    return tuple(out)


def _closed(faces: np.ndarray) -> bool:
    """True when every directed edge (a, b) of the triangles (t, 3) appears once and its
    reverse (b, a) once too: a closed mesh turning one way, whose enclosed volume does
    not depend on the origin."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    seen = {(int(a), int(b)) for a, b in edges}
    return len(seen) == len(edges) and all((b, a) in seen for a, b in seen)


def _real(value: object) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


def packed(areas: tuple[AreaConstraint, ...]) -> tuple[np.ndarray, ...]:
    """The kernels' flat form of ``areas``: (corners (s, 3) int64, ptr (q + 1,) int64,
    target (q,), compliance (q,)). A ring of k particles becomes k rows (k_i, k_{i+1}, -1);
    a mesh its triangles; constraint c owns rows ptr[c]:ptr[c + 1]."""
    rows, ptr = [], [0]
    for con in areas:
        idx = np.asarray(con.indices, np.int64)
        if idx.ndim == 1:
            idx = np.stack([idx, np.roll(idx, -1), np.full(idx.size, -1)], axis=1)
        rows.append(idx)
        ptr.append(ptr[-1] + idx.shape[0])
    corners = np.concatenate(rows) if rows else np.zeros((0, 3), np.int64)
    return (
        np.ascontiguousarray(corners, np.int64),
        np.array(ptr, np.int64),
        np.array([c.target for c in areas], np.float64),
        np.array([c.compliance for c in areas], np.float64),
    )


@njit(cache=True, error_model="numpy")
def measure_gradient(x, corners, start, stop, grad):
    """The measure of the shape in rows start:stop of ``corners`` at x (n, d), returned,
    and its gradient added into ``grad`` (n, d), which the caller zeroes (see `packed`)."""
    value = 0.0
    if x.shape[1] == 2:
        for r in range(start, stop):
            a, b = corners[r, 0], corners[r, 1]
            value += 0.5 * (x[a, 0] * x[b, 1] - x[b, 0] * x[a, 1])
            grad[a, 0] += 0.5 * x[b, 1]
            grad[a, 1] -= 0.5 * x[b, 0]
            grad[b, 0] -= 0.5 * x[a, 1]
            grad[b, 1] += 0.5 * x[a, 0]
        return value
    for r in range(start, stop):
        for k in range(3):
            a, b, c = corners[r, k], corners[r, (k + 1) % 3], corners[r, (k + 2) % 3]
            cx = x[b, 1] * x[c, 2] - x[b, 2] * x[c, 1]
            cy = x[b, 2] * x[c, 0] - x[b, 0] * x[c, 2]
            cz = x[b, 0] * x[c, 1] - x[b, 1] * x[c, 0]
            if k == 0:
                value += (x[a, 0] * cx + x[a, 1] * cy + x[a, 2] * cz) / 6.0
            grad[a, 0] += cx / 6.0
            grad[a, 1] += cy / 6.0
            grad[a, 2] += cz / 6.0
    return value


@njit(cache=True, error_model="numpy")
def project_areas(x, x_old, w, corners, ptr, target, compliance, lam, h, mode, grad, grad_old):
    """One projection of every area constraint on x (n, d), in place; returns the largest
    relative error |A - A0| / |A0| before it. ``mode`` 0: PBD (rigid, the correction along
    the current gradient: x += s W grad, s = -C / (grad . W grad)); 1: XPBD with the
    multipliers ``lam`` (q,) and compliance alpha = compliance / h^2; 2: SHAKE (along the
    gradient at ``x_old``, one Newton step of C(x + s W grad_old) = 0). grad, grad_old:
    (n, d) scratch."""
    worst = 0.0
    n, d = x.shape
    for c in range(target.shape[0]):
        grad[:] = 0.0
        value = measure_gradient(x, corners, ptr[c], ptr[c + 1], grad)
        err = value - target[c]
        rel = abs(err) / abs(target[c])
        if rel > worst:
            worst = rel
        along = grad
        if mode == 2:
            grad_old[:] = 0.0
            measure_gradient(x_old, corners, ptr[c], ptr[c + 1], grad_old)
            along = grad_old
        denom = 0.0
        for p in range(n):
            for q in range(d):
                denom += w[p] * grad[p, q] * along[p, q]
        if mode == 1:
            alpha = compliance[c] / (h * h)
            s = (-err - alpha * lam[c]) / (denom + alpha)
            lam[c] += s
        else:
            if denom == 0.0:
                continue
            s = -err / denom
        for p in range(n):
            for q in range(d):
                x[p, q] += s * w[p] * along[p, q]
    return worst
