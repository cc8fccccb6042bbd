"""The MuJoCo adapter: matching state, exact-solution accuracy, and MuJoCo's traps."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import verlet
from reference import mujoco_engine
from reference.closed_forms import pendulum_period
from reference.engine import SettingError, UnsupportedModel, validate_settings
from reference.mujoco_build import INTEGRATORS, build_spec, layout_of
from reference.mujoco_engine import MujocoEngine
from reference.registry import get_engine
from reference.topology import tree_of
from tests.reference.helpers import (
    G,
    pendulum,
    period_from_crossings,
    stretched_rod,
)

ENGINE = MujocoEngine()


def chain_truth(
    model: verlet.Model, times: np.ndarray, wind: tuple[float, float] = (0.0, 0.0)
) -> np.ndarray:
    """Positions (k, n, 2) of a planar point-mass chain (``verlet.chain``) by DOP853.

    Absolute angles theta: M theta'' = -(c + g) - drag M theta' + Q_wind, with
    M_jk = mu_max(j,k) l_j l_k cos(theta_j - theta_k), mu_k = sum of masses from bob k on.
    """
    n = model.particle_count - 1
    lengths, masses = model.rest, model.masses[1:]
    mu = np.cumsum(masses[::-1])[::-1]
    mu_jk = mu[np.maximum.outer(np.arange(n), np.arange(n))]
    ll = np.outer(lengths, lengths) * mu_jk
    d = np.diff(model.positions, axis=0)
    v = np.diff(model.velocities, axis=0)
    theta0 = np.arctan2(d[:, 0], -d[:, 1])
    omega0 = (d[:, 0] * v[:, 1] - d[:, 1] * v[:, 0]) / lengths**2
    count = n - np.arange(n)  # particles at or beyond link j feel d x / d theta_j

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        th, om = y[:n], y[n:]
        delta = th[:, None] - th[None, :]
        mass = ll * np.cos(delta)
        coriolis = (ll * np.sin(delta)) @ om**2
        gravity = G * mu * lengths * np.sin(th)
        wind_q = count * lengths * (wind[0] * np.cos(th) + wind[1] * np.sin(th))
        acc = np.linalg.solve(mass, -coriolis - gravity - model.drag * mass @ om + wind_q)
        return np.concatenate([om, acc])

    sol = solve_ivp(
        rhs,
        (0.0, float(times[-1])),
        np.concatenate([theta0, omega0]),
        method="DOP853",
        t_eval=times,
        rtol=1e-12,
        atol=1e-12,
    )
    th = sol.y[:n].T
    steps = np.stack([lengths * np.sin(th), -lengths * np.cos(th)], axis=-1)
    return np.concatenate([np.zeros((len(times), 1, 2)), np.cumsum(steps, axis=1)], axis=1)


def max_error(trajectory: verlet.Trajectory, truth: np.ndarray) -> float:
    return float(np.abs(trajectory.positions - truth).max())


def branched() -> verlet.Model:
    """A planar Y: root 0 - 1, then 1 - 2 and 1 - 3, then 2 - 4, moving rigidly at t = 0."""
    angles = {1: 0.4, 2: -0.7, 3: 1.1, 4: 0.2}
    rates = {1: 1.5, 2: -2.0, 3: 0.5, 4: 3.0}
    parent = {1: 0, 2: 1, 3: 1, 4: 2}
    lengths = {1: 0.5, 2: 0.3, 3: 0.4, 4: 0.2}
    pos, vel = np.zeros((5, 2)), np.zeros((5, 2))
    for k in (1, 2, 3, 4):
        a, w, ln = angles[k], rates[k], lengths[k]
        pos[k] = pos[parent[k]] + ln * np.array([np.sin(a), -np.cos(a)])
        vel[k] = vel[parent[k]] + ln * w * np.array([np.cos(a), np.sin(a)])
    return verlet.Model(
        positions=pos,
        velocities=vel,
        masses=[np.inf, 1.0, 0.5, 0.7, 0.2],
        i=[0, 1, 1, 2],
        j=[1, 2, 3, 4],
        name="branched",
    )


def defaults(**overrides):
    """The engine's complete settings with ``overrides`` (as `simulate` fills them)."""
    return validate_settings(ENGINE.name, ENGINE.settings_spec, overrides)


SPINNING_CHAIN = verlet.chain(
    np.linspace(0.3, 1.2, 10), 0.1, 0.1, angular_velocities=np.linspace(-2.0, 3.0, 10)
)


def test_registry_gives_the_mujoco_engine():
    assert isinstance(get_engine("mujoco"), MujocoEngine)


@pytest.mark.parametrize(
    "model",
    [pendulum(60.0), SPINNING_CHAIN, branched()],
    ids=["pendulum-60deg", "chain10-spinning", "branched-tree"],
)
def test_initial_state_matches_the_model(model):
    traj = ENGINE.simulate(model, 1 / 240, 1)
    # Bit-for-bit up to trig round-off of a few ulps (positions ~1 m, speeds ~3 m/s).
    np.testing.assert_allclose(traj.positions[0], model.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.velocities[0], model.velocities, rtol=0, atol=1e-12)


def test_bob_is_the_centre_of_mass_not_the_joint_frame():
    model = SPINNING_CHAIN
    setup = ENGINE.setup(model, 1 / 240, defaults())
    xipos, xpos = setup.mjdata.xipos[1:, ::2], setup.mjdata.xpos[1:, ::2]
    np.testing.assert_allclose(xipos, model.positions[1:], rtol=0, atol=1e-12)  # round-off
    # xpos is the joint, i.e. the parent particle: one link (0.1 m) away from the bob.
    np.testing.assert_allclose(np.linalg.norm(xpos - model.positions[1:], axis=1), 0.1)


@pytest.mark.parametrize("integrator", list(INTEGRATORS), ids=list(INTEGRATORS))
def test_ten_degree_period_matches_the_closed_form(integrator):
    amplitude = np.radians(10.0)
    exact = pendulum_period(1.0, G, amplitude)
    traj = ENGINE.simulate(pendulum(10.0), 1e-3, 8000, integrator=integrator)
    period = period_from_crossings(traj.times, traj.positions[:, 1, 0])
    # Measured 4.0e-7 (Euler = implicitfast) and 5e-10 (RK4); bound 25x the worst, far
    # inside the 0.5 % a wrong timestep or integrator would break.
    assert abs(period / exact - 1) < 1e-5


@pytest.fixture(scope="module")
def sixty_truth():
    times = np.arange(2401) * (1 / 240)
    return times, chain_truth(pendulum(60.0), times)


@pytest.mark.parametrize(
    ("integrator", "low", "high"),
    [("rk4", 0.0, 1e-7), ("euler", 0.0, 1e-2), ("implicitfast", 0.0, 1e-2)],
    ids=["rk4", "euler", "implicitfast"],
)
def test_sixty_degree_pendulum_against_dop853(sixty_truth, integrator, low, high):
    times, truth = sixty_truth
    model = pendulum(60.0)
    traj = ENGINE.simulate(model, 1 / 240, 2400, integrator=integrator)
    np.testing.assert_array_equal(traj.times, times)
    err = max_error(traj, truth)
    # RK4 measured 1.9e-8 (bound 5x; the notes' 2.0e-7 is the stale post-step readout,
    # which this bound rejects); Euler = implicitfast: the notes' independent probe 6.52e-3,
    # bound 1.5x; Euler's value is also pybullet multibody's (test_pybullet, to 1e-12).
    assert low <= err < high
    energy = model.energy(traj.positions, traj.velocities)
    drift = np.abs(energy - energy[0]).max() / abs(energy[0])
    # RK4 measured 1.1e-9 (bound 9x; notes 1.4e-7, a stale post-step readout 6.5e-8);
    # Euler measured 0.62 % (notes +-0.6 %).
    assert drift < (1e-8 if integrator == "rk4" else 1e-2)


def test_without_damping_euler_and_implicitfast_are_the_same_method():
    model = SPINNING_CHAIN
    euler = ENGINE.simulate(model, 1 / 240, 120, integrator="euler")
    implicit = ENGINE.simulate(model, 1 / 240, 120, integrator="implicitfast")
    rk4 = ENGINE.simulate(model, 1 / 240, 120, integrator="rk4")
    # No velocity-dependent force: the implicit correction vanishes (round-off only).
    np.testing.assert_allclose(implicit.positions, euler.positions, rtol=0, atol=1e-12)
    # ...while the integrator setting does reach MuJoCo: RK4 differs by Euler's own O(dt)
    # error, measured 8.2e-3 m after 0.5 s (bound 80x below).
    assert np.abs(rk4.positions - euler.positions).max() > 1e-4


@pytest.mark.parametrize("substeps", [1, 4], ids=["substeps-1", "substeps-4"])
def test_timestep_is_dt_over_substeps_not_the_mjcf_default(substeps):
    dt = 1 / 240
    setup = ENGINE.setup(pendulum(60.0), dt, defaults(substeps=substeps))
    assert setup.mjmodel.opt.timestep == dt / substeps
    assert setup.mjmodel.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    bare = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    # MuJoCo's own defaults, which the adapter must not fall back to.
    assert bare.opt.timestep == 0.002
    assert bare.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    traj = ENGINE.simulate(pendulum(60.0), dt, 24, substeps=substeps)
    assert traj.settings["timestep"] == dt / substeps
    assert setup.mjdata.time == 0.0


def test_substeps_are_first_order_for_euler(sixty_truth):
    _, truth = sixty_truth
    err = [
        max_error(
            ENGINE.simulate(pendulum(60.0), 1 / 240, 2400, integrator="euler", substeps=s), truth
        )
        for s in (1, 4)
    ]
    # First order: 4 substeps cut the error 4x (measured 6.63e-3 -> 1.64e-3); +-25 %.
    assert 3.0 < err[0] / err[1] < 5.0


def test_readout_is_the_state_after_the_step():
    """After mj_step, xipos and cvel still describe the state before the integration."""
    a, h = np.radians(60.0), 1 / 240
    traj = ENGINE.simulate(pendulum(60.0), h, 1, integrator="euler")
    # Semi-implicit Euler from rest: w1 = -h g sin(a), q1 = a + h w1 (closed form).
    w1 = -h * G * np.sin(a)
    q1 = a + h * w1
    np.testing.assert_allclose(traj.positions[1, 1], [np.sin(q1), -np.cos(q1)], atol=1e-14)
    np.testing.assert_allclose(
        traj.velocities[1, 1], w1 * np.array([np.cos(q1), np.sin(q1)]), atol=1e-14
    )
    # The stale readout (no refresh after mj_step) would still show the start pose.
    setup = ENGINE.setup(pendulum(60.0), h, defaults(integrator="euler"))
    mujoco.mj_step(setup.mjmodel, setup.mjdata)
    stale = setup.mjdata.xipos[1, ::2]
    assert np.abs(stale - traj.positions[0, 1]).max() < 1e-14
    assert np.abs(stale - traj.positions[1, 1]).max() > 1e-4


@pytest.mark.parametrize("integrator", ["euler", "rk4"], ids=["euler", "rk4"])
def test_recorded_mujoco_energy_is_current(integrator):
    model = SPINNING_CHAIN
    traj = ENGINE.simulate(model, 1 / 240, 48, integrator=integrator, energy=True, inertia=1e-12)
    mine = model.energy(traj.positions, traj.velocities)
    # MuJoCo adds only the bobs' 1e-12 kg m^2 spin energy (measured 2.3e-11 J); 40x.
    np.testing.assert_allclose(traj.info["energy"], mine, rtol=0, atol=1e-9)
    # data.energy read straight after mj_step lags: it is the energy before the step.
    setup = ENGINE.setup(model, 1 / 240, defaults(integrator=integrator, inertia=1e-12))
    mujoco.mj_step(setup.mjmodel, setup.mjdata)
    lagged = setup.mjdata.energy.sum()
    # Measured lag 2.3e-4 J (Euler: the energy before the step) / 2.1e-8 J (RK4: its last
    # stage); thresholds 2x and 5x below, both far above the current value's 2.3e-11 J.
    assert abs(lagged - mine[1]) > (1e-4 if integrator == "euler" else 4e-9)


@pytest.fixture
def horizontal_100():
    return verlet.chain(np.full(100, np.pi / 2), 0.01, 0.01, name="chain100-horizontal")


@pytest.mark.parametrize(
    ("every", "chunk_bytes"),
    [(1, None), (7, None), (7, 20_000)],
    ids=["record-every-1", "record-every-7", "record-every-7-chunks-of-7-steps"],
)
def test_blow_up_ends_the_run_without_a_silent_reset(
    horizontal_100, every, chunk_bytes, tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    if chunk_bytes is not None:  # 201 doubles a state: a rollout call per 7 steps
        monkeypatch.setattr(mujoco_engine, "CHUNK_BYTES", chunk_bytes)
    model = horizontal_100
    traj = ENGINE.simulate(model, 1 / 240, 240, record_every=every)
    # ENGINE_NOTES table C: MuJoCo RK4 fails at about 0.4 s (measured 0.408 s).
    assert traj.blew_up_at is not None and 0.3 < traj.blew_up_at < 0.5
    # Every recorded step before the flagged one is kept, none from it on.
    bad_step = round(traj.blew_up_at * 240)
    assert len(traj.times) == -(-bad_step // every)
    assert traj.times[-1] < traj.blew_up_at
    assert np.isfinite(traj.positions).all() and np.isfinite(traj.velocities).all()
    assert "BADQACC" in "".join(traj.info["warning_counts"])
    assert any("QACC" in text for text in traj.info["warnings"])
    # Rigid links to round-off until the end: the kept samples are good ones.
    assert model.strain(traj.positions).max() < 1e-9
    # The hanging pose qpos0 (every bob straight below the pivot) never appears.
    assert np.abs(traj.positions[:, 1:, 0]).max(axis=1).min() > 0.05
    # MuJoCo's clock ran on through the failing step: it was not reset to 0.
    assert traj.info["mujoco_time"] == pytest.approx(traj.blew_up_at + 1 / 240, abs=1e-12)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert mujoco.get_mju_user_warning() is None  # the default handler is back


def test_mujoco_defaults_would_reset_silently(horizontal_100, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    layout = layout_of(tree_of(horizontal_100))
    spec = build_spec(
        horizontal_100,
        layout,
        timestep=1 / 240,
        integrator="rk4",
        inertia=1e-9,
        iterations=100,
        energy=False,
    )
    m = spec.compile()  # autoreset left on, the default
    d = mujoco.MjData(m)
    d.qpos[0] = np.pi / 2
    mujoco.mj_forward(m, d)
    for _ in range(240):
        mujoco.mj_step(m, d)
        if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
            break
    assert d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 1
    # Reset to the hanging pose and the clock restarted: nothing else tells the caller.
    assert np.abs(d.qpos).max() == 0.0 and d.time < 0.01
    assert (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_record_every_keeps_every_kth_sample():
    full = ENGINE.simulate(SPINNING_CHAIN, 1 / 240, 60)
    sparse = ENGINE.simulate(SPINNING_CHAIN, 1 / 240, 60, record_every=7)
    np.testing.assert_allclose(sparse.times, np.arange(9) * 7 / 240, rtol=0, atol=1e-15)
    # Readout only refreshes derived quantities: the same states, bit for bit.
    np.testing.assert_array_equal(sparse.positions, full.positions[::7])


def test_branched_tree_conserves_energy():
    model = branched()
    traj = ENGINE.simulate(model, 1 / 480, 960)
    energy = model.energy(traj.positions, traj.velocities)
    # A conservative system under RK4 (O(dt^4)); measured 2.8e-7 J of 3 J, bound 7x.
    assert np.abs(energy - energy[0]).max() < 2e-6
    assert model.strain(traj.positions).max() < 1e-12  # reduced coordinates: rigid links


def forced(links: int, wind: tuple[float, float], drag: float) -> verlet.Model:
    """A 1- or 3-link chain released at rest, with constant wind [N] and drag [1/s]."""
    base = (
        verlet.chain([0.5], 1.0, 1.0)
        if links == 1
        else verlet.chain([1.0, 0.2, -0.5], [0.4, 0.3, 0.3], [0.5, 0.3, 0.2])
    )
    return verlet.Model(
        positions=base.positions, masses=base.masses, i=base.i, j=base.j, wind=wind, drag=drag
    )


@pytest.mark.parametrize(
    ("links", "wind", "drag"),
    [(1, (0.6, 0.2), 0.5), (3, (0.6, 0.2), 0.8), (3, (0.6, 0.2), 0.0), (3, (0.0, 0.0), 0.8)],
    ids=["pendulum-wind-drag", "chain3-wind-drag", "chain3-wind", "chain3-drag"],
)
def test_drag_and_wind_match_the_ode(links, wind, drag):
    model = forced(links, wind, drag)
    # inertia 1e-12: the bobs' spin (I / (m L^2) ~ 5e-8 at 1e-9) would floor the error.
    errors = []
    for substeps in (1, 2):
        traj = ENGINE.simulate(model, 1 / 240, 1200, substeps=substeps, inertia=1e-12)
        errors.append(max_error(traj, chain_truth(model, traj.times, wind)))
    # Measured at dt = 1/240: 4.5e-10 (pendulum) .. 6.8e-7 (chain3, wind only); bound 3x.
    # A drag force held over each step instead errs 1.0e-3 / 2.2e-3 here.
    assert errors[0] < 2e-6
    # Drag is re-evaluated at every RK4 stage, so RK4 keeps fourth order: halving the step
    # cuts the error 16x (measured 15.3 .. 18.7).
    assert 11 < errors[0] / errors[1] < 22
    assert ("every force evaluation" in traj.settings["drag"]) == (drag > 0)
    assert ("xfrc_applied" in traj.settings["wind"]) == any(wind)
    assert mujoco.get_mjcb_passive() is None  # the hook is removed after the run


def test_iterations_have_no_effect_without_contacts():
    few = ENGINE.simulate(SPINNING_CHAIN, 1 / 240, 120, iterations=1)
    many = ENGINE.simulate(SPINNING_CHAIN, 1 / 240, 120, iterations=500)
    # No contact or equality constraint: the constraint solver never runs (bit-identical).
    np.testing.assert_array_equal(few.positions, many.positions)
    assert (few.settings["iterations"], many.settings["iterations"]) == (1, 500)


def test_settings_record_engine_version_and_mappings():
    traj = ENGINE.simulate(pendulum(10.0), 1 / 240, 2, integrator="euler", substeps=2)
    s = traj.settings
    assert (s["engine"], s["version"]) == ("mujoco", mujoco.__version__)
    assert (s["integrator"], s["substeps"], s["record_every"]) == ("euler", 2, 1)
    # the inertia actually used: the planar default (a hinge's bob, bob_inertia)
    assert s["inertia"] == 1e-12 and s["timestep"] == 1 / 480
    assert s["drag"].startswith("none") and s["wind"].startswith("none")


def test_unknown_setting_lists_the_valid_ones():
    valid = (
        "valid settings: energy, eq_dampratio, eq_impedance, eq_timeconst, inertia, "
        "integrator, iterations, pins, record_every, substeps"
    )
    with pytest.raises(SettingError, match=rf"unknown setting 'iteration'; {valid}$"):
        ENGINE.simulate(pendulum(10.0), 1 / 240, 1, iteration=3)


def test_bogus_integrator_is_rejected():
    with pytest.raises(SettingError, match="integrator: 'bogus' is not one of euler, rk4"):
        ENGINE.simulate(pendulum(10.0), 1 / 240, 1, integrator="bogus")


@pytest.mark.parametrize(
    ("model", "reason"),
    [
        (verlet.grid(2, 1, 0.1, 0.1, pinned=[0, 1]), "at least one free particle"),
        (stretched_rod(), "initial lengths equal to rest"),
        (
            verlet.Model(
                positions=[[0, 0], [0, -1]],
                velocities=[[0, 0], [0, 0.5]],
                masses=[np.inf, 1],
                i=[0],
                j=[1],
            ),
            "moves along its link",
        ),
        (
            verlet.Model(
                positions=[[0, 0], [0, -1], [1, -1], [1, 0]],
                velocities=[[0, 0], [0.5, 0], [0, 0], [0, 0]],
                masses=[np.inf, 1, 1, np.inf],
                i=[0, 1, 2],
                j=[1, 2, 3],
            ),
            "moves along its link",
        ),
    ],
    ids=[
        "all-pinned",
        "stretched",
        "radial-velocity",
        "loop-radial-velocity",
    ],
)
def test_unsupported_models_say_why(model, reason):
    assert reason in ENGINE.unsupported_reason(model)
    assert not ENGINE.supports(model)
    with pytest.raises(UnsupportedModel, match=reason):
        ENGINE.simulate(model, 1 / 240, 1)


def test_a_chain_deeper_than_the_xml_parser_allows_compiles():
    # MuJoCo's XML parser stops at 496 nested bodies; the spec has no such limit.
    model = verlet.chain(np.full(497, 0.1), 0.01, 0.01)
    setup = ENGINE.setup(model, 1 / 1000, defaults())
    with pytest.raises(ValueError, match="XML_ELEMENT_DEPTH_EXCEEDED"):
        mujoco.MjModel.from_xml_string(setup.spec.to_xml())
    traj = ENGINE.simulate(model, 1 / 1000, 1)
    np.testing.assert_allclose(traj.positions[0], model.positions, rtol=0, atol=1e-12)
    assert traj.blew_up_at is None and np.isfinite(traj.positions).all()


@pytest.fixture(scope="module")
def falling_1000():
    """A 1 m chain of 1000 links (1 mm, 1 g each) released horizontally at rest, 8 RK4
    steps of 0.1 ms; bob inertia 1e-12 kg m^2 = 1e-3 m l^2."""
    model = verlet.chain(np.full(1000, np.pi / 2), 1e-3, 1e-3, name="chain1000-horizontal")
    return model, ENGINE.simulate(model, 1e-4, 8, inertia=1e-12)


def test_thousand_link_chain_falls_freely_at_first(falling_1000):
    model, traj = falling_1000
    assert traj.blew_up_at is None and len(traj.times) == 9
    assert np.isfinite(traj.positions).all() and np.isfinite(traj.velocities).all()
    fall = traj.positions[:, 1:, 1] - model.positions[1:, 1]
    free = -G * traj.times**2 / 2
    # At rest the links carry no tension (r . a = -|v|^2 = 0 is met by a = -g on every
    # bob), so the tip falls as g t^2 / 2; tension builds only as v^2 grows, so the
    # corrections are of higher order in t, below round-off here (measured 1.3e-15 m of
    # 3.1e-6 m).
    np.testing.assert_allclose(fall[:, -1], free, rtol=0, atol=1e-12)
    # The first bob also spins its 1e-12 kg m^2 about the pivot: a = g m l^2 / (m l^2 + I)
    # (closed form at the horizontal), a deficit I / (m l^2 + I) = 9.99e-4 (measured
    # 9.987e-4 at 0.1 ms; the t^2 terms move it 0.03 %), 1 % tolerance.
    deficit = 1 - fall[1, 0] / free[1]
    assert deficit == pytest.approx(1e-12 / (1e-9 + 1e-12), rel=1e-2)


def test_thousand_link_chain_conserves_energy(falling_1000):
    model, traj = falling_1000
    energy = model.energy(traj.positions, traj.velocities)
    gained = 0.5 * (model.masses[1:, None] * traj.velocities[-1, 1:] ** 2).sum()
    # RK4 on a conservative system: measured drift 3.0e-11 J while 3.1e-5 J of kinetic
    # energy is gained (1e-6 relative); bound 30x the measured drift.
    assert np.abs(energy - energy[0]).max() < 1e-9
    assert gained > 3e-5  # the chain did fall: m g (g t^2 / 2) per bob, 3.1e-5 J in all
    assert model.strain(traj.positions).max() < 1e-12  # reduced coordinates: rigid links


def plain_loop(model: verlet.Model, dt: float, steps: int, **overrides) -> np.ndarray:
    """Bob positions (k, n, 2) from a plain mj_step loop with MuJoCo's own readout
    (xipos after mj_kinematics), every record_every-th step: the pre-rollout path."""
    settings = defaults(**overrides)
    setup = ENGINE.setup(model, dt, settings)
    m, d = setup.mjmodel, setup.mjdata
    d.xfrc_applied[1:, 0], d.xfrc_applied[1:, 2] = model.wind
    out = [d.xipos[1:, ::2].copy()]
    for s in range(1, steps + 1):
        mujoco.mj_step(m, d, settings["substeps"])
        if s % settings["record_every"] == 0:
            mujoco.mj_kinematics(m, d)
            out.append(d.xipos[1:, ::2].copy())
    pos = np.empty((len(out), *model.positions.shape))
    pos[:] = model.positions
    pos[:, setup.layout.particles] = out
    return pos


@pytest.mark.parametrize(
    ("model", "overrides", "chunk_bytes"),
    [
        (SPINNING_CHAIN, {}, mujoco_engine.CHUNK_BYTES),
        (SPINNING_CHAIN, {"substeps": 3, "record_every": 7}, mujoco_engine.CHUNK_BYTES),
        (branched(), {"integrator": "euler", "record_every": 5}, 4096),
        (forced(3, (0.6, 0.2), 0.0), {"substeps": 2}, 4096),
    ],
    ids=["chain10", "chain10-substeps-every7", "branched-euler-chunked", "wind-chunked"],
)
def test_rollout_equals_a_plain_step_loop(model, overrides, chunk_bytes, monkeypatch):
    monkeypatch.setattr(mujoco_engine, "CHUNK_BYTES", chunk_bytes)  # 4096: many chunks
    traj = ENGINE.simulate(model, 1 / 240, 120, **overrides)
    # The same MuJoCo steps; only the readout differs (sums of sin/cos of summed hinge
    # angles against MuJoCo's quaternion chain): round-off, measured <= 5.6e-16 m.
    np.testing.assert_allclose(
        traj.positions, plain_loop(model, 1 / 240, 120, **overrides), rtol=0, atol=1e-12
    )
    assert traj.info["step_seconds"] == traj.wall_seconds > 0
    assert traj.info["readout_seconds"] > 0
    assert "rollout" in traj.settings["stepping"]


@pytest.mark.parametrize("energy", [False, True], ids=["energy-off", "energy-on"])
def test_mujoco_energy_is_computed_only_when_asked(energy):
    setup = ENGINE.setup(pendulum(10.0), 1 / 240, defaults(energy=energy))
    on = bool(setup.mjmodel.opt.enableflags & mujoco.mjtEnableBit.mjENBL_ENERGY)
    assert on == energy
    traj = ENGINE.simulate(pendulum(10.0), 1 / 240, 4, energy=energy)
    assert ("energy" in traj.info) == energy
    assert traj.settings["mujoco_energy"].startswith("mjENBL_ENERGY on" if energy else "off")
