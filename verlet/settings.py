"""The reference solver's settings: their names, defaults and validation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from verlet.codes import Integrator, Ordering, Solver, Start, names

METHODS = ("jakobsen", "shake", "xpbd")  # Method's codes but SHAKE_DIRECT (solver="direct")
INTEGRATORS = names(Integrator)
STARTS = names(Start)
SOLVERS = names(Solver)
ORDERINGS = names(Ordering)
DEFAULT_ITERATIONS = {"jakobsen": 10, "xpbd": 10, "shake": 1000}


class SolverSettingError(ValueError):
    """A solver setting has a bad value. The message names the setting and the value."""


@dataclass(frozen=True)
class SolverSettings:
    """Validated settings of one `simulate` call.

    method: constraint projection, one of METHODS.
    integrator: ``verlet`` (position Verlet), an explicit-velocity baseline (``euler``,
        ``symplectic-euler``), or ``yoshida4``: Yoshida's fourth-order triple jump of the
        symmetric, symplectic RATTLE step (SHAKE positions, velocities projected onto the
        constraints' tangent space by a dense solve: small models). Method shake only
        (either solver): Jakobsen and XPBD are not symmetric, so composing them would not
        raise the order. Substeps, wind and pins as for the others; damping and drag are
        one velocity factor per substep, a first-order split: with either the run is no
        longer fourth order.
    iterations: sweeps per substep (jakobsen, xpbd); the sweep cap for shake.
    tolerance: shake's bound on max |r^2 - L^2| / (2 L^2), dimensionless; for explicit
        Euler also the bound on its linear solves' residuals (relative, see kernels).
    substeps: substeps of h = dt / substeps per step.
    damping: the tutorial's velocity factor per substep (1.0 = none); it equals the
        decay rate -ln(damping) / h [1/s].
    record_every: keep every k-th step.
    start: ``taylor`` (x1 = x0 + v0 h + a h^2 / 2, projected: second order) or
        ``tutorial`` (previous = position: first order, ignores v0).
    solver: for shake, ``gauss-seidel`` sweeps or ``direct`` (Newton on all constraints
        at once: one tridiagonal solve per iteration where the constraints form chains, a
        dense one otherwise, up to 400 constraints; ``iterations`` caps the Newton
        iterations).
    ordering: constraint order of the sweeps, ``sequential`` (the model's) or
        ``colored`` (grouped so that no two neighbours share a particle: no sequential
        dependency, a different but equally valid Gauss-Seidel).
    """

    method: str = "shake"
    integrator: str = "verlet"
    iterations: int = 10
    tolerance: float = 1e-10
    substeps: int = 1
    damping: float = 1.0
    record_every: int = 1
    start: str = "taylor"
    solver: str = "gauss-seidel"
    ordering: str = "sequential"

    def __post_init__(self) -> None:
        def fail(name: str, value: object, rule: str) -> None:
            raise SolverSettingError(f"{name}: {value!r} {rule}")

        if self.method not in METHODS:
            fail("method", self.method, f"is not one of {', '.join(METHODS)}")
        if self.integrator not in INTEGRATORS:
            fail("integrator", self.integrator, f"is not one of {', '.join(INTEGRATORS)}")
        if self.integrator == "yoshida4" and self.method != "shake":
            fail("integrator", self.integrator, f"needs method shake, not {self.method!r}")
        if self.start not in STARTS:
            fail("start", self.start, f"is not one of {', '.join(STARTS)}")
        if self.solver not in SOLVERS:
            fail("solver", self.solver, f"is not one of {', '.join(SOLVERS)}")
        if self.ordering not in ORDERINGS:
            fail("ordering", self.ordering, f"is not one of {', '.join(ORDERINGS)}")
        if self.solver == "direct" and self.method != "shake":
            fail("solver", self.solver, f"applies to method shake only, not {self.method!r}")
        for name in ("iterations", "substeps", "record_every"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                fail(name, value, "must be an integer >= 1")
        if not (_is_number(self.tolerance) and 0 < self.tolerance < 1):
            fail("tolerance", self.tolerance, "must be a number in (0, 1)")
        if not (_is_number(self.damping) and 0 < self.damping <= 1):
            fail("damping", self.damping, "must be a factor in (0, 1]")


def _is_number(value: object) -> bool:
    """A real number that is not a bool (True is an int to Python, not a setting)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


def check_time_step(dt: object) -> float:
    """``dt`` as a float [s], or SolverSettingError naming it."""
    if not _is_number(dt) or not (np.isfinite(dt) and dt > 0):
        raise SolverSettingError(f"dt: {dt!r} must be a finite time step > 0 [s]")
    return float(dt)


def check_steps(steps: object) -> int:
    """``steps`` as an int, or SolverSettingError naming it."""
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
        raise SolverSettingError(f"steps: {steps!r} must be an integer >= 0")
    return int(steps)
