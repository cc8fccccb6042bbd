"""The compiled kernels against the plain-numpy reference stepper, every path to 1e-12."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import verlet
from tests.verlet.reference_stepper import reference_run


def cloth() -> verlet.Model:
    # a 3x3 net pinned at its top corners, compliant (XPBD's alpha matters), in a wind;
    # nudged off the square lattice, whose straight rows make the constraints redundant
    net = verlet.grid(3, 3, 0.1, 0.05, pinned=[0, 2], wind=(0.02, 0.0))
    nudge = np.random.default_rng(5).normal(0.0, 0.01, net.positions.shape)
    return verlet.Model(
        positions=net.positions + nudge * ~net.pinned[:, None],
        masses=net.masses,
        i=net.i,
        j=net.j,
        compliance=np.full(net.constraint_count, 1e-4),
        wind=net.wind,
    )


MODELS = {
    "pendulum": verlet.chain([np.radians(60.0)], 1.0, 1.0),
    "3-link-chain": verlet.chain(
        np.radians([70.0, 40.0, 10.0]),
        [0.3, 0.2, 0.4],
        [1.0, 0.5, 2.0],
        angular_velocities=[1.0, -2.0, 0.5],
        drag=0.3,
    ),
    "3x3-cloth": cloth(),
}
CHAINS = ("pendulum", "3-link-chain")
INTEGRATORS = ("verlet", "euler", "symplectic-euler")
STARTS = ("taylor", "tutorial")
# SHAKE to 1e-13: both sides stop within rounding of the same root, whatever the sweeps.
# The explicit Euler's Gauss-Seidel solves stop at max(iterations, 1000) sweeps: on the
# cloth they need 12334 to reach 1e-13 (condition number 3.9e3; after 1000 the constraint
# accelerations are still 1 m/s^2 off the exact solve), so explicit Euler is checked on
# the chains, where the sweeps converge, and not on the cloth. Gauss-Seidel SHAKE on the
# cloth does not reach 1e-13 within 10^4 sweeps at this step either: both sides then stop
# at the sweep cap, and their unconverged iterates differ (5e-5 m after 12 steps with a
# cap of 200), so SHAKE is checked on the chains, where it converges (an open finding).
ITERATIONS = {"jakobsen": 10, "xpbd": 10, "shake": 10**4}
CASES = [
    (model, dict(method=method, integrator=integ, start=start, ordering=order))
    for model, method, integ, start, order in itertools.product(
        MODELS, ITERATIONS, INTEGRATORS, STARTS, ("sequential", "colored")
    )
    if not (model == "3x3-cloth" and (integ == "euler" or method == "shake"))
] + [
    (model, dict(method="shake", integrator=integ, start=start, solver="direct"))
    for model, integ, start in itertools.product(CHAINS, INTEGRATORS, STARTS)
]


@pytest.mark.parametrize(
    "model_name, settings",
    CASES,
    ids=[f"{name}-{'-'.join(s.values())}" for name, s in CASES],
)
def test_kernels_match_the_reference_stepper(model_name, settings):
    # two substeps and damping so that every factor of the update is exercised; the
    # kernels and the oracle do the same arithmetic in the same order up to rounding, so
    # 12 steps agree to 1e-12 (m, m/s); the direct solve and the Euler linear solves
    # meet at the same root to 1e-13 (tolerance), well inside it
    model = MODELS[model_name]
    kw = dict(
        settings,
        iterations=50 if settings.get("solver") == "direct" else ITERATIONS[settings["method"]],
        tolerance=1e-13,
        substeps=2,
        damping=0.995,
    )
    traj = verlet.simulate(model, 1 / 60, 12, **kw)
    positions, velocities = reference_run(model, 1 / 60, 12, **kw)
    assert traj.blew_up_at is None
    np.testing.assert_allclose(traj.positions, positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.velocities, velocities, rtol=0, atol=1e-12)
