"""pybullet multibody adapter: matched initial state, closed-form physics, and every trap
of ENGINE_NOTES 3a shown to matter (with pybullet's default the result is wrong) and fixed."""

from __future__ import annotations

import numpy as np
import pybullet
import pytest
from scipy.integrate import solve_ivp

import verlet
from reference.closed_forms import pendulum_period
from reference.engine import UnsupportedModel
from reference.pybullet_engine import MAX_LINKS, PybulletEngine, build_multibody
from reference.registry import get_engine
from reference.topology import skeleton_of
from tests.reference.helpers import (
    MOVING_TREES,
    G,
    chain10,
    pendulum,
    period_from_crossings,
    star,
)

ENGINE_TYPE = PybulletEngine  # the module's `engine` fixture (conftest)


def exact_pendulum(amplitude: float, length: float, times: np.ndarray) -> np.ndarray:
    """Bob positions (k, 2) [m] of the point-mass pendulum released from rest (DOP853)."""
    sol = solve_ivp(
        lambda t, y: [y[1], -G / length * np.sin(y[0])],
        (0.0, float(times[-1])),
        [amplitude, 0.0],
        t_eval=times,
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
    )
    th = sol.y[0]
    return np.stack([length * np.sin(th), -length * np.cos(th)], axis=1)


def swing_energy(model: verlet.Model, tr: verlet.Trajectory, amplitude: float) -> np.ndarray:
    """(E(t) - E(0)) / (m g L (1 - cos a)), the energy change in units of the swing energy."""
    e = model.energy(tr.positions, tr.velocities)
    return (e - e[0]) / (G * (1 - np.cos(amplitude)))


@pytest.mark.parametrize("make", MOVING_TREES.values(), ids=MOVING_TREES.keys())
def test_links_stay_rigid(engine, make):
    model = make()
    tr = engine.simulate(model, 1 / 240, 240)
    # reduced coordinates hold every link length exactly: only rounding
    assert model.strain(tr.positions).max() < 1e-12


@pytest.mark.parametrize("make", MOVING_TREES.values(), ids=MOVING_TREES.keys())
def test_samples_are_the_state_after_each_step(engine, make):
    # getLinkStates returns the poses of the step before unless computeForwardKinematics is
    # set; with it, pybullet's semi-implicit Euler in joint space is MuJoCo's Euler bit for
    # bit (ENGINE_NOTES 3a trap 8) at every sample, not one sample late (a lag would show
    # as ~4e-4 m per step on the pendulum).
    model = make()
    # the same bob inertia on both (pybullet's default; MuJoCo's planar default is 1e-12)
    mj = get_engine("mujoco").simulate(model, 1 / 240, 120, integrator="euler", inertia=1e-9)
    pb = engine.simulate(model, 1 / 240, 120, inertia=1e-9)
    np.testing.assert_allclose(pb.positions, mj.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pb.velocities, mj.velocities, rtol=0, atol=1e-10)


def test_small_swing_period(engine):
    a = np.radians(10)
    tr = engine.simulate(pendulum(10), 1 / 1000, 10_000)
    measured = period_from_crossings(tr.times, tr.positions[:, 1, 0])
    # the task's bound; symplectic Euler's period error is ~(w dt)^2 / 24 = 4e-7 here
    assert measured / pendulum_period(1.0, G, a) == pytest.approx(1, abs=5e-3)


def test_energy_kept_without_damping_and_lost_with_default(engine):
    a = np.radians(60)
    model = pendulum(60)
    fixed = swing_energy(model, engine.simulate(model, 1 / 240, 2400), a)
    default = swing_energy(model, engine.simulate(model, 1 / 240, 2400, link_damping=0.04), a)
    # ENGINE_NOTES 5A: the fixed multibody stays within 0.6 % of the swing energy
    assert np.abs(fixed).max() < 0.01
    # pybullet's default damping 0.04 costs 69 % in 10 s (ENGINE_NOTES 3a trap 2)
    assert default[-1] < -0.5


def test_default_velocity_motors_lock_the_joints(engine):
    model = pendulum(60)
    c = engine.client.reset(1 / 240, 50, np.array([0.0, 0.0, -G]))
    mb = build_multibody(
        c,
        model,
        skeleton_of(model),
        motors_off=False,
    )
    start = np.array(c.getLinkState(mb.bodies[0], 0)[0])
    for _ in range(240):
        c.stepSimulation()
    # a default motor holds the released pendulum still for a whole second
    assert np.linalg.norm(np.array(c.getLinkState(mb.bodies[0], 0)[0]) - start) < 1e-9
    tr = engine.simulate(model, 1 / 240, 240)
    # with the motors at force 0 the bob falls through the bottom (x changes sign)
    assert tr.positions[:, 1, 0].min() < -0.5


def test_joint_speed_clamp_is_lifted(engine):
    # a 0.1 m pendulum whirling at 150 rad/s, above pybullet's 100 rad/s clamp
    model = verlet.chain([0.0], 0.1, 1.0, angular_velocities=[150.0])
    w_fixed = np.linalg.norm(engine.simulate(model, 1e-3, 500).velocities[1:, 1], axis=1) / 0.1
    clamped = engine.simulate(model, 1e-3, 500, max_joint_velocity=100.0)
    w_clamped = np.linalg.norm(clamped.velocities[1:, 1], axis=1) / 0.1
    # energy: w^2 = 150^2 - 4 g / L (1 - cos) stays above 147 rad/s
    assert w_fixed.min() > 147
    # the default clamp caps the joint at 100 rad/s (float rounding only)
    assert w_clamped.max() < 100 + 1e-9


@pytest.mark.parametrize("inertia", [1e-9, 1e-3, 0.1], ids=["1e-9", "1e-3", "0.1"])
def test_link_inertia_is_set(engine, inertia):
    a = np.radians(10)
    tr = engine.simulate(pendulum(10), 1 / 1000, 10_000, inertia=inertia)
    info = engine.client.api.getDynamicsInfo(tr.info["body"], 0)
    assert info[2] == pytest.approx((inertia,) * 3, rel=1e-12)  # stored as given
    measured = period_from_crossings(tr.times, tr.positions[:, 1, 0])
    # a physical pendulum: equivalent length (m L^2 + I) / (m L); Euler's period error 4e-7
    assert measured / pendulum_period(1.0 + inertia, G, a) == pytest.approx(1, abs=1e-4)


def test_shape_derived_link_inertia_is_wrong(engine):
    """Why inertia is set: a sphere link (r = 0.01, m = 1) gets the box value 6.67e-5."""
    c = engine.client.reset(1 / 240, 50, np.zeros(3))
    sphere = c.createCollisionShape(pybullet.GEOM_SPHERE, radius=0.01)
    b = c.createMultiBody(
        baseMass=0,
        linkMasses=[1.0],
        linkCollisionShapeIndices=[sphere],
        linkVisualShapeIndices=[-1],
        linkPositions=[[0, 0, 0]],
        linkOrientations=[[0, 0, 0, 1]],
        linkInertialFramePositions=[[0, 0, -1]],
        linkInertialFrameOrientations=[[0, 0, 0, 1]],
        linkParentIndices=[0],
        linkJointTypes=[pybullet.JOINT_REVOLUTE],
        linkJointAxis=[[0, -1, 0]],
    )
    got = c.getDynamicsInfo(b, 0)[2][0]
    assert got == pytest.approx(1 / 6 * 4e-4, rel=1e-6)  # box: m (2r)^2 / 6
    assert got != pytest.approx(0.4 * 1e-4, rel=0.1)  # not the sphere's 2/5 m r^2


def test_reset_keeps_stale_parameters_but_engine_sets_them(engine):
    c = engine.client.api
    c.setPhysicsEngineParameter(fixedTimeStep=0.01, numSubSteps=4)
    c.resetSimulation()
    kept = c.getPhysicsEngineParameters()
    # the trap: resetSimulation keeps fixedTimeStep and numSubSteps
    assert (kept["fixedTimeStep"], kept["numSubSteps"]) == (0.01, 4)
    model = chain10()
    engine.simulate(model, 1 / 100, 50, substeps=4, iterations=3)
    again = engine.simulate(model, 1 / 240, 100)
    fresh = PybulletEngine().simulate(model, 1 / 240, 100)
    np.testing.assert_array_equal(again.positions, fresh.positions)


@pytest.mark.parametrize(("dt", "k"), [(0.1, 11), (1 / 240, 4)], ids=["dt0.1-k11", "dt1/240-k4"])
def test_substeps_are_k_steps_of_dt_over_k(engine, dt, k):
    model = verlet.chain([1.0], 1.0, 1.0)
    sub = engine.simulate(model, dt, 30, substeps=k)
    small = engine.simulate(model, dt / k, 30 * k, record_every=k)
    np.testing.assert_array_equal(sub.positions, small.positions)


def test_numsubsteps_drops_substeps(engine):
    """Why substeps are stepped by hand: numSubSteps = 11 at dt = 0.1 is not 11 substeps."""
    model = verlet.chain([1.0], 1.0, 1.0)
    small = engine.simulate(model, 0.1 / 11, 330, record_every=11)
    body = engine.simulate(model, 0.1, 0).info["body"]
    c = engine.client.api
    c.setPhysicsEngineParameter(fixedTimeStep=0.1, numSubSteps=11)
    for _ in range(30):
        c.stepSimulation()
    own = np.array(c.getLinkState(body, 0)[0])[::2]
    # Bullet's accumulator rounds 0.1 / (0.1 / 11) down to 10 substeps on some steps
    assert np.abs(own - small.positions[-1, 1]).max() > 1e-3


def test_substeps_converge_first_order(engine):
    a = np.radians(60)
    model = pendulum(60)
    errs = []
    for k in (1, 4):
        tr = engine.simulate(model, 1 / 240, 2400, substeps=k)
        errs.append(np.linalg.norm(tr.positions[:, 1] - exact_pendulum(a, 1.0, tr.times), axis=1))
    # semi-implicit Euler is first order: 4 substeps cut the error ~4x (notes: 6.5e-3 -> 1.6e-3)
    assert 3 < errs[0].max() / errs[1].max() < 5
    assert errs[0].max() < 1e-2  # ENGINE_NOTES 5A measured 6.52e-3


def test_iterations_have_no_effect(engine):
    model = chain10()
    one = engine.simulate(model, 1 / 240, 120, iterations=1)
    many = engine.simulate(model, 1 / 240, 120, iterations=200)
    # ENGINE_NOTES 3a trap 7: a contact-free multibody has nothing for the solver to do
    np.testing.assert_array_equal(one.positions, many.positions)
    assert many.settings["numSolverIterations"] == 200


def test_link_cap(engine):
    assert engine.supports(star(MAX_LINKS))
    reason = engine.unsupported_reason(star(MAX_LINKS + 1))
    assert f"at most {MAX_LINKS} links per multibody" in reason
    with pytest.raises(UnsupportedModel, match="needs 122"):
        engine.simulate(star(MAX_LINKS + 1), 1 / 240, 1)
    # a deeper chain is cut into multibodies of at most MAX_LINKS (test_pybullet_deep)
    assert engine.supports(verlet.chain([0.1] * 128, 0.01, 0.01))


@pytest.mark.parametrize("links", [122, 123, 128], ids=["122", "123", "128"])
def test_pybullet_state_api_fails_beyond_the_cap(engine, links):
    """Why the cap: beyond 121 links pybullet reads back wrong joint or link states."""
    model = verlet.chain([0.0] * links, 0.01, 0.01)
    c = engine.client.reset(1 / 240, 50, np.zeros(3))
    tree = skeleton_of(model)
    if links == 128:
        # createMultiBody kept 127 links: asking for the 128th fails
        with pytest.raises(pybullet.error, match="GetJointInfo failed"):
            build_multibody(c, model, tree)
        return
    b = build_multibody(c, model, tree).bodies[0]
    q = np.linspace(0.1, 0.2, links)
    for j in range(links):
        c.resetJointState(b, j, float(q[j]), 0.0)
    back = np.array([s[0] for s in c.getJointStates(b, list(range(links)))])
    assert np.abs(back - q).max() > 1e-3  # a joint's state reads back wrong
    if links >= 123:
        theta = np.cumsum(q)
        bob0 = 0.01 * np.array([np.sin(theta[0]), -np.cos(theta[0])])
        got = np.array(c.getLinkStates(b, [0])[0][0])[::2]
        assert np.abs(got - bob0).max() > 1e-4  # and link 0 reads back in the wrong place


def test_drag_is_linear_drag_applied_each_substep(engine):
    drag, h = 0.5, 1 / 240
    model = verlet.chain([0.0], 1.0, 1.0, angular_velocities=[2.0], gravity=0.0, drag=drag)
    tr = engine.simulate(model, h, 480)
    omega = np.linalg.norm(tr.velocities[:, 1], axis=1)
    # the force -m drag v at the start of each step: v *= (1 - drag h) per step, whose
    # gap to exp(-drag t) is t drag^2 h / 2 = 1.0e-3 at 2 s (first order, as pybullet's
    # integrator); margin 1.5x
    np.testing.assert_allclose(omega, 2.0 * np.exp(-drag * tr.times), rtol=1.5e-3)
    assert abs(omega[-1] / (2.0 * (1 - drag * h) ** 480) - 1) < 1e-6  # the explicit form
    assert tr.settings["drag"].startswith("applyExternalForce")


def test_blow_up_keeps_the_good_samples(engine):
    model = verlet.chain([0.5, 0.3], 1.0, 1.0, gravity=1e150)
    tr = engine.simulate(model, 1 / 240, 50, max_joint_velocity=1e300)
    assert tr.blew_up_at is not None and tr.blew_up_at <= 50 / 240
    assert np.isfinite(tr.positions).all() and np.isfinite(tr.velocities).all()
    assert tr.times[-1] < tr.blew_up_at


def test_settings_are_recorded(engine):
    tr = engine.simulate(pendulum(10), 1 / 240, 3, substeps=2, inertia=1e-6)
    s = tr.settings  # the common head is test_contract's
    assert (s["substeps"], s["inertia"], s["fixedTimeStep"]) == (2, 1e-6, 1 / 480)
    assert s["numSubSteps"] == 0 and s["drag"] == "none"


@pytest.mark.parametrize(
    ("model", "reason"),
    [
        (verlet.grid(3, 3, 0.1, 0.1, pinned=[]), "needs a pinned particle"),
        (
            verlet.Model(positions=[[0, 0], [0, -1], [3, 0]], masses=[np.inf, 1, 1], i=[0], j=[1]),
            "particle 2 is not",
        ),
        (
            verlet.Model(
                positions=[[0, 0], [0, -1]], masses=[np.inf, 1], i=[0], j=[1], compliance=[1e-3]
            ),
            "needs rigid links",
        ),
    ],
    ids=["no-pin", "unreachable", "compliant"],
)
def test_what_cannot_be_built_is_refused(engine, model, reason):
    # the engine-specific reasons; that every refusal has one is test_contract's
    assert reason in engine.unsupported_reason(model)


def test_inertia_with_other_parameters_is_dropped(engine):
    """Why inertia gets a changeDynamics call of its own."""
    model = pendulum(10)
    c = engine.client.reset(1 / 240, 50, np.zeros(3))
    b = build_multibody(
        c, model, skeleton_of(model), inertia=0.1, damping=0.0, max_joint_velocity=1e4
    ).bodies[0]
    assert c.getDynamicsInfo(b, 0)[2] == pytest.approx((0.1,) * 3, rel=1e-12)
    c.changeDynamics(b, 0, localInertiaDiagonal=[0.2] * 3, maxJointVelocity=1e4)
    # pybullet ignored the new inertia silently: still 0.1, not 0.2
    assert c.getDynamicsInfo(b, 0)[2] == pytest.approx((0.1,) * 3, rel=1e-12)


def test_non_rigid_initial_velocity_is_reported(engine):
    # the bob also moves 0.3 m/s along its rod, which a rigid link cannot
    model = verlet.Model(
        positions=[[0.0, 0.0], [0.0, -1.0]],
        masses=[np.inf, 1.0],
        velocities=[[0.0, 0.0], [1.0, 0.3]],
        i=[0],
        j=[1],
    )
    tr = engine.simulate(model, 1 / 240, 1)
    np.testing.assert_allclose(tr.velocities[0, 1], [1.0, 0.0], atol=1e-12)
    assert tr.info["initial_velocity_error"] == pytest.approx(0.3, abs=1e-12)


def test_create_multibody_renumbers_a_branching_tree_depth_first(engine):
    """Why the adapter passes links depth-first: pybullet renumbers them so."""
    c = engine.client.reset(1 / 240, 50, np.zeros(3))
    body = c.createMultiBody(
        baseMass=0,
        linkMasses=[1.0] * 3,
        linkCollisionShapeIndices=[-1] * 3,
        linkVisualShapeIndices=[-1] * 3,
        linkPositions=[[0, 0, 0], [0, 0, 0], [0, 0, -1]],
        linkOrientations=[[0, 0, 0, 1]] * 3,
        linkInertialFramePositions=[[0, 0, -1]] * 3,
        linkInertialFrameOrientations=[[0, 0, 0, 1]] * 3,
        linkParentIndices=[0, 0, 1],  # links 0 and 1 on the base, link 2 under link 0
        linkJointTypes=[pybullet.JOINT_REVOLUTE] * 3,
        linkJointAxis=[[0, -1, 0]] * 3,
    )
    parents = [c.getJointInfo(body, k)[16] for k in range(3)]
    # the trap: link 2 comes back as link 1 (under link 0), link 1 as link 2 (on the base)
    assert parents == [-1, 0, -1]
    # the adapter's branching models read back in place (the cloth: two trees, branching)
    cloth = verlet.grid(4, 4, 0.1, 0.1, pinned=[0, 3])
    assert engine.simulate(cloth, 1 / 240, 0).info["initial_position_error"] < 1e-12
