"""Write a small results folder exactly per docs/RESULTS.md, for the report tests.

The cells are real runs of the reference engines (verlet, and exact where it exists), a
real unsupported cell, a real error (an engine raising on a bad setting) and a real blow-up
(explicit Euler + one Jakobsen sweep on a cloth). Metrics are computed here with the rules
of docs/RESULTS.md / experiments.metrics, kept short: they only feed the report.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

import verlet
from experiments import metrics as em
from experiments.scenarios import check_params, make_scenario
from experiments.store import FAILURE_COLUMNS, METRIC_COLUMNS, compact
from reference import EngineError, UnsupportedModel, get_engine

G = 9.81


def build(scenario: str, params: dict[str, Any]) -> tuple[dict[str, Any], verlet.Model]:
    """The catalog's parameters (defaults filled) and model of ``scenario``."""
    full = check_params(scenario, params)
    return full, make_scenario(scenario, full).model


def key_of(config: dict[str, Any]) -> str:
    body = {k: v for k, v in config.items() if k != "group"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()[:16]


def exact_pendulum(model: verlet.Model, dt: float, steps: int) -> verlet.Trajectory:
    """The single pendulum by DOP853 at rtol = atol = 1e-12 (stands in for the exact
    engine where it cannot be imported)."""
    from scipy.integrate import solve_ivp

    length = float(model.rest[0])
    th0 = math.atan2(model.positions[1, 0], -model.positions[1, 1])
    times = np.arange(steps + 1) * dt
    sol = solve_ivp(
        lambda t, y: [y[1], -G / length * math.sin(y[0])],
        (0.0, times[-1]),
        [th0, 0.0],
        method="DOP853",
        t_eval=times,
        rtol=1e-12,
        atol=1e-12,
    )
    th, om = sol.y
    pos = np.zeros((times.size, 2, 2))
    vel = np.zeros_like(pos)
    pos[:, 1] = np.stack([length * np.sin(th), -length * np.cos(th)], 1)
    vel[:, 1] = np.stack([length * np.cos(th) * om, length * np.sin(th) * om], 1)
    return verlet.Trajectory(times, pos, vel, 0.0, {"engine": "exact", "version": "scipy"})


def metrics_of(
    model: verlet.Model,
    tr: verlet.Trajectory,
    duration: float,
    truth: verlet.Trajectory | None,
    reversal: float | None,
) -> dict[str, float | str]:
    """The scalar metrics of one run, by the rules of experiments.metrics."""
    out: dict[str, float | str] = {}
    pos = tr.positions
    if truth is not None and len(pos):
        ref = em.sample_at(truth.times, truth.positions, tr.times)
        out["max_position_error"] = em.max_position_error(pos, ref)
        out["rms_position_error"] = em.rms_position_error(pos, ref)
        out["final_position_error"] = em.final_position_error(pos[-1], ref[-1])
    gain = 0.0
    if len(pos) > 1:
        vel = em.velocities_or_differences(tr.times, pos, tr.velocities)
        e = em.energy(model, pos, vel)
        v_min, scale = em.energy_range(model)
        out["energy_error_max"] = em.energy_error_max(e, scale)
        out["energy_drift"] = em.energy_drift(tr.times, e, scale)
        out["energy_left_1s"] = em.energy_left(tr.times, e, v_min, scale)
        gain = float(np.max(e - e[0]) / scale)
    if model.constraint_count and len(pos):
        out["max_strain"] = em.max_strain(model, pos)
    if reversal is not None:
        out["reversal_error"] = reversal
    out["stability"] = em.stability(tr.exploded, gain, float(out.get("max_strain", 0.0)))
    out["wall_per_sim_second"] = em.wall_per_sim_second([tr.wall_seconds], duration)
    out["realtime_factor"] = em.realtime_factor([tr.wall_seconds], duration)
    out["blew_up_at"] = math.nan if tr.blew_up_at is None else float(tr.blew_up_at)
    return out


class Writer:
    """Accumulates cells, metric rows and failures, then writes the folder."""

    def __init__(self, root: Path) -> None:
        self.root = root
        (root / "cells").mkdir(parents=True, exist_ok=True)
        self.rows: list[dict[str, str]] = []
        self.failures: list[dict[str, str]] = []
        self.count = 0

    def config(
        self,
        scenario: str,
        params: dict,
        engine: str,
        settings: dict,
        dt: float,
        dur: float,
        group: str,
    ) -> dict[str, Any]:
        full = settings
        try:
            from reference.engine import validate_settings

            eng = get_engine(engine)
            full = validate_settings(engine, eng.settings_spec, settings)
        except EngineError:
            pass
        return {
            "scenario": scenario,
            "params": params,
            "engine": engine,
            "settings": full,
            "dt": dt,
            "duration": dur,
            "role": "truth" if engine == "exact" else "run",
            "group": group,
        }

    def run(
        self,
        scenario: str,
        params: dict,
        engine: str,
        settings: dict,
        dt: float,
        duration: float,
        group: str,
        truth: verlet.Trajectory | None = None,
    ) -> verlet.Trajectory | None:
        params, model = build(scenario, params)
        cfg = self.config(scenario, params, engine, settings, dt, duration, group)
        key = key_of(cfg)
        steps = round(duration / dt)
        self.count += 1
        try:
            if engine == "exact" and scenario == "pendulum" and not _available("exact"):
                tr = exact_pendulum(model, dt, steps)
            else:
                eng = get_engine(engine)
                t0 = time.perf_counter()
                tr = eng.simulate(model, dt, steps, **settings)
                del t0
        except UnsupportedModel as exc:
            self.fail(cfg, key, "unsupported", str(exc))
            return None
        except Exception as exc:  # the runner records any engine error as kind "error"
            self.fail(cfg, key, "error", f"{type(exc).__name__}: {exc}")
            return None
        reversal = None
        if engine == "verlet" and not tr.exploded and cfg["settings"].get("integrator") == "verlet":
            s = dict(cfg["settings"])
            s.pop("start", None)
            if s.get("iterations") == 0:
                s["iterations"] = verlet.DEFAULT_ITERATIONS[s["method"]]
            back_model = verlet.Model(
                positions=tr.positions[-2] if len(tr.positions) > 1 else model.positions,
                masses=model.masses,
                i=model.i,
                j=model.j,
                rest=model.rest,
                gravity=model.gravity,
            )
            back = verlet.simulate(
                back_model, dt, steps - 1, previous_positions=tr.positions[-1], **s
            )
            reversal = float(np.linalg.norm(back.positions[-1] - model.positions, axis=-1).max())
        mets = metrics_of(model, tr, duration, truth, reversal)
        self.write_cell(cfg, key, tr)
        self.add_rows(cfg, key, mets)
        return tr

    def write_cell(self, cfg: dict, key: str, tr: verlet.Trajectory) -> None:
        arrays: dict[str, Any] = {"times": tr.times, "positions": tr.positions}
        if tr.velocities is not None:
            arrays["velocities"] = tr.velocities
        np.savez(
            self.root / "cells" / f"{key}.npz",
            config=json.dumps(cfg, sort_keys=True),
            settings_used=json.dumps(tr.settings, sort_keys=True, default=str),
            info=json.dumps({}),
            wall_seconds=np.float64(tr.wall_seconds),
            blew_up_at=np.float64(math.nan if tr.blew_up_at is None else tr.blew_up_at),
            **arrays,
        )

    def add_rows(self, cfg: dict, key: str, mets: dict[str, float | str]) -> None:
        s = cfg["settings"]
        for name, value in mets.items():
            self.rows.append(
                {
                    "cell": key,
                    "scenario": cfg["scenario"],
                    "params": compact(cfg["params"]),
                    "engine": cfg["engine"],
                    "method": str(s.get("method", "")),
                    "dt": repr(cfg["dt"]),
                    "substeps": str(s.get("substeps", "")),
                    "iterations": str(s.get("iterations", "")),
                    "settings": compact(s),
                    "group": cfg["group"],
                    "metric": name,
                    "value": value if isinstance(value, str) else repr(float(value)),
                    "unit": em.METRICS[name][0],
                    "role": cfg["role"],
                    "truth": "exact" if cfg.get("truth") else "",
                    "truth_cell": cfg.get("truth") or "",
                    "duration": repr(float(cfg["duration"])),
                }
            )

    def fail(self, cfg: dict, key: str, kind: str, reason: str) -> None:
        self.failures.append(
            {
                "cell": key,
                "scenario": cfg["scenario"],
                "params": compact(cfg["params"]),
                "engine": cfg["engine"],
                "settings": compact(cfg["settings"]),
                "dt": repr(cfg["dt"]),
                "kind": kind,
                "reason": reason,
                "group": cfg["group"],
            }
        )

    def finish(self) -> Path:
        self.rows.sort(
            key=lambda r: (
                r["scenario"],
                r["params"],
                r["engine"],
                r["settings"],
                float(r["dt"]),
                r["metric"],
            )
        )
        with (self.root / "metrics.csv").open("w", newline="") as fh:
            w = csv.DictWriter(fh, METRIC_COLUMNS)
            w.writeheader()
            w.writerows(self.rows)
        with (self.root / "failures.csv").open("w", newline="") as fh:
            w = csv.DictWriter(fh, FAILURE_COLUMNS)
            w.writeheader()
            w.writerows(self.failures)
        manifest = {
            "spec": {"name": "report-fixture"},
            "spec_name": "report-fixture",
            "spec_text": "# written by tests/reports/results_fixture.py\n",
            "command": "python -m tests.reports.results_fixture",
            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "versions": {"python": "3", "numpy": np.__version__, "verlet-bench": "0.1.0"},
            "cpu": "test cpu",
            "git_commit": None,
            "cells": self.count,
        }
        (self.root / "manifest.json").write_text(json.dumps(manifest, indent=2))
        return self.root


VERLET_METHODS = ("shake", "jakobsen", "xpbd")
OTHER_ENGINES = ("pymunk", "pybullet", "mujoco")


def _available(name: str) -> bool:
    try:
        get_engine(name)
    except EngineError:
        return False
    return True


def write_results(root: Path) -> Path:
    """Write the fixture folder into ``root`` (created) and return it (a few seconds)."""
    w = Writer(Path(root))
    pend = {"amplitude": 60.0, "length": 1.0, "mass": 1.0}
    dt = 1 / 240
    truth = w.run("pendulum", pend, "exact", {}, dt, 2.0, "headline")
    for m in VERLET_METHODS:
        w.run("pendulum", pend, "verlet", {"method": m}, dt, 2.0, "headline", truth)
    for name in OTHER_ENGINES:
        if _available(name):
            w.run("pendulum", pend, name, {}, dt, 2.0, "headline", truth)
    # an engine raising on a bad setting: recorded as kind "error"
    bad = {"method": "shake", "integrator": "symplectic-euler", "damping": 2.0}
    w.run("pendulum", pend, "verlet", bad, dt, 2.0, "headline")

    for m in VERLET_METHODS:
        w.run(
            "chain", {"links": 5, "angle": 90.0}, "verlet", {"method": m}, 1 / 240, 2.0, "headline"
        )
    cl = {"width": 6, "height": 6}
    for m in VERLET_METHODS:
        w.run("cloth", cl, "verlet", {"method": m}, 1 / 60, 2.0, "headline")
    # explicit Euler + one Jakobsen sweep blows the cloth up (at t = 0.63 s)
    w.run(
        "cloth",
        cl,
        "verlet",
        {"method": "jakobsen", "integrator": "euler", "iterations": 1},
        1 / 60,
        2.0,
        "headline",
    )
    if _available("exact"):
        w.run("cloth", cl, "exact", {}, 1 / 60, 2.0, "headline")
    else:
        cfg = w.config("cloth", build("cloth", cl)[0], "exact", {}, 1 / 60, 2.0, "headline")
        w.fail(cfg, key_of(cfg), "unsupported", "exact: needs a tree of links, the model is a net")

    for h in (1 / 60, 1 / 120, 1 / 240, 1 / 480):
        tr_truth = w.run("pendulum", pend, "exact", {}, h, 2.0, "dt-ladder")
        for m in VERLET_METHODS:
            w.run("pendulum", pend, "verlet", {"method": m}, h, 2.0, "dt-ladder", tr_truth)
    for h in (1 / 240, 1 / 30, 1 / 15):
        tr_truth = w.run("pendulum", pend, "exact", {}, h, 4.0, "integrators")
        for integ in ("verlet", "euler", "symplectic-euler"):
            s = {"method": "shake", "integrator": integ}
            w.run("pendulum", pend, "verlet", s, h, 4.0, "integrators", tr_truth)
    for m in ("shake", "jakobsen"):
        w.run("pendulum", pend, "verlet", {"method": m}, 1 / 240, 10.0, "energy")
    w.run("projectile", {}, "verlet", {"method": "shake"}, 1 / 240, 10.0, "energy")
    for h in (1 / 60, 1 / 240):
        for d in (1.0, 0.99, 0.95):
            w.run("pendulum", pend, "verlet", {"method": "shake", "damping": d}, h, 2.0, "damping")
    for it in (1, 5, 20):
        for m in ("jakobsen", "xpbd"):
            s = {"method": m, "iterations": it}
            w.run("cloth", cl, "verlet", s, 1 / 60, 1.0, "iterations")
            w.run("chain", {"links": 5, "angle": 90.0}, "verlet", s, 1 / 60, 1.0, "iterations")
    for h in (1 / 15, 1 / 60):
        for it in (1, 20):
            s = {"method": "jakobsen", "iterations": it}
            w.run("chain", {"links": 5, "angle": 90.0}, "verlet", s, h, 1.0, "stability-map")
            s = {"method": "jakobsen", "iterations": it, "integrator": "euler"}
            w.run("cloth", cl, "verlet", s, h, 1.0, "stability-map")
    return w.finish()


if __name__ == "__main__":
    import sys

    print(write_results(Path(sys.argv[1] if len(sys.argv) > 1 else "/tmp/report-fixture")))
