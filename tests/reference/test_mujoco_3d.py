"""The MuJoCo adapter in 3-D: ball joints, their quaternion state and its readout."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import verlet
from reference.engine import validate_settings
from reference.mujoco_engine import MujocoEngine
from tests.reference.helpers import G, period_from_crossings

ENGINE = MujocoEngine()

# the plane a planar model is laid into: spanned by (cos 0.7, sin 0.7, 0) and z, so the
# ball joints turn about an axis off MuJoCo's own (a hinge's (0, -1, 0) would hide errors)
ACROSS = np.array([np.cos(0.7), np.sin(0.7), 0.0])
UP = np.array([0.0, 0.0, 1.0])
NORMAL = np.cross(ACROSS, UP)


def laid_in_plane(vectors: np.ndarray) -> np.ndarray:
    """Planar (..., 2) vectors (x, y up) as 3-D ones (..., 3) in the tilted vertical plane."""
    return vectors[..., :1] * ACROSS + vectors[..., 1:2] * UP


def in_3d(planar: verlet.Model) -> verlet.Model:
    """``planar`` laid into the tilted vertical plane: the same system in 3-D."""
    return verlet.Model(
        positions=laid_in_plane(planar.positions),
        velocities=laid_in_plane(planar.velocities),
        masses=planar.masses,
        i=planar.i,
        j=planar.j,
        wind=laid_in_plane(planar.wind),
        drag=planar.drag,
        name=planar.name,
    )


def random_tree() -> verlet.Model:
    """A 3-D tree (0-1, 1-2, 1-3, 2-4, 4-5) in random directions, spinning (seed 3)."""
    rng = np.random.default_rng(3)
    parent = {1: 0, 2: 1, 3: 1, 4: 2, 5: 4}
    lengths = {1: 0.5, 2: 0.3, 3: 0.4, 4: 0.2, 5: 0.25}
    pos, vel = np.zeros((6, 3)), np.zeros((6, 3))
    for k in range(1, 6):
        u = rng.normal(size=3)
        arm = lengths[k] * u / np.linalg.norm(u)
        pos[k] = pos[parent[k]] + arm
        vel[k] = vel[parent[k]] + np.cross(rng.normal(size=3) * 2, arm)
    return verlet.Model(
        positions=pos,
        velocities=vel,
        masses=[np.inf, 1.0, 0.5, 0.7, 0.2, 0.3],
        i=[0, 1, 1, 2, 4],
        j=[1, 2, 3, 4, 5],
        name="tree-3d",
    )


def conical(polar_deg: float, length: float = 1.0) -> tuple[verlet.Model, float]:
    """A conical pendulum at ``polar_deg`` from straight down, moving on its circle at the
    closed-form angular speed w = sqrt(g / (L cos a)); returns the model and w [rad/s]."""
    a = np.radians(polar_deg)
    w = np.sqrt(G / (length * np.cos(a)))
    model = verlet.Model(
        positions=[[0, 0, 0], [length * np.sin(a), 0, -length * np.cos(a)]],
        velocities=[[0, 0, 0], [0, w * length * np.sin(a), 0]],
        masses=[np.inf, 1.0],
        i=[0],
        j=[1],
        name="conical-pendulum",
    )
    return model, float(w)


PLANAR = {
    "pendulum-60deg": (verlet.chain([np.radians(60)], 1.0, 1.0), 2400),
    "chain3-spinning": (
        verlet.chain(
            [1.0, 0.2, -0.5], [0.4, 0.3, 0.3], [0.5, 0.3, 0.2], angular_velocities=[1, -2, 3]
        ),
        240,
    ),
}


@pytest.mark.parametrize("name", list(PLANAR), ids=list(PLANAR))
@pytest.mark.parametrize("integrator", ["rk4", "euler"], ids=["rk4", "euler"])
def test_motion_released_in_a_plane_stays_in_it_and_matches_the_planar_run(name, integrator):
    planar, steps = PLANAR[name]
    # the same bob inertia for both (the default differs: 1e-12 on hinges, 1e-9 on balls)
    same = {"integrator": integrator, "inertia": 1e-9}
    flat = ENGINE.simulate(planar, 1 / 240, steps, **same)
    solid = ENGINE.simulate(in_3d(planar), 1 / 240, steps, **same)
    assert solid.settings["joints"].startswith("ball joints")
    # The same ODE and the same integrator stages (a rotation about a fixed axis: the ball
    # quaternion's exponential map adds angles as the hinge does): only round-off differs,
    # amplified by the chain's chaos. Measured off the plane / off the planar run: 5.6e-14
    # / 4.3e-14 m (pendulum, 10 s), 1.2e-10 / 9.0e-11 m (chain, Euler, 1 s); bound ~40x.
    bound = 1e-12 if name.startswith("pendulum") else 5e-9
    assert np.abs(solid.positions @ NORMAL).max() < bound
    assert np.abs(solid.positions - laid_in_plane(flat.positions)).max() < bound
    assert np.abs(solid.velocities - laid_in_plane(flat.velocities)).max() < 10 * bound


def test_wind_and_drag_act_in_3d_as_in_the_plane():
    base = PLANAR["chain3-spinning"][0]
    planar = verlet.Model(
        positions=base.positions,
        velocities=base.velocities,
        masses=base.masses,
        i=base.i,
        j=base.j,
        wind=(0.6, 0.2),
        drag=0.8,
    )
    flat = ENGINE.simulate(planar, 1 / 240, 1200, inertia=1e-9)  # as the 3-D default
    solid = ENGINE.simulate(in_3d(planar), 1 / 240, 1200, inertia=1e-9)
    # wind and drag enter through xfrc_applied in MuJoCo's axes in both; the planar run
    # is checked against DOP853 in test_mujoco. Round-off only (damped: no chaotic growth):
    # measured 2.8e-13 m over 5 s, bound ~40x.
    assert np.abs(solid.positions - laid_in_plane(flat.positions)).max() < 1e-11
    assert "every force evaluation" in solid.settings["drag"]


@pytest.mark.parametrize("polar_deg", [30.0, 60.0], ids=["polar-30deg", "polar-60deg"])
def test_conical_pendulum_keeps_its_polar_angle_and_period(polar_deg):
    model, w = conical(polar_deg)
    # inertia 1e-12: the bob's spin (I / (m L^2)) moves w by that share
    traj = ENGINE.simulate(model, 1 / 240, 2400, inertia=1e-12)
    bob = traj.positions[:, 1]
    polar = np.arccos(-bob[:, 2] / np.linalg.norm(bob, axis=1))
    # RK4 at 1/240 s (order 4, w dt ~ 0.015): measured deviation 5.4e-11 (30 deg),
    # 3.7e-10 rad (60 deg) over 10 s; bound 10x the worst.
    assert np.abs(polar - np.radians(polar_deg)).max() < 4e-9
    period = period_from_crossings(traj.times, bob[:, 0])
    # the closed-form period 2 pi / w; measured rate error -2.1e-10 .. -7.8e-11 (a fit of
    # the azimuth), the crossings' linear interpolation adds (w dt)^2 / 8 ~ 3e-5 of a step
    assert period == pytest.approx(2 * np.pi / w, rel=1e-7)
    assert model.strain(traj.positions).max() < 1e-12  # reduced coordinates: a rigid rod


@pytest.mark.parametrize(
    ("make", "dt", "bound"),
    [(lambda: conical(60.0)[0], 1 / 240, 1e-9), (random_tree, 1 / 960, 4e-5)],
    ids=["conical-60deg", "random-3d-tree"],
)
def test_rk4_energy_drift_shrinks_with_its_order(make, dt, bound):
    model = make()
    drift = []
    for h in (dt, dt / 2):
        traj = ENGINE.simulate(model, h, round(2.0 / h), inertia=1e-12)
        energy = model.energy(traj.positions, traj.velocities)
        drift.append(np.abs(energy - energy[0]).max() / abs(energy[0]))
    # RK4 is fourth order: halving dt cuts the drift 2^4 = 16x once asymptotic, a quarter
    # less allowed (measured 32x on the conical pendulum, 15.5x on the fast-spinning tree).
    assert drift[0] / drift[1] > 12
    # measured over 2 s: 4.7e-11 (conical, 1/240 s), 4.3e-6 (tree, 1/960 s); bound ~10x
    assert drift[0] < bound


def test_readout_is_mujocos_own_kinematics():
    """The quaternion readout equals MuJoCo's xipos and body velocities on the same state."""
    model = random_tree()
    dt, steps = 1 / 480, 200
    traj = ENGINE.simulate(model, dt, steps, inertia=1e-12)
    setup = ENGINE.setup(
        model, dt, validate_settings(ENGINE.name, ENGINE.settings_spec, {"inertia": 1e-12})
    )
    m, d = setup.mjmodel, setup.mjdata
    particles = setup.layout.particles
    frame = np.zeros(6)
    worst_x = worst_v = 0.0
    for s in range(1, steps + 1):
        mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)  # refresh the derived quantities of the stepped state
        for b in range(1, m.nbody):
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, b, frame, 0)
            v = frame[3:] + np.cross(frame[:3], d.xipos[b] - d.xpos[b])  # at the bob
            worst_v = max(worst_v, np.abs(traj.velocities[s, particles[b - 1]] - v).max())
        worst_x = max(worst_x, np.abs(traj.positions[s, particles] - d.xipos[1:]).max())
    # the same state through other arithmetic (scipy rotations against MuJoCo's own):
    # round-off, measured 1.2e-15 m and 1.1e-14 m/s over 200 steps
    assert worst_x < 1e-13 and worst_v < 1e-12
    np.testing.assert_allclose(traj.positions[0], model.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.velocities[0], model.velocities, rtol=0, atol=1e-12)


def test_a_link_pointing_straight_up_starts_where_the_model_is():
    # the smallest rotation from -z to +z is not unique: the pose turns by pi about x
    model = verlet.Model(
        positions=[[0, 0, 0], [0, 0, 1.0], [0.3, 0, 1.0]],
        velocities=[[0, 0, 0], [0.5, 0, 0], [0.5, 0.2, 0]],
        masses=[np.inf, 1.0, 1.0],
        i=[0, 1],
        j=[1, 2],
    )
    traj = ENGINE.simulate(model, 1 / 240, 2)
    # the model mapped into MuJoCo's joints and back: round-off
    np.testing.assert_allclose(traj.positions[0], model.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.velocities[0], model.velocities, rtol=0, atol=1e-12)


def dumbbell(dim: int) -> tuple[verlet.Model, np.ndarray, float]:
    """Two particles (1 and 3 kg) on a 0.4 m rod, thrown up while spinning about their
    centre of mass at 5 rad/s (in the vertical plane; in 3-D about a tilted axis). Returns
    the model, the centre of mass's launch velocity (dim,) and the spin [rad/s]."""
    masses, spin, launch = np.array([1.0, 3.0]), 5.0, np.array([0.4, 0.0, 3.0])
    rod = (
        np.array([0.3, 0.0, 0.4 * np.sqrt(1 - 0.75**2)]) if dim == 2 else np.array([0.2, 0.3, 0.1])
    )
    rod *= 0.4 / np.linalg.norm(rod)
    axis = np.array([0.0, -1.0, 0.0]) if dim == 2 else np.cross(rod, [0.0, 0.0, 1.0])
    axis /= np.linalg.norm(axis)
    share = masses[::-1] / masses.sum()  # each particle's distance from the centre, per rod
    arms = np.stack([-share[0] * rod, share[1] * rod])
    vel = launch + spin * np.cross(axis, arms)
    pick = [0, 2] if dim == 2 else [0, 1, 2]
    model = verlet.Model(
        positions=(arms + np.array([0.0, 0.0, 1.0]))[:, pick],
        velocities=vel[:, pick],
        masses=masses,
        i=[0],
        j=[1],
    )
    return model, launch[pick], spin


@pytest.mark.parametrize("dim", [2, 3], ids=["planar", "3d"])
def test_a_free_body_flies_its_parabola_and_keeps_its_spin(dim):
    model, launch, spin = dumbbell(dim)
    traj = ENGINE.simulate(model, 1 / 240, 480, inertia=1e-12)
    assert "1 free roots on slide joints" in traj.settings["joints"]
    t = traj.times[:, None]
    weights = model.masses / model.masses.sum()
    centre = np.einsum("p,kpd->kd", weights, traj.positions)
    start = weights @ model.positions
    # no net force but gravity: the centre of mass flies a parabola; the reduced
    # coordinates hold it only to RK4's error in the rod's angle (fourth order: measured
    # 2.2e-10 planar, 1.9e-10 m 3-D over 2 s, 16x less at half the step); bound 5x
    parabola = start + launch * t + 0.5 * model.gravity * t**2
    np.testing.assert_allclose(centre, parabola, rtol=0, atol=1e-9)
    rod = traj.positions[:, 1] - traj.positions[:, 0]
    rate = traj.velocities[:, 1] - traj.velocities[:, 0]
    turning = (
        np.linalg.norm(
            np.cross(rod, rate)
            if dim == 3
            else rod[:, :1] * rate[:, 1:] - rod[:, 1:] * rate[:, :1],
            axis=-1,
        )
        / 0.4**2
    )
    # no torque about the centre: the spin is conserved, and RK4 keeps it to round-off
    # here (measured 7e-15 relative)
    np.testing.assert_allclose(turning, spin, rtol=1e-12)
    assert model.strain(traj.positions).max() < 1e-12
