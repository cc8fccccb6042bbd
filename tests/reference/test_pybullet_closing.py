"""pybullet multibody with closing rods: a second pin and loops as point-to-point
constraints on rod links (the hanging rope, the cloth), their softness, the mass shares,
and the point-to-point's maxForce trap."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import verlet
from experiments.scenarios import make_scenario
from reference.closed_forms import hanging_shape
from reference.pybullet_engine import MAX_FORCE, PybulletEngine, build_multibody
from reference.topology import skeleton_of

ENGINE_TYPE = PybulletEngine  # the module's `engine` fixture (conftest)


def hanging_rope(mass: float = 1.0) -> tuple[verlet.Model, int]:
    """The hanging-rope scenario's model (21 particles, 0.05 m links, drag 2 / s) of a
    total ``mass`` [kg], and its step count (10 s at 1/240 s)."""
    scen = make_scenario("hanging-rope", {"mass": mass})
    return scen.model, round(scen.duration / scen.dt)


def test_hanging_rope_settles_to_its_closed_form_shape(engine):
    model, steps = hanging_rope()
    tr = engine.simulate(model, 1 / 240, steps)
    assert tr.settings["closing_rods"] == 1  # the link onto the second pin
    shape = hanging_shape(model)
    # at rest the shape is set by the point-to-point's residual stretch, measured 1.6e-5
    # of a 0.05 m link in the last second (8e-7 m); the shape is 1.42e-6 m off; bound 3.5x
    assert np.abs(tr.positions[-1] - shape).max() < 5e-6
    assert model.strain(tr.positions[-240:]).max() < 5e-5  # measured 1.58e-5, 3x


@pytest.mark.parametrize(("erp", "bound"), [(0.8, 1e-2), (0.2, 3.5e-2)], ids=["0.8", "0.2"])
def test_erp_sets_how_far_the_closing_rod_gives(engine, erp, bound):
    model, steps = hanging_rope()
    strain = model.strain(engine.simulate(model, 1 / 240, steps, erp=erp).positions).max()
    # the largest stretch comes in the first fall: measured 5.02e-3 at erp 0.8, 1.73e-2 at
    # pybullet's default 0.2 (0 lets it stretch 31 %); bound 2x
    assert strain < bound
    if erp == 0.2:
        assert strain > 2.5 * model.strain(engine.simulate(model, 1 / 240, steps).positions).max()


def test_iterations_beyond_the_default_change_little(engine):
    model, steps = hanging_rope()
    few = model.strain(engine.simulate(model, 1 / 240, steps, iterations=10).positions)
    default = model.strain(engine.simulate(model, 1 / 240, steps).positions)
    many = model.strain(engine.simulate(model, 1 / 240, steps, iterations=200).positions)
    # one closing rod: 10 iterations leave 6.9e-4 of strain at rest, 50 converge (1.58e-5,
    # and 200 give the same to 1e-9)
    assert few[-240:].max() > 10 * default[-240:].max()
    np.testing.assert_allclose(many, default, rtol=0, atol=1e-9)


def test_a_heavy_rope_is_held_only_with_max_force_raised(engine):
    model, steps = hanging_rope(mass=1000.0)  # tension ~ 1e4 N at the pins
    tr = engine.simulate(model, 1 / 240, steps)
    c = engine.client.api
    assert c.getConstraintInfo(tr.info["constraints"][0])[10] == MAX_FORCE
    # strain is mass-independent with the limit lifted: the same 1.6e-5 at rest (3x)
    assert model.strain(tr.positions[-240:]).max() < 5e-5
    engine.client.reset(1 / 240, 50, np.array([0.0, 0.0, -9.81]), erp=0.8)
    mb = build_multibody(c, model, skeleton_of(model))
    for con in mb.constraints:
        c.changeConstraint(con, maxForce=500.0)  # pybullet's default
    for _ in range(240):
        c.stepSimulation()
    bob = np.array(c.getLinkState(mb.body, mb.rods[0], computeForwardKinematics=1)[0])
    # the trap: 500 N cannot hold 1000 kg, the rod's tip falls off the second pin
    assert np.linalg.norm(bob[::2] - model.positions[-1]) > 0.1


def test_particle_masses_are_shared_among_bob_and_rod_tips(engine):
    model = make_scenario("cloth").model
    tr = engine.simulate(model, 1 / 240, 0)
    c, body = engine.client.api, tr.info["body"]
    skeleton = skeleton_of(model)
    at = np.zeros(model.particle_count)
    links = [*tr.info["bobs"], *tr.info["rods"]]
    for particle, link in zip([*skeleton.tree.order, *skeleton.tip], links, strict=True):
        at[particle] += c.getDynamicsInfo(body, link)[0]
    moving = ~model.pinned
    # every moving particle's point mass is the sum of what sits on it
    np.testing.assert_allclose(at[moving], model.masses[moving], rtol=1e-12)


def test_cloth_keeps_a_small_strain(engine):
    scen = make_scenario("cloth")
    steps = round(scen.duration / scen.dt)
    strain = scen.model.strain(engine.simulate(scen.model, scen.dt, steps).positions).max()
    # 26 closing rods, solved together: measured 3.33e-3 over the 2 s at 1/240 s; 2x
    assert strain < 7e-3
    sub = engine.simulate(scen.model, scen.dt, steps, substeps=4).positions
    # 4 substeps cut it to 3.67e-4 (9x): a point-to-point gives way by ~ its step squared
    assert scen.model.strain(sub).max() < strain / 4


def test_turned_3d_hanging_rope_settles_to_the_turned_shape(engine):
    model, steps = hanging_rope()
    turn = Rotation.from_rotvec([0.3, -0.7, 0.4])

    def up(v: np.ndarray) -> np.ndarray:
        return turn.apply(np.insert(v, 1, 0.0, axis=-1))

    turned = verlet.Model(
        positions=up(model.positions),
        masses=model.masses,
        i=model.i,
        j=model.j,
        rest=model.rest,
        gravity=up(model.gravity),
        drag=model.drag,
    )
    tr = engine.simulate(turned, 1 / 240, steps)
    assert tr.settings["joints"] == "spherical"
    # ball joints and the point-to-point in 3-D: the same bound as the planar rope's
    assert np.abs(tr.positions[-1] - up(hanging_shape(model))).max() < 5e-6
