"""MuJoCo's flex behind the engine protocol: the particles as a flex, every distance
constraint an edge held by MuJoCo's edge equality.

This is how a MuJoCo user builds a cloth or a rope: a `flexcomp` whose points become
bodies with slide joints (each a point mass), whose pinned points stay on the world, and
whose edges carry one flex equality (``<edge equality="true"/>``, one constraint row per
edge, the model's gallery does it in flag.xml and poncho_edgeequality.xml). Every link is
then a soft constraint, where `reference.mujoco_engine` keeps spanning trees rigid in
reduced coordinates and makes only the leftover constraints soft.

The flexcomp is ``type="direct"`` with ``dim="1"``: its elements are exactly the model's
constraints. A ``type="grid"`` flexcomp (the gallery's cloths) triangulates a 2-D grid,
adding a diagonal to every cell, and so builds a different system from the model's net,
which has no shear links. Planar models use ``dof="2d"`` (each vertex slides in x and y
of the world): a planar model's (x, y) is MuJoCo's (x, y), gravity (g_x, g_y, 0); a 3-D
model's axes are MuJoCo's, with three slide joints per vertex (``dof="full"``). The
equality's softness takes the `mujoco` engine's settings and defaults (eq_timeconst 2
timesteps, eq_dampratio 1, eq_impedance 0.9999). Measured (RK4, dt = 1/240 s, max strain
over the run / at its end):

| solref, solimp d | hanging rope, 10 s | 6x6 cloth, 2 s | 6x6 cloth-3d, 1 s |
|---|---|---|---|
| MuJoCo's defaults (0.02, 1), 0.95 | 0.072 / 0.044 | 0.059 / 0.047 | 0.25 / 0.096 |
| (2 timesteps, 1), 0.9999: the defaults | 0.012 / 1.6e-5 | 0.0012 / 1.2e-4 | 0.066 / 0.035 |

With every edge soft, the settled rope is off the closed-form shape by 0.024 m with
MuJoCo's defaults (the `mujoco` engine's single soft loop: 8.0e-4 m) and 7.5e-6 m with the
defaults here; each edge's static stretch is (1 - d) tc^2 zeta^2 invweight0 T (tested).
Unlike the `mujoco` engine, a flex needs no pin: a free net falls as a whole, a free
particle flies its parabola.

A compliant constraint is no edge: it is a spatial tendon between its two particles'
bodies with a spring of stiffness 1 / compliance about its rest length, as in the `mujoco`
engine. A free particle on no rigid constraint is a body of its own on slide joints.
Refused: models whose every particle is pinned, or whose t = 0 state is not one of rigid
links (a spring may start stretched).

MuJoCo's flex traps, each handled here (the `mujoco` engine's traps apply as well:
autoreset, the stale readout after mj_step, rollout's zeroed xfrc_applied and warmstart,
refsafe):
- flexcomp exists only in MJCF: the spec API has the low-level flex alone. The flexcomp
  is written as XML (numbers as Python floats: ``repr`` of a numpy float is not MJCF),
  parsed into an `MjSpec`, and edited there.
- flexcomp gives every point the same mass, ``mass / npoint``, pinned points included:
  each vertex body's mass is set to its particle's afterwards.
- flexcomp silently drops a point on no element (no body, no dofs): such particles are
  built as bodies of their own on slide joints, after the flex.
- The edge equality holds each edge at ``flexedge_length0``, its length at qpos0 (the
  t = 0 positions), never a rest length of its own: a model that starts off its rest
  lengths is refused.
- A flex collides with itself and the world unless contacts are disabled (they are).
- Drag cannot be the vertices' joint damping (m * drag on each slide would be exact):
  the compiler refuses joint damping on a flex vertex body. Drag and wind go through the
  `mujoco` engine's passive hook, at every force evaluation (on the hanging rope with RK4
  the stepping took 0.89 s where damping set on the compiled model took 0.18 s).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import mujoco
import numpy as np

from reference.kinematics import sliding_reason, stretched_reason
from reference.mujoco_build import hold_as_spring, set_options, two_site_tendon
from reference.mujoco_engine import MujocoEngine, Setup, eq_timeconst, guard, softness
from reference.stepping import full_state
from verlet import Model

FLEX = "net"  # the flexcomp's name; its vertex bodies are FLEX_<point id>


def _words(values: Any) -> str:
    """MJCF numbers: floats in full precision (``repr`` of a Python float), ints as ints."""
    return " ".join(repr(float(v)) if isinstance(v, float) else str(int(v)) for v in values)


def _loose_bodies(model: Model, particles: np.ndarray) -> str:
    """MJCF bodies of free ``particles`` on no constraint: point masses on slide joints
    (mass set afterwards, as for the flex's vertices)."""
    points = np.zeros((model.particle_count, 3))
    points[:, : model.dim] = model.positions
    joints = "".join(
        f'<joint type="slide" axis="{_words(a.tolist())}"/>' for a in np.eye(3)[: model.dim]
    )
    return "".join(
        f'<body name="{FLEX}_{k}" pos="{_words(points[k].tolist())}">'
        f'<inertial pos="0 0 0" mass="1" diaginertia="1e-9 1e-9 1e-9"/>{joints}</body>'
        for k in particles
    )


def flex_xml(model: Model) -> str:
    """MJCF of the model's rigid constraints as one flexcomp (points, edges, pins; default
    softness), and of its free particles on no rigid constraint as bodies on slide joints
    (a flexcomp drops a point on no element, and needs one element at least)."""
    rigid = model.compliance == 0
    on_edge = np.zeros(model.particle_count, bool)
    on_edge[model.i[rigid]] = on_edge[model.j[rigid]] = True
    loose = _loose_bodies(model, np.flatnonzero(~on_edge & ~model.pinned))
    if not rigid.any():
        return f'<mujoco model="{model.name}"><worldbody>{loose}</worldbody></mujoco>'
    points = np.zeros((model.particle_count, 3))
    points[:, : model.dim] = model.positions
    pins = np.flatnonzero(model.pinned & on_edge)
    pin = f'<pin id="{_words(pins)}"/>' if pins.size else ""
    edges = np.stack([model.i[rigid], model.j[rigid]], axis=1).ravel()
    return (
        f'<mujoco model="{model.name}"><worldbody>'
        f'<flexcomp name="{FLEX}" type="direct" dim="1" '
        f'dof="{"2d" if model.dim == 2 else "full"}" '
        f'point="{_words(points.ravel().tolist())}" element="{_words(edges)}">'
        f'<edge equality="true"/>{pin}</flexcomp>{loose}</worldbody></mujoco>'
    )


class MujocoFlexEngine(MujocoEngine):
    """MuJoCo's flex: point-mass vertices on slide joints, every constraint a soft edge."""

    name = "mujoco-flex"
    events = False  # MujocoEngine's equality switches are not made for the flex
    events_why = (
        "a pinned point is on the world, no body with slide joints: a release would add one mid-run"
    )
    limits = False  # MujocoEngine's limited tendons are not added to the flex
    limits_why = "a flex edge equality holds its length both ways (no one-sided edge)"
    rigid = False  # every edge is a soft equality: a hanging pendulum sags (6.8e-8 m)
    settings_spec = {
        k: replace(
            v,
            help=v.help.replace("the loops' tendon equalities", "the edge equality").replace(
                "without loops", "without edges"
            ),
        )
        for k, v in MujocoEngine.settings_spec.items()
        # vertices on slide joints: no rotation; a pinned point is on the world (no body)
        if k not in ("inertia", "pins")
    }

    def _unsupported_reason(self, model: Model) -> str | None:
        if model.pinned.all():
            return "needs at least one free particle, every particle is pinned"
        rigid = model.compliance == 0
        i, j = model.i[rigid], model.j[rigid]
        return stretched_reason(model, i, j, model.rest[rigid]) or sliding_reason(model, i, j)

    def axes(self, model: Model, vectors: np.ndarray) -> np.ndarray:
        """Model vectors (..., d) in MuJoCo's axes (..., 3): planar (x, y) -> (x, y, 0)."""
        v = np.asarray(vectors, dtype=np.float64)
        out = np.zeros((*v.shape[:-1], 3))
        out[..., : model.dim] = v
        return out

    def setup(self, model: Model, dt: float, settings: dict[str, Any]) -> Setup:
        """Compile the flex for validated ``settings`` and set the t = 0 state."""
        spec = mujoco.MjSpec.from_string(flex_xml(model))
        set_options(
            spec,
            self.axes(model, model.gravity),
            dt / settings["substeps"],
            settings["integrator"],
            settings["iterations"],
            settings["energy"],
        )
        guard(spec, dt, settings)
        impedance = settings["eq_impedance"]
        for equality in spec.equalities:  # the flex's edge equality (none without edges)
            equality.solref = [eq_timeconst(dt, settings), settings["eq_dampratio"]]
            equality.solimp = [impedance, impedance, 0.001, 0.5, 2.0]
        # the particle of each body, in MuJoCo's body order (the flex's vertices in point
        # order, then the loose particles)
        free = np.array([int(b.name.rsplit("_", 1)[1]) for b in spec.bodies[1:]], np.int64)
        for body, k in zip(spec.bodies[1:], free, strict=True):
            body.mass = model.masses[k]
        self._add_springs(spec, model)
        mjmodel = spec.compile()
        mjdata = mujoco.MjData(mjmodel)
        mjdata.qvel[:] = model.velocities[free].ravel()  # one slide joint per model axis
        mujoco.mj_forward(mjmodel, mjdata)
        return Setup(mjmodel, mjdata, spec, free)

    def _add_springs(self, spec: mujoco.MjSpec, model: Model) -> None:
        """Each compliant constraint (but one between two pins) as a spatial tendon with a
        spring, between sites at its particles' bodies (a pin's on the world)."""
        springs = np.flatnonzero(
            (model.compliance > 0) & ~(model.pinned[model.i] & model.pinned[model.j])
        )
        for e, c in enumerate(springs):
            ends = [
                (spec.worldbody, self.axes(model, model.positions[k]))
                if model.pinned[k]
                else (spec.body(f"{FLEX}_{k}"), np.zeros(3))
                for k in (int(model.i[c]), int(model.j[c]))
            ]
            hold_as_spring(two_site_tendon(spec, f"spring{e}", ends), model, int(c))

    def readout(
        self, model: Model, setup: Setup, qpos: np.ndarray, qvel: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Positions [m] and velocities [m/s], shape (k, n, d): each vertex's slide joints
        (one per model axis) move it from its t = 0 position."""
        k, free = len(qpos), setup.particles
        shape = (k, len(free), model.dim)
        pos = model.positions[free] + qpos.reshape(shape)
        return full_state(model, free, pos, qvel.reshape(shape))

    def _structure(
        self, model: Model, dt: float, settings: dict[str, Any], m: mujoco.MjModel
    ) -> dict[str, str]:
        return {
            "joints": (
                f"flexcomp direct dim 1, {'2' if model.dim == 2 else '3'} slide joints per "
                f"vertex, model axes = MuJoCo's{' (z = 0)' if model.dim == 2 else ''}"
            ),
            "loops": (
                f"{m.nflexedge} flex edges under one edge equality, " + softness(dt, settings, m)
                if m.nflex
                else "none (no rigid constraints: free particles on slide joints)"
            ),
            "springs": (
                f"{m.ntendon} spatial tendons of stiffness 1 / compliance and spring length "
                "rest (the compliant constraints)"
                if m.ntendon
                else "none (no compliant constraints)"
            ),
        }
