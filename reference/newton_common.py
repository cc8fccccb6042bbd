"""What the Newton adapters share: the model built as Newton particles and springs, the
device, the step loop with its state swap and forces, and the float32 floor of a run.

Newton (NVIDIA's physics library on Warp) holds particles in float32 on a Warp device: the
CUDA GPU when Warp finds one, else the CPU. A planar model's (x, y) is Newton's (x, y, 0)
and every model's gravity is set as its vector: Newton's default is -9.81 along its up
axis z, which would pull a planar model out of its plane. Each free particle is a Newton
particle of its mass; a pin is a particle of mass 0 (kinematic: inverse mass 0, no gravity).
Each constraint is a spring of stiffness ke = 1 / compliance [N/m] (a rigid constraint gets
the engine's own stiffness, the XPBD adapter's default infinite) and damping kd = 0, with
the model's rest length. A model's timeline is applied between steps in the arrays the
solvers read at every launch (`_apply`): a released pin gets its inverse mass, wind and
drag rate, a new pin loses them and its velocity, a removed constraint's spring ke = 0;
every particle is then read out.

Traps handled here, each tested (tests/reference/test_newton.py):
- particle radius: add_particle's default radius is 0.1 m, and any radius > 0 makes the
  solvers push particles apart closer than two radii (particle-particle contact through a
  hash grid): every particle gets radius 0 (no contact at all);
- rest length: add_spring measures the rest length from the particles' positions when it is
  added; the model's own rest length is set after it;
- speed clamp: particle_max_velocity (1e5 m/s by default) rescales any faster particle: it is
  set to infinity;
- forces: a Newton state's particle_f is what the next step integrates and nothing clears it;
  with two states swapped every step, a force set once acts on every other step. The wind
  (a constant force per particle) and the drag force -m drag v are written into the input
  state before every substep;
- float32: positions and velocities round to about 6e-8 of their size every substep, and a
  velocity made from the difference of two positions, (x_new - x_old) / h, carries that
  error divided by h: the rounding alone moves a run by far more than 1e-7 (60-degree
  pendulum, 1 s at 1/240 s: 1.1e-4 m, the same algorithm in float32 against float64). Each
  run measures its own floor with a rounding twin (`rounding_floor`);
- Warp compiles a solver's kernels on first use (XPBD about 13 s on this machine without
  the backward kernels, 30 s with them) into its kernel cache (``WARP_CACHE_PATH``,
  default ~/.cache/warp), then loads them in milliseconds; `warm_up` does it once (under
  a lock shared by processes);
- kernel launches: an XPBD step of 10 iterations is some 40 kernel launches, each costing
  Python tens of microseconds however small the model (1.6 ms per step on the 50-particle
  rope here, VBD's 3.1 ms on the 6x6 cloth). Newton's own examples capture a step as a
  Warp graph and replay it, on the CPU too: 0.028 and 0.048 ms, bit-identical. ``graph``
  (default on) does that: the graph is captured before the clock starts;
- timing on a GPU: launches return before the kernels run, so every step ends with a
  device synchronize (inside the timed region, as the other engines' work is);
- garbage collection: `import newton` leaves about 500,000 objects (650,000 with a solver)
  that the collector scans at every full collection (0.3 s each) and at the interpreter's
  exit (about 2 s); `newton_library` freezes them (`gc.freeze`) once imported (test:
  `test_newtons_objects_are_frozen_out_of_the_collector`).
"""

from __future__ import annotations

import contextlib
import functools
import gc
import hashlib
import importlib.metadata
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from reference.c_output import c_output_muted
from reference.engine import RECORD_EVERY, SUBSTEPS, EngineBase, Setting
from reference.stepping import full_state, step_loop, trajectory
from verlet import Event, Model, Trajectory, timeline
from verlet.kernel_cache import file_lock

VERSION = (
    f"newton {importlib.metadata.version('newton')}, warp {importlib.metadata.version('warp-lang')}"
)
# The rounding twin runs the model translated by this fraction of its size along every
# axis: the same physics (gravity, wind and drag are the same everywhere), other roundings.
TWIN_SHIFT = 0.123


def _configure_warp():
    """Warp, with its module-load messages off (log level WARNING) and without the adjoint
    (backward) kernels, which nothing here differentiates: generating them more than
    doubles the first compile (XPBD: 30 s -> 13 s here) and changes no forward result.
    Both are Warp's global configuration, set before Newton's modules load."""
    import warp as wp

    wp.config.log_level = max(wp.config.log_level, 30)
    wp.config.enable_backward = False
    return wp


@functools.cache
def _quiet_warp():
    """`_configure_warp`'s Warp, initialised once (its missing-driver warning muted)."""
    wp = _configure_warp()
    with c_output_muted(2):  # "Could not find or load the NVIDIA CUDA driver" on a CPU
        wp.init()
    return wp


@functools.cache
def newton_library():
    """Newton, imported once (Warp quiet); then every object the process holds is frozen
    out of the garbage collector (`gc.freeze`): the half a million objects of Newton's
    import (Warp's parsed kernels) live as long as the process, and each full collection
    scanned them (0.3 s), as did the interpreter's exit (about 2 s of CPU a process)."""
    _quiet_warp()
    import newton

    gc.freeze()
    return newton


@functools.cache
def newton_solver(name: str):
    """The solver class ``newton.solvers.<name>``, imported on its first use (about
    150,000 objects more, frozen likewise)."""
    solver = getattr(newton_library().solvers, name)
    gc.freeze()
    return solver


def device_name() -> str:
    """The Warp device the adapters run on: ``cuda:0`` when Warp finds a GPU, else ``cpu``."""
    wp = _quiet_warp()
    return str(wp.get_preferred_device())


def to_newton(vectors: np.ndarray) -> np.ndarray:
    """Model vectors (..., d) -> Newton vectors (..., 3): planar (x, y) as (x, y, 0)."""
    v = np.asarray(vectors, dtype=float)
    out = np.zeros((*v.shape[:-1], 3))
    out[..., : v.shape[-1]] = v
    return out


@dataclass(frozen=True)
class Springs:
    """How the model's constraints became Newton springs: ke, shape (m,) [N/m] (inf: rigid
    in XPBD); rigid: shape (m,) bool, the constraints of compliance 0."""

    ke: np.ndarray
    rigid: np.ndarray


def spring_stiffness(model: Model, rigid_ke: float) -> Springs:
    """Each constraint's ke: 1 / compliance, or ``rigid_ke`` [N/m] where it is rigid."""
    compliance = np.asarray(model.compliance, float)
    rigid = compliance == 0
    ke = np.where(rigid, rigid_ke, 1.0 / np.where(rigid, 1.0, compliance))
    return Springs(ke, rigid)


def build_model(
    model: Model, springs: Springs, *, shift: float = 0.0, color: bool = False, device: str
):
    """The Newton model of ``model`` (translated by ``shift`` [m] along every axis): one
    particle per model particle (mass 0 at pins, radius 0), one spring per constraint
    (ke from ``springs``, kd 0, the model's rest length), the model's gravity vector, no
    speed clamp. color: run the particle coloring VBD needs."""
    newton = newton_library()
    pos = to_newton(model.positions + shift)
    vel = to_newton(model.velocities)
    builder = newton.ModelBuilder(gravity=tuple(to_newton(model.gravity).tolist()))
    builder.particle_max_velocity = float("inf")
    masses = np.where(model.pinned, 0.0, model.masses)
    for k in range(model.particle_count):
        builder.add_particle(tuple(pos[k]), tuple(vel[k]), float(masses[k]), radius=0.0)
    rest = np.asarray(model.rest, float)
    for c, (i, j) in enumerate(zip(model.i.tolist(), model.j.tolist(), strict=True)):
        builder.add_spring(i, j, float(springs.ke[c]), 0.0, 0.0)
        builder.spring_rest_length[-1] = float(rest[c])  # add_spring measured the positions
    if color:
        builder.color()
    return builder.finalize(device=device)


@dataclass(frozen=True)
class Stepper:
    """A built Newton run: ``advance(s)`` does step s (its substeps), ``read()`` gives the
    moving particles' state (k, 6) [m, m/s] in Newton's axes (a copy)."""

    advance: Callable[[int], None]
    read: Callable[[], np.ndarray]


@functools.cache
def _force_kernel():
    """The Warp kernel f = wind - rate v per particle (rate = m drag [kg/s]): the model's
    forces of a substep, from its start velocity."""
    wp = _quiet_warp()

    @wp.kernel
    def external_forces(
        qd: wp.array(dtype=wp.vec3),
        wind: wp.array(dtype=wp.vec3),
        rate: wp.array(dtype=float),
        f: wp.array(dtype=wp.vec3),
    ):
        k = wp.tid()
        f[k] = wind[k] - rate[k] * qd[k]

    return external_forces


def make_stepper(
    newton_model,
    solver,
    model: Model,
    moving: np.ndarray,
    h: float,
    substeps: int,
    graph: bool,
    plan: Mapping[int, tuple[Event, ...]] | None = None,
) -> Stepper:
    """The step closures of ``solver`` on ``newton_model``: two states swapped after every
    substep of h [s] (an odd count copies the last one back, so every step starts from the
    first state); before each substep a kernel writes the input state's particle_f: the
    wind plus the drag force -m drag v (zero without either). graph: capture a step's
    launches as a Warp graph once and replay it, as Newton's own examples do; else launch
    every kernel from Python. plan: the model's events by the step after which they apply
    (`verlet.timeline.schedule`; those of step 0 before the first), see `_apply`."""
    wp = _quiet_warp()
    states = [newton_model.state(), newton_model.state()]
    control = newton_model.control()
    device = newton_model.device
    every = np.broadcast_to(model.wind, model.positions.shape)
    wind = wp.array(
        np.where(model.pinned[:, None], 0.0, to_newton(every)), dtype=wp.vec3, device=device
    )
    rate = wp.array(
        np.where(model.pinned, 0.0, model.masses) * model.drag, dtype=float, device=device
    )
    kernel, n = _force_kernel(), model.particle_count
    sync = (lambda: None) if device.is_cpu else wp.synchronize_device

    def step() -> None:
        """One step from states[0] into states[0]: substeps swap the two states' roles,
        and an odd count ends in states[1], copied back."""
        for k in range(substeps):
            a, b = states[k % 2], states[(k + 1) % 2]
            wp.launch(kernel, dim=n, inputs=[a.particle_qd, wind, rate], outputs=[a.particle_f])
            solver.step(a, b, control, None, h)
        if substeps % 2:
            wp.copy(states[0].particle_q, states[1].particle_q)
            wp.copy(states[0].particle_qd, states[1].particle_qd)

    replay: Callable[[], None] = step
    if graph:  # capture records the launches, it does not step
        with wp.ScopedCapture(device=device) as capture:
            step()
        replay = functools.partial(wp.capture_launch, capture.graph)

    events = dict(plan or {})

    def advance(s: int) -> None:
        replay()
        sync()
        if s in events:
            _apply(newton_model, states[0], model, events[s], wind, rate)

    if 0 in events:
        _apply(newton_model, states[0], model, events[0], wind, rate)

    if device.is_cpu:  # numpy views of the CPU arrays, made once (numpy() costs 15 us)
        views = [(s.particle_q.numpy(), s.particle_qd.numpy()) for s in states]

        def arrays(k: int) -> tuple[np.ndarray, np.ndarray]:
            return views[k]
    else:  # a device array is copied to the host on every read

        def arrays(k: int) -> tuple[np.ndarray, np.ndarray]:
            return states[k].particle_q.numpy(), states[k].particle_qd.numpy()

    def read() -> np.ndarray:
        q, qd = arrays(0)
        return np.concatenate([q[moving], qd[moving]], 1)

    return Stepper(advance, read)


def _apply(newton_model, state, model: Model, events: tuple[Event, ...], wind, rate) -> None:
    """Apply ``events`` between two steps, in the arrays the solver reads at every launch
    (a captured graph reads them too): a release gives the particle its inverse mass (it
    then gets gravity), its wind and its drag rate; a pin sets them to 0 and stops it; a
    removed constraint's spring gets ke = 0 (XPBD: infinite compliance, no correction;
    VBD: no energy)."""
    inv = newton_model.particle_inv_mass.numpy()
    mass = newton_model.particle_mass.numpy()
    forces, rates = wind.numpy(), rate.numpy()
    ke = newton_model.spring_stiffness.numpy()
    qd = state.particle_qd.numpy()
    for e in events:
        p = e.index
        if e.kind == "remove":
            ke[p] = 0.0
            continue
        m = 0.0 if e.kind == "pin" else float(e.mass)
        inv[p], mass[p] = (0.0 if m == 0.0 else 1.0 / m), m
        forces[p] = 0.0 if m == 0.0 else to_newton(model.wind)
        rates[p] = m * model.drag
        if m == 0.0:
            qd[p] = 0.0
    for array, values in (
        (newton_model.particle_inv_mass, inv),
        (newton_model.particle_mass, mass),
        (wind, forces),
        (rate, rates),
        (newton_model.spring_stiffness, ke),
        (state.particle_qd, qd),
    ):
        array.assign(values)  # in place: a captured graph keeps reading the same memory


def rounding_floor(positions: np.ndarray, twin: np.ndarray) -> float:
    """The float32 floor of a run [m]: the largest distance between its positions (k, n, d)
    and its rounding twin's (the same run translated by TWIN_SHIFT x its size, moved
    back), over the samples both have."""
    k = min(len(positions), len(twin))
    if k == 0:
        return float("nan")
    return float(np.linalg.norm(positions[:k] - twin[:k], axis=-1).max())


def model_size(model: Model) -> float:
    """A length [m] for the twin's shift: the model's largest coordinate, at least 1 m."""
    return max(1.0, float(np.abs(model.positions).max()))


def _cache_folder() -> Path:
    """Warp's kernel cache folder (``WARP_CACHE_PATH``, default ~/.cache/warp/<version>)."""
    wp = _quiet_warp()
    return Path(wp.config.kernel_cache_dir or Path.home() / ".cache" / "warp")


def compile_lock(name: str):
    """An exclusive lock (a file in Warp's kernel cache folder) around a first compile, so
    that processes started together compile once and load the cache after."""
    return file_lock(_cache_folder() / f"verlet-bench-{name}.lock")


_COMPILED: set[str] = set()  # the adapters whose kernels this process has loaded


def newton_settings(
    iterations_help: str, compliance: float, compliance_low: float, compliance_help: str
) -> dict[str, Setting]:
    """The settings every Newton adapter has: substeps, iterations (default 10), the
    compliance of the model's rigid constraints [m/N], the rounding twin, record_every."""
    return {
        "substeps": SUBSTEPS,
        "iterations": Setting("iterations", "int", 10, iterations_help, low=1),
        "rigid_compliance": Setting(
            "rigid_compliance",
            "float",
            compliance,
            compliance_help,
            low=compliance_low,
            unit="m/N",
        ),
        "graph": Setting(
            "graph",
            "bool",
            True,
            "capture each step's kernel launches as a Warp graph and replay it (Newton's "
            "examples do): the same result without Python's launch cost (57x faster per "
            "step on a 2-core EPYC)",
        ),
        "rounding_twin": Setting(
            "rounding_twin",
            "bool",
            True,
            "run a twin translated by 0.123 x the model's size to measure the float32 floor "
            "(doubles the cost; the timing is the main run's)",
        ),
        "record_every": RECORD_EVERY,
    }


class NewtonBase(EngineBase):
    """A Newton particle-solver adapter: the solver class ``solver_name`` of
    ``newton.solvers`` made with the run's iterations; the rest (build, twin, stepping,
    record) is shared. passes: how a solver iteration visits the constraints (record)."""

    version = VERSION
    rigid = True
    precision = "float32"
    events = True  # inverse masses, forces and spring stiffness changed between steps
    limits_why = "its springs act both ways (a one-sided spring is not mapped)"
    color = False  # VBD needs the particle coloring
    solver_name = ""
    passes = ""

    def __init__(self) -> None:
        self._last_floor: tuple[Any, Any, float] = (None, None, float("nan"))

    def preload(self) -> None:
        """`import newton` (about 3 s of CPU: Warp parses its kernels' Python source) and
        `warm_up`: its solvers imported and their kernels loaded (about 3 s more), which
        each forked worker would otherwise do again."""
        warm_up()

    def _rigid_ke(self, settings: Mapping[str, Any]) -> float:
        """The stiffness [N/m] a rigid constraint's spring gets: 1 / ``rigid_compliance``
        (infinite at 0)."""
        c = settings["rigid_compliance"]
        return float("inf") if c == 0 else 1.0 / c

    def _solver(self, newton_model, settings: Mapping[str, Any]):
        solver = newton_solver(self.solver_name)
        return solver(newton_model, iterations=settings["iterations"])

    def _run(self, model: Model, dt: float, steps: int, settings: Mapping[str, Any], shift: float):
        """Build and step one run (translated by ``shift`` [m]); returns the samples and
        the positions, velocities (k, n, d) in the model's axes (translated back)."""
        springs = spring_stiffness(model, self._rigid_ke(settings))
        device = device_name()
        newton_model = build_model(model, springs, shift=shift, color=self.color, device=device)
        solver = self._solver(newton_model, settings)
        plan = dict(timeline.schedule(model, dt, steps))
        # a timeline moves pins: then every particle is read (a held one stays put)
        moving = np.arange(model.particle_count) if plan else np.flatnonzero(~model.pinned)
        h = dt / settings["substeps"]
        stepper = make_stepper(
            newton_model, solver, model, moving, h, settings["substeps"], settings["graph"], plan
        )
        samples = step_loop(stepper.advance, stepper.read, dt, steps, settings["record_every"])
        d = model.dim
        raw = samples.states
        pos, vel = full_state(model, moving, raw[..., :d] - shift, raw[..., 3 : 3 + d])
        return samples, pos, vel, springs, device

    def _simulate(
        self, model: Model, dt: float, steps: int, settings: dict[str, Any]
    ) -> Trajectory:
        # the first run of this process compiles or loads the kernels, once across processes
        first = self.name not in _COMPILED
        with compile_lock(self.name) if first else contextlib.nullcontext():
            samples, pos, vel, springs, device = self._run(model, dt, steps, settings, 0.0)
        _COMPILED.add(self.name)
        floor = float("nan")
        if settings["rounding_twin"]:
            # a repeat of the last run (the harness's timing repeats) has the same floor:
            # the runs are deterministic
            run = (dt, steps, tuple(sorted(settings.items())))
            last_model, last_run, last_floor = self._last_floor
            if last_model is model and last_run == run:
                floor = last_floor
            else:
                shift = TWIN_SHIFT * model_size(model)
                twin = self._run(model, dt, steps, settings, shift)[1]
                floor = rounding_floor(pos, twin)
                self._last_floor = (model, run, floor)
        rigid_ke = float(springs.ke[springs.rigid][0]) if springs.rigid.any() else None
        record = self.record(
            dt,
            steps,
            settings,
            device=device,
            precision="float32",
            float32_floor=floor,
            substepping=f"{settings['substeps']} solver steps of dt / substeps, states swapped",
            spring_ke=(
                "1 / compliance"
                + (f"; rigid constraints {rigid_ke!r} N/m" if rigid_ke is not None else "")
            ),
            spring_kd=0.0,
            particle_radius=0.0,
            particle_max_velocity=float("inf"),
            solver=self.solver_name,
            passes=self.passes,
            wind="particle_f set by a kernel before every substep"
            if np.any(model.wind != 0)
            else "none",
            drag=(
                "force -m drag v in particle_f before every substep" if model.drag > 0 else "none"
            ),
            launches="one Warp graph per step" if settings["graph"] else "each from Python",
        )
        # the record's precision, device and float32_floor are what the report reads
        info = {"device": device, "float32_floor": floor}
        return trajectory(model, samples, pos, vel, record, info)


def warm_marker() -> Path:
    """The file `warm_up` leaves in Warp's kernel cache once it has compiled there the kernels
    of this Newton and of this adapter source (Warp's version names the folder)."""
    source = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:16]
    return _cache_folder() / f"verlet-bench-warm-{importlib.metadata.version('newton')}-{source}"


def warm_up(skip_if_warm: bool = False) -> None:
    """Compile (or load) the Newton solvers' kernels once: a two-particle pendulum a step.

    skip_if_warm: return at once when `warm_marker` exists (no import of Newton, ~4 s, and
    no load of its kernels): the caller only wanted a cold cache filled. A marker whose
    kernels were deleted since costs only time: the first run compiles them, under the lock.
    """
    marker = warm_marker()
    if skip_if_warm and marker.exists():
        return
    from reference import get_engine
    from verlet import chain

    model = chain([0.5], 1.0, 1.0)
    for name in ("newton-xpbd", "newton-vbd"):
        get_engine(name).simulate(model, 0.01, 1, rounding_twin=False)
    with contextlib.suppress(OSError):  # a read-only cache: the next warm-up loads again
        marker.touch()
