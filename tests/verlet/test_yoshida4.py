"""Yoshida4, the triple jump of RATTLE: fourth order, symplectic, SHAKE only (issue 13.7)."""

from __future__ import annotations

import numpy as np
import pytest

import verlet
from tests.verlet.conftest import energy_range_fraction, observed_order, pendulum_motion

# 1/30 .. 1/240 s: from 1/30 on the local slopes are 4 within 0.04 (the asymptotic
# regime), and at 1/240 the position error (1.3e-7 m) is still 10^5 above the exact
# truth's (DOP853, 1e-12) and SHAKE's 1e-14 tolerance (tight so that the solver does not
# floor the error); 5 s is two periods of the 60-degree pendulum (2.15 s).
LADDER = [1 / 30, 1 / 60, 1 / 120, 1 / 240]
DURATION = 5.0
TIGHT = 1e-14


def yoshida4(model: verlet.Model, dt: float, duration: float, **kw) -> verlet.Trajectory:
    return verlet.simulate(
        model, dt, round(duration / dt), integrator="yoshida4", tolerance=TIGHT, **kw
    )


@pytest.mark.parametrize("solver", ["gauss-seidel", "direct"])
def test_observed_order_is_four_in_positions_and_velocities(pendulum60, solver):
    # issue 13's acceptance: order 4 within 0.2 on the 60-degree pendulum; the recorded
    # velocities are the method's own v, so they are fourth order too
    pos_err, vel_err = [], []
    for dt in LADDER:
        traj = yoshida4(pendulum60, dt, DURATION, solver=solver, iterations=50)
        assert traj.blew_up_at is None and traj.info["converged"]
        x, v = pendulum_motion(traj.times, np.radians(60))
        pos_err.append(np.linalg.norm(traj.positions[:, 1] - x, axis=1).max())
        vel_err.append(np.linalg.norm(traj.velocities[:, 1] - v, axis=1).max())
    assert abs(observed_order(pos_err, LADDER) - 4) < 0.2, pos_err
    assert abs(observed_order(vel_err, LADDER) - 4) < 0.2, vel_err


def test_energy_error_is_bounded_and_fourth_order(pendulum60):
    # a symplectic method conserves a modified energy within O(h^4) of the true one: the
    # error oscillates with no trend, so over 200 s (93 periods) the second half's
    # largest error equals the first half's (measured equal to 1e-8 relative; 1 % leaves
    # room only for rounding, which a drift of the method would exceed), and halving dt
    # divides it by 2^4 (measured 16.4; 0.15 in the exponent as for the order)
    worst = []
    for dt in (1 / 30, 1 / 60):
        rel = energy_range_fraction(pendulum60, yoshida4(pendulum60, dt, 200.0))
        first, second = (np.abs(half).max() for half in np.array_split(rel, 2))
        assert second == pytest.approx(first, rel=1e-2)
        worst.append(np.abs(rel).max())
    assert abs(np.log2(worst[0] / worst[1]) - 4) < 0.15, worst


@pytest.mark.parametrize("drag, damping", [(0.5, 1.0), (0.0, 0.99)], ids=["drag", "damping"])
def test_drag_and_damping_are_one_velocity_factor_per_substep(drag, damping):
    # a free particle without gravity: the factor damping exp(-drag h) per substep is the
    # exact decay of the drag's flow, so v after k substeps is v0 (damping exp(-drag h))^k
    # to rounding (1e-12 m/s over 40 substeps)
    model = verlet.Model(
        positions=[[0.0, 0.0]], masses=[1.0], velocities=[[3.0, -4.0]], gravity=[0.0, 0.0],
        drag=drag,
    )  # fmt: skip
    dt, substeps = 0.05, 2
    traj = verlet.simulate(model, dt, 20, integrator="yoshida4", substeps=substeps, damping=damping)
    k = np.arange(21) * substeps
    factor = damping**k * np.exp(-drag * k * dt / substeps)
    expected = factor[:, None] * np.array([3.0, -4.0])
    np.testing.assert_allclose(traj.velocities[:, 0], expected, rtol=0, atol=1e-12)
