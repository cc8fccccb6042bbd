"""The MuJoCo adapter's ``pins`` setting: pins as the world, or as bobs held by connect
equalities (`reference.mujoco_pins`), against the DAE truth, the closed-form hanging shape
and MuJoCo's soft-constraint law, and the release run's "before" equal to the plain run."""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import pytest

import verlet
from experiments.scenarios import hanging_rope, make_scenario
from reference.closed_forms import hanging_shape
from reference.dae_engine import DaeEngine
from reference.engine import SettingError, validate_settings
from reference.exact_engine import ExactEngine
from reference.mujoco_engine import MujocoEngine, eq_timeconst
from tests.reference.helpers import SOFTNESS, rope_tensions
from verlet import Event
from verlet.timeline import event_step

ENGINE = MujocoEngine()
DT = 1 / 240
RELEASE_AT = 0.5  # [s], step 120 of 1/240 s


@cache
def dae_truth(name: str, seconds: float) -> verlet.Trajectory:
    """The DAE truth of scenario ``name`` over ``seconds`` at DT."""
    return DaeEngine().simulate(make_scenario(name).model, DT, round(seconds / DT), cache=False)


def max_error(a: np.ndarray, b: np.ndarray) -> float:
    """Largest particle distance [m] between two position arrays (k, n, d)."""
    return float(np.linalg.norm(a - b, axis=-1).max())


@pytest.mark.parametrize(
    ("name", "seconds", "held", "ratio"),
    [
        # RK4, 1/240 s: measured connect 1.37e-5 m, world 3.7e-3 m (270x)
        ("hanging-rope", 2.0, 4e-5, 100),
        # measured connect 1.35e-5 m, world 1.04e-2 m (770x)
        ("cloth", 2.0, 4e-5, 300),
    ],
    ids=["hanging-rope", "cloth"],
)
def test_held_pins_are_closer_to_the_dae_truth_with_rk4(name, seconds, held, ratio):
    model = make_scenario(name).model
    truth = dae_truth(name, seconds).positions
    steps = round(seconds / DT)
    runs = {p: ENGINE.simulate(model, DT, steps, pins=p) for p in ("world", "connect")}
    err = {p: max_error(r.positions, truth) for p, r in runs.items()}
    # bounds: the measured errors (comment above) x 3; the world build's tendons drift by
    # tc^2 |Jdot qdot| (reference.mujoco_pins), at least `ratio` (measured / 2.7) above
    assert err["connect"] < held
    assert err["world"] > ratio * err["connect"]
    # the two builds differ by the world build's error (the held one is near the truth):
    # measured 0.998 of it; the triangle inequality allows 1 + 1/ratio
    gap = max_error(runs["world"].positions, runs["connect"].positions)
    assert gap < (1 + 1 / ratio) * err["world"]


@pytest.mark.parametrize("integrator", ["euler", "implicitfast"])
def test_auto_keeps_the_world_pins_with_euler(integrator):
    # with Euler (implicitfast is Euler without damping) the held cloth is further off
    # (measured 1.28e-2 m against 7.2e-3 m): auto builds the world pins, and says why
    model = make_scenario("cloth").model
    steps = round(2.0 / DT)
    truth = dae_truth("cloth", 2.0).positions
    auto = ENGINE.simulate(model, DT, steps, integrator=integrator)
    held = ENGINE.simulate(model, DT, steps, integrator=integrator, pins="connect")
    assert auto.settings["pins"] == "world"
    assert f"integrator {integrator}" in auto.settings["pins_mapping"]
    # the measured 1.8x, bound 1.3x
    assert max_error(held.positions, truth) > 1.3 * max_error(auto.positions, truth)


@pytest.mark.parametrize(
    ("name", "params", "used"),
    [
        ("hanging-rope", {}, "connect"),
        ("cloth", {}, "connect"),
        ("cloth-3d", {}, "connect"),
        ("pendulum", {}, "world"),
        ("ragdoll", {}, "world"),
    ],
    ids=["hanging-rope", "cloth", "cloth-3d", "pendulum", "ragdoll"],
)
def test_auto_holds_two_or_more_pins_by_connect_with_rk4(name, params, used):
    model = make_scenario(name, params).model
    run = ENGINE.simulate(model, DT, 2)
    assert run.settings["pins"] == used
    if used == "world":
        assert "auto: 1 pin holding moving particles" in run.settings["pins_mapping"]
    else:
        # every pin a held bob: no world pin is left, the free root is a held pin
        assert run.settings["pins_mapping"].startswith("connect: 2 pins held as bobs")
        assert "1 free roots on slide joints" in run.settings["joints"]


def test_a_held_single_pin_is_a_soft_pendulum():
    # a connect may hold even a single-pin tree's pin (the bob on slide joints): the
    # pendulum swings as the exact one to its soft hold (measured 2.5e-7 m over 2 s, RK4,
    # against 8.5e-10 with the pin as the world); bound 2x
    model = make_scenario("pendulum").model
    steps = round(2.0 / DT)
    truth = ExactEngine().simulate(model, DT, steps).positions
    run = ENGINE.simulate(model, DT, steps, pins="connect")
    assert run.settings["pins"] == "connect"
    assert max_error(run.positions, truth) < 5e-7


@pytest.fixture(scope="module")
def settled_held() -> dict[str, tuple[dict, verlet.Trajectory]]:
    """The hanging rope with both pins held, 20 s at 1/240 s (its drag leaves e^-20 of
    the motion), by SOFTNESS name: (settings, trajectory)."""
    model = hanging_rope().model
    return {
        k: (s, ENGINE.simulate(model, DT, 4800, pins="connect", **s)) for k, s in SOFTNESS.items()
    }


def pin_force(model: verlet.Model, p: int, q: int) -> float:
    """The force [N] a connect holds pin p's bob with in the rope's closed-form rest shape:
    its link's tension toward its neighbour q plus its own weight (the mean of its
    neighbours' mass, the connect build's)."""
    shape = hanging_shape(model)
    link = 0 if p == 0 else model.constraint_count - 1
    tension = rope_tensions(model, shape)[link]
    pull = tension * (shape[q] - shape[p]) / np.linalg.norm(shape[q] - shape[p])
    return float(np.linalg.norm(pull + model.masses[q] * model.gravity))


@pytest.mark.parametrize("run", list(SOFTNESS))
def test_held_pins_give_as_mujocos_soft_constraint_law_says(settled_held, run):
    """At rest a soft equality holds K d r = -R f (K = 1 / (d tc zeta)^2, R = (1 - d) / d
    invweight0): the held bob sits r = (1 - d) tc^2 zeta^2 invweight0 |F| off its pin."""
    model = hanging_rope().model
    overrides, traj = settled_held[run]
    full = validate_settings("mujoco", ENGINE.settings_spec, {"pins": "connect", **overrides})
    setup = ENGINE.setup(model, DT, full)
    end = traj.positions[-1]
    for p, q in ((0, 1), (model.particle_count - 1, model.particle_count - 2)):
        body = int(np.flatnonzero(setup.particles == p)[0]) + 1
        law = (
            (1 - full["eq_impedance"])
            * eq_timeconst(DT, full) ** 2
            * full["eq_dampratio"] ** 2
            * setup.mjmodel.body_invweight0[body, 0]
            * pin_force(model, p, q)
        )
        # the force from the rigid closed form; the rope sagging by the give changes it
        # by about that share (measured 4e-7 and 1.2e-3 relative); 1 %
        drift = np.linalg.norm(end[p] - model.positions[p])
        assert drift == pytest.approx(law, rel=0.01)


@pytest.mark.parametrize("run", list(SOFTNESS))
def test_held_rope_settles_to_the_closed_form_shape(settled_held, run):
    model = hanging_rope().model
    _, traj = settled_held[run]
    end = traj.positions[-1]
    pins = np.flatnonzero(model.pinned)
    give = np.linalg.norm(end[pins] - model.positions[pins], axis=-1).max()
    # the links are hinges (rigid to rounding); the only give is the two holds': each pin
    # let in by `give` lowers the rope by a like amount (measured 1.51 give at both
    # softnesses: 4.7e-7 and 1.3e-3 m); bound 2 give
    assert model.strain(traj.positions).max() < 1e-12
    assert np.abs(end - hanging_shape(model)).max() < 2 * give
    assert np.abs(traj.velocities[-1]).max() < 1e-5  # settled (measured 2.4e-7, 4.2e-7 m/s)


@pytest.mark.parametrize("name", ["hanging-rope", "cloth"])
def test_a_release_runs_as_the_plain_run_until_it(name):
    # with pins = connect the released pin's run is the plain run's build (every pin a
    # held bob, the released one of its neighbours' mean mass either way): the same
    # steps to the bit until the event switches its hold off ("before" comparable)
    timed = make_scenario(name, {"release_at": RELEASE_AT}).model
    plain = dataclasses.replace(timed, events=())
    k = event_step(RELEASE_AT, DT)
    steps = k + 24
    released = ENGINE.simulate(timed, DT, steps, pins="connect")
    held = ENGINE.simulate(plain, DT, steps, pins="connect")
    np.testing.assert_array_equal(released.positions[: k + 1], held.positions[: k + 1])
    # and after it the released corner falls away from its pin (g h^2 / 2 per step^2 at
    # least: 0.5 cm after 0.1 s; measured 6.6 cm rope, 6.7 cm cloth)
    pin = timed.events[0].index
    assert np.linalg.norm(released.positions[-1, pin] - timed.positions[pin]) > 5e-3
    # with the pins as the world the release build (its released pin held, the other
    # the world) is a different build from the plain run: its "before" is not the plain
    # run's (measured 3.2e-3 m rope, 1.3e-3 m cloth apart within 0.5 s)
    apart = max_error(
        ENGINE.simulate(timed, DT, k + 1, pins="world").positions,
        ENGINE.simulate(plain, DT, k + 1, pins="world").positions,
    )
    assert apart > 1e-4


def test_connect_that_cannot_be_built_is_refused_and_auto_falls_back():
    # removing the world build's loop (the link where the two pins' trees meet) maps onto
    # a tendon equality switched off; the held build spans the rope from one free root,
    # where that constraint is a hinge: refused with the reason, auto builds the world
    model = hanging_rope().model
    loop = int(ENGINE.forest(model).loops[0])
    timed = dataclasses.replace(model, events=(Event(0.5, "remove", loop),))
    full = validate_settings("mujoco", ENGINE.settings_spec, {"pins": "connect"})
    reason = ENGINE.settings_reason(timed, full)
    assert reason is not None and reason.startswith("pins = connect: switches equalities off")
    assert f"constraint {loop} is a link of the spanning trees" in reason
    with pytest.raises(SettingError, match="pins = connect"):
        ENGINE.simulate(timed, DT, 2, pins="connect")
    auto = ENGINE.simulate(timed, DT, 2)
    assert auto.settings["pins"] == "world"
    assert "connect cannot be built" in auto.settings["pins_mapping"]


def velocity_product_shares(pins: str) -> dict[int, float]:
    """{equality type: median share of -Jdot qdot in MuJoCo's aref beyond -b v - k r} over
    the rows of the hanging rope 0.5 s into an RK4 run where |Jdot qdot| > 1 m/s^2 (Jdot
    qdot by central differences of efc_pos along qvel, eps 1e-4: O(eps^2) relative)."""
    import mujoco

    model = hanging_rope().model
    full = validate_settings("mujoco", ENGINE.settings_spec, {"pins": pins})
    setup = ENGINE.setup(model, DT, full)
    m, d = setup.mjmodel, setup.mjdata
    mujoco.mj_step(m, d, 120)
    mujoco.mj_forward(m, d)
    n, probe = d.nefc, mujoco.MjData(m)

    def residuals(qpos: np.ndarray) -> np.ndarray:
        probe.qpos[:] = qpos
        mujoco.mj_forward(m, probe)
        return probe.efc_pos[:n].copy()

    eps = 1e-4
    q, v = d.qpos.copy(), d.qvel.copy()
    product = (residuals(q + eps * v) + residuals(q - eps * v) - 2 * residuals(q)) / eps**2
    spring = -d.efc_KBIP[:n, 1] * d.efc_vel[:n] - d.efc_KBIP[:n, 0] * d.efc_pos[:n]
    big = np.abs(product) > 1  # the connect's third (out-of-plane) row has none
    share = -(d.efc_aref[:n] - spring) / np.where(big, product, 1.0)
    kind = m.eq_type[d.efc_id[:n]]
    return {int(k): float(np.median(share[big & (kind == k)])) for k in set(kind[big].tolist())}


def test_mujoco_compensates_the_velocity_product_of_a_connect_not_of_a_tendon():
    # the reason the held build is accurate (reference.mujoco_pins): a connect's aref
    # carries -Jdot qdot (measured share 1.000), a tendon equality's none (0.000), so a
    # tendon that swings settles tc^2 |Jdot qdot| off its length; 2 % covers the
    # differences' O(eps^2) and the rows' spread
    import mujoco

    world = velocity_product_shares("world")
    held = velocity_product_shares("connect")
    assert set(world) == {int(mujoco.mjtEq.mjEQ_TENDON)}
    assert set(held) == {int(mujoco.mjtEq.mjEQ_CONNECT)}  # the held rope: one chain of hinges
    assert abs(world[int(mujoco.mjtEq.mjEQ_TENDON)]) < 0.02
    assert held[int(mujoco.mjtEq.mjEQ_CONNECT)] == pytest.approx(1.0, abs=0.02)


def test_auto_keeps_the_world_pins_below_one_timestep():
    # refsafe off, eq_timeconst 0.002 s = 0.48 timesteps at 1/240 s: the held rope blows
    # up (measured at 0.13 s) where the world one runs (6.0e-3 m off the DAE truth over
    # 2 s); auto builds the world and says why
    model = hanging_rope().model
    steps = round(1.0 / DT)
    held = ENGINE.simulate(model, DT, steps, pins="connect", eq_timeconst=0.002)
    auto = ENGINE.simulate(model, DT, steps, eq_timeconst=0.002)
    assert held.blew_up_at is not None and held.blew_up_at < 0.5
    assert auto.blew_up_at is None and auto.settings["pins"] == "world"
    assert "below one timestep" in auto.settings["pins_mapping"]


@pytest.mark.parametrize("name", ["hanging-rope", "cloth"])
def test_auto_builds_a_release_as_its_plain_run(name):
    # a pin the timeline releases is a pin until then: auto counts it, so the release
    # run and the plain run are the same connect build (the "before" comparable)
    timed = make_scenario(name, {"release_at": RELEASE_AT}).model
    plain = dataclasses.replace(timed, events=())
    k = event_step(RELEASE_AT, DT)
    released = ENGINE.simulate(timed, DT, k)
    held = ENGINE.simulate(plain, DT, k)
    assert released.settings["pins"] == held.settings["pins"] == "connect"
    np.testing.assert_array_equal(released.positions, held.positions)
