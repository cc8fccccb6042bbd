"""Compliant constraints of jakobsen and shake as explicit spring forces (verlet.springs):
statics, the spring-mass period, energy, explicit Euler's growth, one-sided springs and
the stability limit."""

from __future__ import annotations

import numpy as np
import pytest

import verlet
from verlet import springs
from verlet.stepper import compliance_mapping

G = 9.81
SHAKE_INTEGRATORS = ("verlet", "symplectic-euler", "yoshida4")
RUNS = [("jakobsen", integ) for integ in SHAKE_INTEGRATORS[:2]] + [
    ("shake", integ) for integ in SHAKE_INTEGRATORS
]


def hanging_chain(compliance: np.ndarray, m: float = 0.05, link: float = 0.1) -> verlet.Model:
    """A vertical chain of len(compliance) links from a pin, each particle of mass m [kg],
    at its static equilibrium: link k carries the weight m g (n - k) of the particles below
    it and so stretches by compliance_k m g (n - k) (rigid links by nothing)."""
    n = compliance.shape[0]
    stretch = compliance * m * G * (n - np.arange(n))
    y = -np.concatenate([[0.0], np.cumsum(link + stretch)])
    return verlet.Model(
        positions=np.stack([np.zeros(n + 1), y], axis=1),
        masses=np.r_[np.inf, np.full(n, m)],
        i=np.arange(n),
        j=np.arange(1, n + 1),
        rest=np.full(n, link),
        compliance=compliance,
    )


def spring_mass(k: float, m: float, rest: float, y0: float, kind: str = "equal") -> verlet.Model:
    """A particle of mass m [kg] at (0, y0) [m], at rest, on a spring of stiffness k
    [N/m] and rest length ``rest`` [m] to a pin at the origin."""
    return verlet.Model(
        positions=[[0.0, 0.0], [0.0, y0]],
        masses=[np.inf, m],
        i=[0],
        j=[1],
        rest=[rest],
        compliance=[1.0 / k],
        kinds=[kind],
    )


@pytest.mark.parametrize("links", ["all-springs", "mixed"])
@pytest.mark.parametrize(("method", "integrator"), RUNS, ids=["-".join(r) for r in RUNS])
def test_a_compliant_hanging_chain_at_its_static_equilibrium_stays_there(links, method, integrator):
    # every force balances at the closed-form equilibrium, so each step moves nothing but
    # rounding (measured 0 to 6e-16 m over 1 s); bound 1e-12 m. "mixed": every other link
    # rigid, projected beside the springs: SHAKE holds those to its tolerance, |r - L| <
    # tolerance L per link (measured 2.4e-12 m at the default 1e-10), so 1e-13 here
    comp = np.full(6, 2e-3) if links == "all-springs" else np.array([2e-3, 0.0] * 3)
    model = hanging_chain(comp)
    traj = verlet.simulate(
        model, 1 / 240, 240, method=method, integrator=integrator, tolerance=1e-13
    )
    assert traj.blew_up_at is None
    assert np.max(np.abs(traj.positions - model.positions)) < 1e-12
    assert traj.settings["compliance_mapping"] == "spring forces"


@pytest.mark.parametrize("dt", [1 / 240, 1 / 480], ids=["dt-1/240", "dt-1/480"])
@pytest.mark.parametrize(("method", "integrator"), RUNS[:2] + RUNS[2:4], ids=lambda r: r)
def test_a_spring_mass_from_a_pin_oscillates_with_the_closed_form_period(dt, method, integrator):
    # y'' = -(k / m) (y - y_eq): period 2 pi sqrt(m / k). The central difference (and
    # symplectic Euler, the same map for x) has the discrete period
    # 2 pi h / arccos(1 - (w h)^2 / 2) = T (1 - (w h)^2 / 24 + O((w h)^4)): the measured
    # one (10 periods, linearly interpolated up-crossings, measured 7e-8 off it) must be
    # within 1e-6 of it and within the second-order bound 1.01 (w h)^2 / 24 of T (the
    # O((w h)^4) term is 0.2 % of the leading one at w h = 0.13)
    k, m, rest = 100.0, 0.1, 0.3
    y_eq = -(rest + m * G / k)
    model = spring_mass(k, m, rest, y_eq - 0.02)
    omega = np.sqrt(k / m)
    period = 2 * np.pi / omega
    traj = verlet.simulate(model, dt, int(10 * period / dt), method=method, integrator=integrator)
    y = traj.positions[:, 1, 1] - y_eq
    up = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    crossings = traj.times[up] + dt * -y[up] / (y[up + 1] - y[up])
    measured = np.polyfit(np.arange(crossings.size), crossings, 1)[0]
    discrete = 2 * np.pi * dt / np.arccos(1 - (omega * dt) ** 2 / 2)
    assert abs(measured / discrete - 1) < 1e-6
    assert abs(measured / period - 1) < 1.01 * (omega * dt) ** 2 / 24
    assert np.all(traj.positions[:, 1, 0] == 0.0)  # nothing pushes it sideways


def elastic_energy(model: verlet.Model, positions: np.ndarray) -> np.ndarray:
    """sum (l - rest)^2 / (2 c) over the compliant constraints [J], shape (k,)."""
    length = np.linalg.norm(positions[:, model.j] - positions[:, model.i], axis=-1)
    soft = model.compliance > 0
    return 0.5 * np.sum((length[:, soft] - model.rest[soft]) ** 2 / model.compliance[soft], -1)


def test_the_energy_of_a_compliant_chain_under_shake_stays_bounded():
    # SHAKE with explicit springs is symplectic: its energy error oscillates at O(dt^2)
    # and does not drift. A 2-link chain (a rigid link, then a spring, 30 and 15 degrees)
    # for 40 s: the largest error over the first 4 s gives C = error / dt^2 at two dts;
    # the two C agree to second order (measured error ratio 3.97-4.0 per halving, bound
    # 3.5-4.5) and the whole run stays within 1.2 C dt^2 (measured 1.06; a drift grows
    # linearly, 10x over the run)
    base = verlet.chain(np.radians([30.0, 15.0]), 0.25, 0.1)
    model = verlet.Model(
        positions=base.positions, masses=base.masses, i=base.i, j=base.j, compliance=[0.0, 1e-3]
    )
    first, whole = [], []
    for dt in (1 / 480, 1 / 960):
        traj = verlet.simulate(model, dt, round(40 / dt), method="shake")
        energy = model.energy(traj.positions, traj.velocities)
        energy = energy + elastic_energy(model, traj.positions)
        error = np.abs(energy - energy[0])
        first.append(error[: round(4 / dt)].max() / dt**2)
        whole.append(error.max() / dt**2)
    assert 3.5 / 4 < first[0] / first[1] < 4.5 / 4
    assert whole[0] < 1.2 * first[0] and whole[1] < 1.2 * first[1]


@pytest.mark.parametrize(("kind", "y0"), [("max", -0.1), ("min", 0.5)])
def test_a_one_sided_spring_acts_only_past_its_rest_length(kind, y0):
    # a max spring (a slack rope link) is slack while shorter than rest, a min one (a
    # pogo below the particle) while longer: the particle falls free, Verlet's parabola
    # exact to rounding (measured 1e-14 m; bound 1e-12), for 0.2 m; then the spring
    # stops it at the stretch s of energy balance m g (0.2 + s) = k s^2 / 2. The samples
    # miss the turning point by up to h / 2, (w h)^2 / 8 relative, and Verlet's energy
    # error is O((w h)^2): bound (w h)^2 / 4 (measured 0.15 % at w h = 0.13, bound 0.43 %)
    k, m, rest, dt = 100.0, 0.1, 0.3, 1 / 240
    traj = verlet.simulate(spring_mass(k, m, rest, y0, kind), dt, 120, method="shake")
    length = np.abs(traj.positions[:, 1, 1])
    slack = length < rest if kind == "max" else length > rest
    contact = int(np.argmin(slack))
    assert contact > 0 and not slack[contact]
    parabola = y0 - G * traj.times[:contact] ** 2 / 2
    assert np.max(np.abs(traj.positions[:contact, 1, 1] - parabola)) < 1e-12
    drop = 0.2
    s = (m * G + np.sqrt((m * G) ** 2 + 2 * k * m * G * drop)) / k
    furthest = np.max(length - rest) if kind == "max" else np.max(rest - length)
    assert abs(furthest / s - 1) < (np.sqrt(k / m) * dt) ** 2 / 4


def test_the_stability_limit_is_the_closed_form_and_the_run_keeps_its_amplitude():
    # a spring-mass from a pin is one mode, w = sqrt(k / m): the bound is exact and the
    # limit is 2 sqrt(m / k) (w h < 2). Below it Verlet keeps the invariant
    # x_n^2 + x_(n-1)^2 - (2 - (w h)^2) x_n x_(n-1), whose orbit from rest at amplitude A
    # (Taylor start) reaches |x| = A at most: bounded by A to rounding even at 0.99 of
    # the limit (bound A (1 + 1e-9))
    k, m, rest = 100.0, 0.1, 0.3
    y_eq = -(rest + m * G / k)
    model = spring_mass(k, m, rest, y_eq - 0.02)
    limit = 2 * np.sqrt(m / k)
    soft = springs.springs_of(model.i, model.j, model.rest, model.compliance, model.sides)
    assert springs.spring_step_limit(soft, model.inverse_masses) == pytest.approx(limit, 1e-15)
    traj = verlet.simulate(model, 0.99 * limit, 2000, method="shake")
    assert np.max(np.abs(traj.positions[:, 1, 1] - y_eq)) < 0.02 * (1 + 1e-9)


@pytest.mark.parametrize("method", ["jakobsen", "shake"])
def test_explicit_euler_on_a_spring_grows_by_its_closed_form_factor_every_step(method):
    # x += v h, v += a(x_old) h on y'' = -w^2 (y - y_eq) multiplies w^2 (y - y_eq)^2 + v^2
    # by exactly 1 + (w h)^2 per step (its eigenvalues 1 +- i w h): the textbook baseline
    # is unstable at every h, and this is that growth, to rounding (1e-10 relative)
    k, m, rest, dt = 100.0, 0.1, 0.3, 1 / 240
    y_eq = -(rest + m * G / k)
    model = spring_mass(k, m, rest, y_eq - 0.02)
    traj = verlet.simulate(model, dt, 240, method=method, integrator="euler")
    w2 = k / m
    quadratic = w2 * (traj.positions[:, 1, 1] - y_eq) ** 2 + traj.velocities[:, 1, 1] ** 2
    growth = (1 + w2 * dt**2) ** np.arange(quadratic.size)
    np.testing.assert_allclose(quadratic, quadratic[0] * growth, rtol=1e-10)


def test_a_long_uniform_chain_has_the_bound_4_k_over_m():
    # a free-free interior of equal masses m and springs k has w_max^2 -> 4 k / m, the
    # Gershgorin bound's value at every interior particle: exact to rounding
    model = hanging_chain(np.full(20, 2e-3), m=0.05)
    soft = springs.springs_of(model.i, model.j, model.rest, model.compliance, model.sides)
    bound = springs.omega_bound(soft, model.inverse_masses)
    assert bound == pytest.approx(np.sqrt(4 * 500.0 / 0.05), rel=1e-14)


@pytest.mark.parametrize(
    ("settings", "substeps_named"),
    [({}, ""), ({"substeps": 2}, " / 2 substeps"), ({"integrator": "yoshida4"}, "")],
    ids=["verlet", "substeps", "yoshida4"],
)
def test_a_step_beyond_the_springs_stability_limit_is_refused_in_one_line(settings, substeps_named):
    # 1.01 x the limit: the run would grow exponentially (measured: 1e154 m within 84 s
    # unrefused at 1.01 x). The line names dt, the substep limit (2 sqrt(m / k) for
    # Verlet, 1.5734 sqrt(m / k) for Yoshida's triple jump) and a way out
    k, m = 100.0, 0.1
    model = spring_mass(k, m, 0.3, -0.4)
    integ = settings.get("integrator", "verlet")
    limit = springs.STABLE_OMEGA_H[integ] * np.sqrt(m / k)
    dt = 1.01 * limit * settings.get("substeps", 1)
    for call in (
        lambda: verlet.simulate(model, dt, 10, method="shake", **settings),
        lambda: (
            verlet.check_settings(model, dt=dt, method="jakobsen", **settings)
            if integ != "yoshida4"
            else verlet.check_settings(model, dt=dt, method="shake", **settings)
        ),
    ):
        with pytest.raises(verlet.SolverSettingError) as err:
            call()
        text = str(err.value)
        assert text.startswith(f"dt: {dt:g} s{substeps_named} is beyond the stability limit")
        assert f"substep <= {limit:.4g} s" in text and "\n" not in text
    verlet.check_settings(model, dt=0.99 * dt, method="shake", **settings)  # below: fine


def test_the_limit_counts_a_pin_the_timeline_releases_with_its_release_mass():
    # both ends pinned at t = 0 (no spring mode yet); the bob's release at 0.1 s with
    # mass m makes the spring-mass of limit 2 sqrt(m / k): 1.01 x that is refused
    k, m = 100.0, 0.1
    held = verlet.Model(
        positions=[[0.0, 0.0], [0.0, -0.4]], masses=[np.inf, np.inf], i=[0], j=[1],
        rest=[0.3], compliance=[1 / k], events=(verlet.Event(0.1, "release", 1, m),),
    )  # fmt: skip
    limit = 2 * np.sqrt(m / k)
    with pytest.raises(verlet.SolverSettingError, match=f"substep <= {limit:.4g} s"):
        verlet.check_settings(held, dt=1.01 * limit, method="shake")
    verlet.check_settings(held, dt=0.99 * limit, method="shake")


def test_a_particle_released_onto_a_spring_starts_with_the_springs_pull():
    # Stepper.release's Taylor start takes the spring's force on the particle: released
    # at rest 2 cm below its equilibrium it moves as simulate's run from that state does
    # (the same arithmetic to rounding: 1e-12 m after 60 steps); leaving the spring out
    # of its first step puts it (k / m) 0.02 h^2 / 2 = 1.7e-4 m off at once (measured:
    # 2.0e-3 m after the 60 steps)
    k, m, rest = 100.0, 0.1, 0.3
    free = spring_mass(k, m, rest, -(rest + m * G / k) - 0.02)
    held = verlet.Model(
        positions=free.positions, masses=[np.inf, np.inf], i=[0], j=[1], rest=[rest],
        compliance=free.compliance,
    )  # fmt: skip
    stepper = verlet.Stepper(held, 1 / 240, method="shake")
    stepper.step(10)  # held: nothing moves, and the run's own Taylor start is spent
    stepper.release(1, m)
    stepper.step(60)
    traj = verlet.simulate(free, 1 / 240, 60, method="shake")
    assert np.max(np.abs(stepper.positions - traj.positions[-1])) < 1e-12


def test_the_trajectory_records_how_compliance_was_mapped():
    soft = hanging_chain(np.full(3, 2e-3))
    rigid = hanging_chain(np.zeros(3))
    assert compliance_mapping(soft, "shake") == "spring forces"
    assert compliance_mapping(soft, "jakobsen") == "spring forces"
    assert compliance_mapping(soft, "xpbd") == "xpbd"
    assert compliance_mapping(rigid, "shake") == "none"
    traj = verlet.simulate(soft, 1 / 240, 2, method="xpbd")
    assert traj.settings["compliance_mapping"] == "xpbd"
