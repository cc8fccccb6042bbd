"""The MuJoCo adapter on models that are not one tree: second pins and loops held by
tendon equalities, how soft those are, and the traps on the way."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import verlet
from experiments.scenarios import cloth, cloth_3d, hanging_rope
from reference import mujoco_engine
from reference.closed_forms import hanging_shape
from reference.mujoco_build import build_spec, hold_loop_lengths, layout_of
from reference.mujoco_engine import MujocoEngine, eq_timeconst
from reference.mujoco_state import start_pose
from tests.reference.helpers import (
    SOFTNESS,
    assert_free_spring_oscillates,
    assert_spring_bobs,
    full_settings,
    rope_tensions,
)

ENGINE = MujocoEngine()
DT = 1 / 240
# these tests are of the tendon equalities of the world build (pins = world: the pins are
# the trees' roots); the connect build's are in test_mujoco_pins.py
WORLD = {"pins": "world"}
SETTLED_SETTINGS = WORLD  # the `settled` fixture's runs


def test_a_rope_between_two_pins_is_two_chains_and_one_loop():
    model = hanging_rope().model
    forest = ENGINE.forest(model)
    # breadth-first from both pins: chains of 10 and 9 links meet in the middle
    assert len(forest.order) == 19 and forest.loops.tolist() == [10]
    setup = ENGINE.setup(model, DT, full_settings(ENGINE, **WORLD))
    assert (setup.mjmodel.neq, setup.mjmodel.ntendon) == (1, 1)
    assert setup.mjmodel.eq_type[0] == mujoco.mjtEq.mjEQ_TENDON


@pytest.mark.parametrize("run", list(SOFTNESS))
def test_hanging_rope_settles_to_the_closed_form_shape(settled, run):
    model, runs = settled
    _, traj = runs[run]
    shape = hanging_shape(model)
    loop = int(ENGINE.forest(model).loops[0])
    end = traj.positions[-1]
    stretch = np.linalg.norm(end[model.j[loop]] - end[model.i[loop]]) - model.rest[loop]
    # The tree links are rigid (round-off); the only give is the loop's soft stretch, and
    # letting a hanging rope out by d moves no particle by more than d (measured 0.66 d,
    # on both settings: 2.8e-7 and 8.0e-4 m).
    tree = ENGINE.forest(model).constraint
    assert model.strain(traj.positions)[:, tree].max() < 1e-12
    assert np.abs(end - shape).max() < stretch
    assert np.abs(traj.velocities[-1]).max() < 1e-6  # it has settled (measured 9e-9 m/s)


@pytest.mark.parametrize("run", list(SOFTNESS))
def test_static_stretch_is_the_soft_constraint_law(settled, run):
    """At rest MuJoCo's soft equality holds K d r = -R f with K = 1 / (d tc zeta)^2 and
    R = (1 - d) / d * invweight0: a stretch r = (1 - d) tc^2 zeta^2 invweight0 T."""
    model, runs = settled
    overrides, traj = runs[run]
    full = full_settings(ENGINE, **overrides, **WORLD)
    loop = int(ENGINE.forest(model).loops[0])
    end = traj.positions[-1]
    stretch = np.linalg.norm(end[model.j[loop]] - end[model.i[loop]]) - model.rest[loop]
    setup = ENGINE.setup(model, DT, full)
    tension = rope_tensions(model, hanging_shape(model))[loop]
    law = (
        (1 - full["eq_impedance"])
        * eq_timeconst(DT, full) ** 2
        * full["eq_dampratio"] ** 2
        * setup.mjmodel.tendon_invweight0[0]
        * tension
    )
    # the tension from the rigid closed form, the rope sagging by its stretch (strain
    # 8.5e-6 and 2.4e-2) moves it by about that share; measured within 1e-8 of the law
    # with MuJoCo's own force; 3 % covers the softer rope's changed shape
    assert stretch == pytest.approx(law, rel=0.03)


@pytest.mark.parametrize(
    ("make", "substeps", "bound"),
    [
        (cloth, 1, 4e-3),
        (cloth, 4, 3e-4),
        (cloth_3d, 1, 0.1),
        (cloth_3d, 4, 1.2e-2),
    ],
    ids=["cloth", "cloth-4-substeps", "cloth-3d", "cloth-3d-4-substeps"],
)
def test_cloth_holds_its_constraints(make, substeps, bound):
    scenario = make()
    model = scenario.model
    traj = ENGINE.simulate(model, DT, round(scenario.duration / DT), substeps=substeps, **WORLD)
    assert traj.blew_up_at is None
    strain = model.strain(traj.positions)
    forest = ENGINE.forest(model)
    assert len(forest.loops) == 26  # 60 links, 34 free particles
    assert strain[:, forest.constraint].max() < 1e-12  # the spanning trees: rigid
    # the loops' strain, measured at the stiff defaults (tc = 2 timesteps, d = 0.9999):
    # 2.7e-3 / 2.0e-4 (cloth, 2 s), 7.3e-2 / 7.9e-3 (cloth-3d falling, 1 s); bound ~1.5x
    assert strain.max() < bound


@pytest.mark.parametrize("make", [hanging_rope, cloth], ids=["hanging-rope", "cloth"])
def test_loop_strain_falls_with_the_timestep_squared(make):
    scenario = make()
    model = scenario.model
    steps = round(min(scenario.duration, 2.0) / DT)
    worst = [
        model.strain(ENGINE.simulate(model, DT, steps, substeps=s, **WORLD).positions).max()
        for s in (2, 4)
    ]
    # tc = 2 timesteps makes the equality a spring of stiffness ~ 1 / tc^2: halving the
    # timestep quarters the strain (measured 3.8x rope, 3.8x cloth); +-25 %
    assert 3.0 < worst[0] / worst[1] < 5.0


def test_refsafe_would_raise_a_small_time_constant():
    model = hanging_rope().model
    layout = layout_of(ENGINE.forest(model))
    pose = start_pose(model, layout.parent_particle, layout.particles, layout.parent_link)

    def raw(timeconst: float) -> np.ndarray:
        """qpos after 0.5 s of a spec with refsafe left on (MuJoCo's default)."""
        spec = build_spec(
            model,
            layout,
            timestep=DT,
            integrator="rk4",
            inertia=1e-9,
            iterations=100,
            energy=False,
            pose=pose,
            solref=(timeconst, 1.0),
            solimp=(0.99, 0.99, 0.001, 0.5, 2.0),
        )
        m = spec.compile()
        d = mujoco.MjData(m)
        mujoco.mj_step(m, d, 120)
        return d.qpos.copy()

    # MuJoCo silently uses 2 timesteps for anything below: the same run to the bit
    np.testing.assert_array_equal(raw(DT / 2), raw(2 * DT))
    stiff = ENGINE.simulate(model, DT, 240, eq_timeconst=DT / 2, eq_impedance=0.99, **WORLD)
    safe = ENGINE.simulate(model, DT, 240, eq_impedance=0.99, **WORLD)
    assert "refsafe off" in stiff.settings["loops"] and "refsafe on" in safe.settings["loops"]
    assert stiff.settings["eq_timeconst"] == DT / 2
    # the adapter switches refsafe off, so the setting holds: a stiffer loop (measured max
    # strain 7.1e-3 against 4.7e-2 in the first second; bound 2x)
    assert model.strain(stiff.positions).max() < 0.5 * model.strain(safe.positions).max()


def test_chunked_rollout_carries_the_solver_warmstart(monkeypatch):
    model = hanging_rope().model
    whole = ENGINE.simulate(model, DT, 600, **WORLD)
    monkeypatch.setattr(mujoco_engine, "CHUNK_BYTES", 4096)  # a rollout call per 12 steps
    chunked = ENGINE.simulate(model, DT, 600, **WORLD)
    # each chunk starts from the last one's qacc_warmstart: the same steps, to the bit
    np.testing.assert_array_equal(chunked.positions, whole.positions)
    rollout = mujoco_engine.rollout.rollout

    def cold(*args, initial_warmstart=None, **kwargs):
        return rollout(*args, **kwargs)  # the rollout's default: qacc_warmstart zeroed

    monkeypatch.setattr(mujoco_engine.rollout, "rollout", cold)
    restarted = ENGINE.simulate(model, DT, 600, **WORLD)
    # a cold start of the Newton solver at every chunk moves the result (round-off in
    # size here, measured 1.1e-13 m over 10 s, but not the same run)
    assert np.abs(restarted.positions - whole.positions).max() > 0


def test_tendon_equality_holds_its_length_relative_to_qpos0():
    model = hanging_rope().model
    layout = layout_of(ENGINE.forest(model))
    # a bare model's qpos0 hangs every link straight down: the loop's two bobs are then
    # 0.80 m apart (each below its own pin), not its 0.05 m rest length
    spec = build_spec(
        model, layout, timestep=DT, integrator="rk4", inertia=1e-9, iterations=100, energy=False
    )
    m = spec.compile()
    assert abs(m.tendon_length0[0] - model.rest[layout.loops[0]]) > 0.1
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert d.efc_pos[0] == pytest.approx(0.0, abs=1e-15)  # it would hold 0.80 m
    hold_loop_lengths(m, model, layout)
    mujoco.mj_forward(m, d)
    assert d.efc_pos[0] == pytest.approx(m.tendon_length0[0] - model.rest[layout.loops[0]])
    # the adapter builds the bodies in the t = 0 pose: qpos0 is the start, the offset 0
    setup = ENGINE.setup(model, DT, full_settings(ENGINE, **WORLD))
    assert setup.mjmodel.tendon_length0[0] == pytest.approx(model.rest[10], rel=1e-12)
    assert abs(setup.mjmodel.eq_data[0, 0]) < 1e-15
    assert abs(setup.mjdata.efc_pos[0]) < 1e-15


def test_mujocos_distance_equality_is_gone():
    # mjEQ_DISTANCE is still in the enum, but was removed in MuJoCo 2.2.2: a spatial
    # tendon with a tendon equality is the distance constraint
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(name="b", pos=[0, 0, -1])
    body.add_joint(type=mujoco.mjtJoint.mjJNT_BALL)
    body.explicitinertial, body.mass, body.inertia = True, 1.0, [1e-3] * 3
    spec.add_equality(type=mujoco.mjtEq.mjEQ_DISTANCE)
    with pytest.raises(ValueError, match="invalid type in equality constraint"):
        spec.compile()


@pytest.mark.parametrize("plane", ["xy", "xz"], ids=["planar", "3d"])
def test_a_net_without_pins_falls_from_a_free_root(plane):
    model = verlet.grid(3, 3, 0.1, 0.1, plane=plane)
    traj = ENGINE.simulate(model, DT, 240)
    assert "1 free roots on slide joints" in traj.settings["joints"]
    assert "4 tendon equalities" in traj.settings["loops"]  # 12 links, 8 in the tree
    t = traj.times[:, None, None]
    # at rest and uniformly accelerated, no link pulls: every particle falls as g t^2 / 2,
    # which RK4 integrates exactly (measured 1.9e-14 m over 1 s)
    np.testing.assert_allclose(
        traj.positions, model.positions + 0.5 * model.gravity * t**2, rtol=0, atol=1e-12
    )


@pytest.mark.parametrize("dim", [2, 3], ids=["planar", "3d"])
def test_a_compliant_constraint_is_a_spring_of_its_stiffness(dim):
    assert_spring_bobs(ENGINE, dim)


def test_a_spring_between_free_particles_oscillates_about_their_falling_centre():
    assert_free_spring_oscillates(ENGINE)
