"""The DAE truth with inequality distances (reference.dae_limits): impacts, releases and
the motion between them against closed forms and one-degree-of-freedom ODEs in polar
coordinates, which share no code with the Cartesian DAE."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

import verlet
from experiments.scenarios import make_scenario
from reference import get_engine

G, L, DT = 9.81, 1.0, 1 / 240
# DOP853 at the truth's rtol = atol = 1e-12 over a few hundred steps, measured 4e-12 to
# 6e-12 m on each case below; 1e-9 leaves the margin of a thousand steps' tolerance
TRUTH = 1e-9


def _bob(kind: str, position, velocity=(0.0, 0.0)) -> verlet.Model:
    """A pin at the origin and a 1-kg bob joined by one limit of length L."""
    return verlet.Model(
        positions=np.array([[0.0, 0.0], position]),
        velocities=np.array([[0.0, 0.0], velocity]),
        masses=np.array([np.inf, 1.0]),
        i=np.array([0]),
        j=np.array([1]),
        rest=np.array([L]),
        kinds=[kind],
    )


def _pendulum(t0: float, theta0: float, omega0: float, t1: float, sign: float = -1.0):
    """theta(t) of theta'' = sign (g / L) sin theta (angle from the downward vertical for
    sign -1, from the upward one for +1), a dense solution from (t0, theta0, omega0)."""
    return solve_ivp(
        lambda _t, s: [s[1], sign * G / L * np.sin(s[0])],
        (t0, t1),
        [theta0, omega0],
        rtol=1e-13,
        atol=1e-14,
        dense_output=True,
    ).sol


def test_a_bob_on_a_slack_rope_falls_free_then_is_caught_inelastically():
    # at rest 0.6 m beside the pin on a 1-m rope (kind max): free fall until the rope is
    # taut at y = -0.8, the radial velocity taken by the impact, a pendulum after
    x0 = 0.6
    run = get_engine("dae").simulate(_bob("max", (x0, 0.0)), DT, 480, cache=False)
    y_hit = -np.sqrt(L**2 - x0**2)
    t_hit = np.sqrt(-2 * y_hit / G)
    t, p = run.times, run.positions[:, 1]
    before = t < t_hit
    fall = np.stack([np.full(before.sum(), x0), -0.5 * G * t[before] ** 2], axis=1)
    # DOP853 integrates a parabola exactly (a polynomial of its order): rounding
    assert np.abs(p[before] - fall).max() < 1e-12
    normal = np.array([x0, y_hit]) / L
    v_hit = np.array([0.0, -G * t_hit])
    tangential = v_hit - (v_hit @ normal) * normal
    theta0 = np.arctan2(x0, -y_hit)
    omega0 = tangential @ np.array([np.cos(theta0), np.sin(theta0)]) / L
    theta = _pendulum(t_hit, theta0, omega0, t[-1])(t[~before])[0]
    swing = L * np.stack([np.sin(theta), -np.cos(theta)], axis=1)
    assert np.abs(p[~before] - swing).max() < TRUTH
    # the impact takes exactly the radial kinetic energy, m (v . n)^2 / 2 (E(0) = 0)
    energy = run.info["energy"]
    assert energy[0] == 0.0
    assert energy[-1] == pytest.approx(-0.5 * (v_hit @ normal) ** 2, rel=1e-10)
    assert "1 limit events" in run.info["message"]


def test_a_rope_goes_slack_where_its_tension_vanishes_and_the_bob_flies_a_parabola():
    # from the bottom at v0^2 = 3.5 g L: the tension m (v^2 / L + g cos theta) reaches 0
    # at cos theta = (2 - v0^2 / (g L)) / 3 = -1/2 (120 degrees), reached after
    # the integral of L dtheta / v(theta); a parabola from there
    v0 = np.sqrt(3.5 * G * L)
    run = get_engine("dae").simulate(_bob("max", (0.0, -L), (v0, 0.0)), DT, 240, cache=False)
    cos_s = (2 - v0**2 / (G * L)) / 3
    theta_s = np.arccos(cos_s)
    speed = np.sqrt(v0**2 - 2 * G * L * (1 - cos_s))
    t_s = quad(
        lambda a: L / np.sqrt(v0**2 - 2 * G * L * (1 - np.cos(a))), 0, theta_s, epsabs=1e-14
    )[0]
    t, p = run.times, run.positions[:, 1]
    taut = t < t_s
    assert np.abs(np.linalg.norm(p[taut], axis=1) - L).max() < 1e-12  # projected: rounding
    start = L * np.array([np.sin(theta_s), -np.cos(theta_s)])
    v_s = speed * np.array([np.cos(theta_s), np.sin(theta_s)])
    s = t[~taut] - t_s
    flight = start + np.outer(s, v_s) + 0.5 * np.outer(s**2, [0.0, -G])
    inside = np.linalg.norm(flight, axis=1) < L  # until the rope catches it again
    assert inside.sum() > 100  # the flight lasts past the run's end: 125 samples
    assert np.abs(p[~taut][inside] - flight[inside]).max() < TRUTH


def test_a_particle_slides_off_a_sphere_where_the_normal_force_vanishes():
    # a min limit of radius L about a pin is a sphere; from rest 0.1 rad off its top the
    # particle slides and leaves it at cos theta = (2/3) cos theta0, then flies a parabola
    theta0 = 0.1
    start = L * np.array([np.sin(theta0), np.cos(theta0)])
    run = get_engine("dae").simulate(_bob("min", start), DT, 480, cache=False)
    theta_off = np.arccos(2 / 3 * np.cos(theta0))

    def leaves(_t, s):
        return s[0] - theta_off

    leaves.terminal = True
    slide = solve_ivp(
        lambda _t, s: [s[1], G / L * np.sin(s[0])],
        (0, 5),
        [theta0, 0.0],
        rtol=1e-13,
        atol=1e-14,
        events=leaves,
        dense_output=True,
    )
    t_off = slide.t_events[0][0]
    t, p = run.times, run.positions[:, 1]
    on = t < t_off
    theta = slide.sol(t[on])[0]
    assert np.abs(p[on] - L * np.stack([np.sin(theta), np.cos(theta)], axis=1)).max() < TRUTH
    omega = slide.sol(t_off)[1]
    off = L * np.array([np.sin(theta_off), np.cos(theta_off)])
    v_off = L * omega * np.array([np.cos(theta_off), -np.sin(theta_off)])
    s = t[~on] - t_off
    flight = off + np.outer(s, v_off) + 0.5 * np.outer(s**2, [0.0, -G])
    assert np.abs(p[~on] - flight).max() < TRUTH
    # never inside the sphere, by more than rounding
    assert np.linalg.norm(p, axis=1).min() > L * (1 - 1e-12)


@pytest.mark.parametrize("dim", [2, 3], ids=["planar", "3d"])
def test_the_ragdoll_with_limits_holds_them_and_shake_converges_to_it(dim):
    # the truth holds every limit to rounding; verlet shake (Gauss-Seidel to 1e-10)
    # converges to it at first order across the impacts: measured error ratios 1.63 to
    # 2.03 on halving dt / 8 -> dt / 16 -> dt / 32 over 1 s (order 1: 2); the bound 1.4
    # on each halving tells first order from none
    model = make_scenario("ragdoll", {"dim": dim, "limits": 0.9}).model
    truth = get_engine("dae").simulate(model, DT, 240)
    assert "limit events" in truth.info["message"]
    lim = np.flatnonzero(model.sides != 0)
    pos = truth.positions
    apart = np.linalg.norm(pos[:, model.j[lim]] - pos[:, model.i[lim]], axis=-1)
    assert (apart / model.rest[lim]).min() > 1 - 1e-12
    # some limit engages (a sample falls near it: measured 1.5e-5 and 0 above its bound)
    assert (apart / model.rest[lim]).min() < 1 + 1e-4 and "; 0 limit" not in truth.info["message"]
    errors = []
    for refine in (8, 16, 32):
        run = verlet.simulate(
            model, DT / refine, 240 * refine, method="shake", tolerance=1e-10,
            iterations=20_000, record_every=refine,
        )  # fmt: skip
        errors.append(float(np.linalg.norm(run.positions - pos, axis=-1).max()))
    assert errors[0] / errors[1] > 1.4 and errors[1] / errors[2] > 1.4, errors


def test_a_ragdoll_with_limits_let_go_is_solved_through_its_impacts():
    # the 3-D figure let go at its head at 0.5 s: three limits at once traded impacts for
    # ever at 1.668 s before RESTING (reference.dae_limits); the truth now reaches the end
    model = make_scenario("ragdoll", {"dim": 3, "limits": 0.9, "release_at": 0.5}).model
    run = get_engine("dae").simulate(model, DT, 480)
    assert len(run.times) == 481 and np.isnan(run.info.get("failed_at", np.nan))
    lim = np.flatnonzero(model.sides != 0)
    apart = np.linalg.norm(run.positions[:, model.j[lim]] - run.positions[:, model.i[lim]], axis=-1)
    assert (apart / model.rest[lim]).min() > 1 - 1e-12


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ("compliant", "compliant min limit"),
        ("violated", "is violated at t = 0"),
    ],
    ids=["compliant-limit", "violated-at-start"],
)
def test_limits_the_truth_cannot_hold_are_refused_with_the_reason(change, words):
    if change == "compliant":
        model = verlet.Model(
            positions=np.array([[0.0, 0.0], [0.0, 1.0]]),
            masses=np.array([np.inf, 1.0]),
            i=np.array([0]),
            j=np.array([1]),
            compliance=np.array([1e-3]),
            kinds=["min"],
        )
    else:
        model = _bob("min", (0.0, 0.5))  # half inside its 1-m minimum
    reason = get_engine("dae").unsupported_reason(model)
    assert reason is not None and words in reason
