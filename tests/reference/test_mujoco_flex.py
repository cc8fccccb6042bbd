"""The mujoco-flex engine: the model as one MuJoCo flex under its edge equality."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import verlet
from experiments.scenarios import cloth, cloth_3d, hanging_rope
from reference.closed_forms import hanging_shape, pendulum_period
from reference.engine import UnsupportedModel
from reference.mujoco_engine import eq_timeconst
from reference.mujoco_flex_engine import MujocoFlexEngine, flex_xml
from reference.registry import get_engine
from tests.reference.helpers import (
    SOFTNESS,
    G,
    assert_free_spring_oscillates,
    assert_spring_bobs,
    full_settings,
    pendulum,
    period_from_crossings,
    rope_tensions,
    stretched_rod,
)

ENGINE = MujocoFlexEngine()
DT = 1 / 240


def test_registry_gives_the_flex_engine():
    assert isinstance(get_engine("mujoco-flex"), MujocoFlexEngine)


@pytest.mark.parametrize("make", [hanging_rope, cloth, cloth_3d], ids=["rope", "cloth", "cloth-3d"])
def test_the_flex_is_the_model(make):
    model = make().model
    setup = ENGINE.setup(model, DT, full_settings(ENGINE))
    m = setup.mjmodel
    free = np.flatnonzero(~model.pinned)
    # one edge per constraint, at its rest length; one body per free particle (the pins
    # stay on the world), with the particle's mass; one slide joint per model axis
    assert (m.nflex, m.nflexedge, m.neq) == (1, model.constraint_count, 1)
    assert m.eq_type[0] == mujoco.mjtEq.mjEQ_FLEX
    np.testing.assert_array_equal(setup.particles, free)
    np.testing.assert_allclose(m.body_mass[1:], model.masses[free], rtol=1e-15)
    assert m.nv == model.dim * len(free)
    edges = {frozenset(e) for e in np.asarray(m.flex_edge)}
    assert edges == {frozenset((int(a), int(b))) for a, b in zip(model.i, model.j, strict=True)}
    np.testing.assert_allclose(np.sort(m.flexedge_length0), np.sort(model.rest), rtol=1e-12)
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT  # no self-collision


def test_flexcomp_spreads_its_mass_over_every_point():
    model = cloth().model
    raw = mujoco.MjSpec.from_string(flex_xml(model)).compile()
    # flexcomp's default mass 1 over all 36 points, pinned ones included
    np.testing.assert_allclose(raw.body_mass[1:], 1 / 36, rtol=1e-15)
    assert not np.isclose(model.masses[1], 1 / 36)  # 0.36 kg over the 34 free particles
    fixed = ENGINE.setup(model, DT, full_settings(ENGINE)).mjmodel
    np.testing.assert_allclose(fixed.body_mass[1:], model.masses[1], rtol=1e-15)


def test_readout_is_mujocos_own_state():
    model = cloth_3d().model  # 3-D, in a side wind
    traj = ENGINE.simulate(model, DT, 60)
    setup = ENGINE.setup(model, DT, full_settings(ENGINE))
    m, d = setup.mjmodel, setup.mjdata
    d.xfrc_applied[1:, :3] = model.wind
    frame = np.zeros(6)
    for s in range(1, 61):
        mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)  # refresh xipos for the stepped state
        np.testing.assert_array_equal(traj.positions[s, setup.particles], d.xipos[1:])
        for b in range(1, m.nbody):
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, frame, 0)
            np.testing.assert_array_equal(traj.velocities[s, setup.particles[b - 1]], frame[3:])
    np.testing.assert_array_equal(traj.positions[0], model.positions)
    np.testing.assert_array_equal(traj.velocities[0], model.velocities)


@pytest.mark.parametrize("integrator", ["rk4", "euler"], ids=["rk4", "euler"])
def test_ten_degree_period_matches_the_closed_form(integrator):
    traj = ENGINE.simulate(pendulum(10.0), 1e-3, 8000, integrator=integrator)
    period = period_from_crossings(traj.times, traj.positions[:, 1, 0])
    # a soft rod (static stretch 6.8e-8 m at the stiff defaults): measured 7.5e-7 (RK4),
    # -4.7e-8 (Euler); bound 13x the worst, inside the 0.5 % a wrong timestep would break
    assert abs(period / pendulum_period(1.0, G, np.radians(10.0)) - 1) < 1e-5


@pytest.mark.parametrize("run", list(SOFTNESS))
def test_hanging_rope_settles_to_the_closed_form_shape(settled, run):
    model, runs = settled
    _, traj = runs[run]
    end = traj.positions[-1]
    stretch = np.linalg.norm(end[model.j] - end[model.i], axis=1) - model.rest
    # every edge gives: letting a hanging rope out by its total stretch moves no particle
    # by more than that (measured 0.77 and 0.75 of it: 9.1e-6 and 2.4e-2 m)
    assert np.abs(end - hanging_shape(model)).max() < stretch.sum()
    assert np.abs(traj.velocities[-1]).max() < 1e-6  # settled (measured 1.2e-8 m/s)


def test_every_edge_stretches_by_the_soft_constraint_law(settled):
    """r = (1 - d) tc^2 zeta^2 invweight0 T on each edge, as for the tendon equalities."""
    model, runs = settled
    overrides, traj = runs["adapter-defaults"]
    full = full_settings(ENGINE, **overrides)
    end = traj.positions[-1]
    stretch = np.linalg.norm(end[model.j] - end[model.i], axis=1) - model.rest
    m = ENGINE.setup(model, DT, full).mjmodel
    tension = rope_tensions(model, hanging_shape(model))
    law = (
        (1 - full["eq_impedance"])
        * eq_timeconst(DT, full) ** 2
        * full["eq_dampratio"] ** 2
        * m.flexedge_invweight0
        * tension
    )
    # measured within 3.8e-5 of the law (the closed-form tensions of a rigid rope, the
    # edges strained 1.6e-5); 1e-3
    np.testing.assert_allclose(stretch, law, rtol=1e-3)


@pytest.mark.parametrize(
    ("make", "bound"),
    [(cloth, 2e-3), (cloth_3d, 0.1)],
    ids=["cloth", "cloth-3d"],
)
def test_cloth_holds_its_edges(make, bound):
    scenario = make()
    model = scenario.model
    traj = ENGINE.simulate(model, DT, round(scenario.duration / DT))
    assert traj.blew_up_at is None
    # measured at the defaults: 1.2e-3 (cloth, 2 s), 6.6e-2 (cloth-3d falling, 1 s)
    assert model.strain(traj.positions).max() < bound
    assert "60 flex edges" in traj.settings["loops"]


@pytest.mark.parametrize(
    ("model", "reason"),
    [
        (verlet.grid(2, 1, 0.1, 0.1, pinned=[0, 1]), "every particle is pinned"),
        (stretched_rod(), "initial lengths equal to rest"),
    ],
    ids=["all-pinned", "stretched"],
)
def test_unsupported_models_say_why(model, reason):
    assert reason in ENGINE.unsupported_reason(model)
    with pytest.raises(UnsupportedModel, match=reason):
        ENGINE.simulate(model, DT, 1)


def test_a_free_net_falls_freely():
    # no pin: a flex moves as a whole (the tree engine needs a pin to hang links from)
    model = verlet.grid(3, 3, 0.1, 0.1, plane="xz")
    traj = ENGINE.simulate(model, DT, 48)
    fall = traj.positions[:, :, 2] - model.positions[:, 2]
    # at rest and uniformly accelerated, no edge pulls: z = -g t^2 / 2 (RK4 exact on a
    # parabola; round-off only)
    free_fall = np.broadcast_to(-G * traj.times[:, None] ** 2 / 2, fall.shape)
    np.testing.assert_allclose(fall, free_fall, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "model",
    [
        verlet.Model(positions=[[0.2, 1.0]], velocities=[[0.3, 2.0]], masses=[2.0]),
        verlet.Model(
            positions=[[0, 0], [0, -1], [1, 0]],
            velocities=[[0, 0], [0, 0], [0.3, 2.0]],
            masses=[np.inf, 1, 1],
            i=[0],
            j=[1],
        ),
    ],
    ids=["projectile", "pendulum-and-a-loose-particle"],
)
def test_a_particle_on_no_constraint_flies_its_parabola(model):
    traj = ENGINE.simulate(model, DT, 240)
    k = model.particle_count - 1  # the loose particle
    t = traj.times[:, None]
    parabola = model.positions[k] + model.velocities[k] * t + 0.5 * model.gravity * t**2
    # RK4 integrates a constant acceleration exactly: round-off only
    np.testing.assert_allclose(traj.positions[:, k], parabola, rtol=0, atol=1e-12)
    expected = "free particles" if model.constraint_count == 0 else "1 flex edges"
    assert expected in traj.settings["loops"]


def test_flexcomp_drops_a_point_on_no_element():
    raw = mujoco.MjSpec.from_string(
        '<mujoco><worldbody><flexcomp name="f" type="direct" dim="1" dof="2d" '
        'point="0 0 0 1 0 0 2 0 0" element="0 1"><edge equality="true"/></flexcomp>'
        "</worldbody></mujoco>"
    ).compile()
    assert (raw.nbody, raw.nv) == (3, 4)  # point 2 has neither a body nor a dof
    model = verlet.Model(positions=[[0, 0], [1, 0], [2, 0]], masses=[1, 1, 1], i=[0], j=[1])
    setup = ENGINE.setup(model, DT, full_settings(ENGINE))
    assert (setup.mjmodel.nbody, setup.mjmodel.nv) == (4, 6)  # built as a body of its own
    np.testing.assert_array_equal(setup.particles, [0, 1, 2])


@pytest.mark.parametrize(
    ("links", "wind", "drag"),
    [(1, (0.6, 0.2), 0.5), (3, (0.6, 0.2), 0.5), (3, (0.0, 0.0), 0.8)],
    ids=["pendulum-wind-drag", "chain3-wind-drag", "chain3-drag"],
)
def test_wind_and_drag_converge_on_the_rigid_chain(links, wind, drag):
    base = (
        verlet.chain([0.5], 1.0, 1.0)
        if links == 1
        else verlet.chain([1.0, 0.2, -0.5], [0.4, 0.3, 0.3], [0.5, 0.3, 0.2])
    )
    model = verlet.Model(
        positions=base.positions, masses=base.masses, i=base.i, j=base.j, wind=wind, drag=drag
    )
    # the rigid chain: the mujoco engine, checked against DOP853 in test_mujoco
    rigid = get_engine("mujoco").simulate(model, DT, 1200, inertia=1e-12).positions
    off = [
        np.abs(ENGINE.simulate(model, DT, 1200, substeps=s).positions - rigid).max() for s in (1, 4)
    ]
    # the edges' softness (tc = 2 timesteps: stiffness ~ 1 / timestep^2) is all that
    # differs: 4 substeps cut the gap 16x (measured 14.6 .. 16.1); a drag or wind mapped
    # wrong would leave a gap that does not shrink. Gap at 4 substeps measured 5.9e-6
    # (pendulum), 4.2e-4 m (chain); bound ~2.5x
    assert 11 < off[0] / off[1] < 22
    assert off[1] < (1.5e-5 if links == 1 else 1e-3)


@pytest.mark.parametrize("dim", [2, 3], ids=["planar", "3d"])
def test_a_compliant_constraint_is_a_spring_of_its_stiffness(dim):
    assert_spring_bobs(ENGINE, dim)  # a tendon spring, not an edge


def test_a_spring_between_free_particles_oscillates_about_their_falling_centre():
    assert_free_spring_oscillates(ENGINE)


def test_a_flex_vertex_takes_no_joint_damping():
    # the native way to put drag m c on a point mass on slides, refused for flex vertices:
    # drag goes through the passive hook instead (tested above against the rigid chain)
    spec = mujoco.MjSpec.from_string(flex_xml(hanging_rope().model))
    spec.bodies[1].joints[0].damping = [1.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="cannot have joint damping"):
        spec.compile()
    traj = ENGINE.simulate(hanging_rope().model, DT, 2)
    assert "passive hook" in traj.settings["drag"]
