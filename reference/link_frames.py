"""3-D link frames at t = 0: the rotation of each link, its angular velocity, and the joint
coordinates of ball joints relative to the parent link.

A link joins a parent particle to a child particle. Its frame is the minimal rotation
taking the frame's -z axis onto the rod (parent to child); a rod pointing straight up
(+z) turns about +x. The angular velocity is the one that moves the child relative to its
parent without spinning about the rod, w = r x v_rel / |r|^2 (a pinned parent counts as at
rest). Quaternions are scipy's (x, y, z, w), the order pybullet takes.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from verlet import Model

DOWN = np.array([0.0, 0.0, -1.0])  # the rod's direction in its link's own frame


def link_rotations(directions: np.ndarray) -> Rotation:
    """Rotations (links,) taking DOWN onto each of ``directions`` (links, 3), any length
    > 0: about DOWN x u by the angle between them (about +x for u along +z)."""
    u = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    axis = np.cross(DOWN, u)
    sin = np.linalg.norm(axis, axis=1)
    angle = np.arctan2(sin, u @ DOWN)
    unit = np.where(sin[:, None] > 0, axis / np.where(sin > 0, sin, 1.0)[:, None], [1.0, 0.0, 0.0])
    return Rotation.from_rotvec(unit * angle[:, None])


def link_motion(model: Model, parent: np.ndarray, child: np.ndarray) -> tuple[Rotation, np.ndarray]:
    """Each link's rotation (links,) and angular velocity (links, 3) [rad/s] at t = 0.

    parent, child: shape (links,) particle indices of a 3-D model.
    """
    r = model.positions[child] - model.positions[parent]
    v = model.velocities[child] - np.where(
        model.pinned[parent][:, None], 0.0, model.velocities[parent]
    )
    omega = np.cross(r, v) / np.einsum("kd,kd->k", r, r)[:, None]
    return link_rotations(r), omega


def ball_joint_state(
    rotations: Rotation, omega: np.ndarray, parent_link: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Ball-joint coordinates of links with absolute ``rotations`` (links,) and angular
    velocities ``omega`` (links, 3) [rad/s]: the quaternion of each link relative to its
    parent link (links, 4), and the relative angular velocity in the link's own frame
    (links, 3) [rad/s]. parent_link: shape (links,), -1 for a link on the fixed base."""
    up = parent_link >= 0
    above = np.maximum(parent_link, 0)
    base = Rotation.identity(len(parent_link))
    parent_rot = Rotation.concatenate([base, rotations])[np.where(up, above + len(up), 0)]
    relative = parent_rot.inv() * rotations
    rate = omega - np.where(up[:, None], omega[above], 0.0)
    return relative.as_quat(), rotations.inv().apply(rate)
