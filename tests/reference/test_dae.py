"""The DAE truth: the exact chain ODE, closed forms (hanging shape, normal mode, spring),
conservation on a 3-D net with loops and two pins, refusals and the cache."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import verlet
from experiments.scenarios import make_scenario
from reference.closed_forms import hanging_shape, normal_modes
from reference.dae_engine import DaeEngine
from reference.exact_engine import ExactEngine
from tests.reference.helpers import G, hermite_period

ENGINE_TYPE = DaeEngine
EXACT = ExactEngine()


def run(engine: DaeEngine, model: verlet.Model, dt: float, steps: int, **settings):
    """The DAE without the disk cache (every test solves afresh)."""
    return engine.simulate(model, dt, steps, cache=False, **settings)


# scenario, duration [s], record_every, restart: the three chains. The pendulum
# keeps every 4th step (its integrator steps are longer than dt, so a restart per step
# would cost 4x the evaluations for samples nobody compares).
AGREEMENT = {
    "pendulum-60deg-10s": ("pendulum", 10.0, 4, True),
    "double-pendulum-2s": ("double-pendulum", 2.0, 1, True),
    "chain10-1s": ("chain", 1.0, 1, True),
    "chain10-1s-one-solve": ("chain", 1.0, 1, False),
}


@pytest.mark.parametrize("case", list(AGREEMENT), ids=list(AGREEMENT))
def test_agrees_with_the_exact_chain_ode(engine, case):
    name, duration, every, restart = AGREEMENT[case]
    scen = make_scenario(name)
    steps = round(duration / scen.dt)
    dae = run(engine, scen.model, scen.dt, steps, record_every=every, restart=restart)
    exact = EXACT.simulate(scen.model, scen.dt, steps, cache=False, record_every=every)
    assert dae.blew_up_at is None
    np.testing.assert_array_equal(dae.times, exact.times)
    err = np.linalg.norm(dae.positions - exact.positions, axis=-1).max()
    # the bar; both solve to rtol = atol = 1e-12 and measured 6e-13 to 5e-12 m
    assert err < 1e-9


def test_wind_and_drag_enter_as_the_exact_chain_takes_them(engine):
    base = verlet.chain([1.2, 0.4, -0.3], [0.3, 0.2, 0.25], [1.0, 0.6, 0.8], drag=0.4)
    model = dataclasses.replace(base, wind=np.array([0.5, 0.0]))
    dae = run(engine, model, 1 / 240, 240)
    exact = EXACT.simulate(model, 1 / 240, 240, cache=False)
    # the exact engine takes wind and drag as generalized forces of the same m g + wind
    # and -drag v: the same motion, to the 1e-9 m bar (measured 4e-13 m)
    assert np.linalg.norm(dae.positions - exact.positions, axis=-1).max() < 1e-9


def test_the_hanging_rope_keeps_its_closed_form_rest_shape(engine):
    model = make_scenario("hanging-rope", {"drag": 0.0}).model  # no drag to hide a push
    shape = hanging_shape(model)
    tr = run(engine, dataclasses.replace(model, positions=shape), 1 / 240, 480, record_every=8)
    # the closed form closes on the pin to 1e-11 of the rope's length: at equilibrium no
    # net force is left, so nothing grows beyond that error (measured 3e-15 m); a wrong
    # weight or tension would swing the rope by centimetres within the 2 s
    assert np.abs(tr.positions - shape).max() < 1e-10


def test_the_released_hanging_rope_settles_to_the_rest_shape(engine):
    # drag 12 /s damps the slowest mode (about 6 rad/s) near the critical rate: from the
    # V's 5 cm offset the settled error after 3 s is e^(-18) of it, ~1e-9 m; at the
    # scenario's drag 2 /s it would take 10 s to reach 2e-6 m
    model = make_scenario("hanging-rope", {"drag": 12.0}).model
    tr = run(engine, model, 1 / 240, 720, record_every=24)
    off = np.linalg.norm(tr.positions[-1] - hanging_shape(model), axis=-1).max()
    # 100x the estimate above (measured 3e-10 m): the higher modes decay at drag / 2 too
    assert off < 1e-7


@pytest.mark.parametrize("mode", [0], ids=["lowest-mode"])
def test_the_hanging_chain_oscillates_at_its_normal_mode_frequency(engine, mode):
    lengths, masses = [0.3, 0.2, 0.25], [1.0, 0.6, 0.8]
    freqs, shapes = normal_modes(verlet.chain([0.0] * 3, lengths, masses), shapes=True)
    amplitude = 1e-4  # rad
    angles = amplitude * shapes[:, mode] / np.max(np.abs(shapes[:, mode]))
    period = 2 * np.pi / freqs[mode]
    tr = run(engine, verlet.chain(angles, lengths, masses), period / 60, 600)
    measured = hermite_period(tr.times, tr.positions[:, 1, 0], tr.velocities[:, 1, 0])
    # the nonlinear frequency shift is O(amplitude^2) = 1e-8, the Hermite crossings
    # O(h^4) ~ 1e-8 of a period at 60 samples: 1e-6 leaves a margin of 100 (measured 4e-10)
    assert abs(measured / period - 1) < 1e-6


def test_a_compliant_link_oscillates_as_the_spring_it_is(engine):
    mass, compliance, rest, stretch0 = 0.5, 2e-3, 0.4, 0.03
    model = verlet.Model(
        positions=[[0.0, 0.0], [0.0, -(rest + stretch0)]],
        masses=[np.inf, mass],
        i=[0],
        j=[1],
        rest=[rest],
        compliance=[compliance],
    )
    tr = run(engine, model, 1 / 240, 240)
    sag = mass * G * compliance  # static stretch under the weight
    omega = 1.0 / np.sqrt(mass * compliance)  # k = 1 / compliance
    y = -(rest + sag) - (stretch0 - sag) * np.cos(omega * tr.times)
    # force -(l - l0) / compliance along the bond: a harmonic oscillator in y, exactly
    # straight below the pin; 1e-9 m is the bar for the chains (measured 4e-15)
    assert np.abs(tr.positions[:, 1, 1] - y).max() < 1e-9
    assert np.abs(tr.positions[:, 1, 0]).max() == 0.0


def test_a_3d_net_with_loops_and_two_pins_keeps_its_constraints_and_energy(engine):
    scen = make_scenario("cloth-3d", {"width": 3, "height": 3})
    model = scen.model
    tr = run(engine, model, scen.dt, round(scen.duration / scen.dt))
    assert model.dim == 3 and model.pinned.sum() == 2 and model.constraint_count == 12
    # projected at every output to 1e-15: the strain left is the rounding of |x| ~ 0.3 m
    # against 0.1 m links (measured 1e-15); 1e-13 is 100x that
    assert model.strain(tr.positions).max() < 1e-13
    assert tr.info["residual"] < 1e-13
    # no drag: kinetic + gravity + wind energy is conserved up to the integrator's
    # tolerance 1e-12 per step (measured 9e-14 of the largest kinetic energy over 1 s)
    free = ~model.pinned
    e = model.energy(tr.positions, tr.velocities)
    e = e - np.einsum("knd,d->k", tr.positions[:, free], model.wind)
    m = np.where(free, model.masses, 0.0)
    kinetic = 0.5 * np.einsum("n,knd,knd->k", m, tr.velocities, tr.velocities)
    assert np.abs(e - e[0]).max() / kinetic.max() < 1e-10
    assert tr.info["energy_drift"] < 1e-10


def test_the_conical_pendulum_keeps_its_angle_rate_and_angular_momentum(engine):
    a = np.radians(45.0)
    w = np.sqrt(G / np.cos(a))  # the conical rate of a 1 m rod
    model = make_scenario("spherical-pendulum", {"polar": 45.0, "spin": w}).model
    tr = run(engine, model, 1 / 240, 480, record_every=4)
    x, v = tr.positions[:, 1], tr.velocities[:, 1]
    polar = np.arctan2(np.hypot(x[:, 0], x[:, 1]), -x[:, 2])
    azimuth = np.unwrap(np.arctan2(x[:, 1], x[:, 0]))
    lz = x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]  # per unit mass; gravity has no torque on it
    # closed form: constant polar angle, azimuth w t; the DAE's only error is its
    # tolerance 1e-12 per step (measured 1e-15 for all three over 2 s)
    assert np.abs(polar - a).max() < 1e-9
    assert np.abs(azimuth - azimuth[0] - w * tr.times).max() < 1e-9
    assert np.ptp(lz) < 1e-9 * abs(lz[0])


def test_dependent_constraints_are_refused_with_a_reason(engine):
    # the top row hangs taut and straight between its pins: the middle particle's two
    # links pull along one line, so J M^-1 J^T is singular
    taut = verlet.grid(3, 3, 0.1, 0.1, pinned=(0, 2), plane="xz")
    reason = engine.unsupported_reason(taut)
    assert reason is not None and "independent rigid constraints" in reason
    assert engine.supports(make_scenario("cloth-3d").model)


def test_the_cache_serves_the_same_solution_and_keys_every_setting(engine, private_truth_cache):
    model = make_scenario("chain", {"links": 3}).model
    first = engine.simulate(model, 1 / 240, 24)
    again = engine.simulate(model, 1 / 240, 24)
    other = engine.simulate(model, 1 / 240, 24, restart=False)
    assert not first.settings["cached"] and again.settings["cached"]
    np.testing.assert_array_equal(again.positions, first.positions)
    assert not other.settings["cached"]
    assert other.info["cache_key"] != first.info["cache_key"]
