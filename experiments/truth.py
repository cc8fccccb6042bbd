"""Which truth each cell is scored against, and the truths that are not cells.

Rules (by the scenario's ``truth``):
- ``exact``: the exact engine at the same dt, duration and record_every, a cell of role
  ``truth`` run before the cells it scores. pybullet-p2p simulates rigid links (a sphere
  carried by each rod), so its truth is the exact engine with ``link_inertia`` = the
  inertia the p2p run used (``exact-rigid-link``, computed after that run; the exact
  engine's disk cache shares it between cells).
- ``dae``: the DAE engine (`reference.dae_engine`: Cartesian point masses, Lagrange
  multipliers, DOP853, projected at every output) at the same dt, duration and record_every,
  a cell of role ``truth``. Beside it runs the cross-check: verlet shake (tolerance 1e-8,
  the direct solve: tridiagonal on chains, dense on nets of up to DENSE_MAX constraints,
  Gauss-Seidel sweeps beyond) at dt / REFINE (16; the cloths and the hanging rope 4),
  Stormer-Verlet or, where CROSS_CHECK_INTEGRATOR says, Yoshida's fourth-order composition
  of it, recorded every REFINE steps so its samples fall on the cell's times: a cell of role
  ``reference`` scored against the DAE truth. Its largest particle distance to that truth is
  its metric ``truth_distance``; its own error estimated by self-convergence (a second run
  at dt / (2 REFINE)) is ``reference_error_estimate``. A model with area / volume
  constraints is cross-checked by Gauss-Seidel shake instead (their kernel has no direct
  solve), its compliant edges the DAE's own spring forces (second order), or by xpbd
  (AREA_ITERATIONS sweeps) where only xpbd takes the model: a compliant area, or springs
  beyond their stability limit at dt / REFINE.
- ``hanging-shape``: the DAE truth (and its cross-check) for the motion and, for
  final_position_error, the exact static shape `reference.closed_forms.hanging_shape`.
- ``closed-form``: the ballistic parabola x0 + v0 t + g t^2 / 2 (+ wind / m).
A model with inequality constraints (a ragdoll's joint limits) has the DAE truth too (an
active set with inelastic impacts, `reference.dae_limits`); its cross-check runs
Gauss-Seidel sweeps (the direct solve holds equalities only) and converges at first order
only across an impact.
Cells of the exact and the DAE engines are truths themselves where they are the scenario's
truth (role ``truth``, not scored); the DAE on an ``exact`` scenario is a scored run.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from experiments.cells import Cell, engine_settings
from experiments.scenarios import Scenario
from verlet.ordering import chain_order
from verlet.settings import SolverSettingError
from verlet.stepper import DENSE_MAX, check_settings

# dt / REFINE for the converged reference; 16 when not listed
REFINE = {"cloth": 4, "cloth-3d": 4, "hanging-rope": 4}
# The cross-check's integrator where Stormer-Verlet's is not enough to vouch for the DAE at
# the best engine's error (MuJoCo's held pins: 1.4e-5 m on the planar cloth over 2 s and
# the hanging rope over 10 s, at 1/240 s): Verlet's cloth at dt / 4 is 3.75e-5 m off the
# DAE, the rope's at dt / 16 6.7e-5 m (its drag makes Verlet first order); Yoshida's
# composition at dt / 4 is 8.0e-8 m (cloth) and 3.7e-7 m (rope) off, for 2.5x and 8x the
# stepping time (measured). Its self-convergence estimate keeps the factor of order 2:
# measured orders 3.7 (cloth) and 1.9 (rope), so it errs high on the cloth (by 1.2x).
CROSS_CHECK_INTEGRATOR = {"cloth": "yoshida4", "hanging-rope": "yoshida4"}
REFERENCE_TOLERANCE = 1e-8  # shake's strain bound: ~1e-9 m, far below any engine's error
DIRECT_ITERATIONS = 50  # Newton cap of the direct solve: it converges in 1 to 4
REFERENCE_ITERATIONS = 20_000  # sweep cap (a net beyond DENSE_MAX): ~1000-2000 a step
AREA_ITERATIONS = 50  # xpbd sweeps of the cross-check of a model with area constraints
RIGID_LINK = "exact-rigid-link"
CLOSED_FORM = "closed-form"
DAE_TRUTHS = ("dae", "hanging-shape")  # the scenario truths the DAE engine computes


def _freeze(mapping: Mapping[str, Any]) -> tuple[tuple[str, Any], ...]:
    return tuple(sorted(mapping.items()))


def truth_cell(scen: Scenario, dt: float, duration: float, record_every: int) -> Cell | None:
    """The truth cell for runs of ``scen`` at this dt [s] and duration [s], or None where
    the truth is no cell."""
    params = _freeze(scen.params)
    if scen.truth == "exact" or scen.truth in DAE_TRUTHS:
        engine = "exact" if scen.truth == "exact" else "dae"
        settings = engine_settings(engine, {"record_every": record_every}, "truth")
        return Cell(scen.name, params, engine, _freeze(settings), dt, duration, role="truth")
    return None


def cross_check_cell(scen: Scenario, dt: float, duration: float, record_every: int) -> Cell | None:
    """The converged verlet reference of a DAE-truth scenario (role ``reference``, scored
    against the DAE truth cell), or None for the other scenarios."""
    if scen.truth not in DAE_TRUTHS:
        return None
    truth = truth_cell(scen, dt, duration, record_every)
    assert truth is not None
    refine = REFINE.get(scen.name, 16)
    model = scen.model
    chains = chain_order(model.i, model.j, model.particle_count) is not None
    # the direct solve holds every constraint as an equality: limits get the sweeps
    direct = (chains or model.constraint_count <= DENSE_MAX) and not model.has_limits
    if model.areas:  # the area kernel runs no direct solve: shake's sweeps, else xpbd
        sweeps = {"method": "shake", "tolerance": REFERENCE_TOLERANCE}
        sweeps["iterations"] = REFERENCE_ITERATIONS
        try:
            check_settings(model, dt / refine, **sweeps)
        except SolverSettingError:  # a compliant area, or springs too stiff for dt / refine
            sweeps = {"method": "xpbd", "iterations": AREA_ITERATIONS}
        settings = engine_settings(
            "verlet", {**sweeps, "record_every": refine * record_every}, "reference"
        )
        frozen = _freeze(settings)
        return Cell(
            scen.name, _freeze(scen.params), "verlet", frozen, dt / refine, duration,
            "reference", truth.key,
        )  # fmt: skip
    settings = engine_settings(
        "verlet",
        {  # the direct solve: converged, 10x (chains) to 20x (the cloths) cheaper than
            # sweeps; a net too large for its dense matrix gets the sweeps
            "method": "shake",
            "tolerance": REFERENCE_TOLERANCE,
            "iterations": DIRECT_ITERATIONS if direct else REFERENCE_ITERATIONS,
            "record_every": refine * record_every,
            **({"solver": "direct"} if direct else {}),
            **(
                {"integrator": CROSS_CHECK_INTEGRATOR[scen.name]}
                if scen.name in CROSS_CHECK_INTEGRATOR
                else {}
            ),
        },
        "reference",
    )
    params = _freeze(scen.params)
    frozen = _freeze(settings)
    return Cell(scen.name, params, "verlet", frozen, dt / refine, duration, "reference", truth.key)


def run_cell(
    scen: Scenario,
    engine: str,
    settings: Mapping[str, Any],
    dt: float,
    duration: float,
    repeats: int = 1,
) -> list[Cell]:
    """The cells one requested run needs: its truth cell first (when it is a cell), then
    the run itself with ``truth`` naming what it is scored against."""
    params = _freeze(scen.params)
    frozen = _freeze(settings)
    if engine == "exact" or (engine == "dae" and scen.truth in DAE_TRUTHS):
        return [Cell(scen.name, params, engine, frozen, dt, duration, role="truth")]
    every = int(settings.get("record_every", 1))
    if scen.truth == "exact" and engine == "pybullet-p2p" and settings.get("rods") != "body":
        return [Cell(scen.name, params, engine, frozen, dt, duration, "run", RIGID_LINK, repeats)]
    if scen.truth == CLOSED_FORM:
        return [Cell(scen.name, params, engine, frozen, dt, duration, "run", CLOSED_FORM, repeats)]
    truth = truth_cell(scen, dt, duration, every)
    assert truth is not None
    run = Cell(scen.name, params, engine, frozen, dt, duration, "run", truth.key, repeats)
    check = cross_check_cell(scen, dt, duration, every)
    return [truth, run] if check is None else [truth, check, run]


def closed_form_positions(scen: Scenario, times: np.ndarray) -> np.ndarray:
    """Ballistic positions (k, n, d) [m] of an unconstrained model (pinned ones fixed)."""
    m = scen.model
    free = ~m.pinned
    acc = np.where(free[:, None], m.gravity + m.wind * m.inverse_masses[:, None], 0.0)
    vel = np.where(free[:, None], m.velocities, 0.0)
    t = times[:, None, None]
    return m.positions[None] + vel[None] * t + 0.5 * acc[None] * t**2


def final_shape(scen: Scenario) -> np.ndarray | None:
    """The settled shape (n, d) [m] a run should end in, where one is known."""
    if scen.truth != "hanging-shape":
        return None
    from reference.closed_forms import hanging_shape

    return np.asarray(hanging_shape(scen.model), float)


def true_period(scen: Scenario) -> float | None:
    """The exact period [s] of a single pendulum (elliptic integral), else None."""
    if not scen.periodic:
        return None
    from reference.closed_forms import pendulum_period

    p = scen.params
    g = -float(scen.model.gravity[1])
    return float(pendulum_period(float(p["length"]), g, float(np.radians(float(p["amplitude"])))))
