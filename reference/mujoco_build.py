"""MuJoCo models of planar trees built in Python with `mujoco.MjSpec` (no MJCF text).

Each link is a body with one hinge (axis (0, -1, 0), so +q swings toward +x) and a point
mass at its end (explicit inertial at (0, 0, -L) with a tiny diagonal inertia). The model's
(x, y) plane is MuJoCo's (x, z) plane. Built through the spec, a tree may be nested as deep
as memory allows: MuJoCo's XML parser stops at 496 nested bodies (XML_ELEMENT_DEPTH_EXCEEDED
at 497), the spec has no such limit. The cost does: a serial chain's joint-space inertia
matrix is dense (nM = n (n + 1) / 2), and compiling and stepping both grow like n^3
(measured compile 0.16, 1.2, 13.9 s and one RK4 step of 1/240 s 0.008, 0.053, 0.87 s at
250, 500, 1000 links on a shared 2-core machine), so 10,000 links compile in hours.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from reference.topology import Tree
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
    each link hangs from. lengths: shape (links,) [m].
    """

    particles: np.ndarray
    parent_body: np.ndarray
    parent_particle: np.ndarray
    lengths: np.ndarray


def layout_of(tree: Tree) -> Layout:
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
    )


def build_spec(
    model: Model,
    layout: Layout,
    *,
    timestep: float,
    integrator: str,
    inertia: float,
    iterations: int,
    energy: bool,
) -> mujoco.MjSpec:
    """The spec of a planar tree: nested hinge bodies, point mass at each link's end.

    timestep [s] of one mj_step; integrator a key of INTEGRATORS; inertia [kg m^2] the
    diagonal inertia of each bob about its centre of mass; iterations the constraint
    solver's (no effect without contacts); energy: MuJoCo computes its energy at every
    step (mjENBL_ENERGY), off otherwise. Contacts are disabled; joint damping, armature
    and frictionloss keep MuJoCo's default 0. Autoreset is left to the caller.
    """
    spec = mujoco.MjSpec()
    spec.modelname = model.name
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    opt = spec.option
    opt.timestep = timestep
    opt.gravity = [model.gravity[0], 0.0, model.gravity[1]]
    opt.integrator = INTEGRATORS[integrator]
    opt.iterations = iterations
    opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    if energy:
        opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    root = model.positions[int(np.flatnonzero(model.pinned)[0])]
    masses = model.masses[layout.particles]
    bodies = [spec.worldbody]
    for k, parent in enumerate(layout.parent_body):
        pos = [root[0], 0.0, root[1]] if parent == 0 else [0.0, 0.0, -layout.lengths[parent - 1]]
        body = bodies[parent].add_body(name=f"link{k}", pos=pos)
        body.add_joint(name=f"hinge{k}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, -1, 0])
        body.explicitinertial = True
        body.mass = masses[k]
        body.ipos = [0.0, 0.0, -layout.lengths[k]]
        body.inertia = [inertia] * 3
        bodies.append(body)
    return spec
