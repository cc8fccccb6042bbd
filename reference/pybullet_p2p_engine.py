"""pybullet rigid spheres joined by point-to-point constraints (maximal coordinates).

Each free particle is a sphere; its rod to its parent is a JOINT_POINT2POINT constraint
from the sphere's body point P_parent - P_i to the parent's centre, so the rod is rigid
in the sphere and the sphere turns with it. The system is therefore a chain of rigid
links, each with its mass at the bob and a moment of inertia I about it; its truth is
the rigid-link chain (the ``exact`` engine with ``link_inertia`` = I). A pinned root is
a static mass-0 anchor body: maximal-coordinate bodies cannot be constrained to the
world. ENGINE_NOTES 3b lists the defaults set here: mass and inertia in one
changeDynamics call, maxForce 1e9, the global erp, solver iterations, sleeping off,
collisions off.

Limits, measured: maximal coordinates have no coordinate cap (the multibody's is 121
links): 5000 links build (about 10 s) and step. But the iterative solve does not hold a
deep chain: hanging straight down at rest, 122 links stretch 21 % within 1 s at 1/240 s
and 50 iterations, 300 links 37 % within 0.1 s (2 % with 8 substeps), 1000 links 1290 %.
Several pins and loops are refused: a second rod on a sphere is rigid in it and freezes
the angle at that particle, so a closing rod would need a body of its own, another
system; the multibody adapter (`reference.pybullet_engine`) closes them with
point-to-point rods on the exact point masses. 3-D trees are refused too: the spheres'
truth is the rigid-link chain of their inertia, which the exact engine has in the plane
only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet

from reference.engine import RECORD_EVERY, SUBSTEPS, Setting
from reference.kinematics import link_angles
from reference.pybullet_common import BuiltWorld, PlanarTreeBase, to_engine
from reference.topology import Tree
from verlet import Model

MAX_FORCE = 1e9  # [N]; pybullet's default of 500 N lets a heavy bob fall through
INERTIA_RATIO = 1e-2  # default sphere inertia, I = 1e-2 m l^2 (ENGINE_NOTES 3b, trap 3)


@dataclass(frozen=True)
class Spheres:
    """A built p2p world. anchor: the static root body; bodies: shape (links,) sphere ids
    in the order of ``moving`` (model particle indices); constraints: one per sphere;
    inertia: shape (links,) [kg m^2]."""

    anchor: int
    bodies: list[int]
    constraints: list[int]
    moving: np.ndarray
    inertia: np.ndarray


def sphere_inertia(model: Model, tree: Tree, inertia: float) -> np.ndarray:
    """Per-sphere moment of inertia [kg m^2], shape (links,): ``inertia`` if > 0, else
    1e-2 m l^2 of each sphere's link."""
    if inertia > 0:
        return np.full(len(tree.order), inertia)
    return INERTIA_RATIO * model.masses[tree.order] * tree.lengths**2


def sphere_radius(model: Model, tree: Tree, inertia: np.ndarray, radius: float) -> np.ndarray:
    """Per-sphere radius [m], shape (links,): ``radius`` if > 0, else the solid sphere
    whose own inertia 2/5 m r^2 is the inertia used."""
    if radius > 0:
        return np.full(len(tree.order), radius)
    return np.sqrt(2.5 * inertia / model.masses[tree.order])


def build_spheres(
    c,
    model: Model,
    tree: Tree,
    *,
    inertia: np.ndarray,
    radius: np.ndarray,
    linear_damping: float,
) -> Spheres:
    """Create the anchor, the spheres and their constraints in client ``c`` with the
    t = 0 state: linear velocities from the model, angular velocity of each sphere =
    its link's (about -y), so the rods start rigid. inertia, radius: shape (links,)
    [kg m^2], [m]. linear_damping: Bullet's rigid-body linearDamping d, which scales the
    velocity by (1 - d)^h every step of h [s]."""
    pos = to_engine(model.positions)
    anchor = c.createMultiBody(
        baseMass=0,
        baseCollisionShapeIndex=-1,
        basePosition=pos[tree.root].tolist(),
        useMaximalCoordinates=True,
    )
    _, omega = link_angles(model, tree.parent, tree.order)
    vel = to_engine(model.velocities)
    body_of = {tree.root: anchor}
    bodies, constraints = [], []
    for k, (p, q) in enumerate(zip(tree.parent.tolist(), tree.order.tolist(), strict=True)):
        m = float(model.masses[q])
        shape = c.createCollisionShape(pybullet.GEOM_SPHERE, radius=float(radius[k]))
        b = c.createMultiBody(
            baseMass=m,
            baseCollisionShapeIndex=shape,
            basePosition=pos[q].tolist(),
            useMaximalCoordinates=True,
        )
        # mass must come with localInertiaDiagonal, or a stale mass (0 after a reset) is set
        c.changeDynamics(
            b,
            -1,
            mass=m,
            localInertiaDiagonal=[float(inertia[k])] * 3,
            linearDamping=linear_damping,
            angularDamping=0.0,
            activationState=pybullet.ACTIVATION_STATE_DISABLE_SLEEPING,
        )
        c.setCollisionFilterGroupMask(b, -1, 0, 0)
        c.resetBaseVelocity(b, vel[q].tolist(), [0.0, -float(omega[k]), 0.0])
        con = c.createConstraint(
            b,
            -1,
            body_of[p],
            -1,
            pybullet.JOINT_POINT2POINT,
            [0.0, 0.0, 0.0],
            (pos[p] - pos[q]).tolist(),
            [0.0, 0.0, 0.0],
        )
        c.changeConstraint(con, maxForce=MAX_FORCE)
        body_of[q] = b
        bodies.append(b)
        constraints.append(con)
    for b in bodies:
        c.setCollisionFilterPair(anchor, b, -1, -1, 0)
    return Spheres(anchor, bodies, constraints, tree.order, np.asarray(inertia, float))


class PybulletP2PEngine(PlanarTreeBase):
    """pybullet spheres + point-to-point rods: planar trees pinned at one particle."""

    name = "pybullet-p2p"
    settings_spec = {
        "substeps": SUBSTEPS,
        "iterations": Setting("iterations", "int", 50, "numSolverIterations", low=1),
        "erp": Setting(
            "erp", "float", 0.8, "global error reduction (pybullet's default 0.2)", low=0, high=1
        ),
        "inertia": Setting(
            "inertia",
            "float",
            0.0,
            "sphere moment of inertia; 0 = 1e-2 m l^2 of each link",
            low=0,
            unit="kg m^2",
        ),
        "radius": Setting(
            "radius",
            "float",
            0.0,
            "sphere radius; 0 = the solid sphere of the inertia used, sqrt(5 I / (2 m)). "
            "Collisions are off and the inertia is set, yet Bullet's solve shifts slightly "
            "with the shape (60-degree pendulum error 6.5e-3 at 0.001 m, 5.3e-3 at 0.5 m)",
            low=0,
            unit="m",
        ),
        "record_every": RECORD_EVERY,
    }

    def _unsupported_reason(self, model: Model) -> str | None:
        reason = super()._unsupported_reason(model)  # every tree is built: a tree's reason
        if reason is not None and model.constraint_count >= model.particle_count:
            return (
                f"{reason}; graphs with loops (cloth) cannot be built: two offset "
                "point-to-point rods on one sphere make it rigid"
            )
        if reason is not None and np.count_nonzero(model.pinned) > 1:
            return (
                f"{reason}; a rod onto a second pin would be a second offset "
                "point-to-point rod on one sphere, which makes it rigid"
            )
        return reason

    def _build_tree(self, c, model: Model, tree: Tree, settings: dict[str, Any]) -> BuiltWorld:
        inertia = sphere_inertia(model, tree, settings["inertia"])
        # Bullet scales a rigid body's velocity by (1 - d)^h each step: d = 1 - exp(-drag)
        # is the model's linear drag exactly (exp(-drag h), as the Verlet solver applies it)
        damping = -float(np.expm1(-model.drag))
        radius = sphere_radius(model, tree, inertia, settings["radius"])
        world = build_spheres(
            c, model, tree, inertia=inertia, radius=radius, linear_damping=damping
        )
        bodies = world.bodies
        get_pos, get_vel = c.getBasePositionAndOrientation, c.getBaseVelocity

        def read() -> np.ndarray:
            return np.array([get_pos(b)[0] + get_vel(b)[0] for b in bodies])

        def per_sphere(values: np.ndarray) -> float | list[float]:
            """One number if every sphere shares it, else one per particle (root 0)."""
            if np.all(values == values[0]):
                return float(values[0])
            out = np.zeros(model.particle_count)
            out[tree.order] = values
            return out.tolist()

        return BuiltWorld(
            moving=world.moving,
            read=read,
            targets=[(b, -1) for b in bodies],
            wind_at="each sphere centre",
            mapping={
                "inertia": per_sphere(inertia),
                "radius": per_sphere(radius),
                "maxForce": MAX_FORCE,
                "linearDamping": damping,
                "angularDamping": 0.0,
            },
            drag=(
                f"linearDamping = 1 - exp(-drag) = {damping!r}: v *= exp(-drag h) per step"
                if model.drag > 0
                else "none"
            ),
            info={
                "spheres": len(bodies),
                "anchor": world.anchor,
                "bodies": list(bodies),
                "constraints": list(world.constraints),
                # how the harness should read this run's metrics (experiments.execute)
                "scoring_notes": {"energy": "point-mass energy: the spheres' spin is not included"},
            },
        )
