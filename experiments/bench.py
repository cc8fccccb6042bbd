"""The `verlet-bench bench` measurements on a pinned rope: projection kernels against this
machine's floor, wall time per simulated second, and cost at equal accuracy.

The rope: ``n`` links of 1/n m and 1/n kg (1 m, 1 kg in all), pinned at one end and
released from rest tilted 10 degrees from straight down. Every table is timed over
``repeats`` repeats, and every repeat runs every configuration of its table in turn
(interleaved), so slow phases of a shared machine hit all rows alike; every ratio is the
median of same-repeat ratios with its spread (`experiments.bench_stats`). The projection
kernels are each timed right after a sample of the floor kernel (`experiments.bench_floor`),
floor, kernel, floor, kernel, and judged against that sample.

The timed region is the same for every engine: its stepping alone (MuJoCo's
``mujoco.rollout``; pymunk's ``space.step`` loop; pybullet's ``stepSimulation`` loop;
verlet's one compiled call), ``info["step_seconds"]`` where the adapter splits it off; the
readout of the positions (``info["readout_seconds"]``) and everything else the run's call
took (setup, model compile, conversion: its outer wall time minus both) are kept as
columns of their own.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numba import njit

import verlet
from experiments import metrics
from experiments.bench_floor import floor_repeatedly
from experiments.bench_stats import UNMEASURED, least_per_repeat, ratio_spread, spread, verdict
from reference import UnsupportedModel, get_engine
from verlet.ordering import chain_order, color_order
from verlet.projections import (
    project_jakobsen,
    project_shake,
    project_shake_direct,
    project_xpbd,
)

KERNELS = ("jakobsen", "shake", "xpbd", "shake-direct")
# the goals (issue 13): verlet this many times cheaper than every peer's cheapest
# qualifying configuration, by rope size [links]; kernels at most FLOOR_GOAL x the floor
PEER_GOALS = {100: 10.0, 1000: 50.0}
FLOOR_GOAL = 1.1


@dataclass(frozen=True)
class BenchConfig:
    """What one bench run measures.

    repeats: repeats of the timing tables (speed, accuracy); kernel_repeats: of the
    kernel table (floor and kernel samples alternate, so each kernel has that many
    ratios); dt [s] outer step; duration [s] simulated per run; tilt [deg] of the
    release; speed_sizes / accuracy_sizes: rope link counts of the timing table and of
    the equal-accuracy search; kernel_links, kernel_sweeps: the projection-kernel state
    and the sweeps per projection; kernel_seconds [s]: target wall time of one kernel
    sample; substeps_grid, iterations_grid: the search grid; strain_limit (relative) and
    error_limit [m]: the accuracy every searched configuration must reach; search_budget
    [s]: wall time allowed per engine and size; reference_substeps: substeps of the
    converged verlet reference where the exact truth is out of reach (its self-check
    runs twice as many).
    """

    repeats: int = 11
    kernel_repeats: int = 21
    dt: float = 1 / 240
    duration: float = 1.0
    tilt: float = 10.0
    speed_sizes: tuple[int, ...] = (10, 100, 1000)
    accuracy_sizes: tuple[int, ...] = (100, 1000)
    kernel_links: int = 1000
    kernel_sweeps: int = 10
    kernel_seconds: float = 0.02
    substeps_grid: tuple[int, ...] = (1, 2, 4, 8, 16, 32)
    iterations_grid: tuple[int, ...] = (10, 20, 50, 100, 200)
    strain_limit: float = 0.01
    error_limit: float = 0.01
    search_budget: float = 60.0
    reference_substeps: int = 128
    exact_max_links: int = 100

    @property
    def steps(self) -> int:
        return round(self.duration / self.dt)


QUICK = BenchConfig(
    repeats=9,
    speed_sizes=(10, 100),
    accuracy_sizes=(100,),
    substeps_grid=(1, 2, 4, 8, 16),
    iterations_grid=(10, 50),
    search_budget=10.0,
)


@dataclass(frozen=True)
class Run:
    """One engine configuration: ``engine`` is a registry name; ``settings`` its
    keyword settings (for ``verlet``: `verlet.simulate`'s, solver and ordering included)."""

    engine: str
    label: str
    settings: tuple[tuple[str, Any], ...] = ()

    @property
    def kwargs(self) -> dict[str, Any]:
        return dict(self.settings)


def make_run(engine: str, label: str, **settings: Any) -> Run:
    return Run(engine, label, tuple(settings.items()))


# direct SHAKE: Newton converges in 2-3 iterations; 50 only bounds a failing solve
DIRECT = {"method": "shake", "solver": "direct", "iterations": 50}
COLORED = ("ordering", "colored")


def rope(links: int, tilt: float = 10.0) -> verlet.Model:
    """The bench rope: ``links`` links, 1 m and 1 kg in all, tilted ``tilt`` degrees."""
    return verlet.chain(np.full(links, np.radians(tilt)), 1.0 / links, 1.0 / links, name="rope")


def simulate(run: Run, model: verlet.Model, dt: float, steps: int) -> verlet.Trajectory | None:
    """The run's trajectory, or None when its engine cannot represent the model."""
    if run.engine == "verlet":
        return verlet.simulate(model, dt, steps, **run.kwargs)
    try:
        return get_engine(run.engine).simulate(model, dt, steps, **run.kwargs)
    except UnsupportedModel:
        return None


def reached_seconds(traj: verlet.Trajectory, dt: float, steps: int) -> float:
    """Simulated seconds the run reached [s]: up to its blow-up, else steps * dt."""
    return traj.blew_up_at if traj.blew_up_at is not None else steps * dt


def wall_per_sim_second(traj: verlet.Trajectory, dt: float, steps: int) -> float:
    """Wall seconds of the stepping alone (`split_seconds`) per simulated second reached
    (up to a blow-up)."""
    reached = reached_seconds(traj, dt, steps)
    return split_seconds(traj)[0] / reached if reached > 0 else float("nan")


def split_seconds(traj: verlet.Trajectory) -> tuple[float, float]:
    """(stepping, readout) wall seconds of a run: the adapter's ``info["step_seconds"]``
    and ``info["readout_seconds"]`` where it splits them, else (``wall_seconds``, 0):
    verlet's compiled call writes its record as it steps, it has no readout of its own."""
    step = traj.info.get("step_seconds")
    if step is None or not math.isfinite(step):
        return traj.wall_seconds, 0.0
    readout = traj.info.get("readout_seconds")
    return float(step), float(readout) if readout is not None and math.isfinite(readout) else 0.0


Timings = dict[str, list[float]]


def new_timings() -> Timings:
    """Per-repeat lists: ``step`` and ``readout`` [s per simulated second reached],
    ``setup`` [s per run: the call's wall time outside both: building the world, compiling
    the model, converting the record]."""
    return {"step": [], "readout": [], "setup": []}


def timed(
    run: Run, model: verlet.Model, dt: float, steps: int, into: Timings | None = None
) -> verlet.Trajectory | None:
    """`simulate` the run, appending its split times to ``into``; None if unsupported."""
    t0 = time.perf_counter()
    traj = simulate(run, model, dt, steps)
    outer = time.perf_counter() - t0
    if traj is not None and into is not None:
        step, readout = split_seconds(traj)
        reached = reached_seconds(traj, dt, steps)
        nan = float("nan")
        into["step"].append(step / reached if reached > 0 else nan)
        into["readout"].append(readout / reached if reached > 0 else nan)
        into["setup"].append(outer - step - readout)
    return traj


def timing_figures(t: Timings) -> dict[str, Any]:
    """A timed row's JSON figures: the medians of ``t`` (`new_timings`) and every repeat."""
    return {
        "wall_per_sim_second": float(np.median(t["step"])),
        "wall_repeats": list(t["step"]),
        "readout_per_sim_second": float(np.median(t["readout"])),
        "readout_repeats": list(t["readout"]),
        "setup_seconds": float(np.median(t["setup"])),
        "setup_repeats": list(t["setup"]),
    }


def state(blew_up_at: float | None, strain: float, limit: float) -> str:
    """``blew up at T s``, ``exploded`` (a link past metrics.EXPLODED_STRAIN),
    ``stretched`` (strain above ``limit``) or ``ok``."""
    if blew_up_at is not None:
        return f"blew up at {blew_up_at:.3g} s"
    if strain > metrics.EXPLODED_STRAIN:
        return "exploded"
    return "stretched" if strain > limit else "ok"


# ---------------------------------------------------------------- projection kernels


@njit(cache=True, error_model="numpy")
def _project_repeatedly(kind, x_pred, x_old, w, ci, cj, rest, comp, h, iters, tol, calls, x, lam):
    """Project the prediction ``x_pred`` ``calls`` times (x reset each time); returns the
    sweeps (Newton iterations for the direct solve) done in all."""
    total = 0
    for _ in range(calls):
        x[:] = x_pred
        if kind == 0:
            total += project_jakobsen(x, w, ci, cj, rest, iters)
        elif kind == 1:
            project_shake(x, x_old, w, ci, cj, rest, tol, iters)
            total += iters
        elif kind == 2:
            lam[0, :] = 0.0
            total += project_xpbd(x, w, ci, cj, rest, comp, lam[0], h, iters)
        else:
            total += project_shake_direct(x, x_old, w, ci, cj, rest, tol, iters, lam)
    return total


def kernel_state(links: int, tilt: float) -> dict[str, Any]:
    """A real projection problem: the rope after 60 substeps of h = 1/3840 s (direct
    SHAKE, stable there) and the Verlet prediction of its next substep."""
    h = 1 / 3840
    model = rope(links, tilt)
    traj = verlet.simulate(model, h, 60, **DIRECT)
    x_prev, x_old = traj.positions[-2], traj.positions[-1]
    acc = np.where(model.pinned[:, None], 0.0, model.gravity[None, :])
    return {
        "model": model,
        "h": h,
        "x_old": np.ascontiguousarray(x_old),
        "x_pred": np.ascontiguousarray(2 * x_old - x_prev + acc * h * h),
    }


def kernel_rows(sweeps: int) -> list[tuple[str, str, str, int, float]]:
    """(label, kernel, ordering, iterations, tolerance) of each projection timed."""
    # shake Gauss-Seidel at tolerance 1e-300 never stops early: every sweep is timed
    return [
        ("jakobsen sequential", "jakobsen", "sequential", sweeps, 0.0),
        ("jakobsen coloured", "jakobsen", "colored", sweeps, 0.0),
        ("xpbd sequential", "xpbd", "sequential", sweeps, 0.0),
        ("xpbd coloured", "xpbd", "colored", sweeps, 0.0),
        ("shake gauss-seidel", "shake", "sequential", sweeps, 1e-300),
        ("shake gauss-seidel coloured", "shake", "colored", sweeps, 1e-300),
        ("shake direct (per newton it.)", "shake-direct", "chain", 50, 1e-10),
    ]


def _calls_for(sample: Callable[[int], object], seconds: float) -> int:
    """How many calls of ``sample(calls)`` take about ``seconds`` (one warm-up call, untimed:
    it compiles or loads the cache, then three timed)."""
    sample(1)
    t0 = time.perf_counter()
    sample(3)
    per_call = (time.perf_counter() - t0) / 3
    return max(1, round(seconds / max(per_call, 1e-9)))


def measure_kernels(cfg: BenchConfig, log: Callable[[str], None]) -> dict[str, Any]:
    """ns per constraint-iteration of this machine's floor (`bench_floor`) and of every
    projection at ``cfg.kernel_links`` links, timed floor, kernel, floor, kernel, ...
    ``cfg.kernel_repeats`` times; returns ``{"floor": ..., "rows": [...]}``."""
    st = kernel_state(cfg.kernel_links, cfg.tilt)
    model = st["model"]
    n, m = model.particle_count, model.constraint_count
    if not (np.array_equal(model.i, np.arange(m)) and np.array_equal(model.j, np.arange(1, n))):
        raise RuntimeError("the floor kernel needs the rope's links in chain order, k to k + 1")
    prepared = []
    for label, kernel, order, iters, tol in kernel_rows(cfg.kernel_sweeps):
        if order == "colored":
            perm, _ = color_order(model.i, model.j, n)
            ci, cj = model.i[perm], model.j[perm]
        elif order == "chain":
            ci, cj = chain_order(model.i, model.j, n)
            perm = np.arange(m)  # the rope's constraints are already in chain order
        else:
            perm, ci, cj = np.arange(m), model.i, model.j
        args = [KERNELS.index(kernel), st["x_pred"], st["x_old"], model.inverse_masses]
        args += [np.ascontiguousarray(ci), np.ascontiguousarray(cj)]
        args += [model.rest[perm].copy(), model.compliance[perm].copy(), st["h"], iters, tol]
        # the direct solve's scratch: 4 rows + the d rows of the previous bonds
        work = (np.empty_like(st["x_pred"]), np.zeros((4 + st["x_pred"].shape[1], m)))

        def sample(calls: int, args: list = args, work: tuple = work) -> int:
            return _project_repeatedly(*args, calls, *work)

        prepared.append((label, kernel, order, sample, _calls_for(sample, cfg.kernel_seconds)))
    floor_args = (st["x_pred"], model.inverse_masses, model.rest.copy(), cfg.kernel_sweeps)
    floor_x = np.empty_like(st["x_pred"])

    def floor_sample(calls: int) -> int:
        return floor_repeatedly(*floor_args, calls, floor_x)

    floor_calls = _calls_for(floor_sample, cfg.kernel_seconds)

    def ns_per_constraint_iteration(sample: Callable[[int], int], calls: int) -> tuple[float, int]:
        t0 = time.perf_counter()
        total = sample(calls)
        return 1e9 * (time.perf_counter() - t0) / (total * m), total

    walls: dict[str, list[float]] = {p[0]: [] for p in prepared}
    floors: dict[str, list[float]] = {p[0]: [] for p in prepared}
    counts: dict[str, int] = {}
    for r in range(cfg.kernel_repeats):
        for label, _, _, sample, calls in prepared:
            floors[label].append(ns_per_constraint_iteration(floor_sample, floor_calls)[0])
            ns, total = ns_per_constraint_iteration(sample, calls)
            walls[label].append(ns)
            counts[label] = total / calls
        log(f"kernels: repeat {r + 1}/{cfg.kernel_repeats}")
    ref = walls["jakobsen sequential"]
    all_floors = [f for p in prepared for f in floors[p[0]]]
    floor = {
        "kernel": "bench_floor.floor_sweeps: one planar projection per link down the chain",
        "constraints": m,
        "sweeps": cfg.kernel_sweeps,
        "ns_per_constraint_iteration": spread(all_floors),
    }
    rows = [
        kernel_row(
            label,
            kernel,
            order,
            m,
            counts[label],
            walls[label],
            floors[label],
            ref,
            cfg.kernel_sweeps,
        )
        for label, kernel, order, _sample, _calls in prepared
    ]
    return {"floor": floor, "rows": rows}


def kernel_row(
    label: str,
    kernel: str,
    ordering: str,
    constraints: int,
    per_projection: float,
    ns: Sequence[float],
    floor_ns: Sequence[float],
    reference_ns: Sequence[float],
    sweeps: int,
) -> dict[str, Any]:
    """One kernel's JSON row from its timings, all shape (repeats,) [ns per
    constraint-iteration]: ``ns`` its own, ``floor_ns`` the floor sample taken just before
    each, ``reference_ns`` the sequential jakobsen sweep's in the same repeats;
    ``per_projection``: sweeps (Newton iterations) per projection. Every ratio is a
    `ratio_spread` of same-repeat ratios."""
    ns_a = np.asarray(ns, dtype=float)
    ref_a = np.asarray(reference_ns, dtype=float)
    return {
        "label": label,
        "kernel": kernel,
        "ordering": ordering,
        "constraints": constraints,
        "iterations_per_projection": per_projection,
        "ns_per_constraint_iteration": float(np.median(ns_a)),
        "ns_repeats": ns_a.tolist(),
        "floor_ns_repeats": list(map(float, floor_ns)),
        "ratio_to_floor": ratio_spread(ns_a, floor_ns),
        # per iteration, against this run's sequential jakobsen sweep (same repeats)
        "ratio_to_sequential": ratio_spread(ns_a, ref_a),
        "ns_per_constraint_projection": float(np.median(ns_a) * per_projection),
        # one whole projection against `sweeps` sequential jakobsen sweeps
        "projection_ratio_to_jakobsen": ratio_spread(ns_a * per_projection, ref_a * sweeps),
    }


# ---------------------------------------------------------------- wall time per sim second


def speed_runs(iterations: int = 10) -> list[Run]:
    """The timing table's rows: every verlet projection and every peer at one setting."""
    it, col = {"iterations": iterations}, {"ordering": "colored"}
    return [
        make_run("verlet", "verlet jakobsen", method="jakobsen", **it),
        make_run("verlet", "verlet jakobsen coloured", method="jakobsen", **it, **col),
        make_run("verlet", "verlet xpbd", method="xpbd", **it),
        make_run("verlet", "verlet xpbd coloured", method="xpbd", **it, **col),
        make_run("verlet", "verlet shake gauss-seidel", method="shake", iterations=100),
        make_run("verlet", "verlet shake direct", **DIRECT),
        make_run("pymunk", "pymunk", **it),
        make_run("pybullet", "pybullet multibody"),
        make_run("pybullet-p2p", "pybullet-p2p", **it),
        make_run("mujoco", "mujoco euler", integrator="euler"),
        make_run("mujoco", "mujoco rk4", integrator="rk4"),
    ]


def measure_speed(cfg: BenchConfig, log: Callable[[str], None]) -> list[dict[str, Any]]:
    """Wall seconds per simulated second of every `speed_runs` row at every size, split
    into stepping, readout and setup, with the stepping's ratio to verlet jakobsen's
    (same repeats), max strain and blow-up time."""
    runs = speed_runs()
    out = []
    for n in cfg.speed_sizes:
        model = rope(n, cfg.tilt)
        times: dict[str, Timings] = {r.label: new_timings() for r in runs}
        first: dict[str, verlet.Trajectory | None] = {}
        for rep in range(cfg.repeats):
            for run in runs:
                traj = timed(run, model, cfg.dt, cfg.steps, times[run.label])
                if rep == 0:
                    first[run.label] = traj
            log(f"speed: {n} links, repeat {rep + 1}/{cfg.repeats}")
        ref = times[runs[0].label]
        for run in runs:
            traj = first[run.label]
            row: dict[str, Any] = {"links": n, "label": run.label, "engine": run.engine}
            row["settings"] = run.kwargs
            if traj is None:
                row["unsupported"] = get_engine(run.engine).unsupported_reason(model)
                out.append(row)
                continue
            strain = float(model.strain(traj.positions).max())
            row |= speed_figures(times[run.label], ref, strain, traj.blew_up_at, cfg.strain_limit)
            out.append(row)
    return out


def speed_figures(
    times: Timings,
    reference: Timings,
    strain: float,
    blew_up_at: float | None,
    strain_limit: float,
) -> dict[str, Any]:
    """A timing row's figures: ``times`` and ``reference`` (verlet jakobsen's) are
    `new_timings` of the same repeats; ``strain`` the run's max strain (relative). The
    ratio is of the stepping alone."""
    return {
        **timing_figures(times),
        "ratio_to_verlet": ratio_spread(times["step"], reference["step"]),
        "max_strain": strain,
        "blew_up_at": blew_up_at,
        "state": state(blew_up_at, strain, strain_limit),
    }


# ---------------------------------------------------------------- cost at equal accuracy


@dataclass(frozen=True)
class Search:
    """One engine's search space, cheapest first. truth: ``point`` (the point-mass
    chain) or ``rigid`` (rigid links of the engine's sphere inertia: pybullet-p2p)."""

    name: str
    engine: str
    base: tuple[tuple[str, Any], ...]
    iterative: bool
    truth: str = "point"

    def candidates(self, cfg: BenchConfig) -> list[Run]:
        """The grid sorted by a cost proxy, substeps x (iterations + 10): an iteration
        costs about a tenth of a step's fixed work (pymunk, PERF_ANCHORS)."""
        its = cfg.iterations_grid if self.iterative else (0,)
        grid = sorted(
            ((s, it) for s in cfg.substeps_grid for it in its),
            key=lambda p: (p[0] * (p[1] + 10), p[0]),
        )
        out = []
        for s, it in grid:
            settings = (*self.base, ("substeps", s)) + ((("iterations", it),) if it else ())
            label = f"{self.name} dt=1/{round(s / cfg.dt)}" + (f" it={it}" if it else "")
            out.append(Run(self.engine, label, settings))
        return out


SEARCHES = (
    Search("verlet shake direct", "verlet", tuple(DIRECT.items()), False),
    Search("verlet jakobsen coloured", "verlet", (("method", "jakobsen"), COLORED), True),
    Search("verlet xpbd coloured", "verlet", (("method", "xpbd"), COLORED), True),
    Search("pymunk", "pymunk", (), True),
    Search("pybullet multibody", "pybullet", (), False),
    Search("pybullet-p2p", "pybullet-p2p", (), True, truth="rigid"),
    Search("mujoco euler", "mujoco", (("integrator", "euler"),), False),
    Search("mujoco rk4", "mujoco", (("integrator", "rk4"),), False),
)


def truth_of(cfg: BenchConfig, model: verlet.Model, kind: str) -> dict[str, Any]:
    """The positions (k, n, d) [m] every candidate is judged against, and how they were got.

    Up to ``exact_max_links``: the exact engine (point masses, or rigid links of the p2p
    spheres' inertia). Beyond: verlet direct SHAKE at ``reference_substeps``, with its
    self-convergence (against twice the substeps) reported; it must lie 10x below the
    error limit for the verdicts to stand.
    """
    n = model.constraint_count
    if n <= cfg.exact_max_links:
        inertia = 0.0
        if kind == "rigid":
            probe = get_engine("pybullet-p2p").simulate(model, cfg.dt, 0)
            inertia = float(probe.settings["inertia"])
        traj = get_engine("exact").simulate(model, cfg.dt, cfg.steps, link_inertia=inertia)
        return {"positions": traj.positions, "source": "exact", "link_inertia": inertia}
    kw = {"method": "shake", "solver": "direct", "iterations": 50, "tolerance": 1e-12}
    s = cfg.reference_substeps
    ref = verlet.simulate(model, cfg.dt, cfg.steps, substeps=s, **kw)
    fine = verlet.simulate(model, cfg.dt, cfg.steps, substeps=2 * s, **kw)
    self_error = metrics.max_position_error(ref.positions, fine.positions)
    return {
        "positions": ref.positions,
        "source": f"verlet shake direct dt=1/{round(s / cfg.dt)}",
        "self_convergence": self_error,
        "self_convergence_ok": bool(self_error < cfg.error_limit / 10),
        "link_inertia": 0.0,
    }


def judge(
    traj: verlet.Trajectory, model: verlet.Model, truth: np.ndarray, cfg: BenchConfig
) -> dict[str, Any]:
    """Max strain, max position error over the run [m] and whether both are in limits."""
    k = traj.positions.shape[0]
    strain = float(model.strain(traj.positions).max())
    error = metrics.max_position_error(traj.positions, truth[:k])
    ok = (
        traj.blew_up_at is None
        and k == truth.shape[0]
        and strain < cfg.strain_limit
        and error < cfg.error_limit
    )
    return {"max_strain": strain, "max_error": error, "blew_up_at": traj.blew_up_at, "ok": ok}


Simulate = Callable[[Run, verlet.Model, float, int], "verlet.Trajectory | None"]


def search_one(
    search: Search,
    cfg: BenchConfig,
    model: verlet.Model,
    truth: dict[str, Any],
    simulate: Simulate = simulate,
) -> dict[str, Any]:
    """Run the candidates cheapest first until one qualifies, the grid ends or the
    budget is spent. The result holds every ``tried`` record and then ``found`` (the
    qualifying one), or ``stopped`` (why not) and ``closest``, or ``unsupported``.
    ``simulate``: how a candidate is run (`simulate`, or a stand-in in the tests)."""
    tried: list[dict[str, Any]] = []
    spent = 0.0
    result: dict[str, Any] = {"name": search.name, "engine": search.engine, "tried": tried}
    result["truth"] = truth["source"]
    for run in search.candidates(cfg):
        if spent > cfg.search_budget:
            result["stopped"] = f"search budget of {cfg.search_budget:g} s spent"
            break
        t0 = time.perf_counter()
        traj = simulate(run, model, cfg.dt, cfg.steps)
        spent += time.perf_counter() - t0
        if traj is None:
            result["unsupported"] = get_engine(search.engine).unsupported_reason(model)
            return result
        judged = judge(traj, model, truth["positions"], cfg)
        wall = wall_per_sim_second(traj, cfg.dt, cfg.steps)  # this one run, not a median
        tried.append({"label": run.label, "settings": run.kwargs, "wall_once": wall, **judged})
        if judged["ok"]:
            result["found"] = tried[-1]
            result["run"] = run
            return result
    result.setdefault("stopped", "none found in the searched grid")
    if tried:  # the nearest miss: the smallest worst ratio of a figure to its limit
        result["closest"] = min(
            tried,
            key=lambda t: max(t["max_strain"] / cfg.strain_limit, t["max_error"] / cfg.error_limit),
        )
    return result


def measure_accuracy(cfg: BenchConfig, log: Callable[[str], None]) -> list[dict[str, Any]]:
    """Per size: every engine's cheapest qualifying configuration, then all of them timed
    interleaved; ratios to the cheapest verlet one (same repeats)."""
    out = []
    for n in cfg.accuracy_sizes:
        model = rope(n, cfg.tilt)
        truths: dict[str, dict[str, Any]] = {}
        results = []
        for search in SEARCHES:
            # beyond the exact engine's reach one converged point-mass reference judges
            # all; for pybullet-p2p that ignores its sphere inertia (1 % of a link's own)
            kind = search.truth if n <= cfg.exact_max_links else "point"
            if kind not in truths:
                log(f"accuracy: {n} links, truth ({kind})")
                truths[kind] = truth_of(cfg, model, kind)
            log(f"accuracy: {n} links, searching {search.name}")
            results.append(search_one(search, cfg, model, truths[kind]))
        found = [r for r in results if "run" in r]
        times: dict[str, Timings] = {r["name"]: new_timings() for r in found}
        for rep in range(cfg.repeats):
            for r in found:
                timed(r["run"], model, cfg.dt, cfg.steps, times[r["name"]])
            log(f"accuracy: {n} links, timing repeat {rep + 1}/{cfg.repeats}")
        out.append(accuracy_entry(n, truths, results, times))
    return out


def accuracy_entry(
    links: int,
    truths: dict[str, dict[str, Any]],
    results: list[dict[str, Any]],
    times: dict[str, Timings],
) -> dict[str, Any]:
    """One size's JSON entry: ``results`` are `search_one`'s (updated in place: ``run``
    dropped, timings and ratios added); ``times``: the `new_timings` of every found
    configuration by search name, the same repeats. The best verlet is the found verlet
    configuration of least median stepping; ``cheapest_peer_ratio`` is the `ratio_spread`
    of the cheapest peer's stepping in each repeat (whichever peer that is) to the best
    verlet's, or None when no peer qualified."""
    verlets = [r for r in results if "run" in r and r["engine"] == "verlet"]
    best = min(verlets, key=lambda r: np.median(times[r["name"]]["step"])) if verlets else None
    for r in results:
        if r.pop("run", None) is not None:
            r |= timing_figures(times[r["name"]])
            if best is not None:
                r["ratio_to_best_verlet"] = ratio_spread(
                    times[r["name"]]["step"], times[best["name"]]["step"]
                )
    peers = [
        times[r["name"]]["step"] for r in results if r["engine"] != "verlet" and r["name"] in times
    ]
    cheapest = None
    if peers and best is not None:
        cheapest = ratio_spread(least_per_repeat(peers), times[best["name"]]["step"])
    return {
        "links": links,
        "truths": {k: {a: b for a, b in v.items() if a != "positions"} for k, v in truths.items()},
        "best_verlet": best["name"] if best else None,
        "engines": results,
        "cheapest_peer_ratio": cheapest,
    }


# ---------------------------------------------------------------- goals


def goals(result: dict[str, Any]) -> list[dict[str, Any]]:
    """The issue's goals, judged on this run's spreads (`bench_stats.verdict`): every
    kernel at most FLOOR_GOAL x the floor; at each size of PEER_GOALS, verlet that many
    times cheaper than the cheapest qualifying peer. Each entry: ``name``, ``goal``,
    ``at_least``, ``ratio`` (a spread, or None) and ``verdict``; a size where no peer
    qualified adds what the dearest failed peer configuration cost (one run) against the
    best verlet's median, a floor under what a qualifying one would cost."""
    out = []
    for k in result["kernels"]["rows"]:
        out.append(
            {
                "name": f"{k['label']} within {FLOOR_GOAL:g}x of the floor",
                "goal": FLOOR_GOAL,
                "at_least": False,
                "ratio": k["ratio_to_floor"],
                "verdict": verdict(k["ratio_to_floor"], FLOOR_GOAL, at_least=False),
            }
        )
    for acc in result["accuracy"]:
        goal = PEER_GOALS.get(acc["links"])
        if goal is None:
            continue
        ratio = acc["cheapest_peer_ratio"]
        entry: dict[str, Any] = {
            "name": f"verlet {goal:g}x cheaper than every peer at {acc['links']} links",
            "goal": goal,
            "at_least": True,
            "ratio": ratio,
            "verdict": UNMEASURED if ratio is None else verdict(ratio, goal, at_least=True),
        }
        best = next((e for e in acc["engines"] if e["name"] == acc["best_verlet"]), None)
        if ratio is None and best is not None:
            fails = [t for e in acc["engines"] if e["engine"] != "verlet" for t in e["tried"]]
            if fails:
                dearest = max(fails, key=lambda t: t["wall_once"])
                entry["dearest_failed_peer"] = dearest["label"]
                entry["dearest_failed_ratio"] = dearest["wall_once"] / best["wall_per_sim_second"]
        out.append(entry)
    return out


# ---------------------------------------------------------------- the whole bench


def machine() -> dict[str, Any]:
    """CPU (name, clock [MHz] where /proc/cpuinfo tells), package versions and the load
    average when the bench started."""
    import platform

    from experiments.store import cpu_name, versions

    mhz = None
    with contextlib.suppress(OSError):
        for line in open("/proc/cpuinfo").read().splitlines():
            if line.startswith("cpu MHz"):
                mhz = float(line.split(":", 1)[1])
                break
    return {
        "cpu": cpu_name(),
        "cpu_mhz": mhz,
        "platform": platform.platform(),
        "versions": versions(),
        "load_average": list(os.getloadavg()),
    }


def first_call_seconds() -> float:
    """Wall seconds the process's first `verlet.simulate` call took beyond a second,
    identical one (a 10-link direct-SHAKE rope, 1 step): numba's compile or cache load,
    the setup verlet pays once per process, outside every timed region."""
    model = rope(10)
    took = []
    for _ in range(2):
        t0 = time.perf_counter()
        verlet.simulate(model, 1 / 240, 1, **DIRECT)
        took.append(time.perf_counter() - t0)
    return took[0] - took[1]


def run_bench(cfg: BenchConfig, log: Callable[[str], None] = lambda _: None) -> dict[str, Any]:
    """All three measurements: a JSON-ready dict with ``machine``, ``config``,
    ``verlet_first_call_seconds``, ``kernels`` (``floor``, ``rows``), ``speed``,
    ``accuracy`` and ``goals`` (docs/BENCH.md describes the fields)."""
    t0 = time.perf_counter()
    result: dict[str, Any] = {"machine": machine(), "config": asdict(cfg)}
    result["verlet_first_call_seconds"] = first_call_seconds()
    result["kernels"] = measure_kernels(cfg, log)
    result["speed"] = measure_speed(cfg, log)
    result["accuracy"] = measure_accuracy(cfg, log)
    result["goals"] = goals(result)
    result["machine"]["load_average_end"] = list(os.getloadavg())
    result["wall_seconds"] = time.perf_counter() - t0
    return result
