"""pybullet's Featherstone multibody (reduced coordinates) behind the engine protocol.

A model becomes one multibody per pin, each with its fixed base at the pin (and more
where a tree exceeds pybullet's link cap, below): a spanning forest of link trees grown
together from the pins through the moving particles
(`reference.topology.skeleton_of`), each link's centre of mass at its bob, joints relative
to the parent link: revolute about (0, -1, 0) in a planar model (x-z plane, so +q swings
toward +x), ball joints (JOINT_SPHERICAL) in 3-D, where the model's axes are pybullet's
and gravity is the model's vector. Every other constraint (a loop of the cloth, where the
hanging rope's two trees meet, a rod onto a pin) is a closing rod: one more link, hanging
from one end's bob with its centre of mass at the rod's far end, which a point-to-point
constraint (JOINT_POINT2POINT) joins to the far particle's bob (in any multibody), or to
the world at a pin. A point-to-point joins two points; a distance between two bobs needs
the rod between them, so the rod is a rigid link and only its end is left to the
constraint. A particle at the tip of k rods shares its mass equally among its bob and
those k tips (held together, they are its point mass); a rod ending on a pin carries its
carrier's mass there (held still, it moves nothing). The trees' links are exact; the
point-to-point constraints are solved iteratively (``iterations``, global ``erp``) and
give way while things move fast (largest strain at 1/240 s: hanging rope 8.3e-3, cloth
1.0e-3, 3-D cloth 1.8e-2; at rest 1e-10). Of the solver's parameters only those two
matter: contactERP, frictionERP, globalCFM (1e-6), useSplitImpulse and
solverResidualThreshold (1e-12 vs the default) leave the 3-D cloth's and the rope's
strain as it is (measured), and numNonContactInnerIterations k acts as k times the
iterations. Drag is the force -m drag v at each bob, from the state at the start of each
substep.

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
  link 0 wrong from 41; getJointStatesMultiDof returns nothing from 32), per multibody:
  a tree per pin keeps the 3-D cloth (60 links) at 29 and 31 per multibody, and a
  deeper tree is cut into pieces under the cap, each a multibody whose floating base is
  a particle (its mass share, no turning: every force on it acts at its centre), joined
  by closing rods where it was cut. Only more than the cap of links on one particle is
  refused. A 1000-link chain runs as 9 multibodies (at 1/3840 s: strain 2.7e-4, energy
  drift 4e-5 J in 1 s, 136 s of stepping per simulated second on this machine);
- a point-to-point constraint's maxForce defaults to 500 N (ENGINE_NOTES 3b): 1e9.

Inequality constraints (kinds min / max, `verlet.limits`), planar models only: the
skeleton is grown from the model's equalities (`reference.topology.equalities`), and a
min / max distance r between particles a and c that are the parent and a child of one
moving joint particle b of a tree (links a-b and b-c) is a range of the angle q of c's
revolute joint (`joint_limits`): |a - c|^2 = l1^2 + l2^2 - 2 l1 l2 cos(phi), phi the angle
at b and |q| = pi - phi (q = 0 straight, either sign a fold); a min is |q| <= pi - phi_r,
a max |q| >= pi - phi_r (a range about the fold, q = pi: a revolute angle is not wrapped,
so the range is the one holding the start angle). It is set with changeDynamics
(jointLowerLimit, jointUpperLimit, jointLimitForce 1e9) on c's link: Bullet's
btMultiBodyJointLimitConstraint, a one-sided row made only once the joint is past its
bound, stopping it at the velocity level (inelastic, as the truth's stop), plus the
global erp's positional term, erp x pierce / dt left in the velocity: a rebound the truth
does not have. Measured at 1/240 s, a two-link pendulum folding onto a min pierces it by
6.9e-3 of it (up to a step's travel) and over 0.5 s is 2.3e-2 m from the truth at erp 0,
4.5e-2 m at 0.2, 1.9e-1 m at the default 0.8; the ragdoll (limits 0.9) is 1.9e-2 m from
its truth over 0.5 s and its closest pair 0.989 of its minimum over 2 s (pymunk and
MuJoCo the same to 1e-3). A bound the two links always keep is left out. Refused per
model: a pair not of that form (siblings, two joints apart, across a pin or a cut
piece's floating root), a bound the links cannot reach or the start pose breaks, and any
limit in 3-D (the angle between two links at a ball joint is a cone, not one joint
coordinate that those limits bound).

A timeline of releases: the skeleton is the model's (a tree grown from every pin), but
the tree on a pin the timeline releases is built on a floating base that carries the
particle's mass share, held at the pin by a point-to-point onto the world (the world the
child) and removed (removeConstraint) right after the event's step; before it the held
build is as close to the truth as the fixed base (measured on the hanging rope, cloth and
ragdoll). Pinning a particle where it is and removing a constraint (a joint of a tree, or
a closing rod carrying a mass share) are refused per model.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet

from reference.engine import RECORD_EVERY, SUBSTEPS, Setting
from reference.kinematics import link_angles, relative_to_parent
from reference.link_frames import ball_joint_state, link_motion
from reference.pybullet_common import BuiltWorld, LinksBase, to_engine
from reference.topology import Skeleton, equalities, skeleton_of
from verlet import Model, timeline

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
class Multibodies:
    """A skeleton built as multibodies, one per tree (a pinned tree without links has none).

    bodies: pybullet ids. bobs: the (body, link) of each bob, in the order of
    ``moving`` (shape (moving,), the model particle each bob stands for). rods: the
    (body, link) of each closing rod (`Skeleton` order); constraints: the
    point-to-point constraint id that closes each rod. masses: per body, shape (links,)
    [kg] of its links in pybullet's numbering (the bobs' and rods' shares of the
    particle masses).
    """

    bodies: list[int]
    bobs: list[tuple[int, int]]
    moving: np.ndarray
    rods: list[tuple[int, int]]
    constraints: list[int]
    masses: list[np.ndarray]


def mass_shares(model: Model, skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """Mass [kg] of each bob, shape (moving,) in `Skeleton.moving` order, and of each
    closing rod's tip, shape (c,): a particle at the tip of k closing rods shares its mass
    equally among its bob and those k rod tips (held together, they are the particle's
    point mass); a rod ending on a pin has its carrier's mass there (held still, it moves
    nothing; a mass of the bobs' scale keeps the solve well conditioned)."""
    moving_tips = skeleton.tip[~model.pinned[skeleton.tip]]
    shares = 1 + np.bincount(moving_tips, minlength=model.particle_count)
    moving = skeleton.moving
    bob = model.masses[moving] / shares[moving]
    rod = np.where(
        model.pinned[skeleton.tip],
        model.masses[skeleton.carrier],
        model.masses[skeleton.tip] / shares[skeleton.tip],
    )
    return bob, rod


@dataclass(frozen=True)
class JointLimit:
    """An inequality constraint of the model as a range of one revolute joint's angle.

    constraint: its index in the model; child: the particle whose link's joint (at its
    parent particle, the joint particle b) it limits; lower, upper [rad]: the range of
    that joint's angle q (pybullet's, the link's angle from its parent link's
    direction, `relative_to_parent`), chosen around the start angle."""

    constraint: int
    child: int
    lower: float
    upper: float


def joint_limits(model: Model, skeleton: Skeleton) -> list[JointLimit] | str:
    """Each inequality constraint of a planar ``model`` (`verlet.limits`) as a joint
    range of ``skeleton`` (built from its equalities), or why one does not map.

    A min / max distance r between particles a and c, the parent and child of one joint
    particle b in a tree (links a-b and b-c, b a moving particle), bounds the angle phi
    at b: |a - c|^2 = l1^2 + l2^2 - 2 l1 l2 cos(phi), and q = pi - phi up to sign (q = 0
    straight). ``min``: phi >= phi_r, so |q| <= pi - phi_r, a range centred on 0;
    ``max``: phi <= phi_r, so |q| >= pi - phi_r, a range centred on pi (the fold),
    half-width phi_r. A revolute joint's angle is not wrapped: the range is the one
    (of those 2 pi apart) holding the start angle. A bound the links always keep (a
    min below |l1 - l2|, a max at or beyond l1 + l2) is left out; one they cannot keep,
    one the start pose breaks, one not across a single joint of the trees, and any in
    3-D (ball joints) are refused.
    """
    limited = np.flatnonzero(model.kinds != "equal")
    n = model.particle_count
    up = np.full(n, -1)  # each tree particle's parent particle (-1: a root, or pinned)
    length = np.zeros(n)  # [m] of the link ending at each tree particle
    for tree in skeleton.trees:
        up[tree.order] = tree.parent
        length[tree.order] = tree.lengths
    out = []
    for c in limited.tolist():
        a, e, kind = int(model.i[c]), int(model.j[c]), str(model.kinds[c])
        where = f"constraint {c} (kind {kind!r}, particles {a} and {e})"
        if model.dim == 3:
            return (
                f"{where}: a distance limit in 3-D is a cone of a ball joint "
                "(JOINT_SPHERICAL), which pybullet's joint limits (jointLowerLimit / "
                "jointUpperLimit, one angle of a revolute or prismatic joint) do not cover"
            )
        if up[e] >= 0 and up[up[e]] == a:
            joint, child = int(up[e]), e
        elif up[a] >= 0 and up[up[a]] == e:
            joint, child = int(up[a]), a
        else:
            return (
                f"{where}: not across one joint of the trees (its ends are not the parent "
                "and child of one moving particle in the skeleton grown from the pins), so "
                "no single joint angle stands for the distance"
            )
        l1, l2, r = float(length[joint]), float(length[child]), float(model.rest[c])
        cos_phi = (l1**2 + l2**2 - r**2) / (2 * l1 * l2)
        if (kind == "min" and cos_phi >= 1) or (kind == "max" and cos_phi <= -1):
            continue  # the two links keep it in every pose
        if abs(cos_phi) >= 1:
            return (
                f"{where}: its bound {r:g} m is beyond what links of {l1:g} m and {l2:g} m "
                f"across particle {joint} reach ({abs(l1 - l2):g} to {l1 + l2:g} m)"
            )
        phi = float(np.arccos(cos_phi))
        centre, half = (0.0, np.pi - phi) if kind == "min" else (np.pi, phi)
        theta, _ = link_angles(model, np.array([up[joint], joint]), np.array([joint, child]))
        q0 = float(theta[1] - theta[0])
        centre += 2 * np.pi * round((q0 - centre) / (2 * np.pi))
        if abs(q0 - centre) > half + 1e-12:
            return f"{where}: the start pose breaks it (joint angle {q0:g} rad at {joint})"
        out.append(JointLimit(c, child, centre - half, centre + half))
    return out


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


@dataclass(frozen=True)
class LinkSpec:
    """The links of one multibody, in any order a parent comes before its child: up
    (links,) parent link (-1: the base), parent and child (links,) the particles each
    link joins (the child is its centre of mass), lengths (links,) [m], masses (links,)
    [kg]; root: the particle of the base, fixed (base_mass 0: a pin) or floating (its
    mass share base_mass [kg], its centre of mass at the particle, moving with it)."""

    root: int
    up: np.ndarray
    parent: np.ndarray
    child: np.ndarray
    lengths: np.ndarray
    masses: np.ndarray
    base_mass: float = 0.0


def create_links(
    c,
    model: Model,
    spec: LinkSpec,
    *,
    inertia: float,
    damping: float,
    max_joint_velocity: float,
    motors_off: bool,
) -> tuple[int, np.ndarray]:
    """Create one multibody of ``spec``'s links in client ``c`` with its t = 0 state;
    returns its id and the pybullet link number of each of ``spec``'s links, shape
    (links,). Settings as `build_multibody`."""
    nl = len(spec.up)
    # pybullet numbers the links of createMultiBody depth-first whatever the order given:
    # pass them in that order, so that the numbers are ours
    order = depth_first(spec.up)
    index = np.empty(nl, dtype=np.int64)
    index[order] = np.arange(nl)
    up = spec.up[order]
    parent_link = np.where(up >= 0, index[np.maximum(up, 0)], -1)
    parent, child = spec.parent[order], spec.child[order]
    lengths = spec.lengths[order]
    planar = model.dim == 2
    pos = to_engine(model.positions)
    link_pos = [[0.0, 0.0, 0.0] if p < 0 else [0.0, 0.0, -float(lengths[p])] for p in parent_link]
    joint = pybullet.JOINT_REVOLUTE if planar else pybullet.JOINT_SPHERICAL
    body = c.createMultiBody(
        baseMass=spec.base_mass,
        baseCollisionShapeIndex=-1,
        baseVisualShapeIndex=-1,
        basePosition=pos[spec.root].tolist(),
        linkMasses=spec.masses[order].tolist(),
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
    if spec.base_mass > 0:  # a floating base: a particle, not turning (no torque on it)
        c.changeDynamics(body, -1, localInertiaDiagonal=[inertia] * 3)
        c.resetBaseVelocity(body, to_engine(model.velocities[spec.root]).tolist(), [0.0] * 3)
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
    return body, index


def link_cap(model: Model) -> int:
    """The most links one multibody of ``model`` holds: MAX_LINKS revolute (planar),
    MAX_BALL_LINKS ball joints (3-D)."""
    return MAX_LINKS if model.dim == 2 else MAX_BALL_LINKS


def tree_links(skeleton: Skeleton) -> list[int]:
    """Links of each tree's multibody, its tree links plus the closing rods its
    particles carry (a pinned tree without links builds no multibody)."""
    carried = np.bincount(skeleton.member[skeleton.carrier], minlength=len(skeleton.trees))
    return [len(t.order) + int(k) for t, k in zip(skeleton.trees, carried, strict=True)]


def build_multibody(
    c,
    model: Model,
    skeleton: Skeleton,
    *,
    inertia: float = 1e-9,
    damping: float = 0.0,
    max_joint_velocity: float = 1e4,
    motors_off: bool = True,
    limits: list[JointLimit] | None = None,
) -> Multibodies:
    """Create the skeleton as multibodies in client ``c`` (one per tree, its fixed base
    at the tree's pin) and set their t = 0 state.

    Links: the tree's (joint at the parent's bob, centre of mass at the link's own bob),
    then one per closing rod its particles carry, hanging from the carrier's bob with its
    centre of mass at the rod's tip, which a point-to-point constraint joins to the tip
    particle's bob (in any multibody) or to the world at a pin. Joints: revolute about
    (0, -1, 0) in a planar model (x-z plane), ball joints in 3-D. inertia:
    localInertiaDiagonal entry of every link [kg m^2]. damping: linear and angular damping
    of base and links (pybullet's default is 0.04). max_joint_velocity: joint speed clamp
    [rad/s] (pybullet's default is 100). The defaults are the engine's settings'
    defaults. motors_off: give the default motors force 0 (left on, a revolute joint's
    velocity motor holds it still and a ball joint's position motor pulls it back to
    rest). limits: joint ranges (`joint_limits`) set on the links of their particles
    (jointLowerLimit / jointUpperLimit, jointLimitForce MAX_FORCE).
    """
    bob_mass, rod_mass = mass_shares(model, skeleton)
    n = model.particle_count
    bob_at: list[tuple[int, int]] = [(-1, -1)] * n
    rod_at: list[tuple[int, int]] = [(-1, -1)] * len(skeleton.closing)
    bodies, masses, start = [], [], 0
    options = {
        "inertia": inertia,
        "damping": damping,
        "max_joint_velocity": max_joint_velocity,
        "motors_off": motors_off,
    }
    for t, (tree, floating) in enumerate(zip(skeleton.trees, skeleton.floating, strict=True)):
        nt = len(tree.order)
        if nt == 0 and not floating:
            continue
        base = 1 if floating else 0
        rods = np.flatnonzero(skeleton.member[skeleton.carrier] == t)
        link_of = np.full(n, -1)
        link_of[tree.order] = np.arange(nt)
        spec = LinkSpec(
            root=tree.root,
            up=np.concatenate([tree.parent_link, link_of[skeleton.carrier[rods]]]),
            parent=np.concatenate([tree.parent, skeleton.carrier[rods]]),
            child=np.concatenate([tree.order, skeleton.tip[rods]]),
            lengths=np.concatenate([tree.lengths, skeleton.lengths[rods]]),
            masses=np.concatenate([bob_mass[start + base : start + base + nt], rod_mass[rods]]),
            base_mass=float(bob_mass[start]) if floating else 0.0,
        )
        start += base + nt
        body, index = create_links(c, model, spec, **options)
        if floating:
            bob_at[tree.root] = (body, -1)
        for q, k in zip(tree.order.tolist(), index[:nt].tolist(), strict=True):
            bob_at[q] = (body, k)
        for r, k in zip(rods.tolist(), index[nt:].tolist(), strict=True):
            rod_at[r] = (body, k)
        bodies.append(body)
        order = np.empty(len(index), dtype=np.int64)
        order[index] = np.arange(len(index))
        masses.append(spec.masses[order])
    for lim in limits or []:
        body, link = bob_at[lim.child]
        c.changeDynamics(
            body,
            link,
            jointLowerLimit=lim.lower,
            jointUpperLimit=lim.upper,
            jointLimitForce=MAX_FORCE,
        )
    pos = to_engine(model.positions)
    constraints = []
    for r, tip in enumerate(skeleton.tip.tolist()):
        at_pin = bool(model.pinned[tip])
        body, link = rod_at[r]
        other = (-1, -1) if at_pin else bob_at[tip]
        con = c.createConstraint(
            body,
            link,
            other[0],
            other[1],
            pybullet.JOINT_POINT2POINT,
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],  # the rod link's centre of mass: its tip
            pos[tip].tolist() if at_pin else [0.0, 0.0, 0.0],
        )
        c.changeConstraint(con, maxForce=MAX_FORCE)
        constraints.append(con)
    moving = skeleton.moving
    return Multibodies(
        bodies=bodies,
        bobs=[bob_at[q] for q in moving.tolist()],
        moving=moving,
        rods=rod_at,
        constraints=constraints,
        masses=masses,
    )


class PybulletEngine(LinksBase):
    """pybullet multibody: a tree of rigid links from each pin (revolute joints in a
    planar model, ball joints in 3-D), loops and meeting trees closed by point-to-point
    rods, planar min / max distances across one joint as that joint's range."""

    name = "pybullet"
    events = True  # releases: a held bob's point-to-point to the world removed
    limits = True  # planar min / max across one joint: its angle range (`joint_limits`)
    dims = (2, 3)
    settings_spec = {
        "substeps": SUBSTEPS,
        "iterations": Setting(
            "iterations",
            "int",
            200,
            "numSolverIterations of the closing rods' point-to-point constraints (no "
            "effect on a tree). The 3-D cloth at 1/240 s strains 866 % at 50, 7.4 % at "
            "100, 1.8 % at 200 and no less beyond",
            low=1,
        ),
        "erp": Setting(
            "erp",
            "float",
            0.8,
            "global error reduction of the closing rods (no effect on a tree). Measured on "
            "the hanging rope: largest strain 2.9e-2 at pybullet's default 0.2, 8.3e-3 at "
            "0.8, 6.8e-3 at 1; undamped, it loses the least energy at 0.8 (0.079 J in 10 s; "
            "0.088 at 1, 0.122 at 0.2). It also pushes a pierced joint limit back out as a "
            "rebound: a pendulum folding onto a min is 2.3e-2 m from its truth over 0.5 s "
            "at 0, 1.9e-1 m at 0.8",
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
        reason = release_reason(model)
        if reason is not None:
            return f"applies releases of a tree's pin only: {reason}"
        skeleton = skeleton_of(equalities(model), link_cap(model))
        if isinstance(skeleton, str):
            return skeleton
        limits = joint_limits(model, skeleton)
        if isinstance(limits, str):
            return limits
        if len(skeleton.moving) == 0:
            return "needs a moving particle on a link, the model has none"
        links = max(tree_links(skeleton))
        if model.dim == 2 and links > MAX_LINKS:
            return (
                f"at most {MAX_LINKS} links per multibody (tree links + closing rods), the "
                f"model's largest tree needs {links} (createMultiBody truncates beyond 127 "
                "and the state API corrupts beyond 121)"
            )
        if model.dim == 3 and links > MAX_BALL_LINKS:
            return (
                f"at most {MAX_BALL_LINKS} ball-joint links per multibody (tree links + "
                f"closing rods), the model's largest tree needs {links} (getLinkStates "
                "reads link 0 wrong from 41)"
            )
        return None

    def _build(self, c, model: Model, settings: dict[str, Any]) -> BuiltWorld:
        skeleton = skeleton_of(equalities(model), link_cap(model))
        assert not isinstance(skeleton, str)  # simulate checked _unsupported_reason
        limits = joint_limits(model, skeleton)
        assert not isinstance(limits, str)
        timed, model = model, timeline.released_model(model)
        if timed.events:  # a tree on a released pin hangs from a held floating base
            held = {e.index for e in timed.events if e.kind == "release"}
            trees = zip(skeleton.trees, skeleton.floating, strict=True)
            floating = tuple(f or t.root in held for t, f in trees)
            skeleton = dataclasses.replace(skeleton, floating=floating)
        mb = build_multibody(
            c,
            model,
            skeleton,
            inertia=settings["inertia"],
            damping=settings["link_damping"],
            max_joint_velocity=settings["max_joint_velocity"],
            limits=limits,
        )
        # bound once: BulletClient builds them on each lookup
        get_states, get_base, get_base_velocity = (
            c.getLinkStates,
            c.getBasePositionAndOrientation,
            c.getBaseVelocity,
        )
        # one batch read per multibody (its floating base first, then its links): its
        # bobs are contiguous in ``moving`` order
        batches = [
            (b, (b, -1) in mb.bobs, [k for body, k in mb.bobs if body == b and k >= 0])
            for b in mb.bodies
        ]

        def read() -> np.ndarray:
            rows = []
            for body, floating, links in batches:
                if floating:
                    rows.append(get_base(body)[0] + get_base_velocity(body)[0])
                # without computeForwardKinematics the link poses are those of the step
                # before, and every sample would lag one step behind the state
                rows.extend(
                    s[0] + s[6]
                    for s in get_states(
                        body, links, computeLinkVelocity=1, computeForwardKinematics=1
                    )
                )
            return np.array(rows)

        parent = np.concatenate([*(t.parent for t in skeleton.trees), skeleton.carrier])
        child = np.concatenate([*(t.order for t in skeleton.trees), skeleton.tip])
        lengths = np.concatenate([*(t.lengths for t in skeleton.trees), skeleton.lengths])
        nominal = np.linalg.norm(model.positions[child] - model.positions[parent], axis=1)
        closing = len(mb.rods)
        holds = hold_bobs(c, timed, mb)
        mapped = {
            "events_mapping": "release: the tree on the pin built on a floating base (the "
            "particle's mass share from the start) held at the pin by a point-to-point "
            "onto the world, removed (removeConstraint) after the event's step "
            "(verlet.timeline)"
        }
        return BuiltWorld(
            moving=mb.moving,
            read=read,
            targets=list(mb.bobs),
            wind_at="each bob",
            mapping={
                "joints": "revolute about (0, -1, 0)" if model.dim == 2 else "spherical",
                "motors": (
                    "velocity motors force 0"
                    if model.dim == 2
                    else "ball position motors force 0 (setJointMotorControlMultiDof)"
                ),
                "jointDamping": 0.0,
                "multibodies": len(mb.bodies),
                "closing_rods": closing,
                **({"maxForce": MAX_FORCE} if closing or holds else {}),
                **(
                    {"joint_limits": f"{len(limits)} revolute ranges (changeDynamics)"}
                    if model.has_limits
                    else {}
                ),
                **(mapped if holds else {}),
            },
            drag=(
                "applyExternalForce -m drag v at each bob every substep (explicit; "
                "linearDamping is -m d v (1 + |v|) and jointDamping acts on joint rates)"
                if model.drag > 0
                else "none"
            ),
            drag_masses=model.masses[mb.moving],
            info={
                "body": mb.bodies[0],
                "bodies": list(mb.bodies),
                "links": len(mb.bobs) + closing,
                "bobs": list(mb.bobs),
                "rods": list(mb.rods),
                "constraints": list(mb.constraints),
                "length_mismatch": float(np.max(np.abs(nominal - lengths))),
                **({"holds": holds} if holds else {}),
            },
            events=(lambda e: c.removeConstraint(holds[e.index])) if holds else None,
        )


def release_reason(model: Model) -> str | None:
    """Why the multibodies cannot apply ``model``'s timeline (its first event that is not
    a release, or a release of a pin joined to another pin), or None."""
    for k, e in enumerate(model.events):
        where = f"event {k} ({e.kind} at t = {e.time:g} s)"
        if e.kind == "pin":
            return (
                f"{where}: pinning particle {e.index} where it is does not map (a pin is a "
                "fixed base or a point-to-point onto the world made before the run)"
            )
        if e.kind == "remove":
            return (
                f"{where}: constraint {e.index} is a joint of a tree or a closing rod, a "
                "link carrying a share of its tip's mass; removeConstraint would leave "
                "that mass where it is"
            )
        ends = (model.i == e.index) | (model.j == e.index)
        both = np.flatnonzero(ends & model.pinned[model.i] & model.pinned[model.j])
        if both.size:
            return (
                f"{where}: constraint {int(both[0])} joins the released pin {e.index} to "
                "another pin, and the skeleton, grown from the pins, leaves such a "
                "constraint out"
            )
    return None


def hold_bobs(c, model: Model, mb: Multibodies) -> dict[int, int]:
    """For every particle ``model``'s timeline releases (the floating base of ``mb`` it
    roots, built with its release mass share), a point-to-point from the base's centre of
    mass onto the world at its pin (maxForce MAX_FORCE; the world the child, as a 0-link
    multibody needs, ENGINE_NOTES 3b): {particle: constraint id}."""
    pos = to_engine(model.positions)
    bob_of = dict(zip(mb.moving.tolist(), mb.bobs, strict=True))
    out = {}
    for p in [e.index for e in model.events if e.kind == "release"]:
        body, link = bob_of[p]
        con = c.createConstraint(
            body, link, -1, -1, pybullet.JOINT_POINT2POINT, [0.0] * 3, [0.0] * 3, pos[p].tolist()
        )
        c.changeConstraint(con, maxForce=MAX_FORCE)
        out[p] = con
    return out
