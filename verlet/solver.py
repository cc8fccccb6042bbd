"""`simulate`: the reference Verlet solver's whole-trajectory entry point."""

from __future__ import annotations

import numpy as np

from verlet.model import Model
from verlet.settings import (
    DEFAULT_ITERATIONS,
    INTEGRATORS,
    METHODS,
    ORDERINGS,
    SOLVERS,
    STARTS,
    SolverSettingError,
    SolverSettings,
    check_steps,
)
from verlet.stepper import Stepper
from verlet.trajectory import Trajectory

__all__ = [
    "DEFAULT_ITERATIONS",
    "INTEGRATORS",
    "METHODS",
    "ORDERINGS",
    "SOLVERS",
    "STARTS",
    "SolverSettingError",
    "SolverSettings",
    "simulate",
]


def simulate(
    model: Model,
    dt: float,
    steps: int,
    *,
    method: str = "shake",
    iterations: int | None = None,
    tolerance: float = 1e-10,
    substeps: int = 1,
    damping: float = 1.0,
    record_every: int = 1,
    integrator: str = "verlet",
    start: str = "taylor",
    solver: str = "gauss-seidel",
    ordering: str = "sequential",
    previous_positions: np.ndarray | None = None,
) -> Trajectory:
    """Simulate ``model`` for ``steps`` steps of ``dt`` [s] with the reference solver.

    ``iterations`` defaults to DEFAULT_ITERATIONS[method]. ``previous_positions``
    (shape (n, d) [m]) continues a Verlet run from the state (model.positions,
    previous_positions) instead of starting from the model's velocities; swapping the
    two reverses time. Returns a Trajectory of steps // record_every + 1 samples (fewer
    if the state turned non-finite, a direct SHAKE solve did not converge within
    ``iterations``, or explicit Euler's constraint conditions could not all be met to
    ``tolerance``, with ``blew_up_at`` set); ``info`` holds
    ``iterations_used`` (shape (steps,), largest sweep count of each step). One compiled
    call runs every step: this is `Stepper.run` on a fresh `Stepper`.
    """
    steps = check_steps(steps)
    stepper = Stepper(
        model,
        dt,
        method=method,
        iterations=iterations,
        tolerance=tolerance,
        substeps=substeps,
        damping=damping,
        record_every=record_every,
        integrator=integrator,
        start=start,
        solver=solver,
        ordering=ordering,
        previous_positions=previous_positions,
    )
    return stepper.run(steps)
