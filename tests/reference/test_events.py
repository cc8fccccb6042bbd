"""Events during a run: a released pin against the closed form and the DAE truth, and
the engines that cannot apply a timeline refusing it with a reason."""

from __future__ import annotations

import dataclasses
from functools import cache

import mujoco
import numpy as np
import pytest
from mujoco import rollout

import verlet
from experiments.scenarios import make_scenario
from reference import engine_names, get_engine, registry
from reference.dae_engine import DaeEngine
from reference.mujoco_engine import FULL_STATE
from reference.truth_cache import truth_key
from tests.reference.helpers import G
from verlet import Event
from verlet.timeline import event_step, released_model

DAE = DaeEngine()
RELEASE_AT = 0.5  # [s], on the grid of 1/240 s (step 120)
AFTER = 0.1  # [s], the window after the release the acceptance compares


def released_v() -> verlet.Model:
    """The 3-particle hanging rope (one free mass of 1 kg between two pins, in balance at
    rest), its right-hand pin released at 0.25 s with its neighbour's mass (1 kg)."""
    return make_scenario("hanging-rope", {"particles": 3, "drag": 0.0, "release_at": 0.25}).model


def double_pendulum_accelerations(model: verlet.Model) -> np.ndarray:
    """Accelerations [m/s^2], shape (2, 2), of the two bobs of a double pendulum hanging
    from particle 0 at rest in the model's positions: the textbook equations of motion
    (angles from straight down) at zero angular velocity."""
    x = model.positions
    d1, d2 = x[1] - x[0], x[2] - x[1]
    l1, l2 = np.linalg.norm(d1), np.linalg.norm(d2)
    t1, t2 = np.arctan2(d1[0], -d1[1]), np.arctan2(d2[0], -d2[1])
    m1, m2 = model.masses[1], model.events[0].mass
    den = 2 * m1 + m2 - m2 * np.cos(2 * t1 - 2 * t2)
    alpha1 = (-G * (2 * m1 + m2) * np.sin(t1) - m2 * G * np.sin(t1 - 2 * t2)) / (l1 * den)
    alpha2 = 2 * np.sin(t1 - t2) * G * (m1 + m2) * np.cos(t1) / (l2 * den)
    a1 = l1 * alpha1 * np.array([np.cos(t1), np.sin(t1)])
    return np.array([a1, a1 + l2 * alpha2 * np.array([np.cos(t2), np.sin(t2)])])


def first_acceleration(engine: str, model: verlet.Model, dt: float) -> tuple[np.ndarray, float]:
    """The two moving particles' accelerations [m/s^2] (2, 2) just after the release, and
    the largest speed [m/s] before and at it, from ``engine``'s first steps after it.

    dae: Richardson from the velocities one and two steps on, (4 dv(h) - dv(2h)) / 2h,
    O(h^2); verlet: 2 dx / h^2 of its first step, the Taylor restart's (O(h): the jerk);
    the others: dv / h, their first velocity update (MuJoCo's RK4: the step's mean)."""
    k = event_step(model.events[0].time, dt)
    settings = {"cache": False} if engine == "dae" else {}
    tr = get_engine(engine).simulate(model, dt, k + 2, **settings)
    still = float(np.abs(tr.velocities[: k + 1, 1:]).max())
    if engine == "dae":
        v = tr.velocities
        return (4 * (v[k + 1] - v[k]) - (v[k + 2] - v[k]))[1:] / (2 * dt), still
    if engine == "verlet":
        return 2 * (tr.positions[k + 1] - tr.positions[k])[1:] / dt**2, still
    return (tr.velocities[k + 1] - tr.velocities[k])[1:] / dt, still


# the speed [m/s] of an engine whose V is not held exactly until the release: MuJoCo's
# soft connect equality settles into its static stretch (5.5e-8 m) within its time
# constant (2 timesteps, 8.3 ms): about 7e-6 m/s, measured 2.2e-6; Bullet's iterative
# point-to-point solve (50 / 200 iterations, erp 0.8) leaves the p2p rods and the
# multibody's held base moving: measured 3.7e-4 (pybullet-p2p), 2.7e-4 (pybullet)
STILL = {"mujoco": 1e-5, "pybullet-p2p": 1e-3, "pybullet": 1e-3}


@pytest.mark.parametrize(
    "engine, dt, tolerance",
    [
        # Richardson's O(h^2) remainder: measured 5.4e-4 at 1/240 s, 1.2e-4 at 1/960 s
        ("dae", 1 / 960, 4e-4),
        # the jerk's h / 3 in 2 dx / h^2: measured 4.2e-4 m/s^2 at 1/240 s
        ("verlet", 1 / 240, 1.5e-3),
        # at rest pymunk's joint impulses solve J (v + a h) = 0: the constrained a
        # (measured equal to 8 digits, 10 joint iterations)
        ("pymunk", 1 / 240, 1e-6),
        # XPBD's first-order velocity (x_new - x_old) / h in float32: measured 3.0e-3 at
        # 1/240 s (2.7e-2 at 1/960 s: the rounding over h grows). newton-vbd's springs are
        # not rigid: its V is not at rest before the release, no closed form applies
        ("newton-xpbd", 1 / 240, 1e-2),
        # RK4's mean acceleration over the step, a + O(h^2) (the jerk cancels to first
        # order): measured 9.5e-4 at 1/240 s, 5.9e-5 at 1/960 s
        ("mujoco", 1 / 240, 3e-3),
        # Bullet's iterative solve of the p2p rods / of the closing rod onto the held
        # floating base (not converged in 50 / 200 iterations): measured 3.4e-2 / 4.7e-2
        ("pybullet-p2p", 1 / 240, 0.1),
        ("pybullet", 1 / 240, 0.1),
    ],
    ids=["dae", "verlet", "pymunk", "newton-xpbd", "mujoco", "pybullet-p2p", "pybullet"],
)
def test_a_released_pin_starts_at_rest_with_the_closed_form_acceleration(engine, dt, tolerance):
    # the free end of a 2-link V let go at rest: a double pendulum from rest, whose end
    # falls with g plus the pull of its one link (not g: the link's tension changes at
    # once, the links being rigid), closed form -> (-0.686, -10.32) m/s^2
    model = released_v()
    expected = double_pendulum_accelerations(model)
    got, still = first_acceleration(engine, model, dt)
    # at rest until and at the release: the pinned V is in balance (rounding: 1e-10 m/s;
    # float32's 0 for newton-xpbd at 1/240 s); the engines that hold the pin with a
    # constraint of their own: STILL
    assert still < STILL.get(engine, 1e-8)
    assert np.abs(got - expected).max() < tolerance


# the integration of a fall from rest with a constant acceleration a, the distance after
# n steps of h over a h^2: RK4 exact for a polynomial of degree 2 (n^2 / 2); Bullet's
# semi-implicit Euler, v += a h then x += v h (n (n + 1) / 2)
FALL = {
    "mujoco": lambda n: n**2 / 2,
    "pybullet-p2p": lambda n: n * (n + 1) / 2,
    "pybullet": lambda n: n * (n + 1) / 2,
}


@pytest.mark.parametrize(
    "engine, held",
    [
        # the connect equality's static stretch: measured 5.5e-8 m
        ("mujoco", 1e-6),
        # the point-to-point holds the V in balance: measured 0 (p2p and pybullet)
        ("pybullet-p2p", 1e-6),
        ("pybullet", 1e-6),
    ],
    ids=["mujoco", "pybullet-p2p", "pybullet"],
)
def test_the_pin_holds_until_the_release_and_is_gone_after(engine, held):
    # the V's released end (particle 2): at its pin to the engine's tolerance until the
    # release step, then falling from rest with the closed-form acceleration (a held end
    # would stay within `held`): over the first 5 steps the distance from the pin is
    # |a| h^2 FALL(n) to 2 % (the tension changes as the V opens: measured 0.06 %
    # mujoco, 0.21 % pybullet-p2p, 0.31 % pybullet)
    model = dataclasses.replace(released_v(), events=(Event(0.1, "release", 2, 1.0),))
    dt = 1 / 240
    k = event_step(0.1, dt)
    run = get_engine(engine).simulate(model, dt, k + 5)
    dist = np.linalg.norm(run.positions[:, 2] - model.positions[2], axis=-1)
    assert dist[: k + 1].max() < held
    n = np.arange(1, 6)
    accel = np.linalg.norm(double_pendulum_accelerations(model)[1])
    fall = accel * dt**2 * FALL[engine](n)
    np.testing.assert_allclose(dist[k + 1 :], fall, rtol=2e-2)


@cache
def truth(name: str, dt: float) -> verlet.Trajectory:
    """The DAE truth of scenario ``name`` released at RELEASE_AT, AFTER beyond it."""
    scen = make_scenario(name, {"release_at": RELEASE_AT})
    return DAE.simulate(scen.model, dt, round((RELEASE_AT + AFTER) / dt), cache=False)


CASES = [
    (e, s) for e in registry.tested_engine_names() for s in ("hanging-rope", "cloth", "cloth-3d")
] + [
    # the ragdoll's head let go, its only pin (a free body after it), for the engines that
    # build a released pin as a held body (as a free root or floating base there)
    (e, "ragdoll")
    for e in ("mujoco", "pybullet", "pybullet-p2p")
]


@pytest.mark.parametrize("engine, scenario", CASES, ids=[f"{e}-{s}" for e, s in CASES])
def test_every_engine_with_events_agrees_with_the_truth_after_a_release_as_before(engine, scenario):
    # the acceptance: in the first 0.1 s after the release each engine that applies the
    # timeline is as close to the DAE truth as it was before it; the others refuse
    model = make_scenario(scenario, {"release_at": RELEASE_AT}).model
    runner = get_engine(engine)
    if not runner.supports(model):
        reason = runner.unsupported_reason(model)
        plain = dataclasses.replace(model, events=())
        # n/a for the timeline itself (or for what the scenario is without one)
        assert "applies no events" in reason or not runner.supports(plain)
        return
    dt = 1 / 240
    steps = round((RELEASE_AT + AFTER) / dt)
    run = runner.simulate(model, dt, steps)
    k = event_step(RELEASE_AT, dt)
    if run.blew_up_at is not None:
        # newton-xpbd's rigid springs blow up on the planar cloth at 0.33 s, before the
        # release: nothing after it to compare, and the timeline is not the cause
        plain = runner.simulate(dataclasses.replace(model, events=()), dt, steps)
        assert run.blew_up_at == plain.blew_up_at and run.blew_up_at < RELEASE_AT
        return
    err = np.linalg.norm(run.positions - truth(scenario, dt).positions, axis=-1).max(axis=-1)
    before, after = err[: k + 1].max(), err[k:].max()
    # measured after / before: verlet 1.77 (rope), 1.39 (cloth), 3.6 (cloth-3d: the corner
    # of a falling sheet is yanked; second order on both sides, see below); pymunk 0.94
    # and 1.49; newton-xpbd 1.22 and 1.42; newton-vbd 1.08, 2.6 and 1.14; mujoco 1.15,
    # 0.90, 2.40 and 1.51 (ragdoll); pybullet 1.51, 1.74, 1.35 and 1.22; pybullet-p2p
    # 1.45, 2.06, 2.09 and 2.84.
    # Bound 5: the same accuracy, within what the release's own motion adds.
    assert after < 5 * before


def test_verlet_stays_second_order_across_a_release():
    # a release that broke the scheme (a wrong step, a first step inconsistent with the
    # neighbours') leaves a first-order error after it: halving dt must still quarter it.
    # The 3-D cloth has no drag (Verlet's drag is first order). Measured ratio 4.5.
    errors = []
    for dt in (1 / 240, 1 / 480):
        model = make_scenario("cloth-3d", {"release_at": RELEASE_AT}).model
        run = verlet.simulate(model, dt, round((RELEASE_AT + AFTER) / dt))
        k = event_step(RELEASE_AT, dt)
        err = np.linalg.norm(run.positions - truth("cloth-3d", dt).positions, axis=-1)
        errors.append(err[k:].max())
    assert errors[0] / errors[1] > 3.5  # 4 for second order; first order would be 2


def test_pymunk_without_its_rod_flies_free_and_a_pin_holds_it():
    # pymunk integrates x with the old v, then v += g h: from the state after the removal
    # the free flight is x_k + n h v_k + g h^2 n (n - 1) / 2 exactly (rounding 1e-15 m)
    model = verlet.chain(np.radians([60.0]), 1.0, [1.0])
    timed = dataclasses.replace(model, events=(Event(0.25, "remove", 0), Event(0.4, "pin", 1)))
    dt = 1 / 240
    run = get_engine("pymunk").simulate(timed, dt, 120)
    k, stop = event_step(0.25, dt), event_step(0.4, dt)
    n = np.arange(stop - k + 1)[:, None]
    g = np.array([0.0, -G])
    free = run.positions[k, 1] + n * dt * run.velocities[k, 1] + g * dt**2 * n * (n - 1) / 2
    np.testing.assert_allclose(run.positions[k : stop + 1, 1], free, rtol=0, atol=1e-12)
    held = np.broadcast_to(run.positions[stop, 1], (121 - stop, 2))
    np.testing.assert_array_equal(run.positions[stop:, 1], held)
    np.testing.assert_array_equal(run.velocities[stop:, 1], 0.0)


def test_the_dae_pin_stops_the_motion_along_its_links():
    # a pin mid-run is an inelastic catch: after it the DAE's velocities satisfy the
    # constraints to the pinned particle (no speed along its links), to rounding
    model = dataclasses.replace(
        make_scenario("hanging-rope").model, events=(Event(0.3, "pin", 10),)
    )
    dt = 1 / 240
    run = DAE.simulate(model, dt, 96, cache=False)
    k = event_step(0.3, dt)
    x, v = run.positions[k], run.velocities[k]
    assert np.abs(run.velocities[k - 1, 10]).max() > 0.1  # it was moving
    for other in (9, 11):
        bond = x[10] - x[other]
        assert abs(bond @ (v[10] - v[other])) < 1e-12  # [m^2/s]: rounding of O(1) terms
    np.testing.assert_array_equal(run.positions[k:, 10], np.broadcast_to(x[10], (97 - k, 2)))


def test_a_timeline_is_part_of_the_truths_cache_key():
    model = make_scenario("hanging-rope").model
    released = make_scenario("hanging-rope", {"release_at": RELEASE_AT}).model
    later = make_scenario("hanging-rope", {"release_at": 0.6}).model
    keys = {truth_key(m, {"dt": 1 / 240}) for m in (model, released, later)}
    assert len(keys) == 3


@pytest.mark.parametrize("name", engine_names())
def test_every_engine_says_whether_it_applies_a_timeline(name):
    # an engine that runs a model with events applies them (events = True) or refuses the
    # one event it cannot map, naming it (MuJoCo and pybullet: a rope link's removal);
    # every other refuses it with a reason that names the timeline: never a silent wrong run
    engine = get_engine(name)
    model = dataclasses.replace(
        make_scenario("hanging-rope").model, events=(Event(0.1, "remove", 3),)
    )
    reason = engine.unsupported_reason(model)
    if getattr(engine, "events", False):
        assert reason is None or (
            "event 0 (remove at t = 0.1 s): constraint 3 " in reason and "\n" not in reason
        )
    else:
        assert reason is not None and "applies no events" in reason and "\n" not in reason


def test_the_dae_sampled_sparsely_sees_an_off_grid_event_at_its_step():
    # the release at 0.0123 s applies at step 3 (0.0125 s), between records every 5th
    # step: the sparse solve still cuts there, so its samples are the dense solve's (both
    # restart at their outputs; DOP853 at 1e-12 on both: measured 1.5e-14 m apart, as
    # without the event, 1.3e-14)
    model = make_scenario("hanging-rope", {"release_at": 0.0123}).model
    dense = DAE.simulate(model, 1 / 240, 48, cache=False)
    sparse = DAE.simulate(model, 1 / 240, 48, cache=False, record_every=5)
    assert np.abs(sparse.positions - dense.positions[::5]).max() < 1e-10


def test_a_truth_whose_constraints_approach_dependence_stops_with_the_reason():
    # the planar cloth's released corner folds flat: the pivot ratio of J W J^T falls from
    # 0.17 at the release (0.1 s) to 2e-5 at 0.254 s and DOP853's steps shrink to 1e-10 s;
    # the truth stops within PIECE_EVALUATIONS there (seconds) instead of running for hours
    model = make_scenario("cloth", {"release_at": 0.1}).model
    tr = DAE.simulate(model, 1 / 240, 96, cache=False)
    assert tr.blew_up_at is not None and 0.2 < tr.blew_up_at < 0.3
    assert tr.times[-1] < tr.blew_up_at  # every sample kept is before the stop
    assert "nearly dependent" in tr.info["message"]


@pytest.mark.parametrize("engine", ["mujoco", "pybullet", "pybullet-p2p"])
def test_substeps_and_sparse_records_keep_the_release_at_its_step(engine):
    # 2 substeps, every 5th step kept: the samples are the dense run's every 5th (the
    # event step 24 between two records), and the end lets go after step 24's last
    # substep: 2 substeps of the fall from rest later it is |a| (h / 2)^2 FALL(2) from
    # its pin (2 % as in the hold test; at 24 it is still held)
    model = dataclasses.replace(released_v(), events=(Event(0.1, "release", 2, 1.0),))
    dt = 1 / 240
    k = event_step(0.1, dt)
    runner = get_engine(engine)
    dense = runner.simulate(model, dt, 30, substeps=2)
    sparse = runner.simulate(model, dt, 30, substeps=2, record_every=5)
    np.testing.assert_array_equal(sparse.positions, dense.positions[::5])
    dist = np.linalg.norm(dense.positions[:, 2] - model.positions[2], axis=-1)
    accel = np.linalg.norm(double_pendulum_accelerations(model)[1])
    assert dist[k] < 1e-6  # held: the hold test's bound
    assert dist[k + 1] == pytest.approx(accel * (dt / 2) ** 2 * FALL[engine](2), rel=2e-2)


def swinging_triangle() -> verlet.Model:
    """A rigid triangle swinging from its pin 0: links 0-1, 0-2 of 1 m and the bar 1-2
    between the two 1-kg bobs, released from rest (not in balance)."""
    return verlet.Model(
        positions=np.array([[0.0, 0.0], [-0.6, -0.8], [0.8, -0.6]]),
        masses=np.array([np.inf, 1.0, 1.0]),
        i=np.array([0, 0, 1]),
        j=np.array([1, 2, 2]),
    )


def test_mujoco_removes_a_loop_by_switching_its_tendon_equality_off():
    # the triangle's bar 1-2 (a loop: a tendon equality) removed at 0.1 s: MuJoCo then
    # agrees with the DAE truth of the removal (measured 4.8e-8 m over 0.2 s: RK4 and the
    # equality's give, both ~1e-8), while a run that keeps the bar is 3.4e-2 m off it
    model = swinging_triangle()
    timed = dataclasses.replace(model, events=(Event(0.1, "remove", 2),))
    dt, steps = 1 / 240, 48
    mujoco = get_engine("mujoco")
    truth = DAE.simulate(timed, dt, steps, cache=False).positions
    removed = mujoco.simulate(timed, dt, steps).positions
    kept = mujoco.simulate(model, dt, steps).positions
    assert np.linalg.norm(removed - truth, axis=-1).max() < 1e-6
    assert np.linalg.norm(kept - truth, axis=-1).max() > 1e-2


def test_pybullet_p2p_without_its_rod_flies_free():
    # the pendulum's rod body removed at 0.25 s: its sphere flies free, in Bullet's
    # semi-implicit Euler (v += g h, then x += v h) from the state after the removal,
    # x_k + n h v_k + g h^2 n (n + 1) / 2 exactly (rounding: 1e-15 m)
    model = verlet.chain(np.radians([60.0]), 1.0, [1.0])
    timed = dataclasses.replace(model, events=(Event(0.25, "remove", 0),))
    dt = 1 / 240
    run = get_engine("pybullet-p2p").simulate(timed, dt, 90)
    k = event_step(0.25, dt)
    n = np.arange(91 - k)[:, None]
    g = np.array([0.0, -G])
    free = run.positions[k, 1] + n * dt * run.velocities[k, 1] + g * dt**2 * n * (n + 1) / 2
    np.testing.assert_allclose(run.positions[k:, 1], free, rtol=0, atol=1e-12)
    assert np.linalg.norm(run.velocities[k, 1]) > 1.0  # it was swinging


def test_pybullet_p2p_gives_a_removed_rods_mass_to_its_ends():
    # the triangle's link 0-2 removed at 0.1 s: bob 2 then hangs from bob 1 by the bar.
    # Its rod body carried half of bob 2's 1 kg; given back to bob 2's sphere, the run
    # follows the DAE truth of the removal to 1.84e-3 m over 0.2 s (measured; 2.0e-4 m
    # before it: Bullet's iterative solve, growing as the two swing apart), against 3.6e-3
    # m with the half mass lost and 4.8e-2 m with the rod kept: bound 2.5e-3
    model = swinging_triangle()
    timed = dataclasses.replace(model, events=(Event(0.1, "remove", 1),))
    dt, steps = 1 / 240, 48
    truth = DAE.simulate(timed, dt, steps, cache=False).positions
    run = get_engine("pybullet-p2p").simulate(timed, dt, steps)
    assert np.linalg.norm(run.positions - truth, axis=-1).max() < 2.5e-3


def test_mujoco_switches_the_hold_off_in_model_and_data_as_a_plain_step_loop_would():
    # the trap: mujoco.rollout restarts data.eq_active from model.eq_active0 (unless it is
    # one of its controls), so a hold switched off in the data alone is back on in the
    # next rollout. The engine switches both: its run is, to the bit, a plain mj_step loop
    # that switches data.eq_active after the event's step (warmstart carried in both);
    # pins = world: the released pin's hold is the only equality
    engine = get_engine("mujoco")
    model = dataclasses.replace(released_v(), events=(Event(0.1, "release", 2, 1.0),))
    dt, steps = 1 / 240, 36
    k = event_step(0.1, dt)
    settings = {name: s.default for name, s in engine.settings_spec.items()} | {"pins": "world"}
    setup = engine.setup(model, dt, settings)
    m, d = setup.mjmodel, setup.mjdata
    state = np.empty(mujoco.mj_stateSize(m, FULL_STATE))
    mujoco.mj_getState(m, d, state, FULL_STATE)
    d.eq_active[0] = 0
    rollout.rollout(m, d, state, nstep=1)
    assert d.eq_active[0] == 1  # the trap: back on

    setup = engine.setup(model, dt, settings)
    m, d = setup.mjmodel, setup.mjdata
    qpos = [d.qpos.copy()]
    for s in range(1, steps + 1):
        mujoco.mj_step(m, d)
        if s == k:
            d.eq_active[0] = 0
        qpos.append(d.qpos.copy())
    run = engine.simulate(model, dt, steps, pins="world")
    built = released_model(model)
    loop, _ = engine.readout(built, setup, np.array(qpos), np.zeros((steps + 1, m.nv)))
    np.testing.assert_array_equal(run.positions, loop)


@pytest.mark.parametrize("engine", ["mujoco", "pybullet", "pybullet-p2p"])
def test_a_pin_mid_run_is_refused_per_model_with_the_reason(engine):
    # pinning a moving particle where it is has no mapping in these engines (a pin is
    # the world or a body made before the run): refused, naming the event and particle;
    # the same model released instead runs
    rope = make_scenario("hanging-rope", {"particles": 5}).model
    pinned = dataclasses.replace(rope, events=(Event(0.1, "pin", 2),))
    reason = get_engine(engine).unsupported_reason(pinned)
    assert "event 0 (pin at t = 0.1 s): pinning particle 2 where it is" in reason
    released = dataclasses.replace(rope, events=(Event(0.1, "release", 4),))
    assert get_engine(engine).unsupported_reason(released) is None


def test_pybullet_refuses_a_release_of_a_pin_joined_to_another_pin():
    # the multibodies grow from the pins and leave a constraint between two pins out; the
    # released pin's link to the other would be missing: refused, naming it. MuJoCo and
    # pybullet-p2p build the model as the release leaves it, so the link is there
    model = verlet.Model(
        positions=np.array([[0.0, 0.0], [1.0, 0.0], [1.0, -1.0]]),
        masses=np.array([np.inf, np.inf, 1.0]),
        i=np.array([0, 1]),
        j=np.array([1, 2]),
        events=(Event(0.1, "release", 1, 1.0),),
    )
    reason = get_engine("pybullet").unsupported_reason(model)
    assert "constraint 0 joins the released pin 1 to another pin" in reason
    assert get_engine("mujoco").unsupported_reason(model) is None
    assert get_engine("pybullet-p2p").unsupported_reason(model) is None
