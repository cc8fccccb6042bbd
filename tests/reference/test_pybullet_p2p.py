"""pybullet p2p adapter: with its rods in the spheres, matched initial state, its truth is
the rigid-link chain with sphere inertia, and every trap of ENGINE_NOTES 3b shown to matter
and fixed; with its rods as bodies, point masses that follow the DAE truth on 3-D trees,
loops and second pins."""

from __future__ import annotations

import dataclasses

import numpy as np
import pybullet
import pytest

import verlet
from experiments.scenarios import make_scenario
from reference.closed_forms import pendulum_period
from reference.dae_engine import DaeEngine
from reference.engine import SettingError, validate_settings
from reference.exact_engine import ExactEngine
from reference.pybullet_p2p_engine import MAX_FORCE, PybulletP2PEngine, rod_masses
from tests.reference.helpers import G, chain10, pendulum, period_from_crossings, with_forces

ENGINE_TYPE = PybulletP2PEngine  # the module's `engine` fixture (conftest)


def truth(model: verlet.Model, tr: verlet.Trajectory) -> verlet.Trajectory:
    """The rigid-link chain with the sphere inertia the run recorded, at the run's samples."""
    every = tr.settings["record_every"]
    steps = (len(tr.times) - 1) * every
    return ExactEngine().simulate(
        model,
        tr.settings["dt"],
        steps,
        link_inertia=tr.settings["inertia"],
        record_every=every,
        cache=False,
    )


def bob_error(tr: verlet.Trajectory, ref: verlet.Trajectory) -> float:
    """Largest bob position error [m] over the run."""
    return float(np.linalg.norm(tr.positions - ref.positions, axis=-1).max())


def test_spheres_start_turning_with_their_rods(engine):
    model = chain10()
    bodies = engine.simulate(model, 1 / 240, 0).info["bodies"]
    c = engine.client.api
    spin = np.array([c.getBaseVelocity(b)[1] for b in bodies])
    r = np.diff(model.positions, axis=0)
    v = np.diff(model.velocities, axis=0)
    omega = (r[:, 0] * v[:, 1] - r[:, 1] * v[:, 0]) / np.einsum("kd,kd->k", r, r)
    # a rod fixed in its sphere: the sphere turns at the link's rate, about -y
    np.testing.assert_allclose(spin, np.stack([0 * omega, -omega, 0 * omega], 1), atol=1e-12)


@pytest.mark.parametrize("inertia", [0.0, 0.1], ids=["default-inertia", "inertia-0.1"])
def test_small_swing_is_the_physical_pendulum(engine, inertia):
    a = np.radians(10)
    tr = engine.simulate(pendulum(10), 1 / 1000, 10_000, inertia=inertia)
    used = tr.settings["inertia"]
    assert used == pytest.approx(inertia or 1e-2, rel=1e-12)  # default 1e-2 m l^2
    measured = period_from_crossings(tr.times, tr.positions[:, 1, 0])
    # the task's bound, around the sphere's equivalent length (m l^2 + I) / (m l);
    # measured 4e-7 off; I = 0.1 is 4.9 % away from the point mass, so this tells them apart
    assert measured / pendulum_period(1.0 + used, G, a) == pytest.approx(1, abs=5e-3)


def test_pendulum_follows_its_truth(engine):
    model = pendulum(60)
    tr = engine.simulate(model, 1 / 240, 2400)
    ref = truth(model, tr)
    # ENGINE_NOTES 5A: p2p at I = 1e-2 is 6.2e-3 off its NPendulum(c, I) truth; margin 2x
    assert bob_error(tr, ref) < 1.2e-2
    # and scored against point masses it is far worse (notes: 0.14)
    point = ExactEngine().simulate(model, 1 / 240, 2400, cache=False)
    assert bob_error(tr, point) > 5 * bob_error(tr, ref)


def test_world_attachment_needs_an_anchor_body(engine):
    model = pendulum(60)
    tr = engine.simulate(model, 1 / 240, 240)
    c = engine.client.api
    b = tr.info["bodies"][0]
    # the trap: a maximal-coordinate body cannot be constrained to the world (-1)
    with pytest.raises(pybullet.error):
        c.createConstraint(
            b, -1, -1, -1, pybullet.JOINT_POINT2POINT, [0, 0, 0], [0, 0, 1], [0, 0, 0]
        )
    info = c.getConstraintInfo(tr.info["constraints"][0])
    assert info[2] == tr.info["anchor"]  # the rod ends on the anchor body
    assert c.getDynamicsInfo(tr.info["anchor"], -1)[0] == 0.0  # static: mass 0
    np.testing.assert_array_equal(tr.positions[:, 0], 0.0)  # the pinned root never moves


def test_mass_is_kept_with_the_inertia(engine):
    model = verlet.chain([0.3, 0.2, 0.1], [0.1, 0.2, 0.3], [0.5, 1.0, 2.0])
    tr = engine.simulate(model, 1 / 240, 1)
    c = engine.client.api
    masses, inertias = [0.5, 1.0, 2.0], tr.settings["inertia"][1:]
    for b, m, inertia in zip(tr.info["bodies"], masses, inertias, strict=True):
        info = c.getDynamicsInfo(b, -1)
        assert info[0] == m and info[2] == pytest.approx((inertia,) * 3, rel=1e-12)
    # the trap: inertia without mass in the call sets a stale mass (0 after a reset)
    c.changeDynamics(tr.info["bodies"][0], -1, localInertiaDiagonal=[1e-3] * 3)
    assert c.getDynamicsInfo(tr.info["bodies"][0], -1)[0] != 0.5


def test_inertia_per_link_is_recorded(engine):
    uniform = engine.simulate(chain10(), 1 / 240, 1).settings["inertia"]
    assert uniform == pytest.approx(1e-2 * 0.1 * 0.1**2, rel=1e-12)
    mixed = verlet.chain([0.3, 0.2], [0.1, 0.2], [0.5, 1.0])
    per = engine.simulate(mixed, 1 / 240, 1).settings["inertia"]
    # one per particle, 0 for the pinned root: 1e-2 m l^2 of each link
    assert per == pytest.approx([0.0, 1e-2 * 0.5 * 0.01, 1e-2 * 1.0 * 0.04], rel=1e-12)
    assert engine.simulate(mixed, 1 / 240, 1, inertia=3e-4).settings["inertia"] == 3e-4


def test_default_sphere_has_the_inertia_used(engine):
    model = verlet.chain([0.3, 0.2], [0.1, 0.2], [0.5, 1.0])
    s = engine.simulate(model, 1 / 240, 1).settings
    radius = np.array(s["radius"][1:])
    # a uniform solid sphere: I = 2/5 m r^2, so pybullet's own shape inertia matches
    np.testing.assert_allclose(0.4 * np.array([0.5, 1.0]) * radius**2, s["inertia"][1:])
    c = engine.client.api
    shape = c.createCollisionShape(pybullet.GEOM_SPHERE, radius=float(radius[1]))
    b = c.createMultiBody(baseMass=1.0, baseCollisionShapeIndex=shape, useMaximalCoordinates=True)
    assert c.getDynamicsInfo(b, -1)[2][0] == pytest.approx(s["inertia"][2], rel=1e-12)
    assert engine.simulate(model, 1 / 240, 1, radius=0.02).settings["radius"] == 0.02


def test_heavy_bob_is_held(engine):
    # 200 kg: the rod tension reaches m g (3 - 2 cos 60) = 3900 N, above the 500 N default
    model = verlet.chain([np.radians(60)], 1.0, 200.0)
    tr = engine.simulate(model, 1 / 240, 2400)
    c = engine.client.api
    assert c.getConstraintInfo(tr.info["constraints"][0])[10] == MAX_FORCE
    # ENGINE_NOTES 3b trap 5: erp 0.8 keeps the drift at 1.05e-4 (mass-independent); 2x margin
    assert model.strain(tr.positions).max() < 2e-4
    b = c.createMultiBody(baseMass=1.0, useMaximalCoordinates=True)
    default = c.createConstraint(
        b, -1, tr.info["anchor"], -1, pybullet.JOINT_POINT2POINT, [0, 0, 0], [0, 0, 1], [0, 0, 0]
    )
    assert c.getConstraintInfo(default)[10] == 500.0  # pybullet's default


@pytest.mark.parametrize(("erp", "bound"), [(0.8, 2e-4), (0.2, 1e-3)], ids=["0.8", "0.2"])
def test_erp_sets_the_rod_drift(engine, erp, bound):
    model = pendulum(60)
    drift = model.strain(engine.simulate(model, 1 / 240, 2400, erp=erp).positions).max()
    # ENGINE_NOTES 3b trap 5: 1.05e-4 at 0.8, 4.2e-4 at pybullet's 0.2; margin ~2x
    assert drift < bound
    if erp == 0.2:
        strong = model.strain(engine.simulate(model, 1 / 240, 2400).positions).max()
        assert drift > 2.5 * strong  # measured 4.0x


def test_iterations_hold_the_chain(engine):
    model = chain10(np.radians(30))
    strain = {
        it: model.strain(engine.simulate(model, 1 / 240, 240, iterations=it).positions).max()
        for it in (10, 50, 500)
    }
    # measured 4.6e-2, 1.05e-2, 1.2e-3 over 1 s: each step up cuts the stretch > 4x
    assert strain[10] > 3 * strain[50] > 3 * 3 * strain[500]
    assert strain[50] < 2e-2  # the default, measured 1.05e-2, margin ~2x


def test_collisions_are_off(engine):
    # radius 0.08 > half a 0.1 m link: neighbouring spheres overlap all the time
    bodies = engine.simulate(chain10(), 1 / 240, 120, radius=0.08).info["bodies"]
    c = engine.client.api
    c.performCollisionDetection()
    assert c.getContactPoints() == ()
    # the trap: with pybullet's default filter the overlapping spheres collide
    for b in bodies:
        c.setCollisionFilterGroupMask(b, -1, 1, 1)
    c.performCollisionDetection()
    assert len(c.getContactPoints()) > 0


def test_slow_swing_never_sleeps(engine):
    # 0.5 degrees: 0.03 m/s, far below Bullet's 0.8 m/s sleeping threshold, for 4 s
    a = np.radians(0.5)
    tr = engine.simulate(verlet.chain([a], 1.0, 1.0), 1 / 240, 960)
    # still swinging at full amplitude in the last second (undamped; 1 % for sampling)
    assert np.abs(tr.positions[-240:, 1, 0]).max() > 0.99 * np.sin(a)
    c = engine.client.api
    b = tr.info["bodies"][0]
    c.changeDynamics(b, -1, activationState=pybullet.ACTIVATION_STATE_ENABLE_SLEEPING)
    x = []
    for _ in range(960):
        c.stepSimulation()
        x.append(c.getBasePositionAndOrientation(b)[0][0])
    # the trap: with sleeping allowed the bob freezes after Bullet's 2 s deactivation time
    assert np.ptp(x[-240:]) == 0.0


def test_bodies_have_no_damping(engine):
    # zero gravity, spinning at 2 rad/s: a rigid rotor keeps its speed
    model = verlet.chain([0.0], 1.0, 1.0, angular_velocities=[2.0], gravity=0.0)
    tr = engine.simulate(model, 1 / 240, 480)
    speed = np.linalg.norm(tr.velocities[:, 1], axis=1)
    # measured 4.5e-5 relative drift (constraint solver); a 0.04 damping would cost 8 %
    assert np.abs(speed / 2.0 - 1).max() < 2e-4


def test_drag_is_exact_linear_drag(engine):
    drag, inertia = 0.5, 1e-2
    model = verlet.chain([0.0], 1.0, 1.0, angular_velocities=[2.0], gravity=0.0, drag=drag)
    tr = engine.simulate(model, 1 / 240, 480)
    omega = np.linalg.norm(tr.velocities[:, 1], axis=1)
    # drag on the bob only: (m l^2 + I) w' = -drag m l^2 w
    expected = 2.0 * np.exp(-drag / (1 + inertia) * tr.times)
    # measured 5.4e-5, the same as without drag (constraint solver); margin ~4x
    np.testing.assert_allclose(omega, expected, rtol=2e-4)
    assert "linearDamping" in tr.settings["drag"]


def test_drag_swing_follows_its_truth(engine):
    model = verlet.chain([np.radians(60)], 1.0, 1.0, drag=0.3)
    tr = engine.simulate(model, 1 / 240, 1200)
    # same bound as without drag (ENGINE_NOTES 5A, 6.2e-3 with margin 2x)
    assert bob_error(tr, truth(model, tr)) < 1.2e-2
    undamped = engine.simulate(pendulum(60), 1 / 240, 1200)
    assert bob_error(tr, undamped) > 0.1


def test_substeps_are_k_steps_of_dt_over_k(engine):
    model = pendulum(60)
    sub = engine.simulate(model, 0.1, 20, substeps=11)
    small = engine.simulate(model, 0.1 / 11, 220, record_every=11)
    np.testing.assert_array_equal(sub.positions, small.positions)


def test_blow_up_keeps_the_good_samples(engine):
    base = verlet.chain([0.5, 0.3], 1.0, 1e-6)
    # 1e305 N on 1 microgram overflows the acceleration to inf
    model = with_forces(base, wind=(1e305, 0.0))
    tr = engine.simulate(model, 1 / 240, 50)
    assert tr.blew_up_at == pytest.approx(1 / 240)
    assert len(tr.times) == 1 and np.isfinite(tr.positions).all()


def test_settings_are_recorded(engine):
    tr = engine.simulate(pendulum(10), 1 / 240, 3, substeps=2, erp=0.5, iterations=20)
    s = tr.settings  # the common head is test_contract's
    assert (s["erp"], s["numSolverIterations"], s["fixedTimeStep"]) == (0.5, 20, 1 / 480)
    assert s["maxForce"] == MAX_FORCE and s["drag"] == "none"


def test_a_chain_deeper_than_the_multibody_cap_is_built_but_sags(engine):
    # maximal coordinates have no coordinate cap: 300 links (the multibody holds 121;
    # 5000 were measured to build and step). Hanging straight down at rest it should stay
    model = verlet.chain([0.0] * 300, 1 / 300, 1 / 300)
    tr = engine.simulate(model, 1 / 240, 24)
    assert tr.info["spheres"] == 300
    sag = model.strain(tr.positions).max()
    # but the iterative solve cannot hold it: measured strain 0.37 within 0.1 s at the
    # defaults (1/240 s, 50 iterations), 0.0215 with 8 substeps
    assert sag > 0.1
    fine = model.strain(engine.simulate(model, 1 / 240, 24, substeps=8).positions).max()
    assert fine < sag / 10


def test_auto_puts_rods_in_spheres_only_where_they_build(engine):
    assert engine.simulate(pendulum(60), 1 / 240, 1).settings["rods"] == "sphere"
    for name in ("spherical-pendulum", "hanging-rope", "cloth"):
        assert engine.simulate(make_scenario(name).model, 1 / 240, 1).settings["rods"] == "body"
    assert engine.simulate(pendulum(60), 1 / 240, 1, rods="body").settings["rods"] == "body"


@pytest.mark.parametrize(
    ("name", "why"),
    [("cloth", "a loop would be a second offset"), ("hanging-rope", "onto a second pin")],
    ids=["loops", "second-pin"],
)
def test_spheres_cannot_carry_loops_or_second_pins(engine, name, why):
    # two offset point-to-point rods on one sphere make it rigid (ENGINE_NOTES 3b)
    model = make_scenario(name).model
    full = validate_settings(engine.name, engine.settings_spec, {"rods": "sphere"})
    reason = engine.settings_reason(model, full)
    assert reason.startswith("rods = sphere builds planar trees from one pin") and why in reason
    with pytest.raises(SettingError, match="rods = sphere"):
        engine.simulate(model, 1 / 240, 1, rods="sphere")


def test_each_construction_refuses_the_others_settings(engine):
    with pytest.raises(SettingError, match=r"inertia = 0.1 sets the spheres"):
        engine.simulate(make_scenario("cloth").model, 1 / 240, 1, inertia=0.1)
    with pytest.raises(SettingError, match=r"rod_share = 0.5 sets the rod bodies"):
        engine.simulate(pendulum(60), 1 / 240, 1, rod_share=0.5)
    assert engine.simulate(pendulum(60), 1 / 240, 1, rods="body", rod_share=0.5)


def test_compliant_rods_are_refused(engine):
    model = dataclasses.replace(pendulum(10.0), compliance=[1e-4])
    assert "constraint 0 has compliance 0.0001" in engine.unsupported_reason(model)


def test_rod_bodies_hold_the_model_masses(engine):
    model = make_scenario("cloth").model
    tr = engine.simulate(model, 1 / 240, 0)
    sphere, rod = np.array(tr.settings["sphere_mass"]), np.array(tr.settings["rod_mass"])
    # each sphere plus half of each rod on it is its particle's mass (pins hold nothing)
    held = sphere.copy()
    for end in (model.i, model.j):
        np.add.at(held, end, np.where(model.pinned[end], 0.0, rod / 2))
    np.testing.assert_allclose(held[~model.pinned], model.masses[~model.pinned], rtol=1e-12)
    # rod_share 1: a rod takes at most m_i / degree_i, so a sphere keeps at least half
    free = ~model.pinned
    assert np.all(sphere[free] >= 0.5 * model.masses[free] * (1 - 1e-12))
    c = engine.client.api
    for b, m, length in zip(tr.info["rods"], rod, model.rest, strict=True):
        info = c.getDynamicsInfo(b, -1)
        # two point masses m / 2 at +-l / 2 about the centre; none about the axis
        assert info[0] == pytest.approx(m, rel=1e-12)
        assert info[2] == pytest.approx((m * length**2 / 4, m * length**2 / 4, 0.0), rel=1e-12)
    assert rod_masses(model, 0.5)[1] == pytest.approx(0.5 * rod)


def test_rod_body_pendulum_is_the_point_mass_pendulum(engine):
    # the rod holds the whole bob's mass share m / 2 (degree 1): as a uniform rod (inertia
    # m l^2 / 12 across) the period would be sqrt(5/6) = 0.913 of the point mass's
    a = np.radians(10)
    tr = engine.simulate(pendulum(10), 1 / 1000, 10_000, rods="body")
    measured = period_from_crossings(tr.times, tr.positions[:, 1, 0])
    # measured 2.7e-7 off the point mass (the sphere construction's is the physical
    # pendulum's, 1 % longer); 1e-4 tells them apart
    assert measured / pendulum_period(1.0, G, a) == pytest.approx(1, abs=1e-4)


def test_rod_body_drag_is_the_point_mass_drag(engine):
    model = verlet.chain([0.0], 1.0, 1.0, angular_velocities=[2.0], gravity=0.0, drag=0.5)
    tr = engine.simulate(model, 1 / 240, 480, rods="body")
    omega = np.linalg.norm(tr.velocities[:, 1], axis=1)
    # linear and angular damping on the rod scale both its ends: w = w0 exp(-drag t), no
    # inertia factor (the sphere construction's is 1 / (1 + I)); measured 1.6e-5, margin ~6x
    np.testing.assert_allclose(omega, 2.0 * np.exp(-0.5 * tr.times), rtol=1e-4)


@pytest.mark.parametrize(
    ("name", "bound"),
    [("spherical-pendulum", 1.2e-2), ("hanging-rope", 2e-2), ("cloth-3d", 6e-2)],
    ids=["3-D-tree", "second-pin", "3-D-loops"],
)
def test_rod_bodies_follow_the_dae_truth_at_first_order(engine, name, bound):
    model = make_scenario(name).model
    errors = []
    for k in (1, 4):  # dt = 1/240 s and 1/960 s, sampled on the same 1/240 s grid
        tr = engine.simulate(model, 1 / (240 * k), 120 * k, record_every=k)
        ref = DaeEngine().simulate(model, 1 / (240 * k), 120 * k, record_every=k)
        errors.append(float(np.abs(tr.positions - ref.positions).max()))
    # measured over 0.5 s at 1/240 s: 5.8e-3, 9.3e-3, 2.9e-2 (margin 2x); Bullet's
    # semi-implicit Euler is first order: 4x finer cut them 4.1x, 16x, 5.2x (bound 3x)
    assert errors[0] < bound
    assert errors[1] < errors[0] / 3
