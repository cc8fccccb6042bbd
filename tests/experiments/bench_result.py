"""A synthetic bench result: known timings, strains and errors put through the bench's own
arithmetic (`experiments.bench`), so every ratio and verdict follows by hand.

The figures are chosen so that a same-repeat ratio differs from the ratio of medians, and
so that each verdict sits on the side of its limit the tests name. Nothing is measured.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

import verlet
from experiments import bench
from experiments.bench_text import goals

CFG = replace(bench.QUICK, speed_sizes=(10,), accuracy_sizes=(100, 1000))
STEPS = CFG.steps
MODEL = bench.rope(1, CFG.tilt)  # one 1 m link: pin at the origin, tip 1 m away
REST = MODEL.positions  # shape (2, 2) [m]

# ns per constraint-iteration, per repeat; the sequential jakobsen sweep is the reference
KERNEL_REF = [20.0, 40.0, 20.0, 40.0, 30.0]  # median 30
# ratios to KERNEL_REF [1.5, 3, 2.5, 1, 2]: median 2, while the ratio of medians is 50/30
KERNEL_OTHER = [30.0, 120.0, 50.0, 40.0, 60.0]
# median 47 = 2 x 23.5 (the floor: met, <= 2); ratios to KERNEL_REF
# [2.35, 2.5, 2.35, 2.5, 1.33]: median 2.35 (not met)
KERNEL_DIRECT = [47.0, 100.0, 47.0, 100.0, 40.0]
DIRECT_NEWTON = 3.0  # Newton iterations per direct projection

# wall seconds per simulated second, per repeat; verlet jakobsen is the reference
SPEED_REF = [0.1, 0.2, 0.1, 0.2, 0.15]
SPEED_OTHER = [0.3, 0.4, 0.5, 0.2, 0.6]  # ratios [3, 2, 5, 1, 4]: median 3; median 0.4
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


TRUTH = {"positions": np.repeat(REST[None], STEPS + 1, axis=0), "source": "exact"}


def stand_in(outcomes: dict[str, Outcome], calls: list[str]) -> bench.Simulate:
    """A `bench.simulate` stand-in: the run labelled L gives ``outcomes[L]`` (a stretched
    miss, strain 0.5 and error 0.5 m, for labels not listed); ``calls`` records the labels."""

    def run(run: bench.Run, model: verlet.Model, dt: float, steps: int) -> verlet.Trajectory:
        calls.append(run.label)
        o = outcomes.get(run.label, Outcome(0.5, 0.5))
        k = steps + 1 if o.blew_up_at is None else round(o.blew_up_at / dt)
        positions = np.repeat(displaced(o.strain, o.error)[None], k, axis=0)
        times = np.arange(k) * dt
        return verlet.Trajectory(times, positions, None, o.wall, blew_up_at=o.blew_up_at)

    return run


def search(name: str, outcomes: dict[str, Outcome], cfg: bench.BenchConfig = CFG) -> dict:
    """`bench.search_one` of the search ``name`` on stand-in runs."""
    s = next(s for s in bench.SEARCHES if s.name == name)
    return bench.search_one(s, cfg, MODEL, TRUTH, stand_in(outcomes, []))


# accuracy at "100 links": pymunk qualifies at its third candidate (cost 1 x 60)
PYMUNK = {
    "pymunk dt=1/240 it=10": Outcome(0.02, 0.011),
    "pymunk dt=1/480 it=10": Outcome(0.001, 0.02, wall=0.9),
    "pymunk dt=1/240 it=50": Outcome(0.001, 0.005),
}
# the verlet searches qualify at their first candidate
VERLET_OK = {
    "verlet shake direct dt=1/240": Outcome(0.0, 0.002),
    "verlet jakobsen coloured dt=1/240 it=10": Outcome(0.005, 0.004),
}
# mujoco rk4 never qualifies; worst ratio to a limit per candidate: 5, 3, 1.5, 1.55, 4
# (the nearest miss, dt=1/960, has neither the least strain nor the least error)
RK4_MISSES = {
    "mujoco rk4 dt=1/240": Outcome(0.05, 0.03),
    "mujoco rk4 dt=1/480": Outcome(0.005, 0.03),
    "mujoco rk4 dt=1/960": Outcome(0.015, 0.008),
    "mujoco rk4 dt=1/1920": Outcome(0.0155, 0.0078),
    "mujoco rk4 dt=1/3840": Outcome(0.04, 0.025, wall=2.0),
}
# timed walls by search name: best verlet = shake direct (median 0.03 against 0.045)
ACCURACY_WALLS = {
    "verlet shake direct": [0.02, 0.04, 0.02, 0.04, 0.03],
    "verlet jakobsen coloured": [0.01, 0.06, 0.04, 0.05, 0.045],
    # ratios to shake direct [15, 10, 20, 12.5, 10]: median 12.5 (>= 10: met)
    "pymunk": [0.3, 0.4, 0.4, 0.5, 0.3],
}


def kernels() -> list[dict[str, Any]]:
    """The kernel rows: sequential jakobsen is KERNEL_REF, direct SHAKE KERNEL_DIRECT with
    DIRECT_NEWTON iterations, the others KERNEL_OTHER with CFG.kernel_sweeps sweeps."""
    rows = []
    for label, kernel, order, iters, _ in bench.kernel_rows(CFG.kernel_sweeps):
        if kernel == "shake-direct":
            ns, per = KERNEL_DIRECT, DIRECT_NEWTON
        else:
            ns = KERNEL_REF if label == "jakobsen sequential" else KERNEL_OTHER
            per = float(iters)
        rows.append(kernel_row(label, kernel, order, ns, per))
    return rows


def kernel_row(label: str, kernel: str, order: str, ns: list[float], per: float) -> dict:
    return bench.kernel_row(
        label, kernel, order, 1, per, np.array(ns), np.array(KERNEL_REF), CFG.kernel_sweeps
    )


def speed() -> list[dict[str, Any]]:
    """The 10-link timing rows: verlet jakobsen SPEED_REF, the others SPEED_OTHER."""
    rows = []
    for run in bench.speed_runs():
        row: dict[str, Any] = {"links": 10, "label": run.label, "engine": run.engine}
        row["settings"] = run.kwargs
        if run.label == UNSUPPORTED:
            row["unsupported"] = "synthetic: not representable"
        else:
            walls = SPEED_REF if run.label == "verlet jakobsen" else SPEED_OTHER
            strain, blew = SPEED_STATES.get(run.label, (0.001, None))
            row |= bench.speed_figures(walls, SPEED_REF, strain, blew, CFG.strain_limit)
        rows.append(row)
    return rows


def accuracy(links: int, peers_qualify: bool) -> dict[str, Any]:
    """One accuracy entry from stand-in searches: the two verlet searches qualify, mujoco
    rk4 misses, pymunk qualifies only when ``peers_qualify``."""
    results = [
        search("verlet shake direct", VERLET_OK),
        search("verlet jakobsen coloured", VERLET_OK),
        search("pymunk", PYMUNK if peers_qualify else {}),
        search("mujoco rk4", RK4_MISSES),
    ]
    walls = {r["name"]: ACCURACY_WALLS[r["name"]] for r in results if "run" in r}
    truths = {"point": dict(TRUTH)}
    return bench.accuracy_entry(links, truths, results, walls)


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
        "wall_seconds": 12.0,
    }
    out["goals"] = goals(out)
    out["command"] = "verlet-bench bench --quick"
    return out
