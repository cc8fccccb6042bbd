"""pybullet's Featherstone multibody (reduced coordinates) behind the engine protocol.

A model becomes one multibody with a fixed base at its first pin: a spanning tree of links
through the moving particles (`reference.topology.skeleton_of`), each link's centre of
mass at its bob, joints relative to the parent link: revolute about (0, -1, 0) in a
planar model (x-z plane, so +q swings toward +x), ball joints (JOINT_SPHERICAL) in 3-D,
where the model's axes are pybullet's and gravity is the model's vector. Every other
constraint (a loop of the cloth, the rope's second pin) is a closing rod: one more link,
hanging from one end's bob with its centre of mass at the rod's far end, which a
point-to-point constraint (JOINT_POINT2POINT) joins to the far particle's bob, or to the
world at a pin. A particle at the tip of k rods shares its mass equally among its bob and
those k tips (held together, they are its point mass); a rod ending on a pin carries its
carrier's mass there (held still, it moves nothing). The tree's links are exact; the
point-to-point constraints are solved iteratively (``iterations``, global ``erp``) and
are soft.

Every default that changes the physics is switched off (ENGINE_NOTES 3a): velocity motors
(they lock revolute joints), linear and angular damping (0.04, F = -m d v (1 + |v|)), the
100 rad/s joint speed clamp, and the shape-derived link inertia (set explicitly, in a
changeDynamics call of its own: combined with other parameters it is silently ignored).
Traps of this adapter's own, each handled and tested:
- a ball joint's default motor is a position motor that pulls the joint back to its rest
  orientation (a released 3-D pendulum hangs straight within 1 s); VELOCITY_CONTROL is an
  illegal mode for it and TORQUE_CONTROL with force 0 leaves the motor on: only
  setJointMotorControlMultiDof(POSITION_CONTROL, force=[0]) frees it;
- ball-joint rates (resetJointStateMultiDof) are the angular velocity relative to the
  parent, in the child link's frame (`reference.link_frames`);
- createMultiBody numbers the links depth-first whatever order they are given in (a
  branching tree's links come back under other numbers): they are passed in that order;
- the state API holds 121 revolute links, and 40 ball-joint links (getLinkStates reads
  link 0 wrong from 41; getJointStatesMultiDof returns nothing from 32);
- a point-to-point constraint's maxForce defaults to 500 N (ENGINE_NOTES 3b): 1e9.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet

from reference.engine import RECORD_EVERY, SUBSTEPS, Setting
from reference.kinematics import link_angles, relative_to_parent
from reference.link_frames import ball_joint_state, link_motion
from reference.pybullet_common import BuiltWorld, LinksBase, to_engine
from reference.topology import Skeleton, skeleton_of
from verlet import Model

# createMultiBody silently truncates beyond 127 links, and the state API holds 128
# coordinates (7 of the base + one per joint): beyond 121 revolute links resetJointState,
# getJointStates and getLinkStates silently read or write wrong values.
MAX_LINKS = 121
# Ball joints (3 rates each): getJointStatesMultiDof returns nothing beyond 31 links, and
# from 41 links getLinkStates reads link 0 (then more) in the wrong place; the adapter
# reads links only, so 40 holds (tests: test_ball_joint_state_api_fails_beyond_the_cap).
MAX_BALL_LINKS = 40
MAX_FORCE = 1e9  # [N] of a closing rod's point-to-point; pybullet's default 500 N gives way
FREE_QUATERNION = [0.0, 0.0, 0.0, 1.0]  # a ball motor's target: only its force (0) matters


@dataclass(frozen=True)
class Multibody:
    """A built multibody. body: pybullet id; links: shape (moving,) link indices of the
    bobs, in the order of ``moving`` (the model particle each link's bob stands for);
    rods: the link index of each closing rod (`Skeleton` order); constraints: the
    point-to-point constraint id that closes each rod; masses: shape (links,) [kg] of
    every link in pybullet's numbering (the bobs' and rods' shares of the particle masses)."""

    body: int
    links: list[int]
    moving: np.ndarray
    rods: list[int]
    constraints: list[int]
    masses: np.ndarray


def link_masses(model: Model, skeleton: Skeleton) -> np.ndarray:
    """Mass [kg] of every link, shape (tree links + rods,): a particle at the tip of k
    closing rods shares its mass equally among its bob and those k rod tips (held
    together, they are the particle's point mass); a rod ending on a pin has its
    carrier's mass there (held still, it moves nothing; a mass of the bobs' scale keeps
    the solve well conditioned)."""
    tree = skeleton.tree
    moving_tips = skeleton.tip[~model.pinned[skeleton.tip]]
    shares = 1 + np.bincount(moving_tips, minlength=model.particle_count)
    bob = model.masses[tree.order] / shares[tree.order]
    at_pin = model.pinned[skeleton.tip]
    rod = np.where(
        at_pin,
        model.masses[skeleton.carrier],
        model.masses[skeleton.tip] / shares[skeleton.tip],
    )
    return np.concatenate([bob, rod])


def depth_first(parent_link: np.ndarray) -> np.ndarray:
    """Link indices in depth-first preorder, children in index order, shape (links,).
    parent_link: shape (links,), each link's parent link, -1 on the base."""
    children: list[list[int]] = [[] for _ in range(len(parent_link) + 1)]
    for k, p in enumerate(parent_link.tolist()):
        children[p + 1].append(k)
    out: list[int] = []
    stack = children[0][::-1]
    while stack:
        k = stack.pop()
        out.append(k)
        stack.extend(children[k + 1][::-1])
    return np.array(out, dtype=np.int64)


def build_multibody(
    c,
    model: Model,
    skeleton: Skeleton,
    *,
    inertia: float = 1e-9,
    damping: float = 0.0,
    max_joint_velocity: float = 1e4,
    motors_off: bool = True,
) -> Multibody:
    """Create the skeleton as one multibody in client ``c`` and set its t = 0 state.

    Links: the tree's (joint at the parent's bob, centre of mass at the link's own bob),
    then one per closing rod, hanging from its carrier's bob with its centre of mass at
    the rod's tip, which a point-to-point constraint joins to the tip particle's bob (or
    to the world at a pin). Joints: revolute about (0, -1, 0) in a planar model (x-z
    plane), ball joints in 3-D. inertia: localInertiaDiagonal entry of every link
    [kg m^2]. damping: linear and angular damping of base and links (pybullet's default
    is 0.04). max_joint_velocity: joint speed clamp [rad/s] (pybullet's default is 100).
    The defaults are the engine's settings' defaults.
    motors_off: give the default motors force 0 (left on, a revolute joint's velocity
    motor holds it still and a ball joint's position motor pulls it back to rest).
    """
    tree = skeleton.tree
    nt, nr = len(tree.order), len(skeleton.closing)
    nl = nt + nr
    link_of = np.full(model.particle_count, -1)
    link_of[tree.order] = np.arange(nt)
    up = np.concatenate([tree.parent_link, link_of[skeleton.carrier]])
    # pybullet numbers the links of createMultiBody depth-first whatever the order given:
    # pass them in that order, so that the numbers are ours
    order = depth_first(up)
    index = np.empty(nl, dtype=np.int64)
    index[order] = np.arange(nl)
    parent_link = np.where(up[order] >= 0, index[np.maximum(up[order], 0)], -1)
    parent = np.concatenate([tree.parent, skeleton.carrier])[order]
    child = np.concatenate([tree.order, skeleton.tip])[order]
    lengths = np.concatenate([tree.lengths, skeleton.lengths])[order]
    masses = link_masses(model, skeleton)[order]
    bobs, rods = index[:nt], index[nt:]
    planar = model.dim == 2
    link_pos = [[0.0, 0.0, 0.0] if p < 0 else [0.0, 0.0, -float(lengths[p])] for p in parent_link]
    pos = to_engine(model.positions)
    joint = pybullet.JOINT_REVOLUTE if planar else pybullet.JOINT_SPHERICAL
    body = c.createMultiBody(
        baseMass=0,
        baseCollisionShapeIndex=-1,
        baseVisualShapeIndex=-1,
        basePosition=pos[tree.root].tolist(),
        linkMasses=masses.tolist(),
        linkCollisionShapeIndices=[-1] * nl,
        linkVisualShapeIndices=[-1] * nl,
        linkPositions=link_pos,
        linkOrientations=[[0.0, 0.0, 0.0, 1.0]] * nl,
        linkInertialFramePositions=[[0.0, 0.0, -float(length)] for length in lengths],
        linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]] * nl,
        linkParentIndices=[int(p) + 1 for p in parent_link],
        linkJointTypes=[joint] * nl,
        linkJointAxis=[[0.0, -1.0, 0.0] if planar else [0.0, 0.0, 1.0]] * nl,
    )
    links = list(range(nl))
    parents = [c.getJointInfo(body, k)[16] for k in links]
    if parents != parent_link.tolist():  # the depth-first numbering did not hold
        raise RuntimeError(f"pybullet numbered the links' parents {parents}")
    c.changeDynamics(body, -1, linearDamping=damping, angularDamping=damping)
    if planar:
        theta, omega = link_angles(model, parent, child)
        q, qdot = relative_to_parent(theta, parent_link), relative_to_parent(omega, parent_link)
        for k in links:
            c.resetJointState(body, k, float(q[k]), float(qdot[k]))
    else:
        rotations, omega = link_motion(model, parent, child)
        quat, rate = ball_joint_state(rotations, omega, parent_link)
        for k in links:
            c.resetJointStateMultiDof(body, k, quat[k].tolist(), rate[k].tolist())
    for k in links:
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
    if motors_off and planar:
        c.setJointMotorControlArray(body, links, pybullet.VELOCITY_CONTROL, forces=[0.0] * nl)
    elif motors_off:
        # a ball joint has no velocity motor (VELOCITY_CONTROL is an illegal mode) and
        # TORQUE_CONTROL leaves its position motor on: only a position motor of force 0
        # frees it (its first force entry is the limit of all three axes)
        for k in links:
            c.setJointMotorControlMultiDof(
                body, k, pybullet.POSITION_CONTROL, targetPosition=FREE_QUATERNION, force=[0.0]
            )
    constraints = []
    for r in range(nr):
        tip = int(skeleton.tip[r])
        at_pin = bool(model.pinned[tip])
        con = c.createConstraint(
            body,
            int(rods[r]),
            -1 if at_pin else body,
            -1 if at_pin else int(bobs[link_of[tip]]),
            pybullet.JOINT_POINT2POINT,
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],  # the rod link's centre of mass: its tip
            pos[tip].tolist() if at_pin else [0.0, 0.0, 0.0],
        )
        c.changeConstraint(con, maxForce=MAX_FORCE)
        constraints.append(con)
    return Multibody(
        body=body,
        links=bobs.tolist(),
        moving=tree.order,
        rods=rods.tolist(),
        constraints=constraints,
        masses=masses,
    )


class PybulletEngine(LinksBase):
    """pybullet multibody: a spanning tree of rigid links from one pin (revolute joints in
    a planar model, ball joints in 3-D), loops and further pins closed by point-to-point
    rods."""

    name = "pybullet"
    dims = (2, 3)
    settings_spec = {
        "substeps": SUBSTEPS,
        "iterations": Setting(
            "iterations",
            "int",
            50,
            "numSolverIterations: solves the closing rods' point-to-point constraints "
            "(no effect on a tree)",
            low=1,
        ),
        "erp": Setting(
            "erp",
            "float",
            0.8,
            "global error reduction of the closing rods (pybullet's default 0.2: 3.4x the "
            "hanging rope's strain of 0.8; no effect on a tree)",
            low=0,
            high=1,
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

    def _unsupported_reason(self, model: Model) -> str | None:
        skeleton = skeleton_of(model)
        if isinstance(skeleton, str):
            return skeleton
        links = len(skeleton.tree.order) + len(skeleton.closing)
        if len(skeleton.tree.order) == 0:
            return "needs a moving particle on a link, the model has none"
        if model.dim == 2 and links > MAX_LINKS:
            return (
                f"at most {MAX_LINKS} links (tree links + closing rods), the model needs "
                f"{links} (createMultiBody truncates beyond 127 and the state API corrupts "
                "beyond 121)"
            )
        if model.dim == 3 and links > MAX_BALL_LINKS:
            return (
                f"at most {MAX_BALL_LINKS} ball-joint links (tree links + closing rods), the "
                f"model needs {links} (getLinkStates reads link 0 wrong from 41)"
            )
        return None

    def _build(self, c, model: Model, settings: dict[str, Any]) -> BuiltWorld:
        skeleton = skeleton_of(model)
        assert not isinstance(skeleton, str)  # simulate checked _unsupported_reason
        mb = build_multibody(
            c,
            model,
            skeleton,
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

        tree = skeleton.tree
        parent = np.concatenate([tree.parent, skeleton.carrier])
        child = np.concatenate([tree.order, skeleton.tip])
        lengths = np.concatenate([tree.lengths, skeleton.lengths])
        nominal = np.linalg.norm(model.positions[child] - model.positions[parent], axis=1)
        closing = len(mb.rods)
        return BuiltWorld(
            moving=mb.moving,
            read=read,
            targets=[(body, link) for link in links],
            wind_at="each bob",
            mapping={
                "joints": "revolute about (0, -1, 0)" if model.dim == 2 else "spherical",
                "motors": (
                    "velocity motors force 0"
                    if model.dim == 2
                    else "ball position motors force 0 (setJointMotorControlMultiDof)"
                ),
                "jointDamping": 0.0,
                "closing_rods": closing,
                **({"maxForce": MAX_FORCE} if closing else {}),
            },
            drag=(
                "applyExternalForce -m drag v at each bob every substep (explicit; "
                "linearDamping is -m d v (1 + |v|) and jointDamping acts on joint rates)"
                if model.drag > 0
                else "none"
            ),
            drag_masses=model.masses[mb.moving],
            info={
                "body": body,
                "links": len(links) + closing,
                "bobs": list(links),
                "rods": list(mb.rods),
                "constraints": list(mb.constraints),
                "length_mismatch": float(np.max(np.abs(nominal - lengths))),
            },
        )
