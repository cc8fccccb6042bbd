"""Metrics against closed forms: known signals with known answers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import verlet
from experiments import metrics as mt


def test_period_error_of_an_exact_sine_is_zero():
    times = np.arange(0, 20, 1 / 240)
    x = np.sin(2 * np.pi * times / 1.7 + 0.3)
    # linear interpolation of a crossing errs by O(dt^2 x''/x') = 0 at a sine's zero (x'' = 0)
    assert abs(mt.period_error(times, x, 1.7)) < 1e-9


def test_period_error_sees_a_one_percent_slower_swing():
    times = np.arange(0, 20, 1 / 240)
    x = np.sin(2 * np.pi * times / (1.7 * 1.01))
    assert mt.period_error(times, x, 1.7) == pytest.approx(0.01, rel=1e-6)  # exact up to round-off


def test_energy_drift_of_a_linear_trend_is_its_slope():
    times = np.linspace(0, 10, 1001)
    scale = 4.0
    e = 10.0 + scale * 0.002 * times
    assert mt.energy_drift(times, e, scale) == pytest.approx(0.002, rel=1e-9)  # exact fit


def test_energy_error_max_of_a_wobble_is_its_amplitude_over_the_range():
    times = np.linspace(0, 10, 100_001)
    scale = 4.0
    e = 10.0 + scale * 0.01 * np.sin(3 * times)
    # the grid resolves the peak of sin to 1 - cos(3 * 5e-5) ~ 1e-8 relative
    assert mt.energy_error_max(e, scale) == pytest.approx(0.01, rel=1e-8)


def test_energy_left_of_an_exponential_decay():
    times = np.linspace(0, 3, 3001)
    v_min, scale = -5.0, 2.0
    e = v_min + scale * np.exp(-0.7 * times)
    # the grid has a sample at t = 1 exactly, so the interpolation is exact
    assert mt.energy_left(times, e, v_min, scale) == pytest.approx(np.exp(-0.7), rel=1e-12)


def test_energy_floor_of_a_pendulum_is_the_straight_down_state():
    model = verlet.chain([np.radians(60)], 2.0, 3.0)
    v_min, scale = mt.energy_range(model)
    assert v_min == pytest.approx(-3.0 * 9.81 * 2.0, rel=1e-14)  # m g L below the pivot
    assert scale == pytest.approx(3.0 * 9.81 * 2.0 * (1 - np.cos(np.radians(60))), rel=1e-12)


def test_energy_floor_of_a_chain_includes_wind():
    model = verlet.Model(
        positions=[[0, 0], [1, 0]], masses=[np.inf, 2.0], i=[0], j=[1], wind=[2.0 * 9.81, 0.0]
    )  # wind = m g sideways: the force points 45 deg down
    force = np.hypot(2.0 * 9.81, 2.0 * 9.81)
    assert mt.energy_floor(model) == pytest.approx(-force * 1.0, rel=1e-14)


def test_observed_order_of_c_dt_squared_is_two():
    dts = np.array([1 / 60, 1 / 120, 1 / 240, 1 / 480])
    assert mt.observed_order(dts, 3.7 * dts**2) == pytest.approx(2.0, abs=1e-12)


def test_observed_order_needs_two_usable_points():
    assert np.isnan(mt.observed_order([0.1, 0.1], [1.0, 2.0]))


def test_position_errors_on_known_offsets():
    truth = np.zeros((4, 2, 2))
    pos = truth.copy()
    pos[:, 1, 0] = [0.0, 3.0, 0.0, 4.0]  # one particle off by 3 m then 4 m
    assert mt.max_position_error(pos, truth) == 4.0
    assert mt.rms_position_error(pos, truth) == pytest.approx(np.sqrt((9 + 16) / 8), rel=1e-15)
    assert mt.final_position_error(pos[-1], truth[-1]) == 4.0


def test_sample_at_is_exact_on_shared_times_and_linear_between():
    times = np.arange(5) * 0.25
    values = (times**2)[:, None, None] * np.ones((5, 1, 2))
    assert np.array_equal(mt.sample_at(times, values, times[1:4]), values[1:4])
    mid = mt.sample_at(times, values, np.array([0.125]))
    assert mid[0, 0, 0] == pytest.approx(0.5 * (0 + 0.0625), rel=1e-15)


def test_predictability_horizon_is_the_first_crossing_of_one_percent():
    times = np.linspace(0, 10, 101)
    error = 1e-4 * np.exp(times)  # crosses 0.01 * 2 m = 0.02 m at t = ln(200) = 5.298 s
    # the first sample past the crossing is t = 5.3 s
    assert mt.predictability_horizon(times, error, 2.0) == pytest.approx(5.3, abs=1e-12)
    assert mt.predictability_horizon(times, 0 * error, 2.0) == 10.0  # never: the end


@pytest.mark.parametrize(
    ("blew_up", "gain", "strain", "verdict"),
    [
        (False, 0.0, 0.0, "stable"),
        (False, 0.1, 0.005, "stable"),
        (False, 0.0, 0.02, "stretched"),
        (False, 0.6, 0.0, "exploded"),
        (False, 0.0, 12.0, "exploded"),
        (True, 0.0, 0.0, "exploded"),
        (False, float("nan"), 0.0, "exploded"),
    ],
    ids=["still", "small-gain", "two-percent-strain", "energy-gain", "torn", "blew-up", "nan"],
)
def test_stability_rule(blew_up, gain, strain, verdict):
    assert mt.stability(blew_up, gain, strain) == verdict


def test_max_strain_matches_the_model():
    model = verlet.chain([0.0], 1.0, 1.0)
    pos = np.array([model.positions, model.positions * [1, 1.05]])
    assert mt.max_strain(model, pos) == pytest.approx(0.05, rel=1e-12)


def test_reversal_error_is_the_largest_distance():
    start = np.zeros((3, 2))
    back = start.copy()
    back[2] = [0.3, 0.4]
    assert mt.reversal_error(start, back) == pytest.approx(0.5, rel=1e-15)


def test_every_metric_has_a_unit_and_a_description():
    for name, (unit, text) in mt.METRICS.items():
        assert isinstance(unit, str) and text, name


def scored_run(model: verlet.Model, engine: str, steps: int, **settings):
    """``model`` run on ``engine`` for ``steps`` steps of 1/240 s, scored without a truth."""
    from experiments.scoring import score
    from reference import get_engine

    run = get_engine(engine).simulate(model, 1 / 240, steps, **settings)
    return run, score(
        model, run.times, run.positions, run.velocities, walls=[1.0], blew_up_at=None,
        duration=steps / 240, size=1.0,
    )  # fmt: skip


def test_a_removed_constraint_strains_no_more():
    # a pendulum whose rod is removed at 0.25 s flies off: its rod's "strain" after that
    # is no error of the run
    model = verlet.chain(np.radians([60.0]), 1.0, [1.0])
    timed = dataclasses.replace(model, events=(verlet.Event(0.25, "remove", 0),))
    run, scored = scored_run(timed, "verlet", 120, method="shake")
    flown = timed.strain(run.positions[-1])[0]
    assert flown > 0.1  # the bob is well off the rod's circle at the end
    # SHAKE held the rod to its tolerance (1e-10 relative) until the removal
    assert scored.metrics["max_strain"] < 1e-9


def pendulum_with(event: verlet.Event, compliance: float = 0.0) -> verlet.Model:
    """A 60-degree pendulum (1 m, 1 kg) hanging from particle 0, with one event."""
    model = verlet.chain(np.radians([60.0]), 1.0, [1.0])
    return dataclasses.replace(model, compliance=np.array([compliance]), events=(event,))


def released_rope() -> verlet.Model:
    """The 11-particle hanging rope without drag, its right pin let go at 0.5 s."""
    from experiments.scenarios import make_scenario

    params = {"particles": 11, "release_at": 0.5, "drag": 0.0}
    return make_scenario("hanging-rope", params).model


@pytest.mark.parametrize(
    "model",
    [
        released_rope(),
        pendulum_with(verlet.Event(0.25, "remove", 0)),
        pendulum_with(verlet.Event(0.25, "release", 0, mass=1.0)),
    ],
    ids=["released-pin", "removed-rigid-rod", "every-pin-released"],
)
def test_energy_is_scored_through_a_timeline_that_keeps_it(
    model: verlet.Model, private_truth_cache
):
    # a pin does no work and its particle rests until let go (the released mass counted
    # from t = 0: no jump at the release); a rigid rod stores no energy and its removal
    # does no work: the DAE truth solved piecewise, DOP853 at rtol = atol = 1e-12, keeps
    # the energy to its tolerance (measured 2e-14 and 3e-15 of the range over 1 s and
    # 0.5 s; 1e-10 is 100x the tolerance's own size)
    _, truth = scored_run(model, "dae", 240 if model.events[0].kind == "release" else 120)
    assert truth.metrics["energy_error_max"] < 1e-10
    assert "timeline keeps the energy" in truth.notes["energy"]
    if model.events[0].kind == "release" and model.pinned.sum() == 1:
        # the pendulum let go of its only pin falls with no floor: scaled by its swing's
        # range while pinned, m g L (1 - cos 60 deg) = 4.9 J
        assert "every pin is released" in truth.notes["energy"]


@pytest.mark.parametrize(
    "event, compliance, why",
    [
        (verlet.Event(0.25, "pin", 1), 0.0, "pins a moving particle"),
        (verlet.Event(0.25, "remove", 0), 1e-3, "removes a compliant constraint"),
    ],
    ids=["pin-mid-swing", "removed-spring"],
)
def test_energy_is_withheld_where_an_event_changes_it(event, compliance, why):
    # a pin created mid-swing stops the bob (its kinetic energy is gone); a removed spring
    # takes its elastic energy with it: the energy of the run is no conserved quantity
    model = pendulum_with(event, compliance)
    run, scored = scored_run(model, "verlet", 120, method="xpbd")
    if event.kind == "pin":  # the bob moved at 0.25 s and rests from the pin on
        assert np.linalg.norm(run.velocities[59, 1]) > 1.0
        assert np.all(run.velocities[61:, 1] == 0.0)
    assert "energy_error_max" not in scored.metrics and why in scored.notes["energy"]


def test_release_errors_are_the_largest_error_of_each_window():
    # an error growing as t^2 on a 1/240 s grid, a pin released at 0.5 s: the largest
    # error before is at the last sample before 0.5 s, the largest after at 0.6 s
    times = np.arange(0, 241) / 240
    got = mt.release_errors(times, times**2, 0.5)
    before, after = (119 / 240) ** 2, 0.6**2
    assert got["release_error_before"] == pytest.approx(before, rel=1e-12)  # round-off
    assert got["release_error_after"] == pytest.approx(after, rel=1e-12)
    assert got["release_error_ratio"] == pytest.approx(after / before, rel=1e-12)
    # the window before starts 0.1 s before the release: a larger error earlier is not in it
    spiked = np.where(times < 0.39, 10.0, times**2)
    assert (
        mt.release_errors(times, spiked, 0.5)["release_error_before"] == got["release_error_before"]
    )


def test_energy_counts_the_springs_of_compliant_constraints_and_areas():
    # a mass on a compliant link bobbing below its pin (closed form: a harmonic
    # oscillator about the sag m g c) keeps kinetic + gravity + spring energy exactly
    m, c, rest, amp = 0.5, 2e-3, 0.4, 0.02
    omega = 1 / np.sqrt(m * c)
    t = np.linspace(0, 1, 50)
    y = -(rest + m * 9.81 * c) - amp * np.cos(omega * t)
    pos = np.stack([np.zeros((50, 2)), np.stack([0 * t, y], axis=1)], axis=1)
    vel = np.stack([np.zeros((50, 2)), np.stack([0 * t, amp * omega * np.sin(omega * t)], 1)], 1)
    model = verlet.Model(
        positions=pos[0], masses=[np.inf, m], i=[0], j=[1], rest=[rest], compliance=[c]
    )
    e = mt.energy(model, pos, vel)
    assert np.ptp(e) < 1e-12 * np.abs(e).max()  # round-off of a few terms of ~2 J
    # a compliant area adds (A - A0)^2 / (2 c_A): a square ring scaled by 1.1 at rest
    square = np.array([[0.0, 0], [1, 0], [1, 1], [0, 1]])
    ring = verlet.Model(
        positions=square,
        masses=np.ones(4),
        gravity=[0.0, 0.0],
        areas=(verlet.AreaConstraint([0, 1, 2, 3], compliance=0.5),),
    )
    grown = 1.1 * square[None]
    assert mt.energy(ring, grown, np.zeros_like(grown))[0] == pytest.approx(0.21**2 / 1.0)


@pytest.mark.parametrize(("kind", "y0"), [("max", -0.1), ("min", 0.5)], ids=["max", "min"])
def test_a_one_sided_springs_energy_counts_only_past_its_bound(kind, y0):
    # a particle falls free 0.2 m onto a one-sided spring (k 100 N/m, 0.1 kg) and bounces:
    # its total energy is conserved to Verlet's O((w h)^2) (w h = 0.13: measured 0.47 % of
    # the 0.2 J fallen; bound 2 %), which counting (l - l0)^2 / (2 c) while slack (0.4 J
    # at the start of the "max" case, 0.2 J of the "min" one) would break
    k, m = 100.0, 0.1
    model = verlet.Model(
        positions=[[0.0, 0.0], [0.0, y0]], masses=[np.inf, m], i=[0], j=[1], rest=[0.3],
        compliance=[1.0 / k], kinds=[kind],
    )  # fmt: skip
    run = verlet.simulate(model, 1 / 240, 240, method="shake")
    e = mt.energy(model, run.positions, run.velocities)
    assert np.max(np.abs(e - e[0])) < 0.02 * m * 9.81 * 0.2


def test_a_pierced_limit_is_its_own_metric_and_a_spring_strains_nothing():
    # particle 1 on a rigid rod (1 m) from the pin, particle 2 on a spring from it, and a
    # min limit of 1.5 m between the pin and particle 2: the rod held, the spring stretched
    # 10 % (physics: no strain), the limit pierced to 1.35 m (0.1 of its bound past it)
    from experiments.scoring import score

    model = verlet.Model(
        positions=[[0.0, 0.0], [0.0, -1.0], [0.0, -2.0]], masses=[np.inf, 1.0, 1.0],
        i=[0, 1, 0], j=[1, 2, 2], rest=[1.0, 1.0, 1.5], compliance=[0.0, 1e-3, 0.0],
        kinds=["equal", "equal", "min"],
    )  # fmt: skip
    pos = np.array([model.positions, [[0.0, 0.0], [0.0, -1.0], [0.0, -1.35]]])
    scored = score(
        model, np.array([0.0, 0.1]), pos, None, walls=[1.0], blew_up_at=None,
        duration=0.1, size=2.0,
    )  # fmt: skip
    assert scored.metrics["max_strain"] == 0.0  # the rod, exactly
    assert scored.metrics["limit_pierce"] == pytest.approx(0.1, rel=1e-12)
    assert scored.metrics["stability"] == "stable"  # a pierced limit is not a stretched link
