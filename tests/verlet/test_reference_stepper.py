"""The compiled kernels against the plain-numpy reference stepper, every path to 1e-12."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import verlet
from tests.verlet.conftest import cloth
from tests.verlet.reference_stepper import reference_run

MODELS = {
    "pendulum": verlet.chain([np.radians(60.0)], 1.0, 1.0),
    "3-link-chain": verlet.chain(
        np.radians([70.0, 40.0, 10.0]),
        [0.3, 0.2, 0.4],
        [1.0, 0.5, 2.0],
        angular_velocities=[1.0, -2.0, 0.5],
        drag=0.3,
    ),
    "3x3-cloth": cloth(),  # compliant: xpbd only (jakobsen and shake make it springs)
    "3x3-rigid-cloth": cloth(compliance="none"),
    "3x3-sagging-cloth": cloth(sag=0.06, compliance="none"),
    "3x3-spring-cloth": cloth(sag=0.06, compliance="vertical"),  # springs and rigid rows
}
CHAINS = ("pendulum", "3-link-chain")
INTEGRATORS = ("verlet", "euler", "symplectic-euler", "yoshida4")
STARTS = ("taylor", "tutorial")
ORDERINGS = ("sequential", "colored")
# SHAKE to 1e-13: both sides stop within rounding of the same root, whatever the sweeps.
# Explicit Euler's and Yoshida4's linear solves are direct on both sides (condition
# number 3.9e3 on the cloth), so they meet within rounding too.
# On the 3x3 cloth the top middle particle sits 0.4 mm off the line between its pins,
# so its two constraints pull nearly along one line and Gauss-Seidel SHAKE needs about
# 10^4 sweeps to 1e-13; lowered by 6 cm (3x3-sagging-cloth) it needs about 140. SHAKE
# is checked converged on the chains and the sagging cloths, and capped at SHAKE_CAP
# sweeps, unconverged, on the taut rigid cloth: the same sweeps give the same iterate.
# The spring cloth's vertical links are springs for jakobsen and shake (its rows rigid):
# the same spring forces on both sides, in every integrator's acceleration.
ITERATIONS = {"jakobsen": 10, "xpbd": 10, "shake": 10**4}
SHAKE_CAP = 50
# which methods run on each cloth (the chains take all three)
CLOTH_METHODS = {
    "3x3-cloth": ("xpbd",),
    "3x3-rigid-cloth": ("jakobsen",),
    "3x3-sagging-cloth": ("shake",),
    "3x3-spring-cloth": ("jakobsen", "shake"),
}
# steps compared: the first (the start rule), recorded samples after it, every substep's
# update with damping; more steps repeat the same arithmetic (the Python oracle's SHAKE
# sweeps on the sagging cloth cost seconds per case)
STEPS = 6
CASES = [
    (model, dict(method=method, integrator=integ, start=start, ordering=order))
    for model, method, integ, start, order in itertools.product(
        MODELS, ITERATIONS, INTEGRATORS, STARTS, ORDERINGS
    )
    if method in CLOTH_METHODS.get(model, ITERATIONS)
    and not (model in ("3x3-sagging-cloth", "3x3-spring-cloth") and start != "taylor")
    and not (integ == "yoshida4" and (method != "shake" or start != "taylor"))  # no start rule
] + [
    (model, dict(method="shake", integrator=integ, start=start, solver="direct"))
    for model, integ, start in itertools.product(MODELS, INTEGRATORS, STARTS)
    if not (integ == "yoshida4" and start != "taylor")
    and model != "3x3-cloth"  # compliant: xpbd's model
    and (model in CHAINS or start == "taylor")  # the cloths: tridiagonal and dense both
]
CAPPED = [
    dict(method="shake", integrator=integ, start="taylor", ordering=order)
    for integ, order in itertools.product(("verlet", "symplectic-euler"), ORDERINGS)
]


def run_both(model: verlet.Model, settings: dict, iterations: int) -> tuple:
    """(kernel trajectory, oracle positions, oracle velocities) for STEPS steps of 1/60 s:
    two substeps and damping, so that every factor of the update is exercised."""
    kw = dict(settings, iterations=iterations, tolerance=1e-13, substeps=2, damping=0.995)
    traj = verlet.simulate(model, 1 / 60, STEPS, **kw)
    return (traj, *reference_run(model, 1 / 60, STEPS, **kw))


@pytest.mark.parametrize(
    "model_name, settings",
    CASES,
    ids=[f"{name}-{'-'.join(s.values())}" for name, s in CASES],
)
def test_kernels_match_the_reference_stepper(model_name, settings):
    # the kernels and the oracle do the same arithmetic in the same order up to rounding,
    # so STEPS steps agree to 1e-12 (m, m/s); the direct solve and the Euler linear solves
    # meet at the same root to 1e-13 (tolerance), well inside it
    direct = settings.get("solver") == "direct"
    traj, positions, velocities = run_both(
        MODELS[model_name], settings, 50 if direct else ITERATIONS[settings["method"]]
    )
    assert traj.blew_up_at is None
    assert traj.info["converged"]
    np.testing.assert_allclose(traj.positions, positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.velocities, velocities, rtol=0, atol=1e-12)


@pytest.mark.parametrize("settings", CAPPED, ids=["-".join(s.values()) for s in CAPPED])
def test_capped_shake_iterates_match_the_reference_stepper(settings):
    # on the taut cloth SHAKE_CAP sweeps leave SHAKE unconverged (the run says so); the
    # kernels and the oracle then stop at the same iterate, so they agree as above
    traj, positions, velocities = run_both(MODELS["3x3-rigid-cloth"], settings, SHAKE_CAP)
    assert not traj.info["converged"]
    assert np.all(traj.info["iterations_used"] == SHAKE_CAP + 1)
    np.testing.assert_allclose(traj.positions, positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.velocities, velocities, rtol=0, atol=1e-12)
