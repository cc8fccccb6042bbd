"""What one `verlet-bench bench` run measures: its configuration, full and ``--quick``."""

from __future__ import annotations

from dataclasses import dataclass, replace


@dataclass(frozen=True)
class BenchConfig:
    """What one bench run measures.

    repeats: repeats of the timing tables (speed, accuracy), each sample of a
    configuration the least of its run made again until the calls add up to
    min_sample [s] (`bench_runs.timed`); kernel_repeats: of the
    kernel table (floor and kernel samples alternate, so each kernel has that many
    ratios); dt [s]: the step of the timing table and the one the searches start from;
    duration [s] simulated per run; tilt [deg] of the release; speed_sizes /
    accuracy_sizes: rope link counts of the timing table and of the equal-accuracy
    search; kernel_links, kernel_sweeps: the projection-kernel state and the sweeps per
    projection; kernel_seconds [s]: target wall time of one kernel sample.

    The search (`experiments.bench_search`), per engine: every variant of its settings
    (iterations_grid where it iterates; verlet's SHAKE tolerances; pybullet-p2p's erps;
    MuJoCo's integrators, and on the cloth, whose two pins it may hold either way, its
    ``pins`` builds), each with its step rate bisected on the qualification
    boundary between min_hz and max_hz [steps per simulated second] until the rates
    that fail and qualify are within a factor ``resolution``; strain_limit (relative)
    and error_limit [m]: the accuracy a configuration must reach; search_budget [s]:
    wall time allowed per engine and size, link_budgets that of the rope sizes listed (a
    run is not started when the cost its variant's last run predicts would pass the
    budget); confirm_runs: runs of a qualifying configuration during the search, the
    least of them its cost, for runs whose stepping took under confirm_below [s] (a longer
    run is its own average over the machine's busy phases). link_repeats: the timing
    repeats (speed table and the found configurations) of the rope sizes listed.
    reference_substeps: substeps of 1/dt of the converged verlet reference where the exact
    truth (up to exact_max_links) is out of reach (its self-check runs twice as many).

    The cloth (`experiments.bench_runs.net`): cloth_sizes [particles per side] of the
    equal-accuracy search on the planar net, each run over cloth_duration [s], the search
    given cloth_budget [s] per engine and size and the found configurations timed
    cloth_repeats times; probe_steps: steps of a first probe run that measures what one
    whole run would cost (setup included) and stops an engine's search when that exceeds
    its budget (0: no probe, the rope's way); up to cloth_exact_max_side the truth is the
    DAE engine, beyond it the sparse Stormer-SHAKE reference
    (`experiments.bench_reference`) at cloth_reference_substeps substeps of dt, checked
    against half as many; cloth_wind [m/s^2]: the wind force on each free particle over
    its mass. seeded: each size's search starts every variant from its boundary at the
    size before, scaled (`experiments.bench_search.seeds`); False: from 1/dt.
    """

    repeats: int = 11
    # [s] of wall time one timing sample adds up to, its run made again until then and the
    # least of them taken: at 100 links verlet's run steps for 2 ms, and a slow moment of
    # this VM (measured: 2 of 9 repeats at 1.75x for every verlet row, not for MuJoCo's
    # beside them) put the per-repeat ratios at 6.4 to 17.4 around the 10x goal
    min_sample: float = 0.1
    kernel_repeats: int = 21
    dt: float = 1 / 240
    duration: float = 1.0
    tilt: float = 10.0
    speed_sizes: tuple[int, ...] = (10, 100, 1000)
    accuracy_sizes: tuple[int, ...] = (10, 100, 1000)
    kernel_links: int = 1000
    kernel_sweeps: int = 10
    kernel_seconds: float = 0.02
    iterations_grid: tuple[int, ...] = (1, 2, 5, 10, 20, 50)
    tolerances: tuple[float, ...] = (1e-3, 1e-4, 1e-6, 1e-10)
    erps: tuple[float, ...] = (0.8, 1.0, 0.2)
    integrators: tuple[str, ...] = ("euler", "implicitfast", "rk4")
    pins: tuple[str, ...] = ("world", "connect")  # MuJoCo's pin builds (reference.mujoco_pins)
    compliances: tuple[float, ...] = (1e-4, 1e-6, 1e-8)  # [m/N] newton-vbd's springs
    min_hz: int = 15
    max_hz: int = 240 * 2**12
    resolution: float = 1.03
    strain_limit: float = 0.01
    error_limit: float = 0.01
    search_budget: float = 60.0
    # (links, budget [s]) of the rope sizes whose runs near their boundary cost tens of
    # seconds each (1000 links: pymunk 7 to 37 s, MuJoCo 65 s a run, measured), so that
    # 60 s allows one or two runs an engine
    link_budgets: tuple[tuple[int, float], ...] = ((1000, 200.0),)
    confirm_runs: int = 3
    # the search's qualifying runs within this factor of its cheapest are timed again,
    # interleaved, and the least median kept (a slow minute of this VM doubled verlet's
    # cost during its search, measured)
    near: float = 2.0
    # the three runs of a qualifying 1000-link configuration differed by 3 to 10 %
    # (pymunk 25.6, 26.1, 28.1 s; MuJoCo 142, 146, 146 s, measured): one such run costs it
    confirm_below: float = 5.0
    # at 1000 links one repeat of the found configurations takes about 190 s (MuJoCo's
    # alone 142 s) and of the speed table 55 s; their ratios lie 2x and more from the
    # goal's 50x, so three repeats decide them
    link_repeats: tuple[tuple[int, int], ...] = ((1000, 3),)
    reference_substeps: int = 128
    exact_max_links: int = 100
    cloth_sizes: tuple[int, ...] = (10, 30, 100)
    cloth_duration: float = 0.1
    cloth_budget: float = 15.0
    cloth_repeats: int = 5
    cloth_exact_max_side: int = 10
    cloth_reference_substeps: int = 8
    cloth_wind: float = 2.0
    probe_steps: int = 0
    seeded: bool = True

    @property
    def steps(self) -> int:
        return round(self.duration / self.dt)

    @property
    def hz(self) -> int:
        """Steps per simulated second at ``dt``."""
        return round(1 / self.dt)

    def repeats_at(self, links: int) -> int:
        """The timing repeats at a rope of ``links`` links (`link_repeats`, else
        ``repeats``)."""
        return dict(self.link_repeats).get(links, self.repeats)


QUICK = BenchConfig(
    repeats=7,
    min_sample=0.01,
    speed_sizes=(10, 100),
    accuracy_sizes=(10, 100),
    iterations_grid=(1, 10),
    tolerances=(1e-4, 1e-10),
    erps=(0.8,),
    compliances=(1e-4,),
    resolution=1.1,
    search_budget=10.0,
    cloth_sizes=(10,),
    cloth_budget=3.0,
)


def cloth_config(cfg: BenchConfig) -> BenchConfig:
    """The configuration the cloth's searches and timings run under: ``cfg`` with the
    cloth's duration, budget and repeats, and a one-step probe before each search."""
    return replace(
        cfg,
        duration=cfg.cloth_duration,
        search_budget=cfg.cloth_budget,
        repeats=cfg.cloth_repeats,
        probe_steps=1,
    )
