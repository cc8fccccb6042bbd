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
    parents before children; parent_link (links,) is -1 for links on a pin. A parent of -1
    marks a free root: ``child`` on slide joints along the model's axes (qpos 0, qvel its
    velocity), turned by nothing."""
    links = len(child)
    link = parent >= 0
    quats = np.tile([1.0, 0.0, 0.0, 0.0], (links, 1))
    moving = to_mujoco(model, model.velocities[child])
    if model.dim == 2:
        theta, omega = np.zeros(links), np.zeros(links)
        theta[link], omega[link] = link_angles(model, parent[link], child[link])
        rel, rate = relative_to_parent(theta, parent_link), relative_to_parent(omega, parent_link)
        quats[link, 0], quats[link, 2] = np.cos(rel[link] / 2), -np.sin(rel[link] / 2)
        qpos = [np.zeros(1) if up else np.zeros(2) for up in link]
        qvel = [rate[b : b + 1] if up else moving[b, ::2] for b, up in enumerate(link)]
        return StartPose(quats, np.concatenate(qpos), np.concatenate(qvel), np.where(link, rel, 0))
    turned, omega = quats.copy(), np.zeros((links, 3))
    if link.any():
        r, v = _link_vectors(model, parent[link], child[link])
        length2 = np.einsum("kd,kd->k", r, r)
        turned[link] = _from_down(r / np.sqrt(length2)[:, None]).as_quat(scalar_first=True)
        omega[link] = np.cross(r, v) / length2[:, None]
    absolute = Rotation.from_quat(turned, scalar_first=True)
    up = parent_link >= 0
    parent_rot = Rotation.concatenate(
        [absolute[int(p)] if p >= 0 else Rotation.identity() for p in parent_link]
    )
    body = parent_rot.inv() * absolute
    rel_omega = omega - np.where(up[:, None], omega[np.maximum(parent_link, 0)], 0.0)
    ball = absolute.inv().apply(rel_omega)
    qpos = [np.array([1.0, 0.0, 0.0, 0.0]) if up else np.zeros(3) for up in link]
    qvel = [ball[b] if up else moving[b] for b, up in enumerate(link)]
    return StartPose(
        body.as_quat(scalar_first=True), np.concatenate(qpos), np.concatenate(qvel), np.zeros(links)
    )


def joint_addresses(model: Model, free_root: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each body's first qpos and qvel column, shapes (links,): a hinge takes 1 and 1, a
    ball 4 and 3, a free root d and d (its slide joints), in body order."""
    link_q, link_v = (1, 1) if model.dim == 2 else (4, 3)
    nq = np.where(free_root, model.dim, link_q)
    nv = np.where(free_root, model.dim, link_v)
    return np.cumsum(nq) - nq, np.cumsum(nv) - nv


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


def _bases(
    model: Model, particles: np.ndarray, parent: np.ndarray, parent_link: np.ndarray
) -> np.ndarray:
    """Where each link's tree is anchored at t = 0, in MuJoCo's axes, shape (links, 3): its
    pin, or its free root's starting position."""
    anchor = np.where(parent >= 0, parent, particles)
    for k, p in enumerate(parent_link):
        if p >= 0:
            anchor[k] = anchor[p]
    return to_mujoco(model, model.positions[anchor])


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

    A free root moves by its slide joints; the links below it hang from where it is.
    Planar: a link at absolute angle theta (the sum down from its pin of the t = 0 relative
    angles plus the hinge angles) puts its bob at its parent's + L (sin theta, -cos theta),
    moving at its parent's velocity + L omega (cos theta, sin theta). 3-D: a link turned
    by R (its parent's R, its fixed body rotation, its ball quaternion) puts its bob at its
    parent's + R (0, 0, -L), moving at its parent's velocity + w x R (0, 0, -L), with w its
    parent's angular velocity + R qvel.
    """
    base = _bases(model, particles, parent, parent_link)
    free = parent < 0
    qadr, vadr = joint_addresses(model, free)
    d, k, links = model.dim, len(qpos), len(particles)
    # a free root's slide joints: its displacement from t = 0 and its velocity (k, r, d)
    slid = qpos[:, qadr[free, None] + np.arange(d)]
    sliding = qvel[:, vadr[free, None] + np.arange(d)]
    if d == 2:
        turn, rate = np.zeros((k, links)), np.zeros((k, links))
        turn[:, ~free], rate[:, ~free] = qpos[:, qadr[~free]], qvel[:, vadr[~free]]
        absolute = _down_tree(np.stack([turn + pose.angles, rate], axis=-1), parent_link)
        theta, omega = absolute[..., 0], absolute[..., 1]
        sin, cos = np.sin(theta), np.cos(theta)
        rel = np.stack(
            [lengths * sin, -lengths * cos, lengths * omega * cos, lengths * omega * sin], -1
        )
        rel[:, free] += np.concatenate([slid, sliding], axis=-1)
        ends = _down_tree(rel, parent_link)
        pos, vel = base[:, ::2] + ends[..., :2], ends[..., 2:]
        return full_state(model, particles, pos, vel)
    pos, vel, spin = np.empty((k, links, 3)), np.empty((k, links, 3)), np.zeros((k, links, 3))
    rotations: list[Rotation] = []
    body = Rotation.from_quat(pose.body_quats, scalar_first=True)
    slot = np.cumsum(free) - 1
    for b in range(links):
        p = int(parent_link[b])
        if free[b]:
            rotations.append(Rotation.identity(k))
            pos[:, b], vel[:, b] = base[b] + slid[:, slot[b]], sliding[:, slot[b]]
            continue
        joint = Rotation.from_quat(qpos[:, qadr[b] : qadr[b] + 4], scalar_first=True)
        rot = body[b] * joint
        if p >= 0:
            rot = rotations[p] * rot
        rotations.append(rot)
        arm = rot.apply(DOWN * lengths[b])
        spin[:, b] = rot.apply(qvel[:, vadr[b] : vadr[b] + 3]) + (spin[:, p] if p >= 0 else 0.0)
        pos[:, b] = arm + (pos[:, p] if p >= 0 else base[b])
        vel[:, b] = np.cross(spin[:, b], arm) + (vel[:, p] if p >= 0 else 0.0)
    return full_state(model, particles, pos, vel)
