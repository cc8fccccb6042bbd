"""The pymunk adapter: matching the model, and each pymunk trap (ENGINE_NOTES.md section 2)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pymunk
import pytest
from pymunk.batch import BodyFields, Buffer, get_space_bodies
from scipy.integrate import solve_ivp

import verlet
from reference.closed_forms import pendulum_period
from reference.engine import SettingError, UnsupportedModel
from reference.pymunk_engine import DEFAULT_ERROR_BIAS, PymunkEngine, PymunkWorld
from reference.registry import get_engine
from tests.reference.helpers import G, pendulum, period_from_crossings

ENGINE = PymunkEngine()
EPS = np.finfo(float).eps


def free_particle(
    velocity: tuple[float, float] = (0.0, 0.0),
    mass: float = 1.0,
    gravity: float = 0.0,
    drag: float = 0.0,
    wind: tuple[float, float] = (0.0, 0.0),
) -> verlet.Model:
    """One unconstrained particle at the origin."""
    return verlet.Model(
        positions=[[0.0, 0.0]],
        velocities=[velocity],
        masses=[mass],
        gravity=(0.0, -gravity),
        wind=wind,
        drag=drag,
        name="free",
    )


def cloth() -> verlet.Model:
    """A planar 4 x 3 net with two pinned corners and a random initial velocity field."""
    net = verlet.grid(4, 3, 0.1, 0.05, pinned=(0, 3))
    v = np.random.default_rng(7).normal(0.0, 0.3, net.positions.shape)
    return dataclasses.replace(net, velocities=np.where(net.pinned[:, None], 0.0, v))


MODELS = {
    "pendulum": lambda: pendulum(60.0),
    "chain": lambda: verlet.chain(
        [0.3, 0.9, -0.4, 1.2, 0.1],
        0.2,
        [0.1, 0.2, 0.3, 0.2, 0.1],
        angular_velocities=[1.0, -2.0, 0.5, 0.0, 3.0],
    ),
    "cloth": cloth,
}


def test_registry_gives_this_engine():
    assert isinstance(get_engine("pymunk"), PymunkEngine)


@pytest.mark.parametrize("name", list(MODELS), ids=list(MODELS))
def test_initial_sample_is_the_model(name):
    model = MODELS[name]()
    traj = ENGINE.simulate(model, 1 / 240, 10)
    # Positions and velocities are copied into pymunk and read back, no arithmetic: exact.
    np.testing.assert_allclose(traj.positions[0], model.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.velocities[0], model.velocities, rtol=0, atol=1e-12)
    assert traj.times[0] == 0.0
    assert traj.settings["engine"] == "pymunk" and traj.settings["version"] == pymunk.version


def test_pinned_particles_never_move():
    model = cloth()
    traj = ENGINE.simulate(model, 1 / 240, 240)
    pins = model.pinned
    # Pinned particles are world anchors on the static body: bit for bit the model's.
    assert np.array_equal(
        traj.positions[:, pins],
        np.broadcast_to(model.positions[pins], traj.positions[:, pins].shape),
    )
    assert not np.any(traj.velocities[:, pins])
    # ... while the free ones sagged (measured 8 mm in 1 s): the run is not trivially static.
    assert np.abs(traj.positions[-1, ~pins] - model.positions[~pins]).max() > 4e-3


def test_constraints_between_pinned_particles_are_left_out():
    net = verlet.grid(3, 2, 0.1, 0.05, pinned=(0, 1, 2))
    net = dataclasses.replace(net, velocities=np.where(net.pinned[:, None], 0.0, [0.5, 0.0]))
    both = np.flatnonzero(net.pinned[net.i] & net.pinned[net.j])
    world = PymunkWorld(net)
    assert [c for c, j in enumerate(world.joints) if j is None] == both.tolist() == [0, 1]
    assert len(world.space.constraints) == net.constraint_count - both.size
    traj = ENGINE.simulate(net, 1 / 240, 240)
    assert traj.info["skipped_constraints"] == [0, 1]
    # The swinging row moved (1.5 cm measured) and kept its links: stretch measured 5.3e-3,
    # bound 2x that.
    assert np.abs(traj.positions[-1] - net.positions).max() > 1e-2
    assert net.strain(traj.positions).max() < 1.1e-2


def test_small_pendulum_period_matches_elliptic_closed_form():
    amplitude = np.radians(10.0)
    traj = ENGINE.simulate(pendulum(10.0), 1e-3, 10_000)
    period = period_from_crossings(traj.times, traj.positions[:, 1, 0])
    exact = pendulum_period(1.0, G, amplitude)
    # The task's bound: 0.5 % (measured 1e-5 relative: first-order method at dt = 1 ms).
    assert period == pytest.approx(exact, rel=5e-3)


def exact_pendulum(amplitude_deg: float, times: np.ndarray) -> np.ndarray:
    """Bob position (k, 2) [m] of a 1 m pendulum from rest, by DOP853 at rtol = atol = 1e-12."""
    sol = solve_ivp(
        lambda _t, y: [y[1], -G * np.sin(y[0])],
        (0.0, float(times[-1])),
        [np.radians(amplitude_deg), 0.0],
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        t_eval=times,
    )
    return np.stack([np.sin(sol.y[0]), -np.cos(sol.y[0])], axis=1)


def test_sixty_degree_pendulum_error_is_first_order():
    errors = []
    for dt in (1 / 240, 1 / 480):
        traj = ENGINE.simulate(pendulum(60.0), dt, round(10 / dt))
        err = np.linalg.norm(traj.positions[:, 1] - exact_pendulum(60.0, traj.times), axis=1)
        errors.append(err.max())
    # pymunk integrates positions with the old velocity (trap 4): a first-order method,
    # so halving dt halves the error (ratio 2; +-25 % for the error's phase structure)
    assert 1.5 < errors[0] / errors[1] < 2.5
    assert errors[0] < 5e-2  # ENGINE_NOTES table A, by an independent probe: 2.13e-2


# --- trap 1: a PinJoint measures its length when it is created -------------------------


def test_raw_pinjoint_made_before_positioning_has_length_zero():
    space = pymunk.Space()
    body = pymunk.Body(1.0, float("inf"))
    joint = pymunk.PinJoint(space.static_body, body, (0, 0), (0, 0))
    body.position = (0.0, -1.0)
    assert joint.distance == 0.0  # the trap the adapter avoids


def test_joint_lengths_are_the_model_rest_lengths():
    model = MODELS["cloth"]()
    world = PymunkWorld(model)
    assert [j.distance for j in world.joints] == pytest.approx(model.rest, rel=1e-15)
    # A model whose rest length differs from the initial distance: the rest length wins.
    stretched = verlet.Model(
        positions=[[0, 0], [0, -1.2]], masses=[np.inf, 1.0], i=[0], j=[1], rest=[1.0]
    )
    assert PymunkWorld(stretched).joints[0].distance == 1.0
    traj = ENGINE.simulate(stretched, 1 / 240, 1200)
    r = np.linalg.norm(traj.positions[:, 1], axis=1)
    # Baumgarte pulls the error to error_bias**t of its start (0.2 m): after 5 s it is gone.
    assert abs(r[-1] - 1.0) < 1e-3


def test_bodies_are_shapeless_point_masses_on_pin_joints():
    model = MODELS["cloth"]()
    world = PymunkWorld(model)
    dynamic = [b for b in world.bodies if b.body_type == pymunk.Body.DYNAMIC]
    assert len(dynamic) == int((~model.pinned).sum())
    assert all(b.moment == float("inf") and not b.shapes for b in dynamic)
    assert not world.space.shapes  # nothing can collide (trap 6)
    assert all(isinstance(j, pymunk.PinJoint) and not j.collide_bodies for j in world.joints)


# --- trap 2: Body.kinetic_energy has no 1/2 ----------------------------------------------


def test_energy_is_half_m_v_squared_not_pymunks_kinetic_energy():
    model = free_particle(velocity=(5.0, 0.0))
    traj = ENGINE.simulate(model, 1 / 60, 3)
    world = PymunkWorld(model)
    assert world.bodies[0].kinetic_energy == 25.0  # pymunk: m v^2, no 1/2
    # Free flight without gravity keeps 1/2 m v^2 = 12.5 J; doubles are exact here.
    assert np.array_equal(traj.info["energy"], np.full(4, 12.5))


# --- trap 3: Space.damping is a factor per second ----------------------------------------


@pytest.mark.parametrize("dt", [1 / 60, 1 / 240], ids=["dt=1/60", "dt=1/240"])
def test_drag_decays_speed_by_exp_minus_rate_t(dt):
    rate, steps = 0.7, round(2.0 / dt)
    traj = ENGINE.simulate(free_particle(velocity=(3.0, -1.0), drag=rate), dt, steps)
    speed = np.linalg.norm(traj.velocities[:, 0], axis=1)
    exact = np.sqrt(10.0) * np.exp(-rate * traj.times)
    # damping**dt multiplied k times: exact up to k roundings (k <= 480, so < 1e-12).
    np.testing.assert_allclose(speed, exact, rtol=1e-12)
    assert traj.settings["space_damping"] == pytest.approx(np.exp(-rate), rel=1e-15)


# --- traps 4 and 5: step order, and gravity that defaults to zero -------------------------


def test_raw_space_has_no_gravity():
    assert tuple(pymunk.Space().gravity) == (0.0, 0.0)


def test_free_fall_follows_pymunks_step_order():
    dt, steps = 1 / 100, 200
    traj = ENGINE.simulate(free_particle(gravity=G), dt, steps)
    t = traj.times
    y, vy = traj.positions[:, 0, 1], traj.velocities[:, 0, 1]
    # Positions move with the old velocity: x_k = -g dt^2 k(k-1)/2 = -g t^2/2 + g t dt/2, the
    # first-order error of the method; velocities are after the step: v_k = -g t.
    # Rounding of k additions: bound k * eps * |y|.
    np.testing.assert_allclose(y, -G * t**2 / 2 + G * t * dt / 2, rtol=0, atol=steps * EPS * 2)
    np.testing.assert_allclose(vy, -G * t, rtol=0, atol=steps * EPS * 20)
    assert y[1] == 0.0 and vy[1] == pytest.approx(-G * dt, rel=1e-15)
    # Sample k's velocity is the one that carries x_k to x_(k+1) (the recorded pairing).
    np.testing.assert_allclose(np.diff(y) / dt, vy[:-1], rtol=0, atol=1e-10)
    assert traj.settings["velocity_pairing"].startswith("after-step")
    assert traj.settings["gravity"] == [0.0, -G]


# --- wind: pymunk clears forces after each step -------------------------------------------


@pytest.mark.parametrize("substeps", [1, 4], ids=["substeps=1", "substeps=4"])
def test_wind_accelerates_every_free_body_every_step(substeps):
    force = (1.5, -0.5)
    model = verlet.Model(
        positions=[[0, 0], [1, 0]],
        velocities=[[0, 0], [0, 0]],
        masses=[1.0, 3.0],
        gravity=(0, 0),
        wind=force,
    )
    traj = ENGINE.simulate(model, 1 / 120, 240, substeps=substeps)
    accel = np.array(force)[None, :] / model.masses[:, None]
    # v = (F/m) t: one exact-ish addition per substep (960 at most), bound 1e-12.
    np.testing.assert_allclose(traj.velocities[-1], accel * 2.0, rtol=1e-12)
    assert "before each space.step" in traj.settings["wind_mapping"]


# --- traps 7 and 8: iterations, error_bias ------------------------------------------------


def test_single_pin_is_solved_exactly_at_any_iteration_count():
    model = pendulum(60.0)
    one = ENGINE.simulate(model, 1 / 240, 2400, iterations=1)
    hundred = ENGINE.simulate(model, 1 / 240, 2400, iterations=100)
    # One pass solves a single pin exactly; further passes add rounding only (2.5e-15 m
    # measured over 10 s), so 1e-13 is 40x that and far below any solver error (1e-3 m).
    assert np.abs(one.positions - hundred.positions).max() < 1e-13
    # ... while a chain does depend on them, so the setting reaches the space.
    chain = verlet.chain([np.pi / 2] * 10, 0.1, 0.1)
    a = ENGINE.simulate(chain, 1 / 240, 120, iterations=1)
    b = ENGINE.simulate(chain, 1 / 240, 120, iterations=100)
    assert PymunkWorld(chain, iterations=7).space.iterations == 7
    # Measured 3.4e-2 m apart within 0.5 s (table B: it = 10 vs 100 alone differ by 4 mm).
    assert np.abs(a.positions - b.positions).max() > 1e-2


def test_error_bias_reaches_the_joints():
    assert pymunk.PinJoint(pymunk.Body(1, 1), pymunk.Body(1, 1)).error_bias == DEFAULT_ERROR_BIAS
    world = PymunkWorld(MODELS["chain"](), error_bias=1e-9, max_bias=2.0)
    assert all(j.error_bias == 1e-9 and j.max_bias == 2.0 for j in world.joints)
    model = pendulum(60.0)
    drift = {
        bias: model.strain(ENGINE.simulate(model, 1 / 240, 2400, error_bias=bias).positions).max()
        for bias in (1.0, DEFAULT_ERROR_BIAS, 1e-9)
    }
    # pymunk's documented meaning: the fraction of joint error left after 1 s, so a smaller
    # bias corrects faster and the rod drifts less (1: no correction at all)
    assert drift[1.0] > drift[DEFAULT_ERROR_BIAS] > drift[1e-9]


# --- trap 9: the batch readout ------------------------------------------------------------


def test_batch_readout_equals_per_body_readout():
    model = cloth()
    world = PymunkWorld(model)
    for _ in range(50):
        world.space.step(1 / 240)
    pos, vel = (
        np.full((model.particle_count, 2), np.nan),
        np.full((model.particle_count, 2), np.nan),
    )
    f = world.free.size
    for _ in range(2):  # a second read must not append (buffer cleared first)
        state = world.fetch()
        pos[world.free], vel[world.free] = state[:f, :2], state[:f, 2:]
    free = np.flatnonzero(~model.pinned)
    assert np.array_equal(pos[free], [tuple(world.bodies[p].position) for p in free])
    assert np.array_equal(vel[free], [tuple(world.bodies[p].velocity) for p in free])
    assert np.all(np.isnan(pos[model.pinned]))  # static records are never copied
    # The raw API: the static body is appended last, and an uncleared buffer grows.
    buf = Buffer()
    for _ in range(2):
        get_space_bodies(world.space, BodyFields.BODY_ID, buf)
    ids = np.frombuffer(buf.int_buf(), dtype=np.uintp)
    assert ids.size == 2 * (free.size + 1) and ids[free.size] == world.space.static_body.id


# --- substeps, record_every, blow-up ------------------------------------------------------


def test_substeps_equal_steps_of_dt_over_substeps():
    model = MODELS["chain"]()
    sub = ENGINE.simulate(model, 1 / 60, 60, substeps=4)
    fine = ENGINE.simulate(model, 1 / 240, 240, record_every=4)
    # Same h = dt / 4 and the same operations: identical bit for bit.
    assert np.array_equal(sub.positions, fine.positions)
    assert np.allclose(sub.times, fine.times, rtol=1e-14, atol=0)


def test_record_every_keeps_every_kth_step():
    model = MODELS["chain"]()
    full = ENGINE.simulate(model, 1 / 240, 100)
    kept = ENGINE.simulate(model, 1 / 240, 100, record_every=3)
    assert kept.positions.shape[0] == 100 // 3 + 1
    assert np.array_equal(kept.positions, full.positions[::3])


def test_overflow_ends_the_run_with_the_good_samples():
    model = verlet.Model(positions=[[1e308, 0.0]], velocities=[[1e308, 0.0]], masses=[1.0])
    traj = ENGINE.simulate(model, 1.0, 10)
    # x_1 = x_0 + v_0 dt overflows to inf at the first step.
    assert traj.blew_up_at == 1.0
    assert traj.positions.shape == (1, 1, 2) and np.all(np.isfinite(traj.positions))


# --- input checks -------------------------------------------------------------------------


def test_three_d_model_is_unsupported():
    sheet = verlet.grid(3, 3, 0.1, 0.1, pinned=(0,), plane="xz")
    assert "needs a planar model (d = 2)" in ENGINE.unsupported_reason(sheet)
    with pytest.raises(UnsupportedModel, match="d = 3"):
        ENGINE.simulate(sheet, 1 / 240, 1)


def test_compliant_model_is_unsupported():
    soft = dataclasses.replace(pendulum(10.0), compliance=[1e-3])
    with pytest.raises(UnsupportedModel, match="compliance"):
        ENGINE.simulate(soft, 1 / 240, 1)


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"damping": 0.5}, "valid settings: error_bias, iterations, max_bias"),
        ({"iterations": 0}, "iterations: 0 is below the minimum 1"),
        ({"error_bias": 2.0}, "error_bias: 2.0 is above the maximum 1"),
        ({"substeps": 1.5}, "substeps: 1.5 is not an int"),
    ],
    ids=["unknown-setting", "iterations=0", "error_bias=2", "substeps=1.5"],
)
def test_bad_settings_are_refused(settings, message):
    with pytest.raises(SettingError, match=message):
        ENGINE.simulate(pendulum(10.0), 1 / 240, 1, **settings)
