"""pybullet multibody in 3-D: ball joints, the model's axes kept as pybullet's, the ball
joints' own motor trap, the conical pendulum's closed form and the ball-joint link cap."""

from __future__ import annotations

import numpy as np
import pybullet
import pytest
from scipy.spatial.transform import Rotation

import verlet
from experiments.scenarios import make_scenario
from reference.pybullet_engine import MAX_BALL_LINKS, PybulletEngine, build_multibody
from reference.registry import get_engine
from reference.topology import skeleton_of
from tests.reference.helpers import MOVING_TREES, G, pendulum, star

ENGINE_TYPE = PybulletEngine  # the module's `engine` fixture (conftest)

TURN = Rotation.from_rotvec([0.3, -0.7, 0.4])  # an arbitrary rotation of a whole model


def lifted(model: verlet.Model, turn: Rotation) -> verlet.Model:
    """A planar model put into the 3-D x-z plane ((x, y) -> (x, 0, y)), then the whole of
    it (positions, velocities, gravity) turned by ``turn``."""
    pos, vel = (
        turn.apply(np.insert(v, 1, 0.0, axis=1)) for v in (model.positions, model.velocities)
    )
    return verlet.Model(
        positions=pos,
        velocities=vel,
        masses=model.masses,
        i=model.i,
        j=model.j,
        rest=model.rest,
        gravity=turn.apply(np.insert(model.gravity, 1, 0.0)),
    )


def back_to_plane(values: np.ndarray, turn: Rotation) -> np.ndarray:
    """3-D samples (k, n, 3) of a `lifted` model turned back: (x, y, z) with y out of plane."""
    return turn.inv().apply(values.reshape(-1, 3)).reshape(values.shape)


@pytest.mark.parametrize("turned", [False, True], ids=["x-z-plane", "turned"])
@pytest.mark.parametrize("make", MOVING_TREES.values(), ids=MOVING_TREES.keys())
def test_tree_moving_in_a_plane_stays_in_it_and_is_the_planar_run(engine, make, turned):
    planar = make()
    turn = TURN if turned else Rotation.identity()
    flat = engine.simulate(planar, 1 / 240, 240)
    tr = engine.simulate(lifted(planar, turn), 1 / 240, 240)
    pos, vel = back_to_plane(tr.positions, turn), back_to_plane(tr.velocities, turn)
    # ball joints and revolute joints are the same semi-implicit Euler in joint space:
    # measured 9e-15 m, 4e-13 m/s (rounding, amplified by the chaotic chain); margin ~10x
    np.testing.assert_allclose(pos[..., ::2], flat.positions, rtol=0, atol=1e-13)
    np.testing.assert_allclose(vel[..., ::2], flat.velocities, rtol=0, atol=5e-12)
    # out of the plane: rounding grows to 1.1e-9 m in the turned chain (chaotic); 10x
    assert np.abs(pos[..., 1]).max() < 1e-8
    assert tr.info["initial_velocity_error"] < 1e-12  # ball-joint rates set in link frames


def test_spherical_pendulum_without_spin_is_the_planar_pendulum(engine):
    scen = make_scenario("spherical-pendulum", {"polar": 60, "spin": 0})
    tr = engine.simulate(scen.model, 1 / 240, 2400)
    flat = engine.simulate(pendulum(60), 1 / 240, 2400)
    assert np.abs(tr.positions[..., 1]).max() == 0.0  # released in x-z, it stays there
    # the same integrator in other joint coordinates: measured 3e-15 m over 10 s
    np.testing.assert_allclose(tr.positions[..., ::2], flat.positions, rtol=0, atol=1e-13)


def polar_angle(tr: verlet.Trajectory) -> np.ndarray:
    """The rod's angle from straight down (gravity -z), shape (k,) [rad]."""
    r = tr.positions[:, 1] - tr.positions[:, 0]
    return np.arccos(-r[:, 2] / np.linalg.norm(r, axis=1))


def test_conical_pendulum_keeps_its_angle_to_first_order(engine):
    a, length = np.radians(45), 1.0
    w = np.sqrt(G / (length * np.cos(a)))  # the conical rate: the angle stays a
    scen = make_scenario("spherical-pendulum", {"polar": 45, "spin": w})
    dev = []
    for dt in (1 / 240, 1 / 480):
        tr = engine.simulate(scen.model, dt, round(10 / dt))
        dev.append(np.abs(polar_angle(tr) - a).max())
    # pybullet's semi-implicit Euler is first order: measured 2.47e-3 rad over 10 s at
    # 1/240 s (0.16 w dt), 1.23e-3 at 1/480 s; bound 2x the measured value
    assert dev[0] < 5e-3
    assert dev[0] / dev[1] == pytest.approx(2.0, rel=0.1)  # halving dt halves it


def test_3d_chain_holds_its_links_rigid(engine):
    scen = make_scenario("chain-3d")
    tr = engine.simulate(scen.model, scen.dt, round(scen.duration / scen.dt))
    assert tr.blew_up_at is None
    # reduced coordinates hold every link length: rounding only (measured 3e-15)
    assert scen.model.strain(tr.positions).max() < 1e-12
    # and the helix does leave its start (it is released, not frozen by a motor)
    assert np.abs(tr.positions[-1] - scen.model.positions).max() > 0.05


def test_twisted_3d_chain_converges_to_shake_first_order(engine):
    scen = make_scenario("chain-3d")  # a helix: every link's joint turns out of any plane
    model, steps = scen.model, 120  # 0.5 s
    ref = get_engine("verlet").simulate(
        model, 1 / 240, steps, method="shake", solver="direct", tolerance=1e-12, substeps=128
    )
    err = {
        k: np.linalg.norm(
            engine.simulate(model, 1 / 240, steps, substeps=k).positions - ref.positions, axis=-1
        ).max()
        for k in (8, 16)
    }
    # SHAKE at 1/30720 s is second order: 1.3e-7 m from its own half step, far below
    # these. pybullet's semi-implicit Euler is first order: measured 1.67e-2 and 8.29e-3
    # m (1/240 s itself goes unstable at 0.18 s, as the planar chain does); bound 1.5x
    assert err[16] < 1.2e-2
    assert err[8] / err[16] == pytest.approx(2.0, rel=0.1)


def released_3d_pendulum(engine: PybulletEngine, motors_off: bool, mode: int | None = None):
    """x of a 60-degree 3-D pendulum's bob after each of 240 steps of 1/240 s, built with or
    without the adapter's motor fix; ``mode``: a control mode then given force 0."""
    model = make_scenario("spherical-pendulum", {"polar": 60, "spin": 0}).model
    c = engine.client.reset(1 / 240, 50, np.array([0.0, 0.0, -G]))
    mb = build_multibody(
        c,
        model,
        skeleton_of(model),
        motors_off=motors_off,
    )
    if mode is not None:
        c.setJointMotorControlMultiDof(mb.bodies[0], 0, mode, force=[0.0])
    x = []
    for _ in range(240):
        c.stepSimulation()
        x.append(c.getLinkState(mb.bodies[0], 0, computeForwardKinematics=1)[0][0])
    return np.array(x)


def test_default_ball_motor_pulls_the_joint_to_rest(engine):
    freed = released_3d_pendulum(engine, motors_off=True)
    # released at x = +0.87 m, the free bob swings through the bottom to the other side
    # within 1 s (half the 60-degree period is 1.07 s: x = -0.78 m at 1 s)
    assert freed.min() < -0.7
    default = released_3d_pendulum(engine, motors_off=False)
    # the trap: a ball joint's default position motor drags the bob to straight down
    # and holds it there (2e-4 m after 1 s); it never crosses to the other side
    assert np.abs(default[-1]) < 1e-3 and default.min() > -1e-3
    # TORQUE_CONTROL with force 0 does not switch that motor off either
    torque = released_3d_pendulum(engine, motors_off=False, mode=pybullet.TORQUE_CONTROL)
    np.testing.assert_array_equal(torque, default)
    with pytest.raises(pybullet.error, match="Illegal control mode"):  # no velocity motor
        released_3d_pendulum(engine, motors_off=False, mode=pybullet.VELOCITY_CONTROL)


def test_ball_joints_have_no_damping_and_no_speed_clamp(engine):
    # a 0.1 m conical whirl at 150 rad/s (above pybullet's 100 rad/s joint clamp), in
    # zero gravity: an undamped, unclamped joint keeps its rate
    model = verlet.Model(
        positions=[[0, 0, 0], [0.1, 0, 0]],
        velocities=[[0, 0, 0], [0, 15.0, 0]],
        masses=[np.inf, 1.0],
        i=[0],
        j=[1],
        gravity=(0.0, 0.0, 0.0),
    )
    speed = np.linalg.norm(engine.simulate(model, 1e-3, 500).velocities[:, 1], axis=1)
    # measured within rounding: constant |v| = 15 m/s
    np.testing.assert_allclose(speed, 15.0, rtol=1e-9)
    clamped = engine.simulate(model, 1e-3, 500, max_joint_velocity=100.0)
    assert np.linalg.norm(clamped.velocities[1:, 1], axis=1).max() < 10 + 1e-9  # 100 rad/s
    damped = engine.simulate(model, 1e-3, 500, link_damping=0.04)
    assert np.linalg.norm(damped.velocities[-1, 1]) < 0.9 * 15  # pybullet's default 0.04


def test_ball_link_cap(engine):
    assert engine.supports(star(MAX_BALL_LINKS, dim=3))
    reason = engine.unsupported_reason(star(MAX_BALL_LINKS + 1, dim=3))
    assert f"at most {MAX_BALL_LINKS} ball-joint links per multibody" in reason


@pytest.mark.parametrize("links", [32, 41], ids=["32", "41"])
def test_ball_joint_state_api_fails_beyond_the_cap(engine, links):
    """Why the cap: getJointStatesMultiDof returns nothing from 32 ball links, and from
    41 getLinkStates puts link 0 in the wrong place."""
    rng = np.random.default_rng(1)
    tilt = rng.uniform(-0.3, 0.3, (links, 2))  # each link a little off straight down
    directions = np.hstack([tilt, -np.ones((links, 1))])
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    model = verlet.Model(
        positions=np.vstack([np.zeros(3), np.cumsum(0.01 * directions, axis=0)]),
        masses=[np.inf] + [0.01] * links,
        i=np.arange(links),
        j=np.arange(1, links + 1),
        gravity=(0.0, 0.0, -G),
    )
    c = engine.client.reset(1 / 240, 50, np.zeros(3))
    mb = build_multibody(c, model, skeleton_of(model))
    got = np.array(
        [
            s[0]
            for s in c.getLinkStates(
                mb.bodies[0], [k for _, k in mb.bobs], computeForwardKinematics=1
            )
        ]
    )
    wrong = np.abs(got - model.positions[1:]).max(axis=1) > 1e-9
    if links == 32:
        assert c.getJointStateMultiDof(mb.bodies[0], links - 1)[0] == ()  # the state is missing
        assert not wrong.any()  # but the link poses still read right
    else:
        assert wrong[0]  # link 0 reads back in the wrong place


def test_3d_wind_is_a_constant_force_at_each_bob(engine):
    base = make_scenario("chain-3d", {"links": 4}).model
    at_rest = {"positions": base.positions, "masses": base.masses, "i": base.i, "j": base.j}
    windy = verlet.Model(**at_rest, gravity=(0.0, 0.0, -G), wind=(0.02, 0.01, 0.0))
    tilted = verlet.Model(**at_rest, gravity=(0.2, 0.1, -G))  # wind / m, m = 0.1 kg
    a, b = engine.simulate(windy, 1 / 240, 240), engine.simulate(tilted, 1 / 240, 240)
    # equal masses: wind / m adds to gravity, in every axis (measured: rounding)
    np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-12)
