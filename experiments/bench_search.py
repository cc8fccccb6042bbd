"""The symmetric search for each engine's cheapest configuration at equal accuracy.

Every engine, verlet included, goes through the same procedure. Its settings that matter
form variants (iterations from 1 where it iterates, verlet's SHAKE tolerance, pybullet-p2p's
erp, MuJoCo's integrators and, on the cloth, its pin builds), and for each variant the step
rate (steps per simulated second, F; the step is 1/F s) is searched on both sides of the
bench's 1/240 s: from 240 down by halving while the configuration qualifies, or up by
doubling (substeps without a small cap) until it does, then bisected (geometric means)
between the rate that fails and the one that qualifies until they are within a factor
``resolution``. At each size after the first, a variant starts instead from its boundary
at the size before scaled by the ratio of the sizes (`seeds`): the same boundary, found in
fewer of the larger size's dear runs (at 1000 links a pymunk or MuJoCo run near its
boundary costs 10 to 100 s). Qualifying is assumed to hold from some rate on (a finer step
is no less accurate or stable). Rates above the bench's are run as substeps of an outer
step between 1/240 and 1/480 s, so every run is recorded, and judged, at least 240 times
per simulated second.

While the boundaries are bracketed, the pending run of least estimated cost (the
variant's last stepping time scaled by the rate) goes first, so the variants share the
budget by cost. A qualifying run is run ``confirm_runs`` times and costed by the least, so
that one slow moment of a shared machine does not decide the cheapest (a run whose
stepping takes over ``confirm_below`` s once: it averages over those moments itself). A
variant stops early when a failing run already costs more (its one-run stepping time) than
the cheapest qualifying run found so far: a finer step would only cost more. The whole
search stops when its wall-time budget is spent, or when the next run, costed by its
variant's last one, would spend past it. The result is the cheapest
*measured* qualifying run; the bench then times it again with the others, interleaved.

Every run is judged against one truth per model: the exact engine's (or a converged verlet
reference's) positions and velocities at 1/240 s, interpolated to the run's own sample
times by a cubic Hermite spline (scipy). Its interpolation error is checked in the run:
the spline through every second sample, at the samples left out, must lie 10x below the
error limit (the spline through all of them is about 16x better again: h^4).

The cloth (`NET_SEARCHES`, judged by `net_truth_of`) goes through the same search, with a
`probe` first where ``probe_steps`` is set: one step of the first variant at the bench's
dt, in a forked child stopped at the budget, so that an engine whose single run costs more
than the whole budget (at 100x100: MuJoCo's, pybullet-p2p's and pybullet-cloth's setups
alone take over a minute) is reported with its measured figures rather than searched.
"""

from __future__ import annotations

import math
import multiprocessing
import time
from collections.abc import Callable
from dataclasses import dataclass
from itertools import product
from typing import Any

import numpy as np
from scipy.interpolate import CubicHermiteSpline

import verlet
from experiments import metrics
from experiments.bench_config import BenchConfig
from experiments.bench_reference import sparse_shake
from experiments.bench_runs import (
    COLORED,
    DIRECT,
    Run,
    net,
    outer,
    simulate,
    split_seconds,
    unsupported_reason,
    wall_per_sim_second,
)
from reference import get_engine

Variant = tuple[tuple[str, Any], ...]
Simulate = Callable[[Run, verlet.Model, float, int], "verlet.Trajectory | None"]

# how a variant's setting reads in a label
_LABELS: dict[str, Callable[[Any], str]] = {
    "tolerance": lambda v: f" tol={v:g}",
    "iterations": lambda v: f" it={v}",
    "erp": lambda v: f" erp={v:g}",
    "integrator": lambda v: f" {v}",
    "rigid_compliance": lambda v: f" c={v:g}",
    "pins": lambda v: f" pins={v}",
}


def _axis(cfg: BenchConfig, name: str) -> tuple[Any, ...]:
    """The values the configuration searches for the setting ``name``."""
    return {
        "tolerance": cfg.tolerances,
        "iterations": cfg.iterations_grid,
        "erp": cfg.erps,
        "integrator": cfg.integrators,
        "rigid_compliance": cfg.compliances,
        "pins": cfg.pins,
    }[name]


@dataclass(frozen=True)
class Search:
    """One engine's search: ``base`` settings always given, ``axes`` the names of the
    settings varied (`_axis`), cheapest per step first; truth: ``point`` (the point-mass
    chain) or ``rigid`` (rigid links of the engine's sphere inertia: pybullet-p2p)."""

    name: str
    engine: str
    base: Variant
    axes: tuple[str, ...] = ()
    truth: str = "point"

    def variants(self, cfg: BenchConfig) -> list[Variant]:
        """Every combination of the axes' values, the first axis outermost."""
        values = [_axis(cfg, a) for a in self.axes]
        return [tuple(zip(self.axes, combo, strict=True)) for combo in product(*values)]

    def run(self, variant: Variant, hz: int, cfg: BenchConfig) -> Run:
        """The variant at about ``hz`` steps per simulated second: above the bench's rate,
        substeps of an outer step of 1 / (cfg.hz .. 2 cfg.hz) s (the rate rounded to a
        multiple of the substeps)."""
        substeps = max(1, hz // cfg.hz)
        outer_hz = max(1, round(hz / substeps))
        label = f"{self.name} dt=1/{outer_hz * substeps}"
        label += "".join(_LABELS[k](v) for k, v in variant)
        settings = (*self.base, *variant, ("substeps", substeps))
        return Run(self.engine, label, settings, outer_hz)


SEARCHES = (
    Search("verlet shake direct", "verlet", tuple(DIRECT.items()), ("tolerance",)),
    Search(
        "verlet jakobsen coloured", "verlet", (("method", "jakobsen"), COLORED), ("iterations",)
    ),
    Search("verlet xpbd coloured", "verlet", (("method", "xpbd"), COLORED), ("iterations",)),
    Search("pymunk", "pymunk", (), ("iterations",)),
    Search("pybullet multibody", "pybullet", ()),  # iterations are a no-op without contacts
    Search("pybullet-p2p", "pybullet-p2p", (), ("erp", "iterations"), truth="rigid"),
    # the bench rope hangs from one pin: MuJoCo's pins are the world (`pins` auto; a
    # connect would only add a soft constraint), not searched
    Search("mujoco", "mujoco", (), ("integrator",)),
    # Newton on Warp: float32, each step a replayed Warp graph (the rounding twin is the
    # report's, not the bench's); VBD's springs also searched for their stiffness
    Search("newton-xpbd", "newton-xpbd", (("rounding_twin", False),), ("iterations",)),
    Search(
        "newton-vbd", "newton-vbd", (("rounding_twin", False),), ("rigid_compliance", "iterations")
    ),
)


# The cloth (a planar net: two pins, loops): every engine whose adapter takes a net. On a
# net the closing constraints of the reduced-coordinate engines are solved iteratively, so
# their iterations (and pybullet's erp) are searched; verlet's direct SHAKE is the dense
# solve (up to verlet.stepper.DENSE_MAX constraints: 10x10), Gauss-Seidel SHAKE the one
# for every size, its tolerance searched (sweeps capped at NET_SHAKE_SWEEPS).
NET_SHAKE_SWEEPS = 1000
NET_SEARCHES = (
    Search("verlet shake direct", "verlet", tuple(DIRECT.items()), ("tolerance",)),
    Search(
        "verlet shake gauss-seidel coloured",
        "verlet",
        (("method", "shake"), ("iterations", NET_SHAKE_SWEEPS), COLORED),
        ("tolerance",),
    ),
    Search(
        "verlet jakobsen coloured", "verlet", (("method", "jakobsen"), COLORED), ("iterations",)
    ),
    Search("verlet xpbd coloured", "verlet", (("method", "xpbd"), COLORED), ("iterations",)),
    Search("pymunk", "pymunk", (), ("iterations",)),
    Search("pybullet multibody", "pybullet", (), ("erp", "iterations")),
    Search("pybullet-p2p", "pybullet-p2p", (), ("erp", "iterations")),
    # two pins: held as the world or by connect equalities (reference.mujoco_pins)
    Search("mujoco", "mujoco", (), ("integrator", "pins", "iterations")),
    Search("mujoco-flex", "mujoco-flex", (), ("integrator", "iterations")),
    Search("pybullet-cloth", "pybullet-cloth", ()),
    Search("newton-xpbd", "newton-xpbd", (("rounding_twin", False),), ("iterations",)),
    Search(
        "newton-vbd", "newton-vbd", (("rounding_twin", False),), ("rigid_compliance", "iterations")
    ),
)


def hermite(times: np.ndarray, positions: np.ndarray, velocities: np.ndarray):
    """The cubic Hermite spline through positions (k, n, d) [m] with velocities [m/s] at
    times (k,) [s]: a callable of times (j,) giving positions (j, n, d)."""
    return CubicHermiteSpline(times, positions, velocities, axis=0)


def interpolation_check(times: np.ndarray, positions: np.ndarray, velocities: np.ndarray) -> float:
    """Max distance [m] between the spline through every second sample and the samples
    it leaves out (inside its span): an upper bound on the error of the spline through
    all of them."""
    evens = np.arange(0, len(times), 2)
    odds = np.arange(1, evens[-1], 2)
    spline = hermite(times[evens], positions[evens], velocities[evens])
    return metrics.max_position_error(spline(times[odds]), positions[odds])


def truth_of(cfg: BenchConfig, model: verlet.Model, kind: str) -> dict[str, Any]:
    """What every candidate is judged against: ``at`` (times (j,) [s] -> positions (j, n, d)
    [m], the spline through the truth's samples at cfg.dt), its ``source`` and checks.

    Up to ``exact_max_links``: the exact engine (point masses, or rigid links of the p2p
    spheres' inertia). Beyond: verlet direct SHAKE at ``reference_substeps``, with its
    self-convergence (against twice the substeps) reported; it must lie 10x below the
    error limit for the verdicts to stand, and so must the interpolation check.
    """
    n = model.constraint_count
    out: dict[str, Any] = {"link_inertia": 0.0}
    if n <= cfg.exact_max_links:
        if kind == "rigid":
            probe = get_engine("pybullet-p2p").simulate(model, cfg.dt, 0)
            out["link_inertia"] = float(probe.settings["inertia"])
        traj = get_engine("exact").simulate(
            model, cfg.dt, cfg.steps, link_inertia=out["link_inertia"]
        )
        out["source"] = "exact"
    else:
        kw = {"method": "shake", "solver": "direct", "iterations": 50, "tolerance": 1e-12}
        s = cfg.reference_substeps
        traj = verlet.simulate(model, cfg.dt, cfg.steps, substeps=s, **kw)
        fine = verlet.simulate(model, cfg.dt, cfg.steps, substeps=2 * s, **kw)
        self_error = metrics.max_position_error(traj.positions, fine.positions)
        out["source"] = f"verlet shake direct dt=1/{round(s / cfg.dt)}"
        out["self_convergence"] = self_error
        out["self_convergence_ok"] = bool(self_error < cfg.error_limit / 10)
    return _spline_of(out, traj, cfg)


def _spline_of(out: dict[str, Any], traj: verlet.Trajectory, cfg: BenchConfig) -> dict[str, Any]:
    """``out`` with the truth's interpolation check (10x below the error limit to pass) and
    its spline ``at``."""
    check = interpolation_check(traj.times, traj.positions, traj.velocities)
    out["interpolation_check"] = check
    out["interpolation_ok"] = bool(check < cfg.error_limit / 10)
    out["at"] = hermite(traj.times, traj.positions, traj.velocities)
    return out


def net_truth_of(cfg: BenchConfig, model: verlet.Model, side: int) -> dict[str, Any]:
    """The cloth's truth, as `truth_of`'s: up to ``cloth_exact_max_side`` particles per side
    the DAE engine (exact up to DOP853's 1e-12 tolerances); beyond (where the DAE costs
    minutes per 0.1 simulated second: 334 s at 30x30 measured) the sparse Stormer-SHAKE
    reference at ``cloth_reference_substeps`` substeps, its self-check against half as many
    (second order: that gap is about 3x the reference's own error) 10x below the error
    limit for the verdicts to stand."""
    out: dict[str, Any] = {"link_inertia": 0.0}
    if side <= cfg.cloth_exact_max_side:
        traj = get_engine("dae").simulate(model, cfg.dt, cfg.steps)
        out["source"] = "dae"
        return _spline_of(out, traj, cfg)
    s = cfg.cloth_reference_substeps
    traj = sparse_shake(model, cfg.dt, cfg.steps, s)
    coarse = sparse_shake(model, cfg.dt, cfg.steps, max(1, s // 2))
    self_error = metrics.max_position_error(traj.positions, coarse.positions)
    out["source"] = f"sparse shake dt=1/{round(s / cfg.dt)}"
    out["self_check"] = f"against dt=1/{round(max(1, s // 2) / cfg.dt)}"
    out["self_convergence"] = self_error
    out["self_convergence_ok"] = bool(self_error < cfg.error_limit / 10)
    out["reference_seconds"] = traj.wall_seconds + coarse.wall_seconds
    return _spline_of(out, traj, cfg)


def judge(
    traj: verlet.Trajectory,
    model: verlet.Model,
    truth: dict[str, Any],
    cfg: BenchConfig,
    steps: int,
) -> dict[str, Any]:
    """Max strain, max position error [m] over the run against the truth at the run's own
    sample times, and whether the run went all ``steps`` with both in limits."""
    strain = float(model.strain(traj.positions).max())
    error = metrics.max_position_error(traj.positions, truth["at"](traj.times))
    ok = (
        traj.blew_up_at is None
        and len(traj.times) == steps + 1
        and strain < cfg.strain_limit
        and error < cfg.error_limit
    )
    return {"max_strain": strain, "max_error": error, "blew_up_at": traj.blew_up_at, "ok": ok}


def nearest_miss(tried: list[dict[str, Any]], cfg: BenchConfig) -> dict[str, Any]:
    """The tried record nearest to qualifying: of the runs that went the whole way (all
    runs if none did), the smallest worst ratio of strain and error to their limits (a
    run that blew up was judged only up to its blow-up)."""
    whole = [t for t in tried if t["blew_up_at"] is None] or tried
    return min(
        whole,
        key=lambda t: max(t["max_strain"] / cfg.strain_limit, t["max_error"] / cfg.error_limit),
    )


def _probe_child(
    conn: Any, run: Run, model: verlet.Model, dt: float, k: int, simulate: Simulate
) -> None:
    """The probe's run of ``k`` steps of ``dt`` [s], in a child process: sends (call
    seconds, stepping seconds) or None (unsupported) through ``conn``."""
    t0 = time.perf_counter()
    traj = simulate(run, model, dt, k)
    call = time.perf_counter() - t0
    conn.send(None if traj is None else (call, split_seconds(traj)[0]))
    conn.close()


def _probe_in_child(
    run: Run, model: verlet.Model, dt: float, k: int, simulate: Simulate, limit: float
) -> tuple[float, float] | str | None:
    """(call, stepping) seconds of ``k`` steps of the run, measured in a forked child that
    is stopped after ``limit`` s ("timeout"); None when the engine cannot run the model;
    "crashed" when the child ended without an answer."""
    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_probe_child, args=(send, run, model, dt, k, simulate), daemon=True)
    child.start()
    send.close()
    try:
        if not receive.poll(limit):
            return "timeout"
        return receive.recv()
    except EOFError:
        return "crashed"
    finally:
        if child.is_alive():
            child.kill()
        child.join()
        receive.close()


def probe(
    search: Search, cfg: BenchConfig, model: verlet.Model, simulate: Simulate = simulate
) -> dict[str, Any] | None:
    """Run the search's first variant at the bench's dt for ``cfg.probe_steps`` steps and
    estimate one whole run (the call's setup and readout once, the stepping scaled to all
    steps) [s]: None when it fits the budget, else the result's ``stopped`` and
    ``too_slow`` (``label``, ``probe_steps``, ``call_seconds``, ``step_seconds`` per step,
    ``estimated_run_seconds``; a probe that did not finish within the budget has the
    budget as its call's lower bound and no step time), or ``unsupported``. The probe runs
    in a forked child stopped at the budget, so a setup of minutes (MuJoCo's compile of a
    100x100 net's loops: 130 s measured) costs the bench the budget only; a child that
    ends without an answer is probed again in this process. One step of the run on a 3x3
    net first, in this process, loads what a process loads once. A run that already blew up in
    the probe fits (it says nothing of the cost)."""
    run = search.run(search.variants(cfg)[0], cfg.hz, cfg)
    dt, steps = outer(run, cfg)
    k = min(cfg.probe_steps, steps)
    # the engine's imports, compiled kernels and caches loaded here first, once per process
    # as a search pays them, not in every child (Warp's load alone took 6 to 13 s per
    # process, measured: a forked child without it timed out on the 10x10 net)
    simulate(run, net(3), dt, 1)
    answer = _probe_in_child(run, model, dt, k, simulate, cfg.search_budget)
    if answer == "crashed":
        t0 = time.perf_counter()
        traj = simulate(run, model, dt, k)
        answer = None if traj is None else (time.perf_counter() - t0, split_seconds(traj)[0])
    if answer is None:
        return {"unsupported": unsupported_reason(run, model)}
    what = run.label[len(search.name) + 1 :]
    if answer == "timeout":
        return {
            "stopped": (
                f"one run ({what}) takes more than the {cfg.search_budget:g} s budget: its "
                f"setup and {k} step(s) did not finish within it (measured)"
            ),
            "too_slow": {
                "label": run.label,
                "probe_steps": k,
                "call_seconds": cfg.search_budget,
                "step_seconds": None,
                "estimated_run_seconds": None,
            },
        }
    call, stepping = answer
    per_step = stepping / k
    estimate = call + per_step * (steps - k)
    if estimate <= cfg.search_budget:
        return None
    return {
        "stopped": (
            f"one run ({what}) would take about {estimate:.3g} s, over the "
            f"{cfg.search_budget:g} s budget: {k} step(s) measured, {call:.3g} s for the "
            f"call, {per_step:.3g} s per step"
        ),
        "too_slow": {
            "label": run.label,
            "probe_steps": k,
            "call_seconds": call,
            "step_seconds": per_step,
            "estimated_run_seconds": estimate,
        },
    }


def seeds(boundaries: list[dict[str, Any]], scale: float, cfg: BenchConfig) -> dict[Variant, int]:
    """The rates [steps per simulated second] each variant's search starts from at the
    next size: its boundary at this size (the rate that qualified, else the one that
    failed last) times ``scale``, the ratio of the sizes (a rope of n links of 1/n m, a
    net of side n: the links' length is 1/n, and the wave crossing one link sets the
    step), within [cfg.min_hz, cfg.max_hz]. A start, not a bound: the search halves the
    rate from it while the variant qualifies and doubles it while it fails, so the
    boundary it finds does not depend on it; only the budget spent getting there does."""
    out: dict[Variant, int] = {}
    for b in boundaries:
        hz = b["qualifies_hz"] or b["fails_hz"]
        if hz:
            out[tuple(b["settings"].items())] = min(cfg.max_hz, max(cfg.min_hz, round(hz * scale)))
    return out


def search_one(
    search: Search,
    cfg: BenchConfig,
    model: verlet.Model,
    truth: dict[str, Any],
    simulate: Simulate = simulate,
    start: dict[Variant, int] | None = None,
) -> dict[str, Any]:
    """Search every variant's qualification boundary (module docstring) within the
    budget. The result holds every ``tried`` record (``label``, ``settings``, ``hz``,
    ``wall_once``: the stepping of that run per simulated second, for a qualifying one
    the least of ``cfg.confirm_runs`` runs, all in ``wall_runs``; and `judge`'s figures),
    ``boundaries`` (per variant: the rates that failed and qualified, or why the variant
    ended), then ``found`` (the cheapest qualifying record), ``run`` (its Run) and
    ``candidates`` (label -> Run: it and every variant's cheapest qualifying run within
    ``cfg.near`` times its cost, for the bench to time interleaved), and
    ``stopped`` when the budget ran out; without a qualifying run, ``stopped`` and
    ``closest`` (the nearest miss); or ``unsupported``. ``simulate``: how a run is made
    (`bench_runs.simulate`, or a stand-in in the tests); ``start``: the rate each variant
    starts from (`seeds`), cfg.hz where not given."""
    tried: list[dict[str, Any]] = []
    runs: dict[str, Run] = {}
    done: dict[tuple[Variant, int], dict[str, Any]] = {}
    boundaries: list[dict[str, Any]] = []
    result: dict[str, Any] = {"name": search.name, "engine": search.engine, "tried": tried}
    result["truth"] = truth["source"]
    result["boundaries"] = boundaries
    spent = 0.0
    best: dict[str, Any] | None = None

    def attempt(variant: Variant, hz: int, cost: float = 0.0) -> dict[str, Any] | None:
        """The record of the variant at about ``hz``; None when the budget is spent, or
        ``cost`` (the run's stepping [s] its variant's last run predicts, 0 unknown) would
        spend past it, or the engine cannot represent the model (noted in ``result``)."""
        nonlocal spent, best
        if (variant, hz) in done:
            return done[(variant, hz)]
        if spent > cfg.search_budget:
            result["stopped"] = f"search budget of {cfg.search_budget:g} s spent"
            return None
        if spent + cost > cfg.search_budget:
            result["stopped"] = (
                f"search budget of {cfg.search_budget:g} s spent: {spent:.3g} s, and the next "
                f"run ({search.run(variant, hz, cfg).label}) would take about {cost:.3g} s"
            )
            return None
        run = search.run(variant, hz, cfg)
        dt, steps = outer(run, cfg)
        t0 = time.perf_counter()
        traj = simulate(run, model, dt, steps)
        spent += time.perf_counter() - t0
        if traj is None:
            result["unsupported"] = unsupported_reason(run, model)
            return None
        rec = {
            "label": run.label,
            "settings": run.kwargs,
            "hz": run.hz * run.kwargs["substeps"],
            "wall_once": wall_per_sim_second(traj, dt, steps),
            **judge(traj, model, truth, cfg, steps),
        }
        if rec["ok"]:  # a candidate for the cheapest: the least of a few runs (a long run once)
            walls = [rec["wall_once"]]
            if rec["wall_once"] * cfg.duration < cfg.confirm_below:
                for _ in range(cfg.confirm_runs - 1):
                    t0 = time.perf_counter()
                    again = simulate(run, model, dt, steps)
                    spent += time.perf_counter() - t0
                    walls.append(wall_per_sim_second(again, dt, steps))
            rec["wall_once"], rec["wall_runs"] = min(walls), walls
        tried.append(rec)
        runs[run.label] = run
        done[(variant, hz)] = rec
        if rec["ok"] and (best is None or rec["wall_once"] < best["wall_once"]):
            best = rec
        return rec

    def hopeless(rec: dict[str, Any]) -> bool:
        """A failing run that went the whole way and already cost more than the cheapest
        qualifying one: a finer step of its variant would cost more still. (A run that blew
        up says nothing: its cost per simulated second reached can exceed a finer step's.)"""
        if best is None or rec["blew_up_at"] is not None:
            return False
        return rec["wall_once"] >= best["wall_once"]

    # bracket every variant's boundary, halving its rate while it qualifies and doubling
    # it while it fails; the pending run of least estimated cost goes first (the last run's
    # stepping time scaled by the rate), so that no variant's finer, dearer runs take the
    # budget before the others had their turn at that cost
    lo: dict[Variant, int] = {}
    hi: dict[Variant, int] = {}
    ended: dict[Variant, str] = {}
    pending = {v: (start or {}).get(v, cfg.hz) for v in search.variants(cfg)}
    if cfg.probe_steps > 0:
        t0 = time.perf_counter()
        verdict = probe(search, cfg, model, simulate)
        spent += time.perf_counter() - t0
        if verdict is not None:
            result.update(verdict)
            return result
    estimate = dict.fromkeys(pending, 0.0)
    while pending and "stopped" not in result:
        variant = min(pending, key=estimate.__getitem__)  # the first of equals: variant order
        hz = pending.pop(variant)
        rec = attempt(variant, hz, estimate[variant] * cfg.duration)
        if rec is None:
            if "unsupported" in result:
                return result
            break
        (hi if rec["ok"] else lo)[variant] = hz
        if variant in lo and variant in hi:
            continue
        if rec["ok"]:
            if hz <= cfg.min_hz:
                ended[variant] = f"qualifies down to 1/{cfg.min_hz} s"
                continue
            pending[variant] = max(cfg.min_hz, hz // 2)
        elif hopeless(rec):
            ended[variant] = "dearer than the cheapest found"
            continue
        elif hz >= cfg.max_hz:
            ended[variant] = f"fails up to 1/{cfg.max_hz} s"
            continue
        else:
            pending[variant] = min(cfg.max_hz, hz * 2)
        estimate[variant] = rec["wall_once"] * pending[variant] / hz
    # then bisect the bracketed ones, the cheapest qualifying first
    bracketed = [v for v in search.variants(cfg) if v in lo and v in hi]
    bracketed.sort(key=lambda v: done[(v, hi[v])]["wall_once"])
    for variant in bracketed:
        a, b = lo[variant], hi[variant]
        settled = b / a <= cfg.resolution
        while not settled and "stopped" not in result:
            mid = round(math.sqrt(a * b))
            if mid in (a, b):  # neighbouring rates
                settled = True
                break
            rec = attempt(variant, mid, done[(variant, b)]["wall_once"] * mid / b * cfg.duration)
            if rec is None:
                break
            if rec["ok"]:
                b = mid
            elif hopeless(rec):
                ended[variant] = "dearer than the cheapest found"
                break
            else:
                a = mid
            settled = b / a <= cfg.resolution
        lo[variant], hi[variant] = a, b
        if settled:
            ended.setdefault(variant, f"fails at 1/{a} s, qualifies at 1/{b} s")
    for variant in search.variants(cfg):
        if variant in lo or variant in hi:
            boundaries.append(
                {
                    "settings": dict(variant),
                    "fails_hz": lo.get(variant),
                    "qualifies_hz": hi.get(variant),
                    "ended": ended.get(variant, "search budget spent"),
                }
            )
    if best is not None:
        result["found"] = best
        result["run"] = runs[best["label"]]
        # every variant's cheapest qualifying run within cfg.near of the best: the search
        # costs runs one after another, so a slow minute of the machine can reorder them
        # (measured: verlet's 1/307 s at 2.92 ms against 1/540 s at 2.47 ms, 2x its
        # cost in an idle minute); the bench times these again, interleaved, and keeps
        # the least
        near = [done[(v, hi[v])] for v in search.variants(cfg) if v in hi]
        near = [r for r in near if r["ok"] and r["wall_once"] <= cfg.near * best["wall_once"]]
        result["candidates"] = {r["label"]: runs[r["label"]] for r in [best, *near]}
        return result
    result.setdefault("stopped", "no variant qualifies within the searched rates")
    if tried:
        result["closest"] = nearest_miss(tried, cfg)
    return result
