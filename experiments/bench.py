"""The `verlet-bench bench` measurements on a pinned rope: projection kernels against this
machine's floor, wall time per simulated second, and cost at equal accuracy; and the cost
at equal accuracy on the cloth (`bench_runs.net`), by the same code path.

The rope (`bench_runs.rope`): ``n`` links of 1/n m and 1/n kg (1 m, 1 kg in all), pinned
at one end and released from rest tilted 10 degrees from straight down. Every table is
timed over ``repeats`` repeats, and every repeat runs every configuration of its table in
turn (interleaved), so slow phases of a shared machine hit all rows alike; every ratio is
the median of same-repeat ratios with its spread (`experiments.bench_stats`). The
projection kernels are each timed right after a sample of the floor kernel
(`experiments.bench_floor`), floor, kernel, floor, kernel, and judged against that
sample. Every engine is timed on the same region (`experiments.bench_runs`), and each
one's cheapest configuration at equal accuracy comes from the same symmetric search
(`experiments.bench_search`).
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
from numba import njit

import verlet
from experiments.bench_config import BenchConfig, cloth_config
from experiments.bench_floor import floor_repeatedly
from experiments.bench_runs import (
    DIRECT,
    Run,
    Timings,
    make_run,
    net,
    new_timings,
    outer,
    rope,
    state,
    timed,
    timing_figures,
)
from experiments.bench_search import (
    NET_SEARCHES,
    SEARCHES,
    Search,
    net_truth_of,
    search_one,
    seeds,
    truth_of,
)
from experiments.bench_stats import UNMEASURED, least_per_repeat, ratio_spread, spread, verdict
from reference import get_engine
from verlet.copies import copy_rows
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


# ---------------------------------------------------------------- projection kernels


@njit(cache=True, error_model="numpy")
def _project_repeatedly(kind, x_pred, x_old, w, ci, cj, rest, comp, h, iters, tol, calls, x, lam):
    """Project the prediction ``x_pred`` ``calls`` times (x reset each time); returns the
    sweeps (Newton iterations for the direct solve) done in all."""
    total = 0
    side = np.zeros(ci.shape[0], np.int64)  # every constraint an equality
    for _ in range(calls):
        copy_rows(x, x_pred)
        if kind == 0:
            total += project_jakobsen(x, w, ci, cj, rest, side, iters)
        elif kind == 1:
            project_shake(x, x_old, w, ci, cj, rest, side, tol, iters)
            total += iters
        elif kind == 2:
            lam[0, :] = 0.0
            total += project_xpbd(x, w, ci, cj, rest, side, comp, lam[0], h, iters)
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


def _kernel_sample(
    st: dict[str, Any], kernel: str, order: str, iters: int, tol: float
) -> Callable[[int], int]:
    """``sample(calls)``: ``calls`` projections of ``st``'s prediction by ``kernel`` with
    the constraints in ``order``; returns the sweeps done."""
    model = st["model"]
    n, m = model.particle_count, model.constraint_count
    if order == "colored":
        perm, _ = color_order(model.i, model.j, n)
        ci, cj = model.i[perm], model.j[perm]
    elif order == "chain":
        ci, cj = chain_order(model.i, model.j, n)
        perm = np.arange(m)  # the rope's constraints are already in chain order
    else:
        perm, ci, cj = np.arange(m), model.i, model.j
    # writable copies throughout: a read-only array (the model's) would compile another
    # specialization of the kernel and its projections (13 s)
    args = [KERNELS.index(kernel), st["x_pred"].copy(), st["x_old"].copy()]
    args += [model.inverse_masses.copy(), np.array(ci, np.int64), np.array(cj, np.int64)]
    args += [model.rest[perm].copy(), model.compliance[perm].copy(), st["h"], iters, tol]
    # the direct solve's scratch: 4 rows + the d rows of the previous bonds
    work = (np.empty_like(st["x_pred"]), np.zeros((4 + st["x_pred"].shape[1], m)))

    def sample(calls: int) -> int:
        return _project_repeatedly(*args, calls, *work)

    return sample


def _floor_sample(st: dict[str, Any], sweeps: int) -> Callable[[int], int]:
    """``sample(calls)``: ``calls`` floor projections of ``st``'s prediction."""
    model = st["model"]
    args = (st["x_pred"].copy(), model.inverse_masses.copy(), model.rest.copy(), sweeps)
    x = np.empty_like(st["x_pred"])

    def sample(calls: int) -> int:
        return floor_repeatedly(*args, calls, x)

    return sample


def warm_up() -> None:
    """Compile (or load from numba's cache) the bench's kernels on a 3-link rope at rest,
    with the argument types `measure_kernels` uses, without running the solver."""
    model = rope(3, 0.0)
    x = np.ascontiguousarray(model.positions, dtype=np.float64)
    st = {"model": model, "h": 1e-3, "x_old": x, "x_pred": x}
    _kernel_sample(st, "jakobsen", "sequential", 1, 0.0)(0)
    _floor_sample(st, 1)(0)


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
        sample = _kernel_sample(st, kernel, order, iters, tol)
        prepared.append((label, kernel, order, sample, _calls_for(sample, cfg.kernel_seconds)))
    floor_sample = _floor_sample(st, cfg.kernel_sweeps)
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
        make_run("newton-xpbd", "newton-xpbd", rounding_twin=False, **it),
        make_run("newton-vbd", "newton-vbd", rounding_twin=False, **it),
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
        repeats = cfg.repeats_at(n)
        for rep in range(repeats):
            for run in runs:
                traj = timed(run, model, cfg.dt, cfg.steps, times[run.label], cfg.min_sample)
                if rep == 0:
                    first[run.label] = traj
            log(f"speed: {n} links, repeat {rep + 1}/{repeats}")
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


def measure_accuracy(cfg: BenchConfig, log: Callable[[str], None]) -> list[dict[str, Any]]:
    """Per rope size: every engine's cheapest qualifying configuration, then all of them
    timed interleaved; ratios to the cheapest verlet one (same repeats). Beyond the exact
    engine's reach one converged point-mass reference judges all (for pybullet-p2p that
    ignores its sphere inertia, 1 % of a link's own)."""
    return measure_sizes(
        cfg,
        Family(
            "links",
            cfg.accuracy_sizes,
            lambda n: rope(n, cfg.tilt),
            SEARCHES,
            lambda search, n: search.truth if n <= cfg.exact_max_links else "point",
            lambda model, n, kind: truth_of(cfg, model, kind),
            lambda n: f"accuracy: {n} links",
            dict(cfg.link_budgets),
            dict(cfg.link_repeats),
        ),
        log,
    )


def measure_cloth(cfg: BenchConfig, log: Callable[[str], None]) -> list[dict[str, Any]]:
    """The same per size on the cloth (`bench_runs.net`, ``cfg.cloth_sizes`` particles per
    side) under `cloth_config`: every engine that takes a net (`NET_SEARCHES`), judged by
    `net_truth_of`."""
    c = cloth_config(cfg)
    return measure_sizes(
        c,
        Family(
            "side",
            cfg.cloth_sizes,
            lambda n: net(n, cfg.cloth_wind),
            NET_SEARCHES,
            lambda search, n: "point",
            lambda model, n, kind: net_truth_of(c, model, n),
            lambda n: f"cloth: {n}x{n}",
        ),
        log,
    )


@dataclass(frozen=True)
class Family:
    """What `measure_sizes` runs: ``key`` names the size in each entry (``links``,
    ``side``), ``sizes`` the sizes, ``build(size)`` the model, ``searches`` the engines'
    searches, ``kind(search, size)`` the truth kind that judges a search, ``truth(model,
    size, kind)`` that truth (`bench_search.truth_of`'s dict), ``label(size)`` the
    progress prefix, ``budgets`` the search budget [s] and ``repeats`` the timing repeats
    of the sizes listed (else the configuration's)."""

    key: str
    sizes: tuple[int, ...]
    build: Callable[[int], verlet.Model]
    searches: tuple[Search, ...]
    kind: Callable[[Search, int], str]
    truth: Callable[[verlet.Model, int, str], dict[str, Any]]
    label: Callable[[int], str]
    budgets: dict[int, float] = field(default_factory=dict)  # search budget [s] by size
    repeats: dict[int, int] = field(default_factory=dict)  # timing repeats by size


def measure_sizes(
    cfg: BenchConfig, family: Family, log: Callable[[str], None]
) -> list[dict[str, Any]]:
    """Per size of ``family``: every search (`search_one`) against its truth, then every
    found configuration timed ``cfg.repeats`` times (``family.repeats`` at the sizes it
    lists) interleaved (`accuracy_entry`)."""
    out = []
    before: dict[str, list[dict[str, Any]]] = {}  # each search's boundaries at the last size
    for k, n in enumerate(family.sizes):
        budget = replace(cfg, search_budget=family.budgets.get(n, cfg.search_budget))
        model = family.build(n)
        truths: dict[str, dict[str, Any]] = {}
        results = []
        scale = n / family.sizes[k - 1] if k else 1.0
        for search in family.searches:
            kind = family.kind(search, n)
            if kind not in truths:
                log(f"{family.label(n)}, truth ({kind})")
                truths[kind] = family.truth(model, n, kind)
            log(f"{family.label(n)}, searching {search.name}")
            start = seeds(before.get(search.name, []), scale, cfg) if cfg.seeded else None
            results.append(search_one(search, budget, model, truths[kind], start=start))
            before[search.name] = results[-1]["boundaries"]
        found = [r for r in results if "run" in r]
        cands = {(r["name"], k): run for r in found for k, run in r.pop("candidates").items()}
        each: dict[tuple[str, str], Timings] = {key: new_timings() for key in cands}
        repeats = family.repeats.get(n, cfg.repeats)
        for rep in range(repeats):
            for key, run in cands.items():
                timed(run, model, *outer(run, cfg), each[key], cfg.min_sample)
            log(f"{family.label(n)}, timing repeat {rep + 1}/{repeats}")
        times = {r["name"]: choose(r, cands, each) for r in found}
        entry = accuracy_entry(n, truths, results, times, key=family.key)
        if family.key != "links":
            entry |= {"particles": model.particle_count, "constraints": model.constraint_count}
        out.append(entry)
    return out


def choose(
    r: dict[str, Any],
    cands: dict[tuple[str, str], Run],
    each: dict[tuple[str, str], Timings],
) -> Timings:
    """The search result ``r``'s candidate (`search_one`'s ``candidates``, timed
    interleaved in ``each`` by (search name, label)) of least median stepping: it becomes
    ``r``'s ``found`` and ``run``, every candidate's median goes to ``r["selection"]``;
    returns its timings."""
    mine = {k: t for (name, k), t in each.items() if name == r["name"]}
    medians = {k: float(np.median(t["step"])) for k, t in mine.items()}
    label = min(medians, key=medians.__getitem__)
    r["found"] = next(t for t in r["tried"] if t["label"] == label)
    r["run"] = cands[(r["name"], label)]
    r["selection"] = [{"label": k, "wall_per_sim_second": m} for k, m in medians.items()]
    return mine[label]


def accuracy_entry(
    links: int,
    truths: dict[str, dict[str, Any]],
    results: list[dict[str, Any]],
    times: dict[str, Timings],
    key: str = "links",
) -> dict[str, Any]:
    """One size's JSON entry, the size ``links`` under ``key``: ``results`` are
    `search_one`'s (updated in place: ``run`` dropped, timings and ratios added);
    ``times``: the `new_timings` of every found configuration by search name, the same
    repeats. The best verlet is the found verlet configuration of least median stepping;
    ``cheapest_peer_ratio`` is the `ratio_spread` of the cheapest peer's stepping in each
    repeat (whichever peer that is) to the best verlet's, or None when no peer qualified."""
    verlets = [r for r in results if "run" in r and r["engine"] == "verlet"]
    best = min(verlets, key=lambda r: np.median(times[r["name"]]["step"])) if verlets else None
    for r in results:
        r.pop("candidates", None)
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
        key: links,
        "truths": {
            k: {a: b for a, b in v.items() if a not in ("positions", "at")}
            for k, v in truths.items()
        },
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
    qualified adds what the dearest peer run that went the whole way and still failed cost
    (its one-run stepping per simulated second) against the best verlet's median: what a
    peer paid without reaching the accuracy. (A run that blew up early is left out: its
    cost per simulated second reached says little about a whole run.)"""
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
            fails = [
                t
                for e in acc["engines"]
                if e["engine"] != "verlet"
                for t in e["tried"]
                if t["blew_up_at"] is None
            ]
            if fails:
                dearest = max(fails, key=lambda t: t["wall_once"])
                entry["dearest_failed_peer"] = dearest["label"]
                entry["dearest_failed_ratio"] = dearest["wall_once"] / best["wall_per_sim_second"]
        out.append(entry)
    return out


# ---------------------------------------------------------------- the whole bench


def machine() -> dict[str, Any]:
    """CPU (name, clock [MHz] where /proc/cpuinfo tells), package versions, the load
    average when the bench started, the device of the Newton engines, and when and at
    which commit (dirty or not) the bench ran."""
    import datetime
    import platform

    from experiments.store import cpu_name, git_commit, git_dirty, versions
    from reference.newton_common import device_name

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
        # cpu, or cuda:0 where Warp finds a GPU: then not comparable with the CPU rows
        "newton_device": device_name(),
        # when and on what code: a report that shows a copied bench.json can say so
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "git_commit": git_commit(),
        "git_dirty": git_dirty(),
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
    """All four measurements: a JSON-ready dict with ``machine``, ``config``,
    ``verlet_first_call_seconds``, ``kernels`` (``floor``, ``rows``), ``speed``,
    ``accuracy``, ``cloth`` (and ``cloth_seconds``, its wall time) and ``goals``
    (docs/BENCH.md describes the fields)."""
    t0 = time.perf_counter()
    result: dict[str, Any] = {"machine": machine(), "config": asdict(cfg)}
    result["verlet_first_call_seconds"] = first_call_seconds()
    result["kernels"] = measure_kernels(cfg, log)
    result["speed"] = measure_speed(cfg, log)
    result["accuracy"] = measure_accuracy(cfg, log)
    t_cloth = time.perf_counter()
    result["cloth"] = measure_cloth(cfg, log)
    result["cloth_seconds"] = time.perf_counter() - t_cloth
    result["goals"] = goals(result)
    result["machine"]["load_average_end"] = list(os.getloadavg())
    result["wall_seconds"] = time.perf_counter() - t0
    return result
