"""One engine configuration of the bench and how it is run and timed: the rope, the run,
the split of its wall time into stepping, readout and setup, its state in words.

The timed region is the same for every engine: its stepping alone (MuJoCo's
``mujoco.rollout``; pymunk's ``space.step`` loop; pybullet's ``stepSimulation`` loop;
verlet's one compiled call), ``info["step_seconds"]`` where the adapter splits it off; the
readout of the positions (``info["readout_seconds"]``) and everything else the run's call
took (setup, model compile, conversion: its outer wall time minus both) are kept as
columns of their own.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

import verlet
from experiments import metrics
from experiments.bench_config import BenchConfig
from reference import UnsupportedModel, get_engine
from verlet.stepper import check_settings


@dataclass(frozen=True)
class Run:
    """One engine configuration: ``engine`` is a registry name; ``settings`` its
    keyword settings (for ``verlet``: `verlet.simulate`'s, solver and ordering included);
    ``hz``: its outer steps per simulated second (each of ``substeps``), 0 for the
    bench's dt."""

    engine: str
    label: str
    settings: tuple[tuple[str, Any], ...] = ()
    hz: int = 0

    @property
    def kwargs(self) -> dict[str, Any]:
        return dict(self.settings)


def outer(run: Run, cfg: BenchConfig) -> tuple[float, int]:
    """The run's outer step dt [s] and step count over ``cfg.duration``."""
    if run.hz == 0:
        return cfg.dt, cfg.steps
    return 1.0 / run.hz, round(cfg.duration * run.hz)


def make_run(engine: str, label: str, **settings: Any) -> Run:
    return Run(engine, label, tuple(settings.items()))


# direct SHAKE: Newton converges in 2-3 iterations; 50 only bounds a failing solve
DIRECT = {"method": "shake", "solver": "direct", "iterations": 50}
COLORED = ("ordering", "colored")


def rope(links: int, tilt: float = 10.0) -> verlet.Model:
    """The bench rope: ``links`` links, 1 m and 1 kg in all, tilted ``tilt`` degrees."""
    return verlet.chain(np.full(links, np.radians(tilt)), 1.0 / links, 1.0 / links, name="rope")


def net(side: int, wind: float = 2.0) -> verlet.Model:
    """The bench cloth: the planar net of `experiments.scenarios.cloth`, ``side`` x ``side``
    particles, 1 m square (links of 1 / (side - 1) m) and 1 kg in all, its top row a V
    between the two pinned top corners, wind along +x of ``wind`` [m/s^2] times each free
    particle's mass."""
    from experiments.scenarios import cloth

    per_particle = 1.0 / (side * side - 2)
    return cloth(
        width=side, height=side, spacing=1.0 / (side - 1), mass=1.0, wind=wind * per_particle
    ).model


def unsupported_reason(run: Run, model: verlet.Model) -> str | None:
    """Why the run's engine (with the run's settings, for verlet) cannot run ``model``, or
    None: verlet's direct SHAKE refuses a dense net above DENSE_MAX constraints."""
    if run.engine == "verlet":
        try:
            check_settings(model, **run.kwargs)
        except verlet.SolverSettingError as err:
            return str(err)
        return None
    return get_engine(run.engine).unsupported_reason(model)


def simulate(run: Run, model: verlet.Model, dt: float, steps: int) -> verlet.Trajectory | None:
    """The run's trajectory, or None when its engine (or verlet with its settings) cannot
    represent the model (`unsupported_reason`)."""
    if run.engine == "verlet":
        if unsupported_reason(run, model) is not None:
            return None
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


MAX_SAMPLE_RUNS = 1000  # runs in one timing sample at most (a run of ~0 s)


def timed(
    run: Run,
    model: verlet.Model,
    dt: float,
    steps: int,
    into: Timings | None = None,
    min_sample: float = 0.0,
) -> verlet.Trajectory | None:
    """`simulate` the run, appending its split times to ``into``; None if unsupported.

    One sample is the run made again until its calls add up to ``min_sample`` [s] of wall
    time (at most MAX_SAMPLE_RUNS runs; asv's ``number``), and each of its figures is the
    least over those runs (timeit's rule: a slow moment of the shared machine only
    lengthens a run), so a 2 ms run is not timed by one reading of the clock in one such
    moment. Returns the first run's trajectory."""
    first = None
    figures: Timings = new_timings()
    wall = 0.0
    while len(figures["step"]) < MAX_SAMPLE_RUNS:
        t0 = time.perf_counter()
        traj = simulate(run, model, dt, steps)
        outer = time.perf_counter() - t0
        if traj is None or into is None:
            return traj
        first = traj if first is None else first
        step, readout = split_seconds(traj)
        reached = reached_seconds(traj, dt, steps)
        nan = float("nan")
        figures["step"].append(step / reached if reached > 0 else nan)
        figures["readout"].append(readout / reached if reached > 0 else nan)
        figures["setup"].append(outer - step - readout)
        wall += outer
        if wall >= min_sample:
            break
    for key, values in figures.items():
        into[key].append(min(values))
    return first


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
