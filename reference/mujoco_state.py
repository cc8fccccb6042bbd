"""Joint state <-> particle state of MuJoCo's link bodies, planar (hinges) and 3-D (balls).

Axes: a planar model's (x, y) is MuJoCo's (x, z) (hinge axis (0, -1, 0), so +q swings
toward +x); a 3-D model's (x, y, z) is MuJoCo's (x, y, z), gravity passed as it is (the
default (0, 0, -9.81) is MuJoCo's own).

Each link is a body whose frame sits at its parent particle; its bob (a point mass) is at
(0, 0, -L) in that frame. The bodies are built in the t = 0 pose: each body's fixed
orientation relative to its parent (``body_quats``) is the links' relative rotation at
t = 0, so qpos0 (hinge angle 0, ball quaternion identity) *is* the model's starting
configuration. MuJoCo computes the tendon lengths ``tendon_length0`` and the constraint
weights ``*_invweight0`` at qpos0, so the equality constraints of loops are referenced to
the real starting pose, not to every link hanging straight down (where two bobs can
coincide and a tendon has no direction).

A ball joint's qpos is the quaternion (w, x, y, z) of the body relative to its parent's
frame after the fixed body rotation; its qvel is the angular velocity relative to the
parent, expressed in the body's own (rotated) frame. The readout composes these down the
tree with scipy's `Rotation`, vectorized over the recorded samples (no per-sample MuJoCo
call): it is exact kinematics of the recorded qpos/qvel, checked against MuJoCo's own
``xipos`` and body velocities in the tests.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from reference.kinematics import link_angles, relative_to_parent
from reference.stepping import full_state
from verlet import Model

HINGE_AXIS = (0.0, -1.0, 0.0)  # +q swings the bob from -z toward +x
DOWN = np.array([0.0, 0.0, -1.0])  # a bob in its body's frame, per metre of link


def to_mujoco(model: Model, vectors: np.ndarray) -> np.ndarray:
    """Model vectors (..., d) in MuJoCo's axes (..., 3): (x, y) -> (x, 0, y) if d = 2."""
    v = np.asarray(vectors, dtype=np.float64)
    if model.dim == 3:
        return v.copy()
    out = np.zeros((*v.shape[:-1], 3))
    out[..., 0], out[..., 2] = v[..., 0], v[..., 1]
    return out


@dataclass(frozen=True)
class StartPose:
    """The links at t = 0.

    body_quats: shape (links, 4), each body's fixed rotation relative to its parent body
    (w, x, y, z), the link's relative rotation at t = 0. qpos: shape (nq,), qvel: shape
    (nv,) MuJoCo's joint state at t = 0 (qpos = qpos0). angles: shape (links,) planar only,
    the relative link angles at t = 0 [rad] (zeros in 3-D).
    """

    body_quats: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    angles: np.ndarray


def _link_vectors(model: Model, parent: np.ndarray, child: np.ndarray) -> tuple:
    """Link vectors r [m] and relative velocities [m/s] in MuJoCo's axes, (links, 3)."""
    r = model.positions[child] - model.positions[parent]
    v = model.velocities[child] - np.where(
        model.pinned[parent][:, None], 0.0, model.velocities[parent]
    )
    return to_mujoco(model, r), to_mujoco(model, v)


def _from_down(u: np.ndarray) -> Rotation:
    """The smallest rotations taking -z to the unit vectors u (links, 3); a link straight
    up turns by pi about x."""
    axis = np.cross(DOWN, u)
    sin = np.linalg.norm(axis, axis=1)
    angle = np.arctan2(sin, u @ DOWN)
    safe = np.where(sin[:, None] > 0, axis / np.where(sin > 0, sin, 1.0)[:, None], [1.0, 0, 0])
    return Rotation.from_rotvec(safe * angle[:, None])


def start_pose(model: Model, parent: np.ndarray, child: np.ndarray, parent_link: np.ndarray):
    """The StartPose of links joining ``parent`` to ``child`` particles, shape (links,),
    parents before children; parent_link (links,) is -1 for links on a pin."""
    links = len(child)
    if model.dim == 2:
        theta, omega = link_angles(model, parent, child)
        rel, rate = relative_to_parent(theta, parent_link), relative_to_parent(omega, parent_link)
        quats = np.zeros((links, 4))
        quats[:, 0], quats[:, 2] = np.cos(rel / 2), -np.sin(rel / 2)
        return StartPose(quats, np.zeros(links), rate, rel)
    r, v = _link_vectors(model, parent, child)
    length2 = np.einsum("kd,kd->k", r, r)
    absolute = _from_down(r / np.sqrt(length2)[:, None])
    omega = np.cross(r, v) / length2[:, None]
    up = parent_link >= 0
    parent_rot = Rotation.concatenate(
        [absolute[int(p)] if p >= 0 else Rotation.identity() for p in parent_link]
    )
    body = parent_rot.inv() * absolute
    rel_omega = omega - np.where(up[:, None], omega[np.maximum(parent_link, 0)], 0.0)
    qvel = absolute.inv().apply(rel_omega)
    qpos = np.tile([1.0, 0.0, 0.0, 0.0], links)
    return StartPose(body.as_quat(scalar_first=True), qpos, qvel.ravel(), np.zeros(links))


def _down_tree(values: np.ndarray, parent_link: np.ndarray) -> np.ndarray:
    """Each link's value plus those of all its ancestors, shape (k, links, c) like values;
    parent_link (links,) is -1 for a link on a pin and precedes its children."""
    if np.array_equal(parent_link, np.arange(-1, len(parent_link) - 1)):  # a chain
        return np.cumsum(values, axis=1)
    out = values.copy()
    for k, p in enumerate(parent_link):
        if p >= 0:
            out[:, k] += out[:, p]
    return out


def _bases(model: Model, parent: np.ndarray, parent_link: np.ndarray) -> np.ndarray:
    """The pin each link's tree hangs from, in MuJoCo's axes, shape (links, 3)."""
    pin = parent.copy()
    for k, p in enumerate(parent_link):
        if p >= 0:
            pin[k] = pin[p]
    return to_mujoco(model, model.positions[pin])


def _from_mujoco(model: Model, v: np.ndarray) -> np.ndarray:
    return v if model.dim == 3 else v[..., ::2]


def bob_states(
    model: Model,
    pose: StartPose,
    particles: np.ndarray,
    parent: np.ndarray,
    parent_link: np.ndarray,
    lengths: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Positions [m] and velocities [m/s] of every particle, shape (k, n, d), from MuJoCo's
    qpos (k, nq) and qvel (k, nv) of links in body order (particles, parent particles,
    parent_link, lengths [m], each (links,)).

    Planar: a link at absolute angle theta (the sum down from its pin of the t = 0 relative
    angles plus the hinge angles) puts its bob at its parent's + L (sin theta, -cos theta),
    moving at its parent's velocity + L omega (cos theta, sin theta). 3-D: a link turned
    by R (its parent's R, its fixed body rotation, its ball quaternion) puts its bob at its
    parent's + R (0, 0, -L), moving at its parent's velocity + w x R (0, 0, -L), with w its
    parent's angular velocity + R qvel.
    """
    base = _bases(model, parent, parent_link)
    if model.dim == 2:
        absolute = _down_tree(np.stack([qpos + pose.angles, qvel], axis=-1), parent_link)
        theta, omega = absolute[..., 0], absolute[..., 1]
        sin, cos = np.sin(theta), np.cos(theta)
        rel = np.stack(
            [lengths * sin, -lengths * cos, lengths * omega * cos, lengths * omega * sin], -1
        )
        ends = _down_tree(rel, parent_link)
        pos, vel = base[:, ::2] + ends[..., :2], ends[..., 2:]
        return full_state(model, particles, pos, vel)
    k, links = len(qpos), len(particles)
    pos, vel, spin = np.empty((k, links, 3)), np.empty((k, links, 3)), np.empty((k, links, 3))
    rotations: list[Rotation] = []
    body = Rotation.from_quat(pose.body_quats, scalar_first=True)
    for b in range(links):
        joint = Rotation.from_quat(qpos[:, 4 * b : 4 * b + 4], scalar_first=True)
        rot = body[b] * joint
        p = int(parent_link[b])
        if p >= 0:
            rot = rotations[p] * rot
        rotations.append(rot)
        arm = rot.apply(DOWN * lengths[b])
        spin[:, b] = rot.apply(qvel[:, 3 * b : 3 * b + 3]) + (spin[:, p] if p >= 0 else 0.0)
        pos[:, b] = arm + (pos[:, p] if p >= 0 else base[b])
        vel[:, b] = np.cross(spin[:, b], arm) + (vel[:, p] if p >= 0 else 0.0)
    return full_state(model, particles, pos, vel)
