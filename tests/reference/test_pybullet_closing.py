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
from reference.pybullet_engine import MAX_BALL_LINKS, MAX_FORCE, PybulletEngine, build_multibody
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
    # one tree from each pin, closed by one rod where they meet
    assert (tr.settings["multibodies"], tr.settings["closing_rods"]) == (2, 1)
    shape = hanging_shape(model)
    # at rest the rods hold to rounding (strain measured 1e-10 in the last second); what
    # is left is the swing drag 2 / s has not yet damped, e^(-drag t / 2) = 4.5e-5 of a
    # few cm: the shape is measured 1.17e-6 m off; bound 4x
    assert np.abs(tr.positions[-1] - shape).max() < 5e-6
    assert model.strain(tr.positions[-240:]).max() < 1e-8


@pytest.mark.parametrize(("erp", "bound"), [(0.8, 1.7e-2), (0.2, 6e-2)], ids=["0.8", "0.2"])
def test_erp_sets_how_far_the_closing_rod_gives(engine, erp, bound):
    model, steps = hanging_rope()
    strain = model.strain(engine.simulate(model, 1 / 240, steps, erp=erp).positions).max()
    # the largest stretch comes in the first fall: measured 8.34e-3 at erp 0.8, 2.88e-2 at
    # pybullet's default 0.2 (0 lets it stretch 40 %); bound 2x
    assert strain < bound
    if erp == 0.2:
        assert strain > 2.5 * model.strain(engine.simulate(model, 1 / 240, steps).positions).max()


def test_iterations_hold_the_3d_cloth(engine):
    scen = make_scenario("cloth-3d")
    steps = round(scen.duration / scen.dt)
    strain = {
        it: scen.model.strain(engine.simulate(scen.model, scen.dt, steps, iterations=it).positions)
        for it in (50, 200)
    }
    # 26 closing rods in a falling sheet: at 50 iterations the solve loses them (866 %),
    # at the default 200 it holds them to 1.78e-2 (more change nothing); bound 1.5x
    assert strain[50].max() > 1.0
    assert strain[200].max() < 2.7e-2
    # 4 substeps over the first half second, where the 200-iteration run's strain has
    # reached most of its peak: measured 9.4e-4 (the whole second: the same); bound 2x
    four = engine.simulate(scen.model, scen.dt, steps // 2, substeps=4).positions
    assert scen.model.strain(four).max() < 2e-3


def test_a_heavy_rope_is_held_only_with_max_force_raised(engine):
    model, steps = hanging_rope(mass=1000.0)  # tension ~ 1e4 N
    tr = engine.simulate(model, 1 / 240, steps)
    c = engine.client.api
    assert c.getConstraintInfo(tr.info["constraints"][0])[10] == MAX_FORCE
    # strain is mass-independent with the limit lifted: 1e-10 at rest, as the light rope
    assert model.strain(tr.positions[-240:]).max() < 1e-8
    engine.client.reset(1 / 240, 200, np.array([0.0, 0.0, -9.81]), erp=0.8)
    mb = build_multibody(c, model, skeleton_of(model))
    for con in mb.constraints:
        c.changeConstraint(con, maxForce=500.0)  # pybullet's default
    for _ in range(240):
        c.stepSimulation()
    ends = [c.getLinkState(*mb.rods[0], computeForwardKinematics=1)[0]]
    tip = int(skeleton_of(model).tip[0])
    ends.append(c.getLinkState(*mb.bobs[list(mb.moving).index(tip)], computeForwardKinematics=1)[0])
    # the trap: 500 N cannot hold 1000 kg, the rope parts where the rod closes it (0.25 m)
    assert np.linalg.norm(np.subtract(*ends)) > 0.1


def test_particle_masses_are_shared_among_bob_and_rod_tips(engine):
    model = make_scenario("cloth").model
    tr = engine.simulate(model, 1 / 240, 0)
    c = engine.client.api
    skeleton = skeleton_of(model)
    at = np.zeros(model.particle_count)
    links = [*tr.info["bobs"], *tr.info["rods"]]
    for particle, link in zip([*skeleton.moving, *skeleton.tip], links, strict=True):
        at[particle] += c.getDynamicsInfo(*link)[0]
    moving = ~model.pinned
    # every moving particle's point mass is the sum of what sits on it
    np.testing.assert_allclose(at[moving], model.masses[moving], rtol=1e-12)


def test_cloth_keeps_a_small_strain(engine):
    scen = make_scenario("cloth")
    steps = round(scen.duration / scen.dt)
    strain = scen.model.strain(engine.simulate(scen.model, scen.dt, steps).positions).max()
    # two trees and 26 closing rods, solved together: measured 1.03e-3 over the 2 s at
    # 1/240 s; 2x
    assert strain < 2e-3
    sub = engine.simulate(scen.model, scen.dt, steps, substeps=4).positions
    # 4 substeps cut it to 9.2e-5 (11x): a point-to-point gives way by ~ its step squared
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


def test_the_ball_joint_cap_is_per_multibody(engine):
    # the 3-D cloth needs 60 ball-joint links, beyond the 40 one multibody's state holds;
    # a tree from each of its two pins carries about half (the rods go to the smaller)
    model = make_scenario("cloth-3d").model
    tr = engine.simulate(model, 1 / 240, 1)
    counts = [
        sum(b == body for b, _ in tr.info["bobs"] + tr.info["rods"]) for body in tr.info["bodies"]
    ]
    assert sum(counts) == 60 and len(counts) == 2 and max(counts) <= MAX_BALL_LINKS
    # every link reads back where the model put it (rounding only)
    assert tr.info["initial_position_error"] < 1e-12
