"""The stepping interface: a state advanced step by step and changed between steps."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import verlet
from tests.verlet.conftest import overflowing_bond

G = 9.81
DT = 1 / 60


@pytest.mark.parametrize(
    "settings",
    [
        dict(method="shake"),
        dict(method="shake", solver="direct", iterations=50, start="tutorial"),
        dict(method="jakobsen", ordering="colored", substeps=3),
        dict(method="xpbd", integrator="symplectic-euler"),
        dict(method="shake", integrator="euler"),
        dict(method="shake", integrator="yoshida4", substeps=2),
    ],
    ids=[
        "shake",
        "direct-tutorial",
        "jakobsen-colored-substeps",
        "xpbd-symplectic",
        "euler",
        "yoshida4-substeps",
    ],
)
def test_stepping_n_times_equals_simulate_n(settings):
    # simulate is one Stepper.run: stepping one step at a time is the same arithmetic
    model = verlet.chain(np.radians([50.0, 20.0, 5.0]), 0.2, [1.0, 0.5, 0.2], drag=0.2)
    traj = verlet.simulate(model, DT, 30, **settings)
    stepper = verlet.Stepper(model, DT, **settings)
    np.testing.assert_allclose(stepper.velocities, traj.velocities[0], rtol=0, atol=1e-12)
    for k in range(1, 31):
        stepper.step()
        np.testing.assert_allclose(stepper.positions, traj.positions[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(stepper.velocities, traj.velocities[k], rtol=0, atol=1e-12)
    assert stepper.time == pytest.approx(30 * DT, rel=1e-15)


def pendulum_and_a_pinned_particle() -> verlet.Model:
    # particle 2 is pinned on its own: nothing is attached to it
    return verlet.Model(
        positions=[[0.0, 0.0], [0.5, -0.5], [2.0, 1.0]],
        masses=[np.inf, 1.0, np.inf],
        i=[0],
        j=[1],
    )


@pytest.mark.parametrize("velocity", [(0.0, 0.0), (1.5, 2.0)], ids=["at-rest", "thrown"])
def test_a_released_particle_falls_on_the_parabola(velocity):
    # Verlet from the Taylor start is exact for a constant acceleration: after release
    # x(t) = x0 + v t - g t^2 / 2 to rounding (1e-12 m over 1 s), and the velocity
    # (a central difference, exact on a parabola) is v - g t
    stepper = verlet.Stepper(pendulum_and_a_pinned_particle(), DT)
    stepper.step(20)
    x0 = stepper.positions[2]
    np.testing.assert_array_equal(x0, [2.0, 1.0])  # pinned: it did not move
    stepper.release(2, mass=0.3, velocity=velocity)
    v = np.array(velocity)
    for k in range(1, 61):
        stepper.step()
        t = k * DT
        expected = x0 + v * t + np.array([0.0, -G]) * t**2 / 2
        np.testing.assert_allclose(stepper.positions[2], expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(stepper.velocities[2], v + np.array([0.0, -G]), atol=1e-12)


def test_a_rope_let_go_of_falls_as_a_whole():
    # released at its pivot, no particle is pinned: SHAKE's corrections are equal and
    # opposite momenta, so the centre of mass falls freely, its second difference
    # g dt^2 at every step (to rounding) while the rope keeps swinging about it
    rope = verlet.chain(np.radians([60.0, 30.0, 10.0, 0.0]), 0.25, [0.2, 0.1, 0.3, 0.4])
    stepper = verlet.Stepper(rope, DT)
    stepper.step(30)
    stepper.release(0, mass=0.5)
    masses = stepper.masses
    assert np.all(np.isfinite(masses))
    centre = [masses @ stepper.previous_positions / masses.sum()]
    centre.append(masses @ stepper.positions / masses.sum())
    for _ in range(60):
        stepper.step()
        centre.append(masses @ stepper.positions / masses.sum())
    second = np.diff(np.array(centre), 2, axis=0)
    np.testing.assert_allclose(second, np.tile([0.0, -G * DT**2], (60, 1)), rtol=0, atol=1e-13)
    seg = stepper.positions[rope.j] - stepper.positions[rope.i]
    np.testing.assert_allclose(np.linalg.norm(seg, axis=1), rope.rest, rtol=1e-9)


def cloth() -> verlet.Model:
    return verlet.grid(5, 4, 0.1, 0.02, pinned=[0, 4], wind=(0.01, 0.0))


def test_changing_the_wind_equals_a_run_with_that_wind_from_that_state():
    # a Verlet state is (positions, previous positions): simulate continued from the
    # stepper's state with the new wind is the same run (1e-12 m)
    net = cloth()
    stepper = verlet.Stepper(net, DT)
    stepper.step(20)
    x, x_prev = stepper.positions, stepper.previous_positions
    stepper.wind = (-0.03, 0.005)
    stepper.step(40)
    windy = verlet.Model(
        positions=x, masses=net.masses, i=net.i, j=net.j, rest=net.rest, wind=(-0.03, 0.005)
    )
    traj = verlet.simulate(windy, DT, 40, previous_positions=x_prev)
    np.testing.assert_allclose(stepper.positions, traj.positions[-1], rtol=0, atol=1e-12)
    # and the wind mattered: the run without the change ends elsewhere
    calm = verlet.simulate(net, DT, 60)
    assert np.abs(calm.positions[-1] - stepper.positions).max() > 1e-3


def test_a_moved_pin_sits_where_it_is_put_and_the_rope_follows():
    net = cloth()
    stepper = verlet.Stepper(net, DT)
    stepper.step(10)
    for k in range(1, 31):
        where = np.array([0.4 - 0.005 * k, 0.0])  # move the right corner inward
        stepper.pin(4, where)
        stepper.step()
        np.testing.assert_array_equal(stepper.positions[4], where)
    # the rope follows: SHAKE's capped 1000 sweeps hold every constraint after each yank
    # (measured 2e-10 relative in r^2, under the bound 1e-8 with a factor 50 margin)
    seg = stepper.positions[net.j] - stepper.positions[net.i]
    strain = np.abs((seg**2).sum(1) - net.rest**2) / (2 * net.rest**2)
    assert strain.max() < 1e-8


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda s: s.pin(20), "particle: 20 is out of range 0..19"),
        (lambda s: s.pin(1.5), "particle: 1.5 is not an integer index"),
        (lambda s: s.pin(3, (0.0, 0.0, 0.0)), "position: (0.0, 0.0, 0.0) must be 2 finite"),
        (lambda s: s.release(0, mass=-1.0), "mass: -1.0 must be a finite mass > 0 [kg]"),
        (lambda s: s.release(0, mass="heavy"), "mass: 'heavy' is not a number [kg]"),
        (lambda s: s.release(0, 1.0, velocity="up"), "velocity: 'up' is not an array"),
        (lambda s: setattr(s, "wind", (1.0, np.nan)), "wind: (1.0, nan) must be 2 finite"),
        (lambda s: s.step(-1), "steps: -1 must be an integer >= 0"),
    ],
    ids=["index-range", "index-float", "position-shape", "mass", "mass-string", "velocity",
         "wind", "steps"],
)  # fmt: skip
def test_bad_changes_name_the_field_and_the_value(change, message):
    stepper = verlet.Stepper(cloth(), DT)
    before = stepper.positions
    with pytest.raises(ValueError) as err:
        change(stepper)
    assert message in str(err.value) and "\n" not in str(err.value)
    np.testing.assert_array_equal(stepper.positions, before)  # nothing half-changed


def test_a_failed_state_raises_and_stops():
    # an enormous step on a stiff bond overflows (as in test_constraints)
    model = overflowing_bond()
    stepper = verlet.Stepper(model, 10.0, method="jakobsen")
    with pytest.raises(verlet.SolverFailure, match="non-finite"):
        stepper.step(100)
    assert stepper.blew_up_at is not None and stepper.blew_up_at <= 1000.0
    with pytest.raises(verlet.SolverFailure, match="cannot go on"):
        stepper.step()


def test_the_readme_example_runs_and_the_rope_falls():
    readme = Path(__file__).resolve().parents[2] / "README.md"
    section = readme.read_text().split("## Stepping a model yourself", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    scope: dict = {}
    exec(code, scope)
    stepper = scope["stepper"]
    # released after 1 s, the rope's centre of mass has fallen freely for 0.5 s since
    assert stepper.time == pytest.approx(1.5)
    assert np.all(np.isfinite(stepper.positions))
