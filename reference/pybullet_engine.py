"""pybullet's Featherstone multibody (reduced coordinates) behind the engine protocol.

A planar tree hanging from one pinned particle becomes one multibody: a fixed base at
the root, one revolute link per rod (axis (0, -1, 0), so +q swings toward +x), the link's
centre of mass at its bob, joint angles relative to the parent link. Every default that
changes the physics is switched off (ENGINE_NOTES 3a): velocity motors (they lock the
joints), linear and angular damping (0.04, F = -m d v (1 + |v|)), the 100 rad/s joint
speed clamp, and the shape-derived link inertia (set explicitly, in a changeDynamics call
of its own: combined with other parameters it is silently ignored).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet

from reference.engine import RECORD_EVERY, SUBSTEPS, Setting
from reference.kinematics import link_angles, relative_to_parent
from reference.pybullet_common import BuiltWorld, PlanarTreeBase, to_engine
from reference.topology import Tree
from verlet import Model

# createMultiBody silently truncates beyond 127 links, and the state API holds 128
# coordinates (7 of the base + one per joint): beyond 121 links resetJointState,
# getJointStates and getLinkStates silently read or write wrong values.
MAX_LINKS = 121


@dataclass(frozen=True)
class Multibody:
    """A built multibody. body: pybullet id; links: shape (links,) link indices, in the
    order of ``moving`` (the model particle each link's bob stands for)."""

    body: int
    links: list[int]
    moving: np.ndarray


def build_multibody(
    c,
    model: Model,
    tree: Tree,
    *,
    inertia: float,
    damping: float,
    max_joint_velocity: float,
    motors_off: bool = True,
) -> Multibody:
    """Create the tree as one multibody in client ``c`` and set its t = 0 state.

    inertia: localInertiaDiagonal entry of every link [kg m^2]. damping: linear and
    angular damping of base and links (pybullet's default is 0.04). max_joint_velocity:
    joint speed clamp [rad/s] (pybullet's default is 100). motors_off: give the default
    velocity motors force 0 (left on, they hold the joints still).
    """
    nl = len(tree.order)
    lengths = tree.lengths
    parent_link = tree.parent_link
    link_pos = [[0.0, 0.0, 0.0] if p < 0 else [0.0, 0.0, -float(lengths[p])] for p in parent_link]
    root = to_engine(model.positions[tree.root])
    body = c.createMultiBody(
        baseMass=0,
        baseCollisionShapeIndex=-1,
        baseVisualShapeIndex=-1,
        basePosition=root.tolist(),
        linkMasses=[float(m) for m in model.masses[tree.order]],
        linkCollisionShapeIndices=[-1] * nl,
        linkVisualShapeIndices=[-1] * nl,
        linkPositions=link_pos,
        linkOrientations=[[0.0, 0.0, 0.0, 1.0]] * nl,
        linkInertialFramePositions=[[0.0, 0.0, -float(length)] for length in lengths],
        linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]] * nl,
        linkParentIndices=[int(p) + 1 for p in parent_link],
        linkJointTypes=[pybullet.JOINT_REVOLUTE] * nl,
        linkJointAxis=[[0.0, -1.0, 0.0]] * nl,
    )
    theta, omega = link_angles(model, tree.parent, tree.order)
    q, qdot = relative_to_parent(theta, parent_link), relative_to_parent(omega, parent_link)
    links = list(range(nl))
    c.changeDynamics(body, -1, linearDamping=damping, angularDamping=damping)
    for k in links:
        c.resetJointState(body, k, float(q[k]), float(qdot[k]))
        # a call of its own: with maxJointVelocity or linear/angularDamping in the same
        # changeDynamics call, pybullet silently ignores localInertiaDiagonal
        c.changeDynamics(body, k, localInertiaDiagonal=[inertia] * 3)
        c.changeDynamics(
            body,
            k,
            maxJointVelocity=max_joint_velocity,
            linearDamping=damping,
            angularDamping=damping,
            jointDamping=0.0,
        )
    if motors_off:
        c.setJointMotorControlArray(body, links, pybullet.VELOCITY_CONTROL, forces=[0.0] * nl)
    return Multibody(body=body, links=links, moving=tree.order)


class PybulletEngine(PlanarTreeBase):
    """pybullet multibody: planar trees of rigid links hanging from one pinned particle."""

    name = "pybullet"
    settings_spec = {
        "substeps": SUBSTEPS,
        "iterations": Setting(
            "iterations",
            "int",
            50,
            "numSolverIterations (no effect on a contact-free multibody)",
            low=1,
        ),
        "inertia": Setting(
            "inertia", "float", 1e-9, "localInertiaDiagonal of every link", low=0, unit="kg m^2"
        ),
        "link_damping": Setting(
            "link_damping",
            "float",
            0.0,
            "linearDamping = angularDamping of every link, F = -m d v (1 + |v|); "
            "pybullet's default is 0.04, 0 = none",
            low=0,
        ),
        "max_joint_velocity": Setting(
            "max_joint_velocity",
            "float",
            1e4,
            "joint speed clamp (pybullet's default is 100)",
            low=1e-6,
            unit="rad/s",
        ),
        "record_every": RECORD_EVERY,
    }

    def _tree_reason(self, model: Model, tree: Tree) -> str | None:
        if len(tree.order) > MAX_LINKS:
            return (
                f"at most {MAX_LINKS} links, the model has {len(tree.order)} (createMultiBody "
                "truncates beyond 127 and the state API corrupts beyond 121)"
            )
        return None

    def _build(self, c, model: Model, tree: Tree, settings: dict[str, Any]) -> BuiltWorld:
        mb = build_multibody(
            c,
            model,
            tree,
            inertia=settings["inertia"],
            damping=settings["link_damping"],
            max_joint_velocity=settings["max_joint_velocity"],
        )
        body, links = mb.body, mb.links
        get_states = c.getLinkStates  # bound once: BulletClient builds it on each lookup

        def read() -> np.ndarray:
            # without computeForwardKinematics the link poses are those of the step
            # before, and every sample would lag one step behind the state
            states = get_states(body, links, computeLinkVelocity=1, computeForwardKinematics=1)
            return np.array([s[0] + s[6] for s in states])

        nominal = np.linalg.norm(model.positions[tree.order] - model.positions[tree.parent], axis=1)
        return BuiltWorld(
            moving=mb.moving,
            read=read,
            targets=[(body, link) for link in links],
            wind_at="each bob",
            mapping={"motors": "velocity motors force 0", "jointDamping": 0.0},
            drag=(
                "not expressible: linearDamping is -m d v (1 + |v|) and jointDamping acts on "
                "relative joint rates; run without drag"
                if model.drag > 0
                else "none"
            ),
            info={
                "body": body,
                "links": len(links),
                "length_mismatch": float(np.max(np.abs(nominal - tree.lengths))),
            },
        )
