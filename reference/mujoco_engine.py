"""MuJoCo behind the engine protocol: planar trees of rigid links in reduced coordinates.

Each link is a body with one hinge (axis (0, -1, 0), so +q swings toward +x) and a point
mass at its end (`<inertial pos="0 0 -L">` with a tiny diagonal inertia). The model's
(x, y) plane is MuJoCo's (x, z) plane; every array returned is in the model's own axes.

MuJoCo's traps, each handled here:
- On a bad state `mj_step` silently resets to qpos0 (autoreset) and writes
  ``MUJOCO_LOG.TXT`` into the working directory. Autoreset is disabled, the warning
  counters are checked after every step (a new warning ends the run: ``blew_up_at``),
  and a warning handler keeps the message in ``info["warnings"]`` instead of a log file.
- MJCF defaults (timestep 0.002 s, Euler) are never used: timestep = dt / substeps and
  the integrator are set explicitly.
- After `mj_step` the derived quantities (``xipos``, ``cvel``, ``energy``) describe the
  state before the last integration, not ``qpos``/``qvel``: they are recomputed before
  every readout (`mj_kinematics`, `mj_comPos`, `mj_comVel`; `mj_forward` when MuJoCo's own
  energy is recorded).
- Bobs are ``xipos`` (the body's centre of mass), not ``xpos`` (the joint frame).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np

from reference.engine import RECORD_EVERY, SUBSTEPS, Setting, TreeEngine
from reference.kinematics import link_angles, relative_to_parent, rigid_reason
from reference.stepping import full_state, step_loop, trajectory
from reference.topology import Tree
from verlet import Model, Trajectory

INTEGRATORS: dict[str, tuple[str, int]] = {
    "euler": ("Euler", int(mujoco.mjtIntegrator.mjINT_EULER)),
    "rk4": ("RK4", int(mujoco.mjtIntegrator.mjINT_RK4)),
    "implicitfast": ("implicitfast", int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST)),
}

# Deepest body nesting MuJoCo's XML parser accepts (measured: 497 nested bodies fail with
# XML_ELEMENT_DEPTH_EXCEEDED).
MAX_DEPTH = 496


def _sample_parts(nbody: int) -> list[tuple[int, int]]:
    """Where xipos, cvel and subtree_com lie in one recorded sample (energy is last)."""
    return [(0, 3 * nbody), (3 * nbody, 9 * nbody), (9 * nbody, 12 * nbody)]


@dataclass(frozen=True)
class Layout:
    """How MuJoCo's bodies map onto the model's particles.

    particles: shape (links,), the particle carried by body b + 1 (MuJoCo's body order,
    depth-first as written in the MJCF). parent_body: shape (links,), the MuJoCo body id
    of each link's parent body (0 = world). parent_particle: shape (links,), the particle
    each link hangs from. lengths: shape (links,) [m].
    """

    particles: np.ndarray
    parent_body: np.ndarray
    parent_particle: np.ndarray
    lengths: np.ndarray


def layout_of(tree: Tree) -> Layout:
    """The depth-first body order of ``tree`` (MuJoCo numbers bodies in MJCF order)."""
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


def _num(x: float) -> str:
    """A float as MJCF text that parses back to the same double."""
    return repr(float(x))


def build_mjcf(
    model: Model, layout: Layout, *, timestep: float, integrator: str, inertia: float
) -> str:
    """The MJCF text of a planar tree: nested hinge bodies, point mass at each link's end.

    timestep [s] of one mj_step; integrator a key of INTEGRATORS; inertia [kg m^2] the
    diagonal inertia of each bob about its centre of mass. Autoreset is not in the text:
    the engine disables it on the compiled model.
    """
    root = model.positions[int(np.flatnonzero(model.pinned)[0])]
    g = model.gravity
    masses = model.masses[layout.particles]
    inertial = " ".join([_num(inertia)] * 3)
    parts: list[str] = []
    open_bodies = [0]  # bodies come in depth-first order: close back up to the parent
    for k, parent in enumerate(layout.parent_body):
        while open_bodies[-1] != parent:
            parts.append("</body>")
            open_bodies.pop()
        pos = (
            f"{_num(root[0])} 0 {_num(root[1])}"
            if parent == 0
            else f"0 0 {_num(-layout.lengths[parent - 1])}"
        )
        parts.append(
            f'<body name="link{k}" pos="{pos}">'
            f'<joint name="hinge{k}" type="hinge" axis="0 -1 0"/>'
            f'<inertial pos="0 0 {_num(-layout.lengths[k])}" mass="{_num(masses[k])}" '
            f'diaginertia="{inertial}"/>'
        )
        open_bodies.append(k + 1)
    parts.extend(["</body>"] * (len(open_bodies) - 1))

    return (
        f"<mujoco model={quoteattr(model.name)}>"
        '<compiler angle="radian" inertiafromgeom="false"/>'
        f'<option timestep="{_num(timestep)}" gravity="{_num(g[0])} 0 {_num(g[1])}" '
        f'integrator="{INTEGRATORS[integrator][0]}">'
        '<flag contact="disable" energy="enable"/></option>'
        f"<worldbody>{''.join(parts)}</worldbody></mujoco>"
    )


def joint_state(model: Model, layout: Layout) -> tuple[np.ndarray, np.ndarray]:
    """Relative hinge angles q [rad] and rates [rad/s], shape (links,), from the model
    (`link_angles` of each link minus its parent link's; links on the root keep theirs)."""
    theta, omega = link_angles(model, layout.parent_particle, layout.particles)
    parent_link = layout.parent_body - 1
    return relative_to_parent(theta, parent_link), relative_to_parent(omega, parent_link)


@dataclass(frozen=True)
class Setup:
    """A compiled MuJoCo world at t = 0 (qpos, qvel set and mj_forward called).

    mjmodel, mjdata: MuJoCo's model and data. layout: body -> particle map. xml: the MJCF.
    """

    mjmodel: mujoco.MjModel
    mjdata: mujoco.MjData
    layout: Layout
    xml: str


@contextmanager
def captured_warnings(sink: list[str]) -> Iterator[None]:
    """Route MuJoCo's warning text into ``sink`` (no print, no MUJOCO_LOG.TXT), then restore
    the previous handler. The handler is process-wide, like MuJoCo's."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(sink.append)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


@contextmanager
def passive_callback(callback: Callable[[Any, Any], None] | None) -> Iterator[None]:
    """Install ``callback`` as MuJoCo's (process-wide) passive-force hook, then restore it."""
    if callback is None:
        yield
        return
    previous = mujoco.get_mjcb_passive()
    mujoco.set_mjcb_passive(callback)
    try:
        yield
    finally:
        mujoco.set_mjcb_passive(previous)


def _external_forces(model: Model, setup: Setup) -> Callable[[Any, Any], None] | None:
    """Write wind and drag into xfrc_applied (applied at each body's centre of mass).

    Without drag the constant wind is written once and None is returned. With drag the
    returned passive hook recomputes F = wind - m * drag * v_com from the state of every
    force evaluation (each RK4 stage included), so drag is exact to the integrator's order.
    """
    data, layout = setup.mjdata, setup.layout
    wind = np.array([model.wind[0], 0.0, model.wind[1]])
    data.xfrc_applied[1:, :3] = wind
    if model.drag == 0:
        return None
    rate_mass = model.drag * model.masses[layout.particles]
    root = np.asarray(setup.mjmodel.body_rootid)[1:]
    wind_x, wind_z = wind[0], wind[2]

    def hook(_m: Any, d: Any) -> None:
        # Planar hinges about y: w = (0, w_y, 0) exactly, so v = lin + w x r in (x, z) is
        # (lin_x + w_y r_z, lin_z - w_y r_x) (the lean form of _com_velocity).
        cvel = d.cvel[1:]
        r = d.xipos[1:] - d.subtree_com[root]
        force = d.xfrc_applied
        force[1:, 0] = wind_x - rate_mass * (cvel[:, 3] + cvel[:, 1] * r[:, 2])
        force[1:, 2] = wind_z - rate_mass * (cvel[:, 5] - cvel[:, 1] * r[:, 0])

    return hook


def _com_velocity(
    xipos: np.ndarray, cvel: np.ndarray, subtree_com: np.ndarray, rootid: np.ndarray
) -> np.ndarray:
    """Linear velocity [m/s] of each body's centre of mass, shape (k, nbody - 1, 3).

    cvel (k, nbody, 6) is [angular; linear] at the subtree centre of mass of each body's
    root, in world axes; move the linear part to xipos: v + w x (xipos - c).
    """
    w, v = cvel[:, 1:, :3], cvel[:, 1:, 3:]
    r = xipos[:, 1:] - subtree_com[:, rootid[1:]]
    return v + np.cross(w, r)


class MujocoEngine(TreeEngine):
    """MuJoCo in reduced coordinates: planar trees hanging from one pinned particle."""

    name = "mujoco"
    version = mujoco.__version__
    settings_spec = {
        "integrator": Setting(
            "integrator", "choice", "rk4", "MuJoCo integrator", tuple(INTEGRATORS)
        ),
        "substeps": SUBSTEPS,
        "iterations": Setting(
            "iterations",
            "int",
            100,
            "constraint solver iterations (opt.iterations); no effect without contacts",
            low=1,
        ),
        "record_every": RECORD_EVERY,
        "inertia": Setting(
            "inertia", "float", 1e-9, "diagonal inertia of each bob", low=1e-12, unit="kg m^2"
        ),
        "energy": Setting(
            "energy", "bool", False, "record MuJoCo's own energy in info['energy'] (slower)"
        ),
    }

    def _tree_reason(self, model: Model, tree: Tree) -> str | None:
        layout = layout_of(tree)
        depth = np.zeros(len(layout.particles) + 1, dtype=np.int64)
        for k, parent in enumerate(layout.parent_body):
            depth[k + 1] = depth[parent] + 1
        if depth.max() > MAX_DEPTH:
            return (
                f"the tree is {depth.max()} links deep; MuJoCo's MJCF parser nests at most "
                f"{MAX_DEPTH} bodies"
            )
        return rigid_reason(model, layout.parent_particle, layout.particles, layout.lengths)

    def setup(self, model: Model, dt: float, settings: dict[str, Any]) -> Setup:
        """Compile the world for validated ``settings`` and set the t = 0 state."""
        layout = layout_of(self.tree(model))
        timestep = dt / settings["substeps"]
        xml = build_mjcf(
            model,
            layout,
            timestep=timestep,
            integrator=settings["integrator"],
            inertia=settings["inertia"],
        )
        mjmodel = mujoco.MjModel.from_xml_string(xml)
        mjmodel.opt.timestep = timestep
        mjmodel.opt.integrator = INTEGRATORS[settings["integrator"]][1]
        mjmodel.opt.iterations = settings["iterations"]
        mjmodel.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        mjdata = mujoco.MjData(mjmodel)
        qpos, qvel = joint_state(model, layout)
        mjdata.qpos[:] = qpos
        mjdata.qvel[:] = qvel
        mujoco.mj_forward(mjmodel, mjdata)
        return Setup(mjmodel, mjdata, layout, xml)

    def _simulate(
        self, model: Model, dt: float, steps: int, settings: dict[str, Any]
    ) -> Trajectory:
        setup = self.setup(model, dt, settings)
        m, d, layout = setup.mjmodel, setup.mjdata, setup.layout
        substeps, every = settings["substeps"], settings["record_every"]
        want_energy = settings["energy"]
        nbody = m.nbody
        hook = _external_forces(model, setup)
        messages: list[str] = []
        warn = d.warning.number
        clean = warn.tobytes()
        kinematics, com_pos, com_vel = mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_comVel
        forward, step = mujoco.mj_forward, mujoco.mj_step
        # one sample: xipos (nbody, 3), cvel (nbody, 6), subtree_com (nbody, 3), energy
        buf = np.zeros(12 * nbody + 1)
        xi, cv, sc = (buf[a:b].reshape(nbody, -1) for a, b in _sample_parts(nbody))

        def advance(s: int) -> tuple[int, str] | None:
            step(m, d, substeps)
            if warn.tobytes() != clean:
                # the step that started from the bad qpos, qvel or qacc MuJoCo flagged
                return s - 1, "MuJoCo warning: " + (messages[-1] if messages else "")
            return None

        def read() -> np.ndarray:
            # after mj_step the derived quantities describe the state before the step
            if want_energy:
                forward(m, d)
                buf[-1] = d.energy[0] + d.energy[1]
            else:
                kinematics(m, d)
                com_pos(m, d)
                com_vel(m, d)
            xi[:], cv[:], sc[:] = d.xipos, d.cvel, d.subtree_com
            return buf

        with captured_warnings(messages), passive_callback(hook):
            samples = step_loop(advance, read, dt, steps, every, read_every_step=False)
        raw = samples.states
        parts = [raw[:, a:b].reshape(len(raw), nbody, -1) for a, b in _sample_parts(nbody)]
        positions, velocities = self._to_model_axes(model, layout, *parts, m)

        info: dict[str, Any] = {
            "warnings": messages,
            "warning_counts": {mujoco.mjtWarning(k).name: int(c) for k, c in enumerate(warn) if c},
            "mujoco_time": float(d.time),
            "body_particles": layout.particles.tolist(),
            "mjcf": setup.xml,
        }
        if want_energy:
            info["energy"] = raw[:, -1].copy()
        out = self._record(model, dt, steps, settings, m)
        return trajectory(model, samples, positions, velocities, out, info)

    @staticmethod
    def _to_model_axes(
        model: Model,
        layout: Layout,
        xi: np.ndarray,
        cv: np.ndarray,
        sc: np.ndarray,
        m: mujoco.MjModel,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Recorded xipos / cvel / subtree_com (k, nbody, .) as (k, n, 2) model-axis arrays."""
        v = _com_velocity(xi, cv, sc, np.asarray(m.body_rootid))
        return full_state(model, layout.particles, xi[:, 1:, ::2], v[:, :, ::2])

    def _record(
        self, model: Model, dt: float, steps: int, settings: dict[str, Any], m: mujoco.MjModel
    ) -> dict[str, Any]:
        """Every setting used, with how drag, wind and damping were mapped."""
        drag = (
            f"xfrc_applied -m*{model.drag!r}*v at each bob's centre of mass, recomputed at "
            "every force evaluation (passive hook; RK4 stages included)"
            if model.drag
            else "none (drag = 0)"
        )
        wind = (
            "constant xfrc_applied at each bob's centre of mass"
            if np.any(model.wind)
            else "none (wind = 0)"
        )
        return self.record(
            dt,
            steps,
            settings,
            timestep=float(m.opt.timestep),
            joints="hinge axis (0, -1, 0), model (x, y) = MuJoCo (x, z)",
            drag=drag,
            wind=wind,
            damping="none (joint damping, armature, frictionloss 0)",
            contact="disabled",
            autoreset="disabled; a MuJoCo warning ends the run (blew_up_at)",
        )
