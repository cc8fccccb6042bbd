"""Helpers that build the common shapes as `Model`s: pendulum chains and cloth grids."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from verlet.model import Model


def chain(
    angles: Sequence[float],
    lengths: Sequence[float] | float,
    masses: Sequence[float] | float,
    *,
    pivot: Sequence[float] = (0.0, 0.0),
    angular_velocities: Sequence[float] | None = None,
    gravity: float = 9.81,
    drag: float = 0.0,
    name: str = "chain",
) -> Model:
    """A planar serial chain hanging from a pinned pivot (particle 0).

    angles: absolute angle of each link from straight down [rad], shape (links,);
        positive swings toward +x. lengths [m], masses [kg] of the bobs: scalars or
        one per link. angular_velocities: absolute dtheta/dt of each link [rad/s].
    Particle k + 1 is the bob at the end of link k; constraints join k to k + 1.
    """
    th = np.asarray(angles, dtype=float).reshape(-1)
    nl = th.size
    ls = np.broadcast_to(np.asarray(lengths, dtype=float), (nl,))
    ms = np.broadcast_to(np.asarray(masses, dtype=float), (nl,))
    om = np.zeros(nl) if angular_velocities is None else np.asarray(angular_velocities, float)
    steps = np.stack([ls * np.sin(th), -ls * np.cos(th)], axis=1)
    dsteps = np.stack([ls * np.cos(th) * om, ls * np.sin(th) * om], axis=1)
    pos = np.vstack([np.asarray(pivot, float)[None, :], np.asarray(pivot) + np.cumsum(steps, 0)])
    vel = np.vstack([np.zeros((1, 2)), np.cumsum(dsteps, 0)])
    return Model(
        positions=pos,
        velocities=vel,
        masses=np.concatenate([[np.inf], ms]),
        i=np.arange(nl),
        j=np.arange(1, nl + 1),
        rest=ls.copy(),
        gravity=(0.0, -gravity),
        drag=drag,
        name=name,
    )


def grid(
    width: int,
    height: int,
    spacing: float,
    mass: float,
    *,
    pinned: Sequence[int] = (),
    plane: str = "xy",
    shear: bool = False,
    gravity: float = 9.81,
    wind: Sequence[float] | None = None,
    drag: float = 0.0,
    name: str = "cloth",
) -> Model:
    """A width x height net of particles with structural (and optional shear) constraints.

    Particle p = r * width + c sits at column c, row r (row 0 on top). plane ``xy``
    gives a planar (d = 2) net hanging in the gravity plane; ``xz`` a 3-D sheet lying
    horizontal (d = 3, gravity -z). pinned: particle indices held fixed.
    wind: constant force per particle [N], shape (d,).
    """
    cols, rows = np.meshgrid(np.arange(width), np.arange(height))
    cols = cols.ravel().astype(float) * spacing
    rows = rows.ravel().astype(float) * spacing
    if plane == "xy":
        pos = np.stack([cols, -rows], axis=1)
        g = (0.0, -gravity)
    elif plane == "xz":
        pos = np.stack([cols, rows, np.zeros_like(cols)], axis=1)
        g = (0.0, 0.0, -gravity)
    else:
        raise ValueError(f"plane: {plane!r} is not one of xy, xz")
    idx = np.arange(width * height).reshape(height, width)
    pairs = [
        np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], 1),
        np.stack([idx[:-1, :].ravel(), idx[1:, :].ravel()], 1),
    ]
    if shear:
        pairs.append(np.stack([idx[:-1, :-1].ravel(), idx[1:, 1:].ravel()], 1))
        pairs.append(np.stack([idx[:-1, 1:].ravel(), idx[1:, :-1].ravel()], 1))
    ij = np.concatenate(pairs)
    masses = np.full(width * height, float(mass))
    masses[list(pinned)] = np.inf
    return Model(
        positions=pos,
        masses=masses,
        i=ij[:, 0],
        j=ij[:, 1],
        gravity=g,
        wind=wind,
        drag=drag,
        name=name,
    )
