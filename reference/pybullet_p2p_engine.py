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

That construction (``rods = "sphere"``) builds planar trees from one pin only: a second
rod on a sphere is rigid in it and freezes the angle at that particle, and the spheres'
truth, rigid links of their inertia, exists in the plane only. Every other model (loops,
several pins, 3-D, free particles) is built with ``rods = "body"``: every rod is a body of
its own, a thin rod of mass m_r along its axis with the inertia m_r l^2 / 4 about its
centre (and none about its axis), so it is exactly two point masses m_r / 2 held at its
ends; a point-to-point constraint at each end joins it to the centre of a particle's
sphere (or to a static anchor at a pin). A sphere held at its centre only is a point
mass (no force turns it), so the system is the model's point masses on massless rods
when each sphere keeps its particle's mass less the halves of its rods; its truth is the
model's own (the DAE), energy included. m_r = rod_share x min(m_i / degree_i) over the
rod's free ends (rod_share 1 by default: every sphere keeps at least half its mass);
lighter rods converge worse in Bullet's iterative solve (measured max error over 1 s at
1/240 s, rod_share 0.1 / 0.5 / 1 / 1.9: cloth 0.044 / 0.016 / 0.014 / 0.018, hanging
rope 0.053 / 0.019 / 0.015 / 0.044). Drag is linearDamping 1 - exp(-drag) on spheres
and rods and the same angularDamping on the rods, which scales both end velocities of a
rod by exp(-drag h) as the model's drag does. ``rods = "auto"`` (the default) takes the
sphere construction where it builds, the body construction elsewhere. Compliant
constraints are refused: a point-to-point is rigid.

A timeline of releases: the model is built with rods = body as its releases leave it (each
released particle a sphere of its mass share and rods from the start), the sphere held at
its pin by a point-to-point onto a static anchor (a maximal-coordinate body cannot be
constrained to the world) that is removed (removeConstraint) right after the event's
step. A removed constraint's rod body and its two point-to-points are taken out then,
and each free end's sphere gets the rod's half mass back (mass and inertia in one
changeDynamics call, ENGINE_NOTES 3b trap 2; its velocity kept), so it is the particle's
whole point mass again. Pinning a particle where it is is refused per model. rods =
sphere builds no model with a timeline: its truth, rigid links of the spheres' inertia,
is a fixed tree.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet

from reference.engine import (
    RECORD_EVERY,
    SUBSTEPS,
    Setting,
    SettingError,
    compliance_reason,
    dimension_reason,
)
from reference.kinematics import link_angles
from reference.pybullet_common import BuiltWorld, LinksBase, to_engine
from reference.topology import Tree, tree_of
from verlet import Event, Model, timeline

MAX_FORCE = 1e9  # [N]; pybullet's default of 500 N lets a heavy bob fall through
SPHERE_INERTIA = 1e-3  # [m^2] x mass: a rod-body sphere's inertia (held at its centre: unused)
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


@dataclass(frozen=True)
class RodBodies:
    """A built rod-body world. spheres: {particle: body id} of the free particles, in
    particle order; anchors: {particle: static body id} of the pins; rods: shape (m,) rod
    body ids, one per model constraint; constraints: shape (m, 2) the point-to-point ids
    at each rod's (i, j) end; sphere_mass: shape (n,) [kg] (0 at pins); rod_mass: shape
    (m,) [kg]."""

    spheres: dict[int, int]
    anchors: dict[int, int]
    rods: list[int]
    constraints: list[tuple[int, int]]
    sphere_mass: np.ndarray
    rod_mass: np.ndarray


def rod_masses(model: Model, share: float) -> tuple[np.ndarray, np.ndarray]:
    """(sphere masses (n,), rod masses (m,)) [kg]: each rod m_r = share x the smallest
    m_i / degree_i of its free ends, and each free sphere its particle's mass less half of
    every rod on it (so sphere + the rods' end halves = the model's mass). Pins get 0."""
    n = model.particle_count
    degree = np.bincount(np.concatenate([model.i, model.j]), minlength=n).astype(float)
    free = ~model.pinned
    per_end = np.where(free, model.masses / np.maximum(degree, 1), np.inf)
    rod = share * np.minimum(per_end[model.i], per_end[model.j])
    sphere = np.where(free, model.masses, 0.0)
    for end in (model.i, model.j):
        np.subtract.at(sphere, end, np.where(free[end], rod / 2, 0.0))
    return sphere, rod


def z_onto(u: np.ndarray) -> list[float]:
    """The quaternion (x, y, z, w) that turns +z onto the direction of u (3,)."""
    u = np.asarray(u, float) / np.linalg.norm(u)
    c = float(u[2])
    if c < -1 + 1e-12:
        return [1.0, 0.0, 0.0, 0.0]  # half a turn about x
    axis = np.cross([0.0, 0.0, 1.0], u)
    s = np.sqrt(2 * (1 + c))
    return [*(axis / s).tolist(), s / 2]


def build_rod_bodies(c, model: Model, *, share: float, damping: float) -> RodBodies:
    """Create, in client ``c``, a sphere per free particle (its share of the mass,
    `rod_masses`; no shape), a static anchor per pin and a rod body per constraint with
    a point-to-point at each end onto the particle's body centre, all in the t = 0 state:
    each rod at the midpoint of its ends, its axis (body z) along them, moving with the
    mean of their velocities and turning at the rate their difference gives. damping:
    Bullet's linearDamping d of every body (and angularDamping of the rods), which scales
    a velocity by (1 - d)^h per step of h [s]."""
    pos, vel = to_engine(model.positions), to_engine(model.velocities)
    sphere_mass, rod_mass = rod_masses(model, share)
    body_of, spheres, anchors = {}, {}, {}
    no_sleep = pybullet.ACTIVATION_STATE_DISABLE_SLEEPING
    for k in range(model.particle_count):
        if model.pinned[k]:
            b = c.createMultiBody(
                baseMass=0, basePosition=pos[k].tolist(), useMaximalCoordinates=True
            )
            anchors[k] = b
        else:
            m = float(sphere_mass[k])
            b = c.createMultiBody(
                baseMass=m, basePosition=pos[k].tolist(), useMaximalCoordinates=True
            )
            # held at its centre only: its inertia never acts (nothing turns it)
            c.changeDynamics(
                b,
                -1,
                mass=m,
                localInertiaDiagonal=[m * SPHERE_INERTIA] * 3,
                linearDamping=damping,
                angularDamping=0.0,
                activationState=no_sleep,
            )
            c.resetBaseVelocity(b, vel[k].tolist(), [0.0, 0.0, 0.0])
            spheres[k] = b
        body_of[k] = b
    rest = np.asarray(model.rest, float)
    rods, constraints = [], []
    for e, (a, b) in enumerate(zip(model.i.tolist(), model.j.tolist(), strict=True)):
        r = pos[b] - pos[a]
        length, m = float(rest[e]), float(rod_mass[e])
        rod = c.createMultiBody(
            baseMass=m,
            basePosition=((pos[a] + pos[b]) / 2).tolist(),
            baseOrientation=z_onto(r),
            useMaximalCoordinates=True,
        )
        across = m * length**2 / 4  # two point masses m / 2 at +-l / 2
        c.changeDynamics(
            rod,
            -1,
            mass=m,
            localInertiaDiagonal=[across, across, 0.0],  # 0: it never spins about its axis
            linearDamping=damping,
            angularDamping=damping,
            activationState=no_sleep,
        )
        dv = vel[b] - vel[a]
        c.resetBaseVelocity(
            rod, ((vel[a] + vel[b]) / 2).tolist(), (np.cross(r, dv) / (r @ r)).tolist()
        )
        ends = []
        for end, side in ((a, -1.0), (b, 1.0)):
            con = c.createConstraint(
                rod,
                -1,
                body_of[end],
                -1,
                pybullet.JOINT_POINT2POINT,
                [0.0, 0.0, 0.0],
                [0.0, 0.0, side * length / 2],
                [0.0, 0.0, 0.0],
            )
            c.changeConstraint(con, maxForce=MAX_FORCE)
            ends.append(con)
        rods.append(rod)
        constraints.append((ends[0], ends[1]))
    return RodBodies(spheres, anchors, rods, constraints, sphere_mass, rod_mass)


def base_states(c, bodies: list[int]) -> Callable[[], np.ndarray]:
    """The ``read`` of a world of maximal-coordinate bodies: their base position and
    linear velocity, shape (len(bodies), 6) [m, m/s], in engine axes."""
    # bound once: BulletClient builds them on each lookup
    get_pos, get_vel = c.getBasePositionAndOrientation, c.getBaseVelocity

    def read() -> np.ndarray:
        return np.array([get_pos(b)[0] + get_vel(b)[0] for b in bodies]).reshape(-1, 6)

    return read


def release_reason(model: Model) -> str | None:
    """Why the p2p world cannot apply ``model``'s timeline (its first pin event), or None."""
    for k, e in enumerate(model.events):
        where = f"event {k} ({e.kind} at t = {e.time:g} s)"
        if e.kind == "pin":
            return (
                f"{where}: pinning particle {e.index} where it is does not map (a pin is a "
                "static anchor body made before the run)"
            )
    return None


def timeline_of(
    c, model: Model, world: RodBodies, holds: dict[int, tuple[int, int]]
) -> Callable[[Event], None]:
    """The `BuiltWorld.events` of a rod-body world: a release removes the particle's hold
    (`hold_spheres`); a removal takes the constraint's rod body and its two
    point-to-points out and gives each free end's sphere the rod's half mass, so the
    sphere is the particle's whole point mass again (the rod's halves moved with the
    sphere centres they were held at: its velocity is kept, as the momentum is)."""
    mass = {p: float(world.sphere_mass[p]) for p in world.spheres}

    def apply(e: Event) -> None:
        if e.kind == "release":
            c.removeConstraint(holds[e.index][1])
            return
        for con in world.constraints[e.index]:
            c.removeConstraint(con)
        c.removeBody(world.rods[e.index])
        half = float(world.rod_mass[e.index]) / 2
        for end in (int(model.i[e.index]), int(model.j[e.index])):
            if end in world.spheres:
                mass[end] += half
                c.changeDynamics(
                    world.spheres[end],
                    -1,
                    mass=mass[end],
                    localInertiaDiagonal=[mass[end] * SPHERE_INERTIA] * 3,
                )

    return apply


def hold_spheres(c, model: Model, spheres: dict[int, int]) -> dict[int, tuple[int, int]]:
    """For every particle ``model``'s timeline releases (its sphere in ``spheres``, built
    with the release mass), a static anchor at its pin and a point-to-point from the
    sphere's centre onto it (maxForce MAX_FORCE): {particle: (anchor, constraint)}. A
    maximal-coordinate body cannot be constrained to the world (ENGINE_NOTES 3b)."""
    pos = to_engine(model.positions)
    out = {}
    for p in [e.index for e in model.events if e.kind == "release"]:
        anchor = c.createMultiBody(
            baseMass=0, basePosition=pos[p].tolist(), useMaximalCoordinates=True
        )
        con = c.createConstraint(
            spheres[p], -1, anchor, -1, pybullet.JOINT_POINT2POINT, [0.0] * 3, [0.0] * 3, [0.0] * 3
        )
        c.changeConstraint(con, maxForce=MAX_FORCE)
        out[p] = (anchor, con)
    return out


def sphere_reason(model: Model) -> str | None:
    """Why ``rods = "sphere"`` cannot build ``model`` (a planar tree from one pin, no
    timeline), or None."""
    if model.events:
        return (
            "a timeline: its truth, rigid links of the spheres' inertia, is a fixed tree "
            "(the exact engine applies no events)"
        )
    reason = dimension_reason((2,), model)
    if reason is None:
        tree = tree_of(model)
        reason = tree if isinstance(tree, str) else None
    if reason is None:
        return None
    if model.constraint_count >= model.particle_count:
        reason += "; a loop would be a second offset point-to-point rod on one sphere"
    elif np.count_nonzero(model.pinned) > 1:
        reason += "; a rod onto a second pin would be a second offset rod on one sphere"
    return reason


def construction(model: Model, rods: str) -> str:
    """The construction ``rods`` (auto, sphere, body) builds ``model`` with."""
    if rods == "auto":
        return "sphere" if sphere_reason(model) is None else "body"
    return rods


class PybulletP2PEngine(LinksBase):
    """pybullet bodies joined by point-to-point constraints: rods carried by spheres
    (planar trees from one pin) or rods as bodies of their own (any model)."""

    name = "pybullet-p2p"
    events = True  # release: a hold removed; remove: a rod body and its point-to-points
    limits_why = "point-to-point constraints hold a point both ways (no one-sided joint)"
    dims = (2, 3)
    settings_spec = {
        "substeps": SUBSTEPS,
        "iterations": Setting("iterations", "int", 50, "numSolverIterations", low=1),
        "erp": Setting(
            "erp", "float", 0.8, "global error reduction (pybullet's default 0.2)", low=0, high=1
        ),
        "rods": Setting(
            "rods",
            "choice",
            "auto",
            "sphere: each rod fixed in its child's sphere (planar trees from one pin; truth "
            "the rigid links of the sphere inertia); body: each rod a body of its own between "
            "point-mass spheres (any model; truth the model's own); auto: sphere where it "
            "builds, else body",
            choices=("auto", "sphere", "body"),
        ),
        "rod_share": Setting(
            "rod_share",
            "float",
            1.0,
            "rods = body: each rod's mass as a share of the smallest m_i / degree_i of its "
            "free ends (the spheres keep the rest)",
            low=0.01,
            high=1.9,
        ),
        "inertia": Setting(
            "inertia",
            "float",
            0.0,
            "rods = sphere: sphere moment of inertia; 0 = 1e-2 m l^2 of each link",
            low=0,
            unit="kg m^2",
        ),
        "radius": Setting(
            "radius",
            "float",
            0.0,
            "rods = sphere: sphere radius; 0 = the solid sphere of the inertia used, "
            "sqrt(5 I / (2 m)). Collisions are off and the inertia is set, yet Bullet's solve "
            "shifts slightly with the shape (60-degree pendulum error 6.5e-3 at 0.001 m, "
            "5.3e-3 at 0.5 m)",
            low=0,
            unit="m",
        ),
        "record_every": RECORD_EVERY,
    }

    def _unsupported_reason(self, model: Model) -> str | None:
        reason = release_reason(model)
        if reason is not None:
            return f"applies releases and removals only: {reason}"
        return compliance_reason(model, "point-to-point constraints")

    def settings_reason(self, model: Model, settings, dt: float | None = None) -> str | None:
        rods = settings["rods"]
        if rods == "sphere":
            reason = sphere_reason(model)
            if reason is not None:
                return f"rods = sphere builds planar trees from one pin: {reason}"
        if construction(model, rods) == "body":
            used = [k for k in ("inertia", "radius") if settings[k] != 0]
            if used:
                return (
                    f"{used[0]} = {settings[used[0]]!r} sets the spheres of rods = sphere; "
                    "this model is built with rods = body, whose spheres are point masses"
                )
        elif settings["rod_share"] != 1.0:
            return (
                f"rod_share = {settings['rod_share']!r} sets the rod bodies of rods = body; "
                "this model is built with rods = sphere (set rods = body to use it)"
            )
        return None

    def _build(self, c, model: Model, settings: dict[str, Any]) -> BuiltWorld:
        reason = self.settings_reason(model, settings)
        if reason is not None:
            raise SettingError(f"{self.name}: {reason}")
        if construction(model, settings["rods"]) == "sphere":
            tree = tree_of(model)
            assert isinstance(tree, Tree)
            return self._build_tree(c, model, tree, settings)
        return self._build_bodies(c, model, settings)

    def _build_bodies(self, c, model: Model, settings: dict[str, Any]) -> BuiltWorld:
        damping = -float(np.expm1(-model.drag))  # (1 - d)^h = exp(-drag h)
        built = timeline.released_model(model)  # a released pin is a held sphere throughout
        world = build_rod_bodies(c, built, share=settings["rod_share"], damping=damping)
        moving = np.fromiter(world.spheres, int, len(world.spheres))
        bodies = list(world.spheres.values())
        holds = hold_spheres(c, model, world.spheres)
        timed = {}
        if model.events:
            timed = {
                "events_mapping": "release: the particle's sphere (its mass and rods built "
                "from the start) held at its pin by a point-to-point onto a static anchor, "
                "removed (removeConstraint) after the event's step (verlet.timeline); "
                "remove: the rod body and its two point-to-points removed, each free end's "
                "sphere given the rod's half mass (mass and inertia in one changeDynamics)",
            }
        return BuiltWorld(
            moving=moving,
            read=base_states(c, bodies),
            targets=[(b, -1) for b in bodies],
            wind_at="each sphere centre",
            mapping={
                "rods": "body",
                "rod_mass": world.rod_mass.tolist(),
                "sphere_mass": world.sphere_mass.tolist(),
                "rod_inertia": "m_r l^2 / 4 across, 0 about the axis (point masses at its ends)",
                "maxForce": MAX_FORCE,
                "linearDamping": damping,
                "angularDamping": f"{damping!r} on the rods, 0 on the spheres",
                **timed,
            },
            drag=(
                f"linearDamping = 1 - exp(-drag) = {damping!r} on spheres and rods and the "
                "same angularDamping on the rods: v *= exp(-drag h) per step at every rod end"
                if model.drag > 0
                else "none"
            ),
            info={
                "spheres": len(bodies),
                "anchors": list(world.anchors.values()),
                "bodies": bodies,
                "rods": list(world.rods),
                "constraints": [list(pair) for pair in world.constraints],
                **({"holds": {p: list(h) for p, h in holds.items()}} if holds else {}),
            },
            events=timeline_of(c, built, world, holds) if model.events else None,
        )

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

        def per_sphere(values: np.ndarray) -> float | list[float]:
            """One number if every sphere shares it, else one per particle (root 0)."""
            if np.all(values == values[0]):
                return float(values[0])
            out = np.zeros(model.particle_count)
            out[tree.order] = values
            return out.tolist()

        return BuiltWorld(
            moving=world.moving,
            read=base_states(c, bodies),
            targets=[(b, -1) for b in bodies],
            wind_at="each sphere centre",
            mapping={
                "rods": "sphere",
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
