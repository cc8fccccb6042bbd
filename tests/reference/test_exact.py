"""The exact engine: periods, modes, energy, t = 0 state, rigid links, cache, refusals."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import simpson

import verlet
from reference import npendulum, pendulum_period
from reference.closed_forms import normal_modes
from reference.engine import SettingError, UnsupportedModel
from reference.exact_engine import ExactEngine
from reference.registry import get_engine
from reference.topology import tree_of
from tests.reference.helpers import G, hermite_period, pendulum

ENGINE = ExactEngine()


def run(model: verlet.Model, dt: float, steps: int, **settings) -> verlet.Trajectory:
    """The exact engine without the disk cache (every test solves afresh)."""
    return ENGINE.simulate(model, dt, steps, cache=False, **settings)


@pytest.mark.parametrize("amplitude_deg", [10.0, 60.0, 150.0], ids=["10deg", "60deg", "150deg"])
def test_single_pendulum_period_matches_elliptic_form(amplitude_deg):
    model = pendulum(amplitude_deg)
    traj = run(model, 1 / 240, 2400)
    period = hermite_period(traj.times, traj.positions[:, 1, 0], traj.velocities[:, 1, 0])
    exact = pendulum_period(1.0, G, np.radians(amplitude_deg))
    # rtol = 1e-12 phase error and O(h^4) ~ 1e-12 interpolation: 1e-8 is the brief's bar.
    assert abs(period / exact - 1) < 1e-8


def test_two_link_right_hand_side_matches_textbook_double_pendulum():
    rng = np.random.default_rng(7)
    m1, m2, l1, l2 = 0.7, 1.9, 0.8, 0.45
    model = verlet.chain([0.3, -0.2], [l1, l2], [m1, m2])
    system = npendulum.chain_system(model, tree_of(model))
    px, py = np.ascontiguousarray(system.P.T)
    args = (system.B, system.inertia, px, py, 0.0)
    for _ in range(20):
        t1, t2, w1, w2 = rng.uniform(-3, 3, 4)
        d = t1 - t2
        den = 2 * m1 + m2 - m2 * np.cos(2 * d)
        a1 = (
            -G * (2 * m1 + m2) * np.sin(t1)
            - m2 * G * np.sin(t1 - 2 * t2)
            - 2 * np.sin(d) * m2 * (w2**2 * l2 + w1**2 * l1 * np.cos(d))
        ) / (l1 * den)
        a2 = (
            2
            * np.sin(d)
            * (w1**2 * l1 * (m1 + m2) + G * (m1 + m2) * np.cos(t1) + w2**2 * l2 * m2 * np.cos(d))
        ) / (l2 * den)
        out = npendulum.rhs(0.0, np.array([t1, t2, w1, w2]), *args)
        # Same equations in two algebraic forms: they agree to rounding (~1e-15 relative).
        np.testing.assert_allclose(out, [w1, w2, a1, a2], rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("mode", [0, 1, 2], ids=["mode0", "mode1", "mode2"])
def test_chain_released_in_a_normal_mode_oscillates_at_its_frequency(mode):
    base = verlet.chain([0.0, 0.0, 0.0], [0.3, 0.2, 0.25], [1.0, 0.6, 0.8])
    freqs, shapes = normal_modes(base, shapes=True)
    amplitude = 1e-4  # rad
    angles = amplitude * shapes[:, mode] / np.max(np.abs(shapes[:, mode]))
    model = verlet.chain(angles, [0.3, 0.2, 0.25], [1.0, 0.6, 0.8])
    period = 2 * np.pi / freqs[mode]
    dt = period / 60
    traj = run(model, dt, 600)
    theta, omega = traj.info["theta"], traj.info["omega"]
    measured = hermite_period(traj.times, theta[:, 0], omega[:, 0])
    # The nonlinear frequency shift is O(amplitude^2) = 1e-8; 1e-6 leaves a margin of 100.
    assert abs(measured / period - 1) < 1e-6
    # The other modes stay unexcited up to the O(amplitude^3) nonlinear coupling.
    q = np.linalg.solve(shapes, theta.T)
    others = np.delete(q, mode, axis=0)
    assert np.max(np.abs(others)) < 1e-6 * np.max(np.abs(q[mode]))


def _range(model: verlet.Model, traj: verlet.Trajectory) -> np.ndarray:
    """(E(t) - E(0)) / (E(0) - V_down) from Model.energy (independent of the engine's)."""
    e = model.energy(traj.positions, traj.velocities)
    down = verlet.chain(np.zeros(model.constraint_count), model.rest, model.masses[1:])
    v_down = float(down.energy(down.positions, down.velocities))
    return (e - e[0]) / (e[0] - v_down)


ENERGY_CASES = {
    "pendulum-60deg-10s": (pendulum(60.0), 1 / 240, 2400),
    "chain10-horizontal-2s": (verlet.chain(np.full(10, np.pi / 2), 0.1, 0.1), 1 / 240, 480),
    "rope50-horizontal-1s": (verlet.chain(np.full(50, np.pi / 2), 0.02, 0.02), 1 / 240, 240),
}


@pytest.mark.parametrize("case", list(ENERGY_CASES), ids=list(ENERGY_CASES))
def test_energy_is_conserved_without_drag(case):
    model, dt, steps = ENERGY_CASES[case]
    traj = run(model, dt, steps)
    drift = np.max(np.abs(_range(model, traj)))
    # The brief's bar; measured 1e-11 (pendulum) to 1e-13 (chains) at rtol = 1e-12.
    assert drift < 1e-9
    assert traj.info["energy_drift"] < 1e-9
    assert traj.blew_up_at is None


def test_energy_with_drag_decreases_by_the_dissipated_work():
    model = verlet.chain([1.2, 0.4, -0.3], [0.3, 0.2, 0.25], [1.0, 0.6, 0.8], drag=0.4)
    traj = run(model, 1 / 240, 1200)
    e = model.energy(traj.positions, traj.velocities)
    assert np.all(np.diff(e) < 0)
    m = model.masses[1:]
    v = traj.velocities[:, 1:]
    power = model.drag * np.einsum("n,knd,knd->k", m, v, v)
    dissipated = simpson(power, x=traj.times)
    # dE/dt = -drag sum m v^2 exactly; Simpson's O(h^4) error at h = 1/240 is ~1e-8 of it.
    assert abs((e[0] - e[-1]) / dissipated - 1) < 1e-6


def test_wind_tilts_the_equilibrium_and_stiffens_the_pendulum():
    wind_n, mass, length = 3.0, 1.0, 0.8
    tilt = np.arctan2(wind_n, mass * G)
    g_eff = np.hypot(G, wind_n / mass)
    at_rest = verlet.Model(
        positions=[[0.0, 0.0], [length * np.sin(tilt), -length * np.cos(tilt)]],
        masses=[np.inf, mass],
        i=[0],
        j=[1],
        wind=[wind_n, 0.0],
    )
    still = run(at_rest, 1 / 240, 480)
    # A state at the exact equilibrium stays there up to the tolerances (1e-12).
    assert np.max(np.abs(still.positions - at_rest.positions)) < 1e-10
    hanging = verlet.Model(
        positions=[[0.0, 0.0], [0.0, -length]], masses=[np.inf, mass], i=[0], j=[1], wind=[3.0, 0]
    )
    traj = run(hanging, 1 / 240, 2400)
    th, om = traj.info["theta"][:, 0] - tilt, traj.info["omega"][:, 0]
    period = hermite_period(traj.times, th, om)
    # Released at rest 'tilt' from the tilted equilibrium under g_eff: elliptic period.
    assert abs(period / pendulum_period(length, g_eff, tilt) - 1) < 1e-8
    assert (
        np.max(np.abs(traj.info["energy"] - traj.info["energy"][0]))
        < 1e-9 * (traj.info["energy_range"])
    )


def _moving_chain(n: int, seed: int) -> verlet.Model:
    rng = np.random.default_rng(seed)
    return verlet.chain(
        rng.uniform(-2, 2, n),
        rng.uniform(0.05, 0.3, n),
        rng.uniform(0.1, 2, n),
        pivot=(0.3, 1.7),
        angular_velocities=rng.uniform(-3, 3, n),
    )


@pytest.mark.parametrize("n", [1, 10, 50], ids=["1link", "10links", "50links"])
def test_first_sample_reproduces_the_model_state(n):
    model = _moving_chain(n, seed=n)
    traj = run(model, 1 / 240, 4)
    # Angles are read back from the positions: only rounding separates the two states.
    assert np.max(np.abs(traj.positions[0] - model.positions)) < 1e-12
    assert np.max(np.abs(traj.velocities[0] - model.velocities)) < 1e-12
    assert np.all(traj.positions[:, 0] == model.positions[0])
    assert traj.times.shape == (5,)
    assert np.max(model.strain(traj.positions)) < 1e-12


@pytest.mark.parametrize(
    "steps, every", [(0, 1), (7, 3), (240, 5)], ids=["0steps", "7by3", "240by5"]
)
def test_samples_fall_on_the_solver_times(steps, every):
    model = _moving_chain(3, seed=5)
    traj = run(model, 0.01, steps, record_every=every)
    ref = verlet.simulate(model, 0.01, steps, record_every=every)
    # Bit-equal times let metrics pair samples of different engines without searching.
    assert np.array_equal(traj.times, ref.times)
    assert traj.positions.shape == ref.positions.shape == (steps // every + 1, 4, 2)


@pytest.mark.parametrize(
    "inertia, amplitude_deg",
    [(0.01, 5.0), (0.1, 5.0), (0.1, 60.0)],
    ids=["I=0.01-5deg", "I=0.1-5deg", "I=0.1-60deg"],
)
def test_rigid_link_bob_is_a_physical_pendulum(inertia, amplitude_deg):
    mass, length = 1.0, 0.5
    model = pendulum(amplitude_deg, length=length, mass=mass)
    traj = run(model, 1 / 240, 2400, link_inertia=inertia)
    assert traj.settings["truth"] == "dop853-rigid-link"
    period = hermite_period(traj.times, traj.positions[:, 1, 0], traj.velocities[:, 1, 0])
    equivalent = (mass * length**2 + inertia) / (mass * length)
    a = np.radians(amplitude_deg)
    # (m l^2 + I) theta'' = -m g l sin(theta) is a simple pendulum of the equivalent length.
    assert abs(period / pendulum_period(equivalent, G, a) - 1) < 1e-8
    small = 2 * np.pi * np.sqrt((mass * length**2 + inertia) / (mass * G * length))
    # The small-amplitude form is low by the finite-amplitude factor 1 + a^2/16 + O(a^4).
    assert abs(period / small - 1 - a**2 / 16) < a**4 / 100
    point = run(model, 1 / 240, 2400)
    assert point.settings["truth"] == "dop853-point-mass"
    assert not np.allclose(point.positions, traj.positions, atol=1e-3)


def test_cache_serves_the_same_bits_and_keys_on_dt(tmp_path, monkeypatch):
    monkeypatch.setenv("VERLET_BENCH_CACHE", str(tmp_path))
    model = _moving_chain(5, seed=3)
    first = ENGINE.simulate(model, 1 / 240, 240, record_every=2)
    second = ENGINE.simulate(model, 1 / 240, 240, record_every=2)
    assert first.settings["cached"] is False and second.settings["cached"] is True
    assert len(list(tmp_path.glob("*.npz"))) == 1
    for name in ("times", "positions", "velocities"):
        assert np.array_equal(getattr(first, name), getattr(second, name))
    assert np.array_equal(first.info["energy"], second.info["energy"])
    other = ENGINE.simulate(model, 1 / 100, 100, record_every=2)  # samples the first has not
    assert other.settings["cached"] is False
    assert other.info["cache_key"] != first.info["cache_key"]
    # the same solution (to the tolerance) at 0.1 s and 0.2 s, sampled by both
    np.testing.assert_allclose(other.positions[[5, 10]], first.positions[[12, 24]], atol=1e-9)
    (tmp_path / f"{first.info['cache_key']}.npz").write_bytes(b"not a zip")
    again = ENGINE.simulate(model, 1 / 240, 240, record_every=2)
    assert again.settings["cached"] is False
    assert np.array_equal(again.positions, first.positions)
    off = ENGINE.simulate(model, 1 / 240, 240, record_every=2, cache=False)
    assert off.settings["cached"] is False


def test_settings_record_engine_version_and_mappings():
    traj = get_engine("exact").simulate(pendulum(30.0), 0.01, 10, cache=False)
    s = traj.settings
    assert s["engine"] == "exact" and s["version"] == ENGINE.version
    assert (s["rtol"], s["atol"], s["link_inertia"], s["record_every"]) == (1e-12, 1e-12, 0.0, 1)
    assert {"drag_mapping", "wind_mapping", "damping_mapping"} <= set(s)


UNSUPPORTED = {
    "cloth-grid": (verlet.grid(4, 3, 0.1, 0.1, pinned=[0]), "tree"),
    "3d-chain": (
        verlet.Model(positions=[[0, 0, 0], [0.0, 0.0, -1.0]], masses=[np.inf, 1.0], i=[0], j=[1]),
        "planar",
    ),
    "two-pins": (verlet.grid(3, 1, 0.1, 0.1, pinned=[0, 2]), "pinned"),
    "branching-tree": (
        verlet.Model(
            positions=[[0, 0], [0, -1], [-0.5, -1.5], [0.5, -1.5]],
            masses=[np.inf, 1, 1, 1],
            i=[0, 1, 1],
            j=[1, 2, 3],
        ),
        "serial",
    ),
    "sideways-gravity": (
        verlet.Model(
            positions=[[0, 0], [0, -1]], masses=[np.inf, 1], i=[0], j=[1], gravity=[1, -9]
        ),
        "gravity",
    ),
    "stretched-link": (
        verlet.Model(positions=[[0, 0], [0, -1.1]], masses=[np.inf, 1], i=[0], j=[1], rest=[1.0]),
        "lengths equal to rest",
    ),
}


@pytest.mark.parametrize("case", list(UNSUPPORTED), ids=list(UNSUPPORTED))
def test_unsupported_models_are_refused_with_a_reason(case):
    model, word = UNSUPPORTED[case]
    reason = ENGINE.unsupported_reason(model)
    assert reason is not None and word in reason
    assert not ENGINE.supports(model)
    with pytest.raises(UnsupportedModel, match=f"^exact: .*{word}"):
        ENGINE.simulate(model, 0.01, 10)


def test_unknown_setting_lists_the_valid_ones():
    with pytest.raises(SettingError, match=r"unknown setting 'substeps'.*link_inertia.*rtol"):
        ENGINE.simulate(pendulum(30.0), 0.01, 10, substeps=2)
    with pytest.raises(SettingError, match="link_inertia"):
        ENGINE.simulate(pendulum(30.0), 0.01, 10, link_inertia=-1.0)


def _counting_solves(monkeypatch) -> list[int]:
    """Count the DOP853 solves of the exact engine from here on."""
    calls: list[int] = []
    real = npendulum.integrate

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(npendulum, "integrate", counted)
    return calls


def test_a_coarser_sampling_of_one_solve_is_its_samples(tmp_path, monkeypatch):
    monkeypatch.setenv("VERLET_BENCH_CACHE", str(tmp_path))
    model = _moving_chain(5, seed=3)
    fine = ENGINE.simulate(model, 1 / 240, 480)  # 2 s
    calls = _counting_solves(monkeypatch)
    coarse = ENGINE.simulate(model, 1 / 60, 120)
    assert calls == [] and coarse.settings["cached"] is True
    assert coarse.info["cache_key"] != fine.info["cache_key"]
    assert np.array_equal(coarse.positions, fine.positions[::4])
    assert np.array_equal(coarse.velocities, fine.velocities[::4])
    assert np.array_equal(coarse.info["energy"], fine.info["energy"][::4])
    direct = run(model, 1 / 60, 120)
    assert np.array_equal(coarse.times, direct.times)
    # the same DOP853 steps, sampled at times that differ by at most an ulp (~4e-16 s):
    # the speeds (< 10 m/s) move the samples by < 1e-14 m
    assert np.abs(coarse.positions - direct.positions).max() < 1e-13
    assert coarse.blew_up_at is None and direct.blew_up_at is None
    # served once, then stored under its own key (the one solve: the direct one)
    assert ENGINE.simulate(model, 1 / 60, 120).settings["cached"] is True and calls == [1]


@pytest.mark.parametrize(
    ("dt", "steps", "why"),
    [(1 / 60, 60, "another-end"), (1 / 100, 200, "no-whole-stride")],
    ids=["another-end", "no-whole-stride"],
)
def test_a_truth_that_is_no_sampling_of_a_stored_one_is_solved(
    tmp_path, monkeypatch, dt, steps, why
):
    monkeypatch.setenv("VERLET_BENCH_CACHE", str(tmp_path))
    model = _moving_chain(5, seed=3)
    ENGINE.simulate(model, 1 / 240, 480)
    calls = _counting_solves(monkeypatch)
    assert ENGINE.simulate(model, dt, steps).settings["cached"] is False
    assert calls == [1], why


def test_a_cut_family_index_or_a_lost_member_costs_a_solve_only(tmp_path, monkeypatch):
    monkeypatch.setenv("VERLET_BENCH_CACHE", str(tmp_path))
    model = _moving_chain(5, seed=3)
    fine = ENGINE.simulate(model, 1 / 240, 480)
    (index,) = tmp_path.glob("*.family")
    with open(index, "a") as fh:
        fh.write("0x1.1p-8 48")  # a line cut by a kill
    calls = _counting_solves(monkeypatch)
    assert ENGINE.simulate(model, 1 / 120, 240).settings["cached"] is True and calls == []
    (tmp_path / f"{fine.info['cache_key']}.npz").unlink()
    half = ENGINE.simulate(model, 1 / 120, 240)  # stored itself when served: still there
    assert half.settings["cached"] is True and calls == []
    assert ENGINE.simulate(model, 1 / 30, 60).settings["cached"] is True  # from the 1/120
    (tmp_path / f"{half.info['cache_key']}.npz").unlink()
    for path in tmp_path.glob("*.npz"):
        path.unlink()
    assert ENGINE.simulate(model, 1 / 30, 60).settings["cached"] is False and calls == [1]
    keys = [line.split()[2] for line in index.read_text().splitlines() if len(line.split()) == 3]
    assert len(keys) == len(set(keys)) == 3  # 1/240, 1/120, 1/30: a member solved again once


def test_a_finer_member_that_failed_fails_the_coarse_one_at_its_first_missing_sample():
    model = _moving_chain(3, seed=1)
    params = {"rtol": 1e-12, "atol": 1e-12, "link_inertia": 0.0, "equations": 0}
    family = ENGINE._family(model, params, 1 / 60, 4, 1)  # samples at 0, 1/60, ..., 4/60
    assert family.samples == 5 and family.spacing == 1 / 60
    rows = 7  # a 1/120 member reached 7 of its 9 samples (0 .. 6/120), then failed
    fine = {
        name: np.arange(rows * 2.0).reshape(rows, 2)
        for name in ("positions", "velocities", "theta", "omega")
    }
    fine |= {"energy": np.arange(rows * 1.0), "times": np.arange(rows) / 120}
    fine["failed_at"] = np.float64(7 / 120)
    out = family.subsample(fine, 2)
    assert out["positions"].shape[0] == 4  # 0, 2/120, 4/120, 6/120
    assert np.array_equal(out["times"], np.arange(4) * (1 / 60))
    assert float(out["failed_at"]) == 4 * (1 / 60)
