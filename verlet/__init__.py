"""The reference Verlet solver: numpy + numba only, knows nothing of engines or plots."""

# first: numba's cache must know every kernel source before any kernel is decorated
from verlet import kernel_cache  # noqa: F401
from verlet.builders import chain, grid
from verlet.model import Model, ModelError
from verlet.solver import (
    DEFAULT_ITERATIONS,
    INTEGRATORS,
    METHODS,
    SolverSettingError,
    SolverSettings,
    simulate,
)
from verlet.trajectory import Trajectory

__all__ = [
    "DEFAULT_ITERATIONS",
    "INTEGRATORS",
    "METHODS",
    "Model",
    "ModelError",
    "SolverSettingError",
    "SolverSettings",
    "Trajectory",
    "chain",
    "grid",
    "simulate",
]
