"""A synthetic bench result: known timings, strains and errors put through the bench's own
arithmetic (`experiments.bench`), so every ratio and verdict follows by hand.

The figures are chosen so that a same-repeat ratio differs from the ratio of medians, and
so that each verdict sits on the side of its limit the tests name. Nothing is measured.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

import verlet
from experiments import bench
from experiments.bench_config import QUICK, BenchConfig, cloth_config
from experiments.bench_search import NET_SEARCHES, SEARCHES, Search, Simulate, search_one
from experiments.bench_stats import spread

# the searches go up to 1/1920 s: a rule that never qualifies is tried at 240 .. 1920
CFG = replace(
    QUICK,
    repeats=5,
    kernel_repeats=5,
    speed_sizes=(10,),
    accuracy_sizes=(100, 1000),
    max_hz=1920,
)
STEPS = CFG.steps
MODEL = bench.rope(1, CFG.tilt)  # one 1 m link: pin at the origin, tip 1 m away
REST = MODEL.positions  # shape (2, 2) [m]

# Spreads are numpy's 10th and 90th percentiles of 5 per-repeat values: with the values
# sorted s0 <= ... <= s4, low = s0 + 0.4 (s1 - s0) and high = s3 + 0.6 (s4 - s3).

# ns per constraint-iteration, per repeat: the floor sample taken before each kernel sample
FLOOR = [20.0, 40.0, 20.0, 40.0, 25.0]
# the sequential jakobsen sweep, the reference of "x seq": to FLOOR [1, 1, 1, 1, 1.2]:
# median 1, spread 1 to 1.12, so "within 1.1x" is inside the noise
KERNEL_REF = [20.0, 40.0, 20.0, 40.0, 30.0]
# the other sequential kernels: to KERNEL_REF [1.5, 3, 2.5, 1, 2] (median 2, while the
# ratio of medians is 50 / 30); to FLOOR [1.5, 3, 2.5, 1, 2.4]: median 2.4, spread 1.2 to
# 2.8, wholly above 1.1: not met
KERNEL_OTHER = [30.0, 120.0, 50.0, 40.0, 60.0]
# the coloured kernels: to FLOOR [0.5, 0.5, 0.5, 0.5, 0.6]: spread 0.5 to 0.56: goal met
KERNEL_FAST = [10.0, 20.0, 10.0, 20.0, 15.0]
# direct SHAKE: to FLOOR [2.35, 2.5, 2.35, 2.5, 1.6]: median 2.35, spread 1.9 to 2.5; to
# KERNEL_REF [2.35, 2.5, 2.35, 2.5, 1.33]: median 2.35
KERNEL_DIRECT = [47.0, 100.0, 47.0, 100.0, 40.0]
DIRECT_NEWTON = 3.0  # Newton iterations per direct projection

# wall seconds per simulated second of the stepping, per repeat; verlet jakobsen is the
# reference; readout [s per simulated second] and setup [s per run] beside it
SPEED_REF = [0.1, 0.2, 0.1, 0.2, 0.15]
# ratios to SPEED_REF [3, 2, 5, 1, 4]: median 3, spread 1.4 to 4.6; median 0.4
SPEED_OTHER = [0.3, 0.4, 0.5, 0.2, 0.6]
SPEED_READOUT = [0.05, 0.07, 0.06, 0.05, 0.05]  # median 0.05
SPEED_SETUP = [0.01, 0.03, 0.02, 0.02, 0.02]  # median 0.02
# (label, strain, blew_up_at) of the rows with a state other than ok
SPEED_STATES = {
    "verlet xpbd": (0.02, None),  # stretched (limit 1 %)
    "pymunk": (10.0, None),  # exploded (past metrics.EXPLODED_STRAIN = 9)
    "mujoco euler": (0.0, 0.5),  # blew up at 0.5 s
}
UNSUPPORTED = "pybullet multibody"


@dataclass(frozen=True)
class Outcome:
    """What a stand-in candidate run gives: max strain (relative), max position error [m]
    against `TRUTH`, wall seconds of stepping, and the blow-up time [s] or None."""

    strain: float
    error: float
    wall: float = 0.5
    blew_up_at: float | None = None


def displaced(strain: float, error: float) -> np.ndarray:
    """The link's two ends moved so that its strain is ``strain`` and the larger end
    displacement is ``error`` [m] (needs error >= strain / 2), shape (2, 2) [m].

    The ends move by -/+ (strain/2) along the link (length 1 + strain) and both by w
    across it, |w| = sqrt(error^2 - strain^2 / 4): each end then moves exactly ``error``.
    """
    along = (REST[1] - REST[0]) / np.linalg.norm(REST[1] - REST[0])
    across = np.array([-along[1], along[0]])
    w = np.sqrt(error**2 - strain**2 / 4) * across
    return REST + np.array([-strain / 2 * along + w, strain / 2 * along + w])


def _constant_truth(times: np.ndarray) -> np.ndarray:
    """The resting link at every time (j,) asked: shape (j, 2, 2) [m]."""
    return np.repeat(REST[None], len(times), axis=0)


TRUTH = {"at": _constant_truth, "source": "exact"}

# A stand-in run's outcome from its step rate hz [steps per simulated second] and settings.
Rule = Callable[[int, dict[str, Any]], Outcome]


def stand_in(rule: Rule, calls: list[str]) -> Simulate:
    """A `bench_runs.simulate` stand-in: a run gives ``rule(hz, settings)`` (hz: its rate,
    outer steps times substeps); ``calls`` records the labels run."""

    def run(run: bench.Run, model: verlet.Model, dt: float, steps: int) -> verlet.Trajectory:
        calls.append(run.label)
        o = rule(run.hz * run.kwargs["substeps"], run.kwargs)
        k = steps + 1 if o.blew_up_at is None else round(o.blew_up_at / dt)
        positions = np.repeat(displaced(o.strain, o.error)[None], k, axis=0)
        times = np.arange(k) * dt
        return verlet.Trajectory(times, positions, None, o.wall, blew_up_at=o.blew_up_at)

    return run


def search(
    name: str,
    rule: Rule,
    cfg: BenchConfig = CFG,
    calls: list[str] | None = None,
    searches: tuple[Search, ...] = SEARCHES,
) -> dict:
    """`bench_search.search_one` of the search ``name`` (of ``searches``) on stand-in runs."""
    s = next(s for s in searches if s.name == name)
    return search_one(s, cfg, MODEL, TRUTH, stand_in(rule, [] if calls is None else calls))


def from_rate(threshold: int, ok: Outcome, miss: Outcome = Outcome(0.5, 0.5)) -> Rule:
    """Qualifies (``ok``) from ``threshold`` steps per simulated second on, else ``miss``;
    the stepping costs 1 ms per 1000 steps either way (wall = hz * 1e-6 s)."""

    def rule(hz: int, _settings: dict[str, Any]) -> Outcome:
        o = ok if hz >= threshold else miss
        return replace(o, wall=hz * 1e-6)

    return rule


# the verlet searches qualify from 1/240 s on, at every tolerance and iteration count
VERLET_DIRECT = from_rate(240, Outcome(0.0, 0.002))
VERLET_JAKOBSEN = from_rate(240, Outcome(0.005, 0.004))


def pymunk_rule(hz: int, settings: dict[str, Any]) -> Outcome:
    """pymunk at "100 links": 1 iteration qualifies from 1/480 s, 10 from 1/240 s; a step
    costs (iterations + 10) us, so 10 iterations at 1/240 (4.8 ms) beat 1 at 1/480 (5.28)."""
    needs = 480 if settings["iterations"] == 1 else 240
    o = Outcome(0.001, 0.005) if hz >= needs else Outcome(0.02, 0.011)
    return replace(o, wall=hz * (settings["iterations"] + 10) * 1e-6)


# mujoco qualifies from 1/240 s on with every integrator
MUJOCO = from_rate(240, Outcome(0.0, 0.001))

# pybullet multibody never qualifies (CFG searches up to 1/1920 s); worst ratio to a limit
# per rate: 5, 3, 1.5, 1.55 (the nearest miss, 1/960, has neither the least strain nor the
# least error); its finest run is the dearest peer run of all (2 s)
PYBULLET_MISSES = {
    240: Outcome(0.05, 0.03),
    480: Outcome(0.005, 0.03),
    960: Outcome(0.015, 0.008),
    1920: Outcome(0.0155, 0.0078, wall=2.0),
}


def pybullet_rule(hz: int, _settings: dict[str, Any]) -> Outcome:
    """PYBULLET_MISSES at its rates; the bisection never starts (nothing qualifies)."""
    return PYBULLET_MISSES[hz]


def never(hz: int, _settings: dict[str, Any]) -> Outcome:
    """A stretched miss at every rate, 1 ms per 1000 steps (at most 1.92 ms in CFG)."""
    return Outcome(0.5, 0.5, wall=hz * 1e-6)


# timed stepping [s per simulated second] by search name: best verlet = shake direct
# (median 0.03 against 0.045)
ACCURACY_WALLS = {
    "verlet shake direct": [0.02, 0.04, 0.02, 0.04, 0.03],
    "verlet jakobsen coloured": [0.01, 0.06, 0.04, 0.05, 0.045],
    # ratios to shake direct [15, 9, 20, 12.5, 10]: median 12.5
    "pymunk": [0.3, 0.36, 0.4, 0.5, 0.3],
    # ratios [25, 15, 15, 11.25, 20]: median 15
    "mujoco": [0.5, 0.6, 0.3, 0.45, 0.6],
}
# the cheaper peer repeat by repeat: [15, 9, 15, 11.25, 10], median 11.25 (not 12.5, the
# least of the peers' medians); spread 9.4 to 15 holds the goal 10: inside the noise
CHEAPEST_PEER = [15.0, 9.0, 15.0, 11.25, 10.0]
ACCURACY_READOUT = 0.004  # every repeat, peers; verlet has none
ACCURACY_SETUP = 0.2  # every repeat


def kernels() -> dict[str, Any]:
    """The kernel table: floor FLOOR; sequential jakobsen KERNEL_REF, the other sequential
    kernels KERNEL_OTHER and the coloured ones KERNEL_FAST, CFG.kernel_sweeps sweeps each;
    direct SHAKE KERNEL_DIRECT with DIRECT_NEWTON iterations."""
    rows = []
    for label, kernel, order, iters, _ in bench.kernel_rows(CFG.kernel_sweeps):
        per = float(iters)
        if kernel == "shake-direct":
            ns, per = KERNEL_DIRECT, DIRECT_NEWTON
        elif label == "jakobsen sequential":
            ns = KERNEL_REF
        else:
            ns = KERNEL_FAST if order == "colored" else KERNEL_OTHER
        rows.append(
            bench.kernel_row(label, kernel, order, 1, per, ns, FLOOR, KERNEL_REF, CFG.kernel_sweeps)
        )
    floor = {
        "kernel": "synthetic floor",
        "constraints": 1,
        "sweeps": CFG.kernel_sweeps,
        "ns_per_constraint_iteration": spread(FLOOR * len(rows)),
    }
    return {"floor": floor, "rows": rows}


def timings(step: list[float], readout: float, setup: float) -> bench.Timings:
    n = len(step)
    return {"step": list(step), "readout": [readout] * n, "setup": [setup] * n}


def speed() -> list[dict[str, Any]]:
    """The 10-link timing rows: verlet jakobsen SPEED_REF, the others SPEED_OTHER."""
    ref: bench.Timings = {"step": SPEED_REF, "readout": [0.0] * 5, "setup": SPEED_SETUP}
    other: bench.Timings = {"step": SPEED_OTHER, "readout": SPEED_READOUT, "setup": SPEED_SETUP}
    rows = []
    for run in bench.speed_runs():
        row: dict[str, Any] = {"links": 10, "label": run.label, "engine": run.engine}
        row["settings"] = run.kwargs
        if run.label == UNSUPPORTED:
            row["unsupported"] = "synthetic: not representable"
        else:
            times = ref if run.label == "verlet jakobsen" else other
            strain, blew = SPEED_STATES.get(run.label, (0.001, None))
            row |= bench.speed_figures(times, ref, strain, blew, CFG.strain_limit)
        rows.append(row)
    return rows


def accuracy(links: int, peers_qualify: bool) -> dict[str, Any]:
    """One accuracy entry from stand-in searches: the two verlet searches qualify,
    pybullet multibody misses, pymunk and mujoco qualify only when ``peers_qualify``."""
    results = [
        search("verlet shake direct", VERLET_DIRECT),
        search("verlet jakobsen coloured", VERLET_JAKOBSEN),
        search("pymunk", pymunk_rule if peers_qualify else never),
        search("pybullet multibody", pybullet_rule),
        search("mujoco", MUJOCO if peers_qualify else never),
    ]
    times = {
        r["name"]: timings(
            ACCURACY_WALLS[r["name"]],
            0.0 if r["engine"] == "verlet" else ACCURACY_READOUT,
            ACCURACY_SETUP,
        )
        for r in results
        if "run" in r
    }
    truths = {"point": dict(TRUTH)}
    return bench.accuracy_entry(links, truths, results, times)


# The cloth (10x10): its searches run under cloth_config(CFG): a one-step probe first.
# Gauss-Seidel SHAKE qualifies from 1/240 s, mujoco-flex from 1/480 s; pybullet-p2p's one
# step costs PROBE_STEP s, so one run (CLOTH_CFG.steps steps) would cost far over the budget
CLOTH_CFG = cloth_config(CFG)
PROBE_STEP = 100.0
CLOTH_SIDE, CLOTH_PARTICLES, CLOTH_CONSTRAINTS = 10, 100, 180
CLOTH_WALLS = {
    "verlet shake gauss-seidel coloured": [0.02, 0.04, 0.02, 0.04, 0.03],
    # ratios [20, 10, 25, 10, 20]: median 20
    "mujoco-flex": [0.4, 0.4, 0.5, 0.4, 0.6],
}


def too_slow(_hz: int, _settings: dict[str, Any]) -> Outcome:
    """Every step costs PROBE_STEP s (the probe's one step included)."""
    return Outcome(0.5, 0.5, wall=PROBE_STEP)


def cloth() -> list[dict[str, Any]]:
    """The cloth section: one 10x10 entry from stand-in searches of `NET_SEARCHES`."""
    results = [
        search(
            "verlet shake gauss-seidel coloured", VERLET_DIRECT, CLOTH_CFG, searches=NET_SEARCHES
        ),
        search("mujoco-flex", from_rate(480, Outcome(0.001, 0.002)), CLOTH_CFG, None, NET_SEARCHES),
        search("pybullet-p2p", too_slow, CLOTH_CFG, searches=NET_SEARCHES),
    ]
    times = {
        r["name"]: timings(CLOTH_WALLS[r["name"]], 0.0, ACCURACY_SETUP)
        for r in results
        if "run" in r
    }
    truths = {"point": {**TRUTH, "source": "dae"}}
    entry = bench.accuracy_entry(CLOTH_SIDE, truths, results, times, key="side")
    return [entry | {"particles": CLOTH_PARTICLES, "constraints": CLOTH_CONSTRAINTS}]


def result() -> dict[str, Any]:
    """A whole bench result as `verlet-bench bench` writes it, goals included."""
    out: dict[str, Any] = {
        "machine": {
            "cpu": "Synthetic CPU",
            "cpu_mhz": 2000.0,
            "platform": "test",
            "versions": {},
            "load_average": [1.0, 1.0, 1.0],
            "load_average_end": [2.0, 2.0, 2.0],
        },
        "config": asdict(CFG),
        "kernels": kernels(),
        "speed": speed(),
        "accuracy": [accuracy(100, True), accuracy(1000, False)],
        "cloth": cloth(),
        "cloth_seconds": 3.0,
        "verlet_first_call_seconds": 0.5,
        "wall_seconds": 12.0,
    }
    out["goals"] = bench.goals(out)
    out["command"] = "verlet-bench bench --quick"
    return out
