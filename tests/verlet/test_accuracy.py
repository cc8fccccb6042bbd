"""Accuracy of the solver against closed forms and the exact pendulum (issue acceptance 1-4, 10)."""

from __future__ import annotations

import numpy as np
import pytest

import verlet
from tests.verlet.conftest import energy_range_fraction, max_error, observed_order

DT_LADDER = [1 / 60, 1 / 120, 1 / 240, 1 / 480, 1 / 960]


@pytest.mark.parametrize(
    "v0, substeps",
    [((0.0, 0.0), 1), ((3.0, 4.0), 1), ((-2.0, 7.5), 4)],
    ids=["free-fall", "projectile", "projectile-4-substeps"],
)
def test_constant_acceleration_is_exact(v0, substeps):
    # Verlet with the Taylor start reproduces x0 + v0 t + g t^2 / 2 exactly; 1e-12 m leaves
    # room only for rounding (100 steps, |x| < 10 m; the two-step recurrence accumulates
    # rounding like steps^2 * eps * |a h^2|, about 1e-13 m here).
    x0 = np.array([[0.5, 2.0]])
    model = verlet.Model(positions=x0, masses=[2.0], velocities=[v0])
    dt, steps = 0.01 * substeps, 100 // substeps
    traj = verlet.simulate(model, dt, steps, method="jakobsen", substeps=substeps)
    t = traj.times[:, None]
    expected = x0 + np.asarray(v0) * t + 0.5 * model.gravity * t**2
    assert traj.positions.shape == (steps + 1, 1, 2)
    np.testing.assert_allclose(traj.positions[:, 0], expected, rtol=0, atol=1e-12)
    # central-difference velocities are exact for a quadratic path too
    np.testing.assert_allclose(
        traj.velocities[:, 0], np.asarray(v0) + model.gravity * t, rtol=0, atol=1e-10
    )


@pytest.mark.parametrize(
    "method, low, high",
    [("shake", 1.9, 2.1), ("jakobsen", -np.inf, 1.1)],
    ids=["shake-second-order", "jakobsen-first-order-at-best"],
)
def test_observed_order_on_the_60_degree_pendulum(pendulum60, method, low, high):
    # acceptance 2: the band is the (2.0 +/- 0.1 for shake, below 1.1 for jakobsen)
    errors = [
        max_error(verlet.simulate(pendulum60, dt, round(10 / dt), method=method), np.radians(60))
        for dt in DT_LADDER
    ]
    order = observed_order(errors, DT_LADDER)
    assert low <= order <= high, (errors, order)


def test_shake_error_at_240_hz(pendulum60):
    # acceptance 2: below 1e-3 m (measured 4.7e-4 m, DESIGN.md's table)
    err = max_error(verlet.simulate(pendulum60, 1 / 240, 2400, method="shake"), np.radians(60))
    assert err < 1e-3


def test_tutorial_start_costs_the_order(pendulum60):
    # previous = position drops shake to first order (measured 1.07); 1.3 separates 1 from 2
    errors = [
        max_error(
            verlet.simulate(pendulum60, dt, round(10 / dt), method="shake", start="tutorial"),
            np.radians(60),
        )
        for dt in DT_LADDER
    ]
    assert observed_order(errors, DT_LADDER) < 1.3


def test_shake_conserves_energy_for_100_seconds(pendulum60):
    # acceptance 3: |E - E0| within 1e-3 of the range; a symplectic method has no trend, so
    # the fitted drift over 100 s must be far below the bound too (1e-4 of the range).
    traj = verlet.simulate(pendulum60, 1 / 240, 24000, method="shake")
    rel = energy_range_fraction(pendulum60, traj)
    assert np.abs(rel).max() < 1e-3
    slope = np.polyfit(traj.times, rel, 1)[0]
    assert abs(slope * traj.times[-1]) < 1e-4


def test_jakobsen_loses_energy(pendulum60):
    # acceptance 3: the tutorial's relaxation is dissipative with constraints (DESIGN: -44 % in
    # 10 s at 240 Hz); over 100 s the loss must exceed 10 % of the range.
    traj = verlet.simulate(pendulum60, 1 / 240, 24000, method="jakobsen")
    rel = energy_range_fraction(pendulum60, traj)
    assert rel[-1] < -0.10


def test_time_reversal_recovers_the_start():
    # acceptance 4: Stormer-Verlet with SHAKE is time-reversible; what remains is rounding and
    # the 1e-12 constraint tolerance, accumulated over 2000 steps: far below 1e-8 m.
    model = verlet.chain(np.radians([70.0, 40.0, 10.0]), [0.5, 0.3, 0.2], [1.0, 0.5, 2.0])
    fwd = verlet.simulate(model, 1 / 240, 1000, method="shake", tolerance=1e-12)
    x_end = fwd.positions[-1]
    x_before = fwd.positions[-2]
    back_model = verlet.Model(
        positions=x_before,
        masses=model.masses,
        i=model.i,
        j=model.j,
        rest=model.rest,
        gravity=model.gravity,
    )
    back = verlet.simulate(
        back_model, 1 / 240, 999, method="shake", tolerance=1e-12, previous_positions=x_end
    )
    assert np.abs(back.positions[-1] - model.positions).max() < 1e-8


def test_explicit_euler_gains_energy_and_is_first_order(pendulum60):
    # acceptance 10: explicit Euler of the constrained equations pumps energy in (measured
    # +66 % of the range in 10 s at 240 Hz, growing at every dt) and is first order: over
    # the fine end of the ladder, where the error is small, the slope is 1 +/- 0.15
    # (measured 1.08).
    dts = DT_LADDER[2:]
    errors = []
    for dt in DT_LADDER:
        traj = verlet.simulate(pendulum60, dt, round(10 / dt), method="shake", integrator="euler")
        rel = energy_range_fraction(pendulum60, traj)
        assert np.polyfit(traj.times, rel, 1)[0] > 0, f"no energy gain at dt = {dt}"
        assert rel[-1] > 0.05, f"energy gain at dt = {dt} is only {rel[-1]:.3f} of the range"
        if dt in dts:
            errors.append(max_error(traj, np.radians(60)))
    assert abs(observed_order(errors, dts) - 1.0) < 0.15


def test_symplectic_euler_is_first_order_with_bounded_energy(pendulum60):
    # the second baseline: first order too (measured 1.07) and, being symplectic, its energy
    # error oscillates without growth: bounded by O(h) (measured 0.6 % of the range at 240 Hz,
    # 2.5 % at 60 Hz), so 5 % at 240 Hz and no upward trend over 10 s.
    errors = []
    for dt in DT_LADDER:
        traj = verlet.simulate(
            pendulum60, dt, round(10 / dt), method="shake", integrator="symplectic-euler"
        )
        errors.append(max_error(traj, np.radians(60)))
        if dt == 1 / 240:
            rel = energy_range_fraction(pendulum60, traj)
            assert np.abs(rel).max() < 0.05
            assert abs(np.polyfit(traj.times, rel, 1)[0] * traj.times[-1]) < 0.01
    assert 0.85 < observed_order(errors, DT_LADDER) < 1.3
