"""Planar link kinematics at t = 0, and whether the model's state is one of rigid links.

A link joins a parent particle to a child particle. Its absolute angle theta is measured
from straight down (-y), positive toward +x: theta = atan2(dx, -dy). Reduced-coordinate
engines (exact, pybullet multibody, MuJoCo) and the p2p rope start from these angles.
"""

from __future__ import annotations

import numpy as np

from verlet import Model

# Relative tolerance of the rigid-state checks. Float64 positions of size |x| give a link
# of length l a length error of about eps |x| / l and its relative velocity a radial part
# of about eps |v| / |v_rel|; 1e-9 admits ratios up to ~4e6 (a 1 mm link 4 km from the
# origin), while a model that really stretches or slides a link is off by far more.
RIGID_TOLERANCE = 1e-9


def _link_vectors(
    model: Model, parent: np.ndarray, child: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Each link's vector r = child - parent [m] and the child's velocity relative to its
    parent [m/s] (a pinned parent counts as at rest), both shape (links, d), at t = 0."""
    r = model.positions[child] - model.positions[parent]
    v = model.velocities[child] - np.where(
        model.pinned[parent][:, None], 0.0, model.velocities[parent]
    )
    return r, v


def _worst_beyond_tolerance(relative: np.ndarray) -> int | None:
    """Index of the largest of ``relative`` (links,) errors if it exceeds RIGID_TOLERANCE,
    else None."""
    if relative.size == 0 or relative.max() <= RIGID_TOLERANCE:
        return None
    return int(np.argmax(relative))


def link_angles(
    model: Model, parent: np.ndarray, child: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Absolute angle and angular velocity of planar links at t = 0.

    parent, child: shape (links,) particle indices. Returns theta (links,) [rad] from
    straight down, positive toward +x, and omega (links,) [rad/s] = (r x v_rel) / |r|^2
    (a pinned parent counts as at rest).
    """
    r, v = _link_vectors(model, parent, child)
    theta = np.arctan2(r[:, 0], -r[:, 1])
    omega = (r[:, 0] * v[:, 1] - r[:, 1] * v[:, 0]) / np.einsum("kd,kd->k", r, r)
    return theta, omega


def relative_to_parent(values: np.ndarray, parent_link: np.ndarray) -> np.ndarray:
    """Joint coordinates from absolute link values, shape (links,): each link's value minus
    its parent link's (parent_link -1: a link on the root keeps its own)."""
    up = parent_link >= 0
    return values - np.where(up, values[np.maximum(parent_link, 0)], 0.0)


def stretched_reason(model: Model, i: np.ndarray, j: np.ndarray, rest: np.ndarray) -> str | None:
    """Why the t = 0 distances of particle pairs (i, j) are not their rest lengths [m]
    (relative RIGID_TOLERANCE), naming the first pair off; None when they are."""
    d = np.linalg.norm(model.positions[j] - model.positions[i], axis=1)
    k = _worst_beyond_tolerance(np.abs(d - rest) / rest)
    if k is None:
        return None
    return (
        f"needs initial lengths equal to rest: particles {int(i[k])}-{int(j[k])} are "
        f"{float(d[k])!r} m apart, rest {float(rest[k])!r} m"
    )


def sliding_reason(model: Model, parent: np.ndarray, child: np.ndarray) -> str | None:
    """Why the t = 0 velocities do not keep the links' lengths: the first child that moves
    along its link (radial speed over the relative speed above RIGID_TOLERANCE)."""
    r, v = _link_vectors(model, parent, child)
    radial = np.einsum("kd,kd->k", r, v) / np.linalg.norm(r, axis=1)
    speed = np.linalg.norm(v, axis=1)
    share = np.where(speed > 0, np.abs(radial) / np.where(speed > 0, speed, 1.0), 0.0)
    k = _worst_beyond_tolerance(share)
    if k is None:
        return None
    return (
        f"needs initial velocities that keep link lengths: particle {int(child[k])} moves "
        f"along its link at {float(radial[k])!r} m/s"
    )


def rigid_reason(
    model: Model, parent: np.ndarray, child: np.ndarray, rest: np.ndarray
) -> str | None:
    """Why the t = 0 state is not one of rigid links (stretched or sliding), or None."""
    return stretched_reason(model, parent, child, rest) or sliding_reason(model, parent, child)
