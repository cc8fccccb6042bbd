"""The reference solver behind the engine protocol (a thin adapter over verlet.simulate)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from reference.engine import RECORD_EVERY, SUBSTEPS, EngineBase, Setting, validate_settings
from verlet import (
    DEFAULT_ITERATIONS,
    INTEGRATORS,
    METHODS,
    Model,
    SolverSettingError,
    Trajectory,
    check_settings,
    simulate,
)
from verlet.solver import ORDERINGS, SOLVERS, STARTS


class VerletEngine(EngineBase):
    name = "verlet"
    version = "verlet-bench"
    events = True  # the Stepper applies the timeline between kernel calls
    areas = True  # area / volume constraints: their own kernel (verlet.area_kernel)
    limits = True  # max / min kinds: projected only when violated (`verlet.limits`)
    settings_spec = {
        "method": Setting("method", "choice", "shake", "constraint projection", METHODS),
        "integrator": Setting(
            "integrator", "choice", "verlet", "time integrator (yoshida4: shake only)", INTEGRATORS
        ),
        "iterations": Setting(
            "iterations",
            "int",
            0,
            "sweeps per substep (shake: cap); 0 = method default",
            low=0,
        ),
        "tolerance": Setting(
            "tolerance", "float", 1e-10, "shake: max |r^2-L^2|/(2L^2)", low=1e-15, high=0.5
        ),
        "damping": Setting(
            "damping", "float", 1.0, "velocity factor per substep (1 = none)", low=1e-6, high=1
        ),
        "start": Setting("start", "choice", "taylor", "first step", STARTS),
        "solver": Setting(
            "solver",
            "choice",
            "gauss-seidel",
            "shake: sweeps or direct (Newton; dense beyond chains, up to 400 constraints)",
            SOLVERS,
        ),
        "ordering": Setting(
            "ordering", "choice", "sequential", "constraint order of the sweeps", ORDERINGS
        ),
        "substeps": SUBSTEPS,
        "record_every": RECORD_EVERY,
    }

    def settings_reason(
        self, model: Model, settings: Mapping[str, Any], dt: float | None = None
    ) -> str | None:
        """The solver's own refusal of these settings on ``model`` (e.g. solver "direct"
        with jakobsen, or a dense direct solve over its constraint limit; with ``dt`` [s]
        also jakobsen's and shake's spring forces beyond their stability limit), or None."""
        s = {k: v for k, v in settings.items() if k != "record_every"}
        if s.get("iterations") == 0:
            s["iterations"] = None  # the method's default
        try:
            check_settings(model, dt, **s)
        except SolverSettingError as exc:
            return str(exc)
        return None

    def _simulate(
        self, model: Model, dt: float, steps: int, settings: dict[str, Any]
    ) -> Trajectory:
        s = dict(settings)
        if s["iterations"] == 0:
            s["iterations"] = DEFAULT_ITERATIONS[s["method"]]
        tr = simulate(model, dt, steps, **s)
        # the solver's own record (its iteration default filled in) after the common head
        return dataclasses.replace(tr, settings={**self.record(dt, steps, {}), **tr.settings})

    def reverse(
        self, model: Model, dt: float, positions: np.ndarray, settings: dict[str, Any]
    ) -> np.ndarray | None:
        """Run a recorded trajectory back to its start: swap its last two states (which
        reverses Verlet's time) and step as many steps back with the run's own settings.

        positions: the run's samples (k, n, d) [m]; settings: as `simulate` takes them.
        Returns where the run back ends (n, d) [m] (inf where it blew up), or None where
        a reversal does not apply (substeps, sparse records, a non-Verlet integrator,
        fewer than 3 samples, a model with events or inequality constraints)."""
        s = validate_settings(self.name, self.settings_spec, settings)
        if s["substeps"] != 1 or s["record_every"] != 1 or s["integrator"] != "verlet":
            return None
        if len(positions) < 3 or model.events or model.has_limits:
            return None  # a timeline, or a limit's inelastic stop, does not run backwards
        if s["iterations"] == 0:
            s["iterations"] = DEFAULT_ITERATIONS[s["method"]]
        s.pop("start")  # the reversed run continues from two states: no start rule
        back = dataclasses.replace(model, positions=positions[-2], velocities=None)
        run = simulate(back, dt, len(positions) - 2, previous_positions=positions[-1], **s)
        if run.blew_up_at is not None:
            return np.full(positions[0].shape, np.inf)
        return run.positions[-1]
