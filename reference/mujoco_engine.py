"""MuJoCo behind the engine protocol: rigid links in reduced coordinates, planar or 3-D.

The links span the model from its pins (`reference.topology.forest_of`): planar links turn
on hinges, 3-D links on ball joints. The world is built with `mujoco.MjSpec`
(`reference.mujoco_build`, no nesting limit) and stepped by MuJoCo's own C loop,
`mujoco.rollout`, which records the full physics state (time, qpos, qvel) after every
mj_step. Bob positions and velocities are computed from the recorded joint state after the
loop (the readout, `reference.mujoco_state`: exact kinematics of qpos/qvel vectorized over
the samples, not an mj_kinematics call per sample), timed on its own. A planar model's
(x, y) plane is MuJoCo's (x, z) plane, a 3-D model's axes are MuJoCo's; every array
returned is in the model's own axes.

An inequality constraint (kind min / max) is a limited spatial tendon beside the links
(`reference.mujoco_limits`; planar models only, see LIMITS_3D).
Every constraint the spanning trees leave out (a loop of the cloth, the hanging rope's
second pin) is a spatial tendon between its two bobs (or a bob and a world site at the pin)
held at its rest length by a tendon equality. MuJoCo's equalities are soft: the solver
treats each as a damped spring whose stiffness follows solref (time constant tc, damping
ratio zeta) and whose give follows solimp's impedance d. At rest the stretch is
r = (1 - d) tc^2 zeta^2 invweight0 T (T the tension; tested), and in motion the strain
falls like tc^2. Measured (RK4, dt = 1/240 s, max strain of any link over the run / at
the end; the spanning trees' links stay rigid to 1e-15):

| solref, solimp d | hanging rope, 10 s | 6x6 cloth, 2 s | 6x6 cloth-3d, 1 s |
|---|---|---|---|
| MuJoCo's defaults (0.02, 1), (0.9 .. 0.95) | 0.23 / 0.024 | 0.013 / 0.0052 | 0.20 / 0.075 |
| (2 timesteps, 1), 0.99 | 0.047 / 8.5e-4 | 0.0028 / 2.1e-4 | 0.073 / 0.012 |
| (2 timesteps, 1), 0.9999: the defaults here | 0.046 / 8.5e-6 | 0.0027 / 1.5e-4 | 0.073 / 0.012 |
| the same, 4 substeps | 0.0032 / 5.3e-7 | 2.0e-4 / 5.0e-5 | 0.0079 / 0.0021 |
| (timestep / 2, 1), 0.99, refsafe off | 0.0071 / 5.3e-5 | 5.1e-4 / 1.2e-4 | 0.017 / 0.0038 |

The settled rope is off the closed-form shape by 8.0e-4 m with MuJoCo's defaults and by
1.5e-6 m (motion left after 10 s) with the defaults here. The defaults are what a MuJoCo
user after stiff constraints sets: the smallest time constant refsafe allows (2
timesteps, so it shrinks with substeps), critical damping and the largest impedance
MuJoCo accepts (mjMAXIMP = 0.9999); a smaller time constant is stiffer with RK4 but makes
Euler blow up in the first 0.05 s on all three (implicitfast too, on the rope).

The pins (setting ``pins``, `reference.mujoco_pins`, which has the measurements): the world
(the trees' roots) or, with ``connect``, bobs held at their points by connect equalities;
the default ``auto`` holds them by connect equalities where the model has two or more pins,
the integrator is RK4 and the equalities' time constant is at least one timestep (the held
rope and cloth 250 to 750 times closer to the truth), the world otherwise.

A timeline (`reference.mujoco_events`): a pin the timeline releases is a bob from the
start (the model built as its releases leave it), held at the pin by a connect equality
(the loops' solref and solimp: at rest it gives 5.5e-8 m under the V's 1 kg) that is
switched off right after the event's step, the run rolled out in pieces between the
event steps; a removed loop's tendon equality is switched off the same way. Pinning a
particle where it is, and removing a link, a spring or a limit, are refused per model.

A part of the model that no link ties to a pin (a projectile, a free-falling net) hangs
from a free root: its lowest-indexed particle on slide joints along the model's axes.
Compliant constraints are never links: each is a spatial tendon between its two bobs with
stiffness 1 / compliance and spring length rest, so it pulls (l - rest) / compliance along
the bond, as the model defines it. Refused: models whose every particle is pinned, or
whose t = 0 state is not one of rigid links (a spring may start stretched).

MuJoCo's traps, each handled here:
- On a bad state `mj_step` silently resets to qpos0 (autoreset) and writes
  ``MUJOCO_LOG.TXT`` into the working directory. Autoreset is disabled; the rollout stops
  at the first warning (its counters are checked before every mj_step) and the adapter
  checks them after it (a warning ends the run: ``blew_up_at``); a warning handler keeps
  the message in ``info["warnings"]`` instead of a log file.
- MuJoCo's defaults (timestep 0.002 s, Euler) are never used: timestep = dt / substeps and
  the integrator are set explicitly.
- After `mj_step` the derived quantities (``xipos``, ``cvel``, ``energy``) describe the
  state before the last integration, not ``qpos``/``qvel``: positions and velocities come
  from the recorded qpos/qvel, and MuJoCo's own energy (the ``energy`` setting) from
  `mj_forward` on each recorded state.
- Bobs are the bodies' centres of mass (``xipos``), not the joint frames (``xpos``).
- A ball joint's qpos is a quaternion (w, x, y, z) and its qvel the angular velocity
  relative to the parent *in the body's own rotated frame* (nq = 4, nv = 3 per joint): the
  readout rotates it into the world before summing down the tree.
- `mujoco.rollout` zeroes ``xfrc_applied`` unless it is a control: constant wind is
  passed as the rollout's control; with drag, wind and drag are written by a passive-force
  hook at every force evaluation.
- `mujoco.rollout` also zeroes the constraint solver's warmstart (``qacc_warmstart``)
  unless given one: every chunk gets the previous chunk's, so a chunked run is the same
  run to the bit.
- ``mjEQ_DISTANCE`` is still in the enum but was removed in MuJoCo 2.2.2 (compiling one
  fails): a distance is a two-site spatial tendon under a tendon equality.
- A tendon equality holds ten_length - tendon_length0 = polycoef[0], relative to the
  length at qpos0, not an absolute length; and MuJoCo weighs each constraint's softness
  by ``invweight0``, also computed at qpos0. The bodies are built in the t = 0 pose, so
  qpos0 is the start (a bare model's hangs every link straight down, where a loop's two
  bobs may coincide), and polycoef[0] = rest - tendon_length0 is set after compiling.
- refsafe (on by default) silently raises a solref time constant below 2 timesteps to 2
  timesteps: an ``eq_timeconst`` below that switches refsafe off, so the setting holds.
- `mujoco.rollout` restarts ``eq_active`` from ``eq_active0`` unless it is a control: a
  switched-off equality is switched off in both (``data.eq_active``, ``model.eq_active0``),
  so a run is, to the bit, a plain mj_step loop that switches ``data.eq_active`` (tested).
- A tendon's spring length defaults to -1, its length at qpos0 (here the t = 0 pose, which
  a spring may start stretched from): the rest length is set explicitly.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout

from reference import mujoco_events, mujoco_pins
from reference.engine import RECORD_EVERY, SUBSTEPS, EngineBase, Setting, SettingError
from reference.kinematics import sliding_reason, stretched_reason
from reference.mujoco_build import INTEGRATORS, Layout, build_spec, hold_loop_lengths, layout_of
from reference.mujoco_limits import add_limits
from reference.mujoco_state import StartPose, bob_states, start_pose, to_mujoco
from reference.stepping import NON_FINITE, Samples, trajectory
from reference.topology import Forest, equalities, forest_of
from verlet import Model, Trajectory, timeline

# What mujoco.rollout records after every mj_step: time, qpos, qvel (act etc. are empty).
FULL_STATE = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
# MuJoCo's bounds on a constraint's impedance d (mjMINIMP, mjMAXIMP in mjmodel.h)
IMPEDANCE_MIN, IMPEDANCE_MAX = 0.0001, 0.9999
# MuJoCo's refsafe keeps solref's time constant at or above this many timesteps
REFSAFE_STEPS = 2.0
# Largest rollout output buffer [bytes]; longer runs go through it in chunks (each one
# starts from the last state of the previous and its solver warmstart, qacc_warmstart).
CHUNK_BYTES = 1 << 26


@dataclass(frozen=True)
class Setup:
    """A compiled MuJoCo world at t = 0 (qpos, qvel set and mj_forward called).

    mjmodel, mjdata: MuJoCo's model and data. spec: the MjSpec it was compiled from.
    particles: shape (nbody - 1,), the particle each moving body carries. layout: the
    links behind the bodies and pose: the t = 0 pose they were built in (None for bodies
    that are particles, as a flex's vertices are). built: the model the bodies were built
    from (`reference.mujoco_pins.built_model`; None: the flex's, the model itself).
    """

    mjmodel: mujoco.MjModel
    mjdata: mujoco.MjData
    spec: mujoco.MjSpec
    particles: np.ndarray
    layout: Layout | None = None
    pose: StartPose | None = None
    built: Model | None = None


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


def wind_forces(wind: np.ndarray, nbody: int) -> np.ndarray | None:
    """The constant wind [N] (3,), in MuJoCo's axes, on every bob as MuJoCo's xfrc_applied,
    shape (nbody * 6,) (force at each body's centre of mass; the world body gets none), or
    None without wind."""
    if not np.any(wind):
        return None
    xfrc = np.zeros((nbody, 6))
    xfrc[1:, :3] = wind
    return xfrc.ravel()


def drag_hook(model: Model, setup: Setup, wind: np.ndarray) -> Callable[[Any, Any], None] | None:
    """The passive hook that writes wind and drag into xfrc_applied (at each body's centre
    of mass), or None without drag.

    It computes F = wind - m * drag * v_com (wind (3,) [N] in MuJoCo's axes) from the state
    of every force evaluation (each RK4 stage included), so drag is exact to the
    integrator's order.
    """
    if model.drag == 0:
        return None
    rate_mass = (model.drag * model.masses[setup.particles])[:, None]
    root = np.asarray(setup.mjmodel.body_rootid)[1:]

    def hook(_m: Any, d: Any) -> None:
        # cvel = (w, v at the root's subtree centre of mass): a bob moves at v + w x r
        # (planar hinges about y: w = (0, w_y, 0) exactly, so this stays in the x-z plane)
        cvel = d.cvel[1:]
        r = d.xipos[1:] - d.subtree_com[root]
        d.xfrc_applied[1:, :3] = wind - rate_mass * (cvel[:, 3:] + np.cross(cvel[:, :3], r))

    return hook


@dataclass(frozen=True)
class Rolled:
    """What `roll_out` recorded.

    states: shape (k, nstate), the full physics state at t = 0 and after every
    ``record_every``-th step (rows after a flagged step repeat its state). flagged: the
    0-based index of the mj_step (substep) during which MuJoCo raised a warning, or None.
    seconds: wall time of the rollout calls [s].
    """

    states: np.ndarray
    flagged: int | None
    seconds: float


def roll_out(
    m: mujoco.MjModel,
    d: mujoco.MjData,
    substeps: int,
    every: int,
    steps: int,
    xfrc: np.ndarray | None = None,
) -> Rolled:
    """Run steps * substeps mj_steps from d's state in `mujoco.rollout`, in chunks of at
    most CHUNK_BYTES of output, keeping the state after every ``every``-th step.

    xfrc: shape (nbody * 6,), xfrc_applied held at every step (the rollout's control), or
    None for zero (the rollout clears xfrc_applied when it is not a control).
    """
    nstate = mujoco.mj_stateSize(m, FULL_STATE)
    spec = int(mujoco.mjtState.mjSTATE_XFRC_APPLIED)
    per_step = nstate + (0 if xfrc is None else len(xfrc))
    stride = substeps * every
    chunk = stride * max(1, CHUNK_BYTES // (8 * per_step * stride))
    total = steps * substeps
    state0 = np.empty(nstate)
    mujoco.mj_getState(m, d, state0, FULL_STATE)
    kept = [state0[None].copy()]
    buf = np.empty((1, min(chunk, total), nstate))
    flagged, done, seconds = None, 0, 0.0
    while done < total:
        n = min(chunk, total - done)
        out = buf if n == buf.shape[1] else np.empty((1, n, nstate))
        control = None if xfrc is None else np.tile(xfrc, (1, n, 1))
        warm = d.qacc_warmstart.copy()  # the rollout would zero it
        t0 = time.perf_counter()
        rollout.rollout(
            m, d, state0, control, control_spec=spec, nstep=n, initial_warmstart=warm, state=out
        )
        seconds += time.perf_counter() - t0
        kept.append(out[0, stride - 1 :: stride].copy())
        if d.warning.number.any():
            # the rollout stops at a warning and repeats that state to the end
            flagged = done + int(np.argmax(out[0, :, 0] == out[0, -1, 0]))
            break
        state0 = out[0, -1].copy()
        done += n
    return Rolled(np.concatenate(kept), flagged, seconds)


def roll_out_switching(
    m: mujoco.MjModel,
    d: mujoco.MjData,
    substeps: int,
    every: int,
    steps: int,
    xfrc: np.ndarray | None,
    switches: list[tuple[int, list[int]]],
) -> Rolled:
    """`roll_out` of a model whose equalities the timeline switches off: the run is
    rolled out in pieces between the event steps (each piece from d's state and
    warmstart, as `roll_out` chains its chunks), the equalities of step k switched off
    right after step k (before any step for k = 0), so the sample at step k shows the
    state the event acts on and step k + 1 is the first without them
    (`verlet.timeline`); the samples kept are every ``every``-th step's of the whole run."""
    state0 = np.empty(mujoco.mj_stateSize(m, FULL_STATE))
    mujoco.mj_getState(m, d, state0, FULL_STATE)
    pieces, flagged, seconds, start = [state0[None]], None, 0.0, 0
    for k, ids in [*switches, (steps, [])]:
        if k > start:
            rolled = roll_out(m, d, substeps, 1, k - start, xfrc)
            pieces.append(rolled.states[1:])
            seconds += rolled.seconds
            if rolled.flagged is not None:
                flagged = start * substeps + rolled.flagged
                break
            start = k
        mujoco_events.switch_off(m, d, ids)
    return Rolled(np.concatenate(pieces)[::every], flagged, seconds)


PLANAR_INERTIA = 1e-12  # [kg m^2] a hinge's bob: it only adds to m L^2 (shift I / (2 m L^2))
BALL_INERTIA = 1e-9  # [kg m^2] a ball joint's twist about its rod has only this inertia


def bob_inertia(model: Model, settings: dict[str, Any]) -> float:
    """The bobs' diagonal inertia [kg m^2]: the setting, or where it is 0 the default of
    the joint kind. A hinge's bob adds I to the link's m L^2, slowing the pendulum by
    I / (2 m L^2): MuJoCo's 1e-9 floored RK4's error against the point-mass truth at
    1.5e-8 m on the 10-s pendulum (order 0.2 below dt 1/240); 1e-12 lowers the floor a
    thousandfold. A ball joint also turns about its rod, where the bob's inertia is all
    there is: at 1e-12 the mass matrix is too ill-conditioned (a planar release drifts
    1e-7 m out of its plane with Euler), so 3-D models keep 1e-9."""
    value = float(settings.get("inertia", 0.0))
    if value > 0:
        return value
    return PLANAR_INERTIA if model.dim == 2 else BALL_INERTIA


def eq_timeconst(dt: float, settings: dict[str, Any]) -> float:
    """The loops' solref time constant [s]: the setting, or 2 MuJoCo timesteps if unset."""
    if settings["eq_timeconst"] is not None:
        return float(settings["eq_timeconst"])
    return REFSAFE_STEPS * dt / settings["substeps"]


def guard(spec: mujoco.MjSpec, dt: float, settings: dict[str, Any]) -> None:
    """Switch autoreset off (a warning ends the run instead), and refsafe too when the
    equalities' time constant is below 2 timesteps (refsafe would silently raise it)."""
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    if eq_timeconst(dt, settings) < REFSAFE_STEPS * dt / settings["substeps"]:
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_REFSAFE)


class MujocoEngine(EngineBase):
    """MuJoCo in reduced coordinates: rigid links hanging from pins, planar (hinges) or
    3-D (ball joints), loops and second pins held by tendon equalities."""

    name = "mujoco"
    events = True  # releases and loop removals: equalities switched off (`mujoco_events`)
    limits = True  # kinds max / min: limited spatial tendons (`reference.mujoco_limits`)
    version = mujoco.__version__
    dims = (2, 3)
    settings_spec = {
        "integrator": Setting(
            "integrator", "choice", "rk4", "MuJoCo integrator", tuple(INTEGRATORS)
        ),
        "substeps": SUBSTEPS,
        "iterations": Setting(
            "iterations",
            "int",
            100,
            "constraint solver iterations (opt.iterations); no effect without loops",
            low=1,
        ),
        "record_every": RECORD_EVERY,
        "inertia": Setting(
            "inertia",
            "float",
            0.0,
            "diagonal inertia of each bob; 0 = 1e-12 on planar models (hinges), 1e-9 in 3-D "
            "(ball joints)",
            low=0.0,
            unit="kg m^2",
        ),
        "energy": Setting(
            "energy",
            "bool",
            False,
            "compute MuJoCo's own energy at every step and record it in info['energy'] (slower)",
        ),
        "eq_timeconst": Setting(
            "eq_timeconst",
            "float",
            None,
            "time constant of the loops' tendon equalities (solref[0]); unset: 2 x timestep, "
            "the stiffest MuJoCo's refsafe allows (below that refsafe is switched off)",
            low=1e-9,
            unit="s",
        ),
        "eq_dampratio": Setting(
            "eq_dampratio",
            "float",
            1.0,
            "damping ratio of the loops' tendon equalities (solref[1])",
            low=1e-6,
        ),
        "eq_impedance": Setting(
            "eq_impedance",
            "float",
            IMPEDANCE_MAX,
            "impedance d of the loops' tendon equalities (solimp dmin = dmax); the static "
            "stretch grows like 1 - d",
            low=IMPEDANCE_MIN,
            high=IMPEDANCE_MAX,
        ),
        "pins": Setting(
            "pins",
            "choice",
            "auto",
            "world: the pins are the world (the trees' roots); connect: every pin a bob held "
            "at its point by a connect equality; auto: connect with RK4 on two or more pins "
            "(eq_timeconst at least one timestep), else world",
            mujoco_pins.PINS,
        ),
    }

    def _unsupported_reason(self, model: Model) -> str | None:
        if model.has_limits and model.dim == 3:
            return LIMITS_3D
        return self._build_reason(model, "world")

    def _build_reason(self, model: Model, pins: str) -> str | None:
        """Why ``model`` cannot be built with ``pins`` (world or connect), or None."""
        built = mujoco_pins.built_model(model, pins)
        reason = mujoco_events.events_reason(model, built)
        if reason is not None:
            return f"switches equalities off only: {reason}"
        # the limits are tendons beside the links; a released pin is a bob from the start
        built = equalities(built)
        forest = forest_of(built)
        if forest.order.size == 0:
            return "needs at least one free particle, every particle is pinned"
        link = ~forest.free_root
        rigid = built.compliance == 0
        return (
            stretched_reason(built, built.i[rigid], built.j[rigid], built.rest[rigid])
            or sliding_reason(built, forest.parent[link], forest.order[link])
            or sliding_reason(built, built.i[forest.loops], built.j[forest.loops])
        )

    def settings_reason(
        self, model: Model, settings: Mapping[str, Any], dt: float | None = None
    ) -> str | None:
        """Why ``pins`` = connect cannot build ``model`` (auto falls back to world), or None;
        ``dt`` [s] does not matter here."""
        if settings.get("pins") != "connect":
            return None
        reason = self._build_reason(model, "connect")
        return None if reason is None else f"pins = connect: {reason}"

    def pins_used(self, model: Model, dt: float, settings: Mapping[str, Any]) -> tuple[str, str]:
        """The build of ``model``'s pins at steps of ``dt`` [s] under validated ``settings``
        (world or connect) and why (auto's rule, `reference.mujoco_pins`)."""
        asked = settings["pins"]
        if asked != "auto":
            return asked, "set"
        timestep = dt / settings["substeps"]
        why = mujoco_pins.auto_reason(
            model, settings["integrator"], eq_timeconst(dt, dict(settings)), timestep
        )
        if why is None:
            failed = self._build_reason(model, "connect")
            if failed is None:
                return "connect", "auto: two or more pins, RK4"
            why = f"connect cannot be built: {failed}"
        return "world", f"auto: {why}"

    def forest(self, model: Model, pins: str = "world") -> Forest:
        """The model's links, loops and springs (`forest_of` of its equalities, as MuJoCo
        builds it with ``pins``: a released pin is a bob from the start, and with connect
        every pin)."""
        return forest_of(equalities(mujoco_pins.built_model(model, pins)))

    def setup(self, model: Model, dt: float, settings: dict[str, Any]) -> Setup:
        """Compile the world for validated ``settings`` and set the t = 0 state (a pin the
        timeline releases, and with ``pins`` connect every pin, is a bob held by a connect
        equality, `mujoco_events`)."""
        reason = self.settings_reason(model, settings)
        if reason is not None:
            raise SettingError(f"{self.name}: {reason}")
        pins, _ = self.pins_used(model, dt, settings)
        timed, model = model, mujoco_pins.built_model(model, pins)
        layout = layout_of(forest_of(equalities(model)))
        pose = start_pose(model, layout.parent_particle, layout.particles, layout.parent_link)
        solref = (eq_timeconst(dt, settings), settings["eq_dampratio"])
        solimp = (settings["eq_impedance"], settings["eq_impedance"], 0.001, 0.5, 2.0)
        spec = build_spec(
            equalities(model),
            layout,
            timestep=dt / settings["substeps"],
            integrator=settings["integrator"],
            inertia=bob_inertia(model, settings),
            iterations=settings["iterations"],
            energy=settings["energy"],
            pose=pose,
            solref=solref,
            solimp=solimp,
        )
        if self.limits:
            add_limits(spec, model, layout, solref, solimp)
        mujoco_events.add_holds(spec, mujoco_pins.held(timed, pins), layout, solref, solimp)
        guard(spec, dt, settings)
        mjmodel = spec.compile()
        hold_loop_lengths(mjmodel, equalities(model), layout)
        mjdata = mujoco.MjData(mjmodel)
        mjdata.qpos[:] = pose.qpos
        mjdata.qvel[:] = pose.qvel
        mujoco.mj_forward(mjmodel, mjdata)
        return Setup(mjmodel, mjdata, spec, layout.particles, layout, pose, model)

    def axes(self, model: Model, vectors: np.ndarray) -> np.ndarray:
        """Model vectors (..., d) in the MuJoCo world's axes (..., 3)."""
        return to_mujoco(model, vectors)

    def readout(
        self, model: Model, setup: Setup, qpos: np.ndarray, qvel: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Positions [m] and velocities [m/s], shape (k, n, d), of the recorded joint
        states qpos (k, nq), qvel (k, nv)."""
        layout, pose = setup.layout, setup.pose
        assert layout is not None and pose is not None  # built by `setup`
        return bob_states(
            model,
            pose,
            layout.particles,
            layout.parent_particle,
            layout.parent_link,
            layout.lengths,
            qpos,
            qvel,
        )

    def _simulate(
        self, model: Model, dt: float, steps: int, settings: dict[str, Any]
    ) -> Trajectory:
        setup = self.setup(model, dt, settings)
        m, d = setup.mjmodel, setup.mjdata
        substeps, every = settings["substeps"], settings["record_every"]
        messages: list[str] = []
        wind = self.axes(model, model.wind)
        xfrc = None if model.drag else wind_forces(wind, m.nbody)
        # a released pin (with pins = connect, every pin) is a bob throughout
        built = timeline.released_model(model) if setup.built is None else setup.built
        with captured_warnings(messages), passive_callback(drag_hook(built, setup, wind)):
            if model.events:
                switches = mujoco_events.switches(model, built, m, dt, steps)
                rolled = roll_out_switching(m, d, substeps, every, steps, xfrc, switches)
            else:
                rolled = roll_out(m, d, substeps, every, steps, xfrc)
        counts = {mujoco.mjtWarning(k).name: int(c) for k, c in enumerate(d.warning.number) if c}
        mujoco_time = float(d.time)

        # blow-up rule: a warning during a substep of step s means the state after step
        # s - 1 (where that step started) was bad; so is a recorded state not finite
        bad, why = None, None
        if rolled.flagged is not None:
            bad = rolled.flagged // substeps
            why = "MuJoCo warning: " + (messages[-1] if messages else "")
        finite = np.isfinite(rolled.states).all(axis=1)
        if not finite.all() and (bad is None or int(np.argmin(finite)) * every < bad):
            bad, why = int(np.argmin(finite)) * every, NON_FINITE
        kept = len(rolled.states) if bad is None else min(len(rolled.states), -(-bad // every))
        states = rolled.states[:kept]

        t0 = time.perf_counter()
        nq, nv = m.nq, m.nv
        positions, velocities = self.readout(
            built, setup, states[:, 1 : 1 + nq], states[:, 1 + nq : 1 + nq + nv]
        )
        info: dict[str, Any] = {}
        if settings["energy"]:
            with captured_warnings(messages):
                info["energy"] = _mujoco_energy(m, d, states)
        readout = time.perf_counter() - t0

        samples = Samples(
            states=states,
            times=np.arange(kept) * dt * every,
            wall_seconds=rolled.seconds,
            blew_up_at=None if bad is None else bad * dt,
            failure=why,
        )
        info |= {
            "warnings": messages,
            "warning_counts": counts,
            "mujoco_time": mujoco_time,
            "body_particles": setup.particles.tolist(),
            "step_seconds": rolled.seconds,
            "readout_seconds": readout,
        }
        out = self._record(model, dt, steps, settings, m)
        return trajectory(model, samples, positions, velocities, out, info)

    def _record(
        self, model: Model, dt: float, steps: int, settings: dict[str, Any], m: mujoco.MjModel
    ) -> dict[str, Any]:
        """Every setting used, with how drag, wind, damping and energy were mapped."""
        drag = (
            f"xfrc_applied -m*{model.drag!r}*v at each bob's centre of mass, recomputed at "
            "every force evaluation (passive hook; RK4 stages included)"
            if model.drag
            else "none (drag = 0)"
        )
        wind = (
            "constant xfrc_applied at each bob's centre of mass (the rollout's control; with "
            "drag, written by the passive hook)"
            if np.any(model.wind)
            else "none (wind = 0)"
        )
        energy = (
            "mjENBL_ENERGY on: computed at every step; info['energy'] from mj_forward on "
            "each recorded state, after the loop"
            if settings["energy"]
            else "off (mjENBL_ENERGY not set)"
        )
        return self.record(
            dt,
            steps,
            settings,
            timestep=float(m.opt.timestep),
            inertia=bob_inertia(model, settings),
            eq_timeconst=eq_timeconst(dt, settings),
            **self._structure(model, dt, settings, m),
            drag=drag,
            wind=wind,
            damping="none (joint damping, armature, frictionloss 0)",
            contact="disabled",
            autoreset="disabled; a MuJoCo warning ends the run (blew_up_at)",
            mujoco_energy=energy,
            stepping="mujoco.rollout (MuJoCo's C loop); readout after the loop, timed apart",
        )

    def _structure(
        self, model: Model, dt: float, settings: dict[str, Any], m: mujoco.MjModel
    ) -> dict[str, str]:
        """How the particles and constraints became MuJoCo's joints and equalities."""
        lim = int(np.count_nonzero(model.kinds != "equal"))  # limited tendons, added last
        holds = int(np.count_nonzero(m.eq_type == mujoco.mjtEq.mjEQ_CONNECT))  # held pins
        loops = m.neq - holds
        pins, why = self.pins_used(model, dt, settings)
        released = len(mujoco_pins.held(model, "world"))
        timed = {
            "pins": pins,
            "pins_mapping": (
                f"connect: {holds} pins held as bobs by connect equalities "
                + (f"({released} released by the timeline)" if released else "")
                + ", "
                + softness(dt, settings, m)
                if pins == "connect"
                else "world: the pins are the trees' roots"
            )
            + f" ({why})",
        }
        if model.events:
            timed["events_mapping"] = (
                f"release: the bob held at its pin by a connect equality ({released}, the loops' "
                "solref and solimp); remove: a loop's tendon equality; each switched off "
                "(data.eq_active and model.eq_active0) after the event's step, the rollout "
                "in pieces between the event steps (verlet.timeline)"
            )
        return {
            "joints": (
                "hinge axis (0, -1, 0), model (x, y) = MuJoCo (x, z)"
                if model.dim == 2
                else "ball joints, model (x, y, z) = MuJoCo (x, y, z)"
            )
            + (f"; {roots} free roots on slide joints" if (roots := _free_roots(model, m)) else ""),
            "loops": (
                f"{loops} tendon equalities (one per rigid constraint off the spanning trees), "
                + softness(dt, settings, m)
                if loops
                else "none (a tree)"
            ),
            "springs": (
                f"{springs} spatial tendons of stiffness 1 / compliance and spring "
                "length rest (the compliant constraints)"
                if (springs := m.ntendon - loops - lim)
                else "none (no compliant constraints)"
            ),
            **(
                {
                    "limits": f"{lim} limited spatial tendons (kinds min / max), solref and "
                    "solimp of the equalities"
                }
                if lim
                else {}
            ),
            **timed,
        }


# measured: the 3-D ragdoll with limits 0.9 (ball joints) turns non-finite at 0.28 s (rk4),
# 0.30 s (euler), 1.08 s (implicitfast), also with 4 substeps, and with a bob inertia of
# 1e-6 and 1e-4 kg m^2 (1e-3 runs: 1 % of a link's m L^2, no longer point masses); without
# limits it runs
LIMITS_3D = (
    "its limited tendons on ball joints (3-D) turn non-finite within a second (measured on "
    "the 3-D ragdoll); limits map on planar hinges only"
)


def _free_roots(model: Model, m: mujoco.MjModel) -> int:
    """How many bodies of ``m`` are free roots (``model.dim`` slide joints each)."""
    return int(np.count_nonzero(m.jnt_type == mujoco.mjtJoint.mjJNT_SLIDE)) // model.dim


def softness(dt: float, settings: dict[str, Any], m: mujoco.MjModel) -> str:
    """The equalities' solref, solimp and refsafe, for the settings record."""
    refsafe = "off" if m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_REFSAFE else "on"
    return (
        f"solref ({eq_timeconst(dt, settings)!r}, {settings['eq_dampratio']!r}), "
        f"solimp d = {settings['eq_impedance']!r}, refsafe {refsafe}"
    )


def _mujoco_energy(m: mujoco.MjModel, d: mujoco.MjData, states: np.ndarray) -> np.ndarray:
    """MuJoCo's potential + kinetic energy [J] of each recorded state (k, nstate): set the
    state and call mj_forward (``energy`` after mj_step would lag by one step)."""
    energy = np.empty(len(states))
    for i, state in enumerate(states):
        mujoco.mj_setState(m, d, state, FULL_STATE)
        mujoco.mj_forward(m, d)
        energy[i] = d.energy[0] + d.energy[1]
    return energy
