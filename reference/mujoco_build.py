"""MuJoCo models of link systems built in Python with `mujoco.MjSpec` (no MJCF text).

Each link is a body with one joint at its parent particle (planar: a hinge about
(0, -1, 0), so +q swings toward +x; 3-D: a ball) and a point mass at its end (explicit
inertial at (0, 0, -L) with a tiny diagonal inertia), built in its t = 0 pose
(`reference.mujoco_state`). The rigid links span the model from every pin, and from a free
root (a particle on slide joints) in each part no pin holds (`forest_of`); each rigid
constraint left over (a loop, a second pin) is a spatial tendon between the two bobs (or
a bob and a world site at the pin) held at its rest length by a tendon equality, each
compliant one such a tendon with a spring. Built through the spec, a tree may be nested
as deep as memory allows: MuJoCo's XML parser stops at 496 nested bodies
(XML_ELEMENT_DEPTH_EXCEEDED at 497), the spec has no such limit. The cost does: a serial
chain's joint-space inertia matrix is dense (nM = n (n + 1) / 2), and compiling and
stepping both grow like n^3 (measured compile 0.16, 1.2, 13.9 s and one RK4 step of
1/240 s 0.008, 0.053, 0.87 s at 250, 500, 1000 links on a shared 2-core machine), so
10,000 links compile in hours; 3-D chains carry 3 dofs a link (a 100-link 3-D chain
steps RK4 at 7.4 ms per step of 1/240 s)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from reference.mujoco_state import HINGE_AXIS, StartPose, to_mujoco
from reference.topology import Forest, Tree
from verlet import Model

INTEGRATORS: dict[str, int] = {
    "euler": int(mujoco.mjtIntegrator.mjINT_EULER),
    "rk4": int(mujoco.mjtIntegrator.mjINT_RK4),
    "implicitfast": int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST),
}


@dataclass(frozen=True)
class Layout:
    """How MuJoCo's bodies map onto the model's particles.

    particles: shape (links,), the particle carried by body b + 1 (MuJoCo's body order,
    depth-first as the bodies are added). parent_body: shape (links,), the MuJoCo body id
    of each link's parent body (0 = world). parent_particle: shape (links,), the particle
    each link hangs from (-1: a free root). lengths: shape (links,) [m]. loops: shape
    (k,), the model constraints held by tendon equalities (none for a tree). springs:
    shape (s,), the compliant constraints, tendons with a spring.
    """

    particles: np.ndarray
    parent_body: np.ndarray
    parent_particle: np.ndarray
    lengths: np.ndarray
    loops: np.ndarray
    springs: np.ndarray

    @property
    def free_root(self) -> np.ndarray:
        """shape (links,) bool: bodies that are free roots (a particle on slide joints at
        the body's origin, length 0), not links."""
        return self.parent_particle < 0

    @property
    def parent_link(self) -> np.ndarray:
        """shape (links,): each link's parent link in body order, -1 on a pin."""
        return self.parent_body - 1


def layout_of(tree: Tree | Forest) -> Layout:
    """The depth-first body order of ``tree`` (MuJoCo numbers bodies depth-first)."""
    children: dict[int, list[int]] = {}
    for k, p in enumerate(tree.parent_link):
        children.setdefault(int(p), []).append(k)
    links: list[int] = []
    parents: list[int] = []
    body_of = {-1: 0}
    stack = [(k, -1) for k in reversed(children.get(-1, []))]
    while stack:
        k, p = stack.pop()
        links.append(k)
        parents.append(body_of[p])
        body_of[k] = len(links)
        stack.extend((c, k) for c in reversed(children.get(k, [])))
    idx = np.array(links, dtype=np.int64)
    return Layout(
        particles=tree.order[idx].copy(),
        parent_body=np.array(parents, dtype=np.int64),
        parent_particle=tree.parent[idx].copy(),
        lengths=tree.lengths[idx].copy(),
        loops=getattr(tree, "loops", np.zeros(0, np.int64)).copy(),
        springs=getattr(tree, "springs", np.zeros(0, np.int64)).copy(),
    )


def set_options(
    spec: mujoco.MjSpec,
    gravity: np.ndarray,
    timestep: float,
    integrator: str,
    iterations: int,
    energy: bool,
) -> None:
    """MuJoCo's options for a run: gravity (3,) [m/s^2] in MuJoCo's axes, timestep [s] of
    one mj_step, integrator (a key of INTEGRATORS), the constraint solver's iterations,
    MuJoCo's own energy on or off; contacts disabled."""
    opt = spec.option
    opt.timestep = timestep
    opt.gravity = np.asarray(gravity, dtype=np.float64).tolist()
    opt.integrator = INTEGRATORS[integrator]
    opt.iterations = iterations
    opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    if energy:
        opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)


def build_spec(
    model: Model,
    layout: Layout,
    *,
    timestep: float,
    integrator: str,
    inertia: float,
    iterations: int,
    energy: bool,
    pose: StartPose | None = None,
    solref: tuple[float, float] = (0.02, 1.0),
    solimp: tuple[float, ...] = (0.9, 0.95, 0.001, 0.5, 2.0),
) -> mujoco.MjSpec:
    """The spec of the links: nested joint bodies, a point mass at each link's end, a
    tendon equality for each loop constraint.

    timestep [s] of one mj_step; integrator a key of INTEGRATORS; inertia [kg m^2] the
    diagonal inertia of each bob about its centre of mass; iterations the constraint
    solver's (no effect without equality constraints or contacts); energy: MuJoCo computes
    its energy at every step (mjENBL_ENERGY), off otherwise. pose: the t = 0 pose the
    bodies are built in (None: every link hanging straight down, qpos0 of a bare MuJoCo
    model). solref (timeconst [s], dampratio) and solimp (MuJoCo's 5 impedance numbers) of
    every equality. Contacts are disabled; joint damping, armature and frictionloss keep
    MuJoCo's default 0. Autoreset is left to the caller, and so is each tendon equality's
    offset (its polycoef[0] is rest - tendon_length0, known only after compiling:
    `hold_loop_lengths`).
    """
    spec = mujoco.MjSpec()
    spec.modelname = model.name
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    set_options(spec, to_mujoco(model, model.gravity), timestep, integrator, iterations, energy)
    free = layout.free_root
    anchors = to_mujoco(
        model, model.positions[np.where(free, layout.particles, layout.parent_particle)]
    )
    masses = model.masses[layout.particles]
    ball = model.dim == 3
    slides = np.eye(3)[[0, 2] if model.dim == 2 else [0, 1, 2]]  # along the model's axes
    bodies = [spec.worldbody]
    for k, parent in enumerate(layout.parent_body):
        pos = anchors[k] if parent == 0 else [0.0, 0.0, -layout.lengths[parent - 1]]
        body = bodies[parent].add_body(name=f"link{k}", pos=list(pos))
        if pose is not None:
            body.quat = pose.body_quats[k].tolist()
        if free[k]:  # a free root: a point mass on slide joints
            for a, axis in enumerate(slides):
                body.add_joint(
                    name=f"slide{k}_{a}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis.tolist()
                )
        elif ball:
            body.add_joint(name=f"ball{k}", type=mujoco.mjtJoint.mjJNT_BALL)
        else:
            body.add_joint(name=f"hinge{k}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=HINGE_AXIS)
        body.explicitinertial = True
        body.mass = masses[k]
        body.ipos = [0.0, 0.0, -layout.lengths[k]]
        body.inertia = [inertia] * 3
        bodies.append(body)
    _add_loops(spec, model, layout, bodies, solref, solimp)
    return spec


def _add_loops(
    spec: mujoco.MjSpec,
    model: Model,
    layout: Layout,
    bodies: list,
    solref: tuple[float, float],
    solimp: tuple[float, ...],
) -> None:
    """A spatial tendon through two sites (the bobs, or a pin on the world body) for every
    loop constraint, with a tendon equality on it; then one for every compliant
    constraint, with a spring of stiffness 1 / compliance about its rest length (MuJoCo's
    default spring length, -1, would be the length at qpos0). Loops' tendons come first."""
    body_of = {int(p): k + 1 for k, p in enumerate(layout.particles)}

    def tendon(name: str, c: int) -> mujoco.MjsTendon:
        ends = []
        for particle in (int(model.i[c]), int(model.j[c])):
            if particle in body_of:
                b = body_of[particle]
                ends.append((bodies[b], [0.0, 0.0, -layout.lengths[b - 1]]))
            else:  # a pin
                ends.append((spec.worldbody, to_mujoco(model, model.positions[particle])))
        return two_site_tendon(spec, name, ends)

    for e, c in enumerate(layout.loops):
        tendon(f"loop{e}", int(c))
        spec.add_equality(
            name=f"loop{e}",
            type=mujoco.mjtEq.mjEQ_TENDON,
            objtype=mujoco.mjtObj.mjOBJ_TENDON,
            name1=f"loop{e}",
            solref=list(solref),
            solimp=list(solimp),
        )
    for e, c in enumerate(layout.springs):
        hold_as_spring(tendon(f"spring{e}", int(c)), model, int(c))


def two_site_tendon(spec: mujoco.MjSpec, name: str, ends: list) -> mujoco.MjsTendon:
    """A spatial tendon ``name`` through a site at each of ``ends``: (body spec, position
    (3,) [m] in that body's frame) pairs."""
    out = spec.add_tendon(name=name)
    for end, (body, pos) in zip("ab", ends, strict=True):
        site = body.add_site(name=name + end, pos=np.asarray(pos, dtype=np.float64).tolist())
        out.wrap_site(site.name)
    return out


def hold_as_spring(tendon: mujoco.MjsTendon, model: Model, c: int) -> None:
    """Make ``tendon`` the model's compliant constraint c: a linear spring of stiffness
    1 / compliance about the rest length (MuJoCo's default spring length, -1, would be the
    tendon's length at qpos0)."""
    tendon.stiffness = [1.0 / model.compliance[c], 0.0, 0.0]
    tendon.springlength = [model.rest[c], model.rest[c]]


def hold_loop_lengths(m: mujoco.MjModel, model: Model, layout: Layout) -> None:
    """Set each loop's tendon equality to hold its rest length.

    MuJoCo's tendon equality holds ten_length - tendon_length0 = polycoef[0], the length
    *relative to qpos0* (mjModel.tendon_length0, computed by the compiler), not an absolute
    length: polycoef[0] = rest - tendon_length0 (0 when qpos0 is the t = 0 pose of a model
    that starts at rest lengths; a bare model's qpos0 hangs every link straight down).
    """
    for e, c in enumerate(layout.loops):
        m.eq_data[e, 0] = model.rest[c] - m.tendon_length0[e]
