"""Closed forms the engines are scored against: period, normal modes, hanging shapes."""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

import numpy as np
from scipy.linalg import eigh
from scipy.optimize import brentq, root
from scipy.special import ellipk

from reference.npendulum import chain_system
from reference.topology import tree_of
from verlet import Model


def pendulum_period(length: float, gravity: float, amplitude_rad: float) -> float:
    """Period [s] of a simple pendulum of ``length`` [m] under ``gravity`` [m/s^2]
    released at ``amplitude_rad`` from straight down: 4 sqrt(L/g) K(sin^2(a/2)),
    K the complete elliptic integral of the first kind of parameter m = k^2."""
    if not (np.isfinite(length) and length > 0):
        raise ValueError(f"length: {length!r} must be a finite length > 0 [m]")
    if not (np.isfinite(gravity) and gravity > 0):
        raise ValueError(f"gravity: {gravity!r} must be a finite acceleration > 0 [m/s^2]")
    if not (np.isfinite(amplitude_rad) and abs(amplitude_rad) < np.pi):
        raise ValueError(f"amplitude_rad: {amplitude_rad!r} must be finite and below pi [rad]")
    return float(4.0 * np.sqrt(length / gravity) * ellipk(np.sin(amplitude_rad / 2.0) ** 2))


def mode_matrices(model: Model, link_inertia: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Mass and stiffness matrices (M [kg m^2], K [N m]), shape (links, links), of a
    planar chain or tree of point masses linearized about hanging straight down, in the
    absolute link angles of ``reference.topology.tree_of`` order."""
    if model.dim != 2:
        raise ValueError(f"model: needs a planar model (d = 2), got d = {model.dim}")
    if model.gravity[0] != 0.0 or not model.gravity[1] < 0.0:
        raise ValueError(f"gravity: {model.gravity.tolist()} must point along -y")
    if np.any(model.wind != 0.0):
        raise ValueError(f"wind: {model.wind.tolist()}: straight down is no equilibrium")
    tree = tree_of(model)
    if isinstance(tree, str):
        raise ValueError(f"model: {tree}")
    system = chain_system(model, tree, link_inertia)
    M = system.B + np.diag(system.inertia)
    K = np.diag(-system.P[:, 1])
    return M, K


def normal_modes(
    model: Model, link_inertia: float = 0.0, *, shapes: bool = False
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Angular frequencies [rad/s], ascending, shape (links,), of the small oscillations
    of a hanging chain or tree of point masses (bobs of ``link_inertia`` [kg m^2] about
    their centres when > 0): the generalized eigenproblem K v = w^2 M v.

    With ``shapes`` also returns the mode shapes, shape (links, links), column k the
    absolute link angles of mode k, M-normalized (v^T M v = 1).
    """
    M, K = mode_matrices(model, link_inertia)
    w2, vecs = eigh(K, M)
    freqs = np.sqrt(w2)
    return (freqs, vecs) if shapes else freqs


def rope_path(model: Model) -> np.ndarray:
    """Particle indices, shape (n,), along a rope joining exactly two pinned particles.

    The rope starts at the lower-indexed pin. Raises ValueError naming what is wrong."""
    n, m = model.particle_count, model.constraint_count
    pins = np.flatnonzero(model.pinned)
    if pins.size != 2:
        raise ValueError(f"model: needs exactly two pinned particles, the model has {pins.size}")
    if m != n - 1:
        raise ValueError(f"model: needs a path ({n - 1} constraints for {n} particles), has {m}")
    if np.any(model.compliance > 0):
        raise ValueError("model: needs rigid links, the model has compliant constraints")
    adj: list[list[int]] = [[] for _ in range(n)]
    for a, b in zip(model.i, model.j, strict=True):
        adj[a].append(int(b))
        adj[b].append(int(a))
    path = [int(pins[0])]
    prev = -1
    while len(path) < n:
        nxt = [q for q in adj[path[-1]] if q != prev]
        if len(nxt) != 1 or nxt[0] in path:
            break
        prev = path[-1]
        path.append(nxt[0])
    if len(path) != n or path[-1] != pins[1] or len(adj[path[-1]]) != 1:
        raise ValueError("model: needs one rope from pin to pin through all the particles")
    return np.array(path, dtype=np.int64)


def _link_lengths(model: Model, path: np.ndarray) -> np.ndarray:
    lookup = {}
    for c, (a, b) in enumerate(zip(model.i, model.j, strict=True)):
        lookup[(int(a), int(b))] = lookup[(int(b), int(a))] = c
    return np.array([model.rest[lookup[(int(a), int(b))]] for a, b in pairwise(path)])


def _walk(start: np.ndarray, t0: np.ndarray, lengths: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """Vertices of a chain whose first link pulls on the start pin with ``t0`` [N]."""
    tension = t0[None, :] - np.concatenate([np.zeros((1, 2)), np.cumsum(forces, 0)])
    unit = tension / np.linalg.norm(tension, axis=1, keepdims=True)
    return start + np.concatenate([np.zeros((1, 2)), np.cumsum(lengths[:, None] * unit, 0)])


def hanging_shape(model: Model) -> np.ndarray:
    """Static equilibrium positions [m], shape (n, 2), of a planar rope pinned at both ends.

    The model must hold exactly two pinned particles joined by one serial path of rigid
    links (lengths = the model's rest lengths) through point masses. Each link's tension
    vector is the first one minus the constant forces (m g + wind) on the bobs before it;
    the first tension (2 unknowns) is solved with scipy.optimize.root so that the chain
    closes on the second pin. Pinned particles keep their places.
    """
    if model.dim != 2:
        raise ValueError(f"model: needs a planar model (d = 2), got d = {model.dim}")
    path = rope_path(model)
    lengths = _link_lengths(model, path)
    a, b = model.positions[path[0]], model.positions[path[-1]]
    chord = float(np.linalg.norm(b - a))
    total = float(lengths.sum())
    if not chord < total:
        raise ValueError(f"model: pins {chord:.6g} m apart, not less than the rope's {total:.6g} m")
    free = path[1:-1]
    forces = model.masses[free, None] * model.gravity[None, :] + model.wind[None, :]
    net = forces.sum(0)
    scale = float(np.linalg.norm(net))
    if not scale > 0:
        raise ValueError("model: no net load on the rope, its hanging shape is undetermined")
    guess = _tension_guess(a, b, lengths, net)

    def residual(t0: np.ndarray) -> np.ndarray:
        return (_walk(a, t0 * scale, lengths, forces)[-1] - b) / total

    sol = root(residual, guess / scale, method="hybr", options={"xtol": 1e-15})
    err = float(np.max(np.abs(residual(sol.x)))) * total
    if not err < 1e-11 * total:
        raise ValueError(f"model: the hanging chain did not close on the pin ({err:.3g} m off)")
    out = np.array(model.positions, dtype=np.float64)
    out[path] = _walk(a, sol.x * scale, lengths, forces)
    out[path[-1]] = b
    return out


def _tension_guess(
    a: np.ndarray, b: np.ndarray, lengths: np.ndarray, net: np.ndarray
) -> np.ndarray:
    """First-link tension [N] of the continuous catenary under the net load ``net``."""
    down = net / np.linalg.norm(net)
    across = np.array([-down[1], down[0]])
    chord = b - a
    if chord @ across < 0:
        across = -across
    span, drop = float(chord @ across), float(chord @ down)
    total = float(lengths.sum())
    weight = float(np.linalg.norm(net))
    if span < 1e-9 * total:
        return -down * weight
    c = _catenary_parameter(span, total, -drop)
    x0 = span / 2.0 - c * np.arctanh(-drop / total)
    slope = np.sinh((0.0 - x0) / c)  # dy/dx of y = c cosh((x - x0)/c), y up = -down
    horizontal = weight / total * c
    return horizontal * (across - slope * down)


def _catenary_parameter(span: float, length: float, rise: float) -> float:
    """Catenary parameter c [m]: sqrt(L^2 - h^2) = 2 c sinh(D / (2 c)), solved with brentq."""
    ratio = np.sqrt(length**2 - rise**2) / span
    if not ratio > 1.0:
        raise ValueError(f"length: {length!r} must exceed the chord (span {span!r}, rise {rise!r})")
    hi = 1.0
    while np.sinh(hi) / hi < ratio:
        hi *= 2.0
    half = brentq(lambda z: np.sinh(z) / z - ratio, 1e-12, hi, xtol=1e-15, rtol=1e-15)
    return span / (2.0 * half)


def catenary(
    span: float,
    length: float,
    arc: Sequence[float] | np.ndarray | None = None,
    *,
    rise: float = 0.0,
) -> np.ndarray:
    """Points [m], shape (k, 2), of the continuous uniform catenary of ``length`` [m]
    hanging from pins at (0, 0) and (span, rise) under gravity along -y, at the arc
    lengths ``arc`` [m] from the first pin (default 101 evenly spaced).

    y = c cosh((x - x0) / c) + y0 with c from sqrt(L^2 - h^2) = 2 c sinh(D / (2 c))
    (brentq) and x0 = D / 2 - c artanh(h / L).
    """
    if not (np.isfinite(span) and span > 0):
        raise ValueError(f"span: {span!r} must be a finite distance > 0 [m]")
    if not (np.isfinite(length) and length > np.hypot(span, rise)):
        chord = float(np.hypot(span, rise))
        raise ValueError(f"length: {length!r} must exceed the pins' distance {chord!r} [m]")
    s = np.linspace(0.0, length, 101) if arc is None else np.asarray(arc, dtype=np.float64)
    c = _catenary_parameter(span, length, rise)
    x0 = span / 2.0 - c * np.arctanh(rise / length)
    u0 = -x0 / c
    u = np.arcsinh(s / c + np.sinh(u0))
    x = x0 + c * u
    y = c * (np.cosh(u) - np.cosh(u0))
    return np.stack([x, y], axis=1)
