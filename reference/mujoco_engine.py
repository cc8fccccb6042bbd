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

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np

from reference.engine import RECORD_EVERY, SUBSTEPS, EngineBase, Setting, UnsupportedModel
from reference.topology import Tree, tree_of
from verlet import Model, Trajectory

INTEGRATORS: dict[str, tuple[str, int]] = {
    "euler": ("Euler", int(mujoco.mjtIntegrator.mjINT_EULER)),
    "rk4": ("RK4", int(mujoco.mjtIntegrator.mjINT_RK4)),
    "implicitfast": ("implicitfast", int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST)),
}

# Initial lengths and rates must agree with the rigid links to this relative tolerance.
_CONSISTENCY = 1e-9
# Deepest body nesting MuJoCo's XML parser accepts (measured: 497 nested bodies fail with
# XML_ELEMENT_DEPTH_EXCEEDED).
MAX_DEPTH = 496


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
    """Relative hinge angles q [rad] and rates [rad/s], shape (links,), from the model.

    Absolute angle from straight down: theta = atan2(dx, -dy) of each link; q is theta
    minus the parent link's theta (0 for links on the root).
    """
    d = model.positions[layout.particles] - model.positions[layout.parent_particle]
    v = model.velocities[layout.particles] - model.velocities[layout.parent_particle]
    theta = np.arctan2(d[:, 0], -d[:, 1])
    omega = (d[:, 0] * v[:, 1] - d[:, 1] * v[:, 0]) / np.einsum("kd,kd->k", d, d)
    pb = layout.parent_body
    has_parent = pb > 0
    q, qd = theta.copy(), omega.copy()
    q[has_parent] -= theta[pb[has_parent] - 1]
    qd[has_parent] -= omega[pb[has_parent] - 1]
    return q, qd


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


class MujocoEngine(EngineBase):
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

    def unsupported_reason(self, model: Model) -> str | None:
        if model.dim != 2:
            return f"only planar models (d = 2) are supported, the model has d = {model.dim}"
        tree = tree_of(model)
        if isinstance(tree, str):
            return tree
        layout = layout_of(tree)
        depth = np.zeros(len(layout.particles) + 1, dtype=np.int64)
        for k, parent in enumerate(layout.parent_body):
            depth[k + 1] = depth[parent] + 1
        if depth.max() > MAX_DEPTH:
            return (
                f"the tree is {depth.max()} links deep; MuJoCo's MJCF parser nests at most "
                f"{MAX_DEPTH} bodies"
            )
        parents = layout.parent_particle
        d = model.positions[layout.particles] - model.positions[parents]
        length = np.linalg.norm(d, axis=1)
        bad = np.flatnonzero(np.abs(length - layout.lengths) > _CONSISTENCY * layout.lengths)
        if bad.size:
            p = int(layout.particles[bad[0]])
            return (
                f"rigid links need initial lengths equal to rest; particle {p} is at "
                f"{length[bad[0]]!r} m from its parent, rest {layout.lengths[bad[0]]!r} m"
            )
        v = model.velocities[layout.particles] - model.velocities[parents]
        radial = np.einsum("kd,kd->k", d, v) / length
        bad = np.flatnonzero(
            np.abs(radial) > _CONSISTENCY * np.maximum(1.0, np.linalg.norm(v, axis=1))
        )
        if bad.size:
            p = int(layout.particles[bad[0]])
            return (
                f"rigid links need initial velocities that keep lengths; particle {p} "
                f"moves along its link at {radial[bad[0]]!r} m/s"
            )
        return None

    def setup(self, model: Model, dt: float, settings: dict[str, Any]) -> Setup:
        """Compile the world for validated ``settings`` and set the t = 0 state."""
        tree = tree_of(model)
        if isinstance(tree, str):
            raise UnsupportedModel(f"{self.name}: {tree}")
        layout = layout_of(tree)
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
        count = steps // every + 1
        nbody = m.nbody
        xi = np.empty((count, nbody, 3))
        cv = np.empty((count, nbody, 6))
        sc = np.empty((count, nbody, 3))
        energy = np.empty(count) if want_energy else None
        hook = _external_forces(model, setup)
        messages: list[str] = []
        warn = d.warning.number
        clean = warn.tobytes()
        kinematics, com_pos, com_vel = mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_comVel
        forward, step = mujoco.mj_forward, mujoco.mj_step
        failed_step: int | None = None
        recorded = 0
        with captured_warnings(messages), passive_callback(hook):
            t0 = time.perf_counter()
            xi[0], cv[0], sc[0] = d.xipos, d.cvel, d.subtree_com
            if energy is not None:
                energy[0] = d.energy[0] + d.energy[1]
            recorded = 1
            for s in range(1, steps + 1):
                step(m, d, substeps)
                if warn.tobytes() != clean:
                    failed_step = s - 1
                    break
                if s % every == 0:
                    if energy is not None:
                        forward(m, d)
                        energy[recorded] = d.energy[0] + d.energy[1]
                    else:
                        kinematics(m, d)
                        com_pos(m, d)
                        com_vel(m, d)
                    xi[recorded], cv[recorded], sc[recorded] = d.xipos, d.cvel, d.subtree_com
                    recorded += 1
            positions, velocities = self._to_model_axes(model, layout, xi, cv, sc, recorded, m)
            wall = time.perf_counter() - t0

        # The first bad step: the one MuJoCo flagged (its start state had a bad qpos, qvel
        # or qacc), or the first recorded non-finite sample; samples from it on are dropped.
        sample_step = np.arange(recorded) * every
        bad_step = failed_step
        finite = np.isfinite(positions).all(axis=(1, 2)) & np.isfinite(velocities).all(axis=(1, 2))
        if not finite.all():
            first = int(sample_step[np.argmin(finite)])
            bad_step = first if bad_step is None else min(bad_step, first)
        keep = slice(None) if bad_step is None else sample_step < bad_step
        times = (np.arange(recorded) * dt * every)[keep]
        positions, velocities = positions[keep], velocities[keep]
        if energy is not None:
            energy = energy[:recorded][keep]
        blew_up_at = None if bad_step is None else bad_step * dt

        info: dict[str, Any] = {
            "warnings": messages,
            "warning_counts": {mujoco.mjtWarning(k).name: int(c) for k, c in enumerate(warn) if c},
            "mujoco_time": float(d.time),
            "body_particles": layout.particles.tolist(),
            "mjcf": setup.xml,
        }
        if energy is not None:
            info["energy"] = energy
        return Trajectory(
            times=times,
            positions=positions,
            velocities=velocities,
            wall_seconds=wall,
            settings=self._record(model, dt, settings, m),
            blew_up_at=blew_up_at,
            info=info,
        )

    @staticmethod
    def _to_model_axes(
        model: Model,
        layout: Layout,
        xi: np.ndarray,
        cv: np.ndarray,
        sc: np.ndarray,
        recorded: int,
        m: mujoco.MjModel,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Recorded xipos / cvel of ``recorded`` samples as (k, n, 2) model-axis arrays."""
        xi, cv, sc = xi[:recorded], cv[:recorded], sc[:recorded]
        n = model.particle_count
        positions = np.broadcast_to(model.positions, (recorded, n, 2)).copy()
        velocities = np.zeros((recorded, n, 2))  # the pinned root never moves
        positions[:, layout.particles] = xi[:, 1:, ::2]
        v = _com_velocity(xi, cv, sc, np.asarray(m.body_rootid))
        velocities[:, layout.particles] = v[:, :, ::2]
        return positions, velocities

    def _record(
        self, model: Model, dt: float, settings: dict[str, Any], m: mujoco.MjModel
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
        return {
            "engine": self.name,
            "version": self.version,
            "dt": dt,
            **settings,
            "timestep": float(m.opt.timestep),
            "joints": "hinge axis (0, -1, 0), model (x, y) = MuJoCo (x, z)",
            "drag": drag,
            "wind": wind,
            "damping": "none (joint damping, armature, frictionloss 0)",
            "contact": "disabled",
            "autoreset": "disabled; a MuJoCo warning ends the run (blew_up_at)",
        }
