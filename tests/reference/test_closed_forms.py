"""Closed forms: elliptic period, normal modes, the discrete hanging chain, the catenary."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import jn_zeros

import verlet
from reference import hanging_shape, normal_modes, pendulum_period
from reference.closed_forms import catenary, rope_path
from tests.reference.helpers import G


@pytest.mark.parametrize("amplitude", [0.1, 0.3], ids=["0.1rad", "0.3rad"])
def test_period_follows_the_amplitude_series(amplitude):
    a = amplitude
    t0 = 2 * np.pi * np.sqrt(0.7 / G)
    series = t0 * (1 + a**2 / 16 + 11 * a**4 / 3072)
    # The series' next term is 173 a^6 / 737280: bound the remainder by twice it.
    assert abs(pendulum_period(0.7, G, a) / series - 1) < 2 * 173 * a**6 / 737280


@pytest.mark.parametrize("amplitude_deg", [45.0, 170.0], ids=["45deg", "170deg"])
def test_period_equals_the_energy_integral(amplitude_deg):
    a = np.radians(amplitude_deg)
    # T = 4 sqrt(L/g) * int_0^a dtheta / sqrt(2 (cos theta - cos a)), from energy conservation.
    integral, _ = quad(lambda th: 1 / np.sqrt(2 * (np.cos(th) - np.cos(a))), 0, a, limit=200)
    # quad handles the integrable endpoint singularity to ~1e-10 relative.
    assert abs(pendulum_period(1.3, G, a) / (4 * np.sqrt(1.3 / G) * integral) - 1) < 1e-8


def test_period_tends_to_the_small_angle_form():
    # Relative correction a^2 / 16 = 6e-14 at a = 1e-6: the forms agree to rounding.
    assert pendulum_period(2.0, 3.7, 1e-6) == pytest.approx(2 * np.pi * np.sqrt(2 / 3.7), rel=1e-12)


@pytest.mark.parametrize(
    "length, gravity, amplitude, field",
    [(0.0, G, 0.1, "length"), (1.0, -G, 0.1, "gravity"), (1.0, G, np.pi, "amplitude_rad")],
    ids=["zero-length", "negative-gravity", "amplitude-pi"],
)
def test_period_rejects_bad_input(length, gravity, amplitude, field):
    with pytest.raises(ValueError, match=f"^{field}: "):
        pendulum_period(length, gravity, amplitude)


@pytest.mark.parametrize(
    "length, gravity", [(1.0, 9.81), (0.25, 1.62)], ids=["1m-earth", "0.25m-moon"]
)
def test_two_link_equal_chain_modes(length, gravity):
    model = verlet.chain([0.0, 0.0], length, 0.5, gravity=gravity)
    expected = np.sqrt(gravity / length * (2 - np.array([1, -1]) * np.sqrt(2)))
    # A 2x2 symmetric eigenproblem: exact up to rounding.
    np.testing.assert_allclose(normal_modes(model), expected, rtol=1e-12)


def test_single_pendulum_mode_and_rigid_bob():
    model = verlet.chain([0.4], 0.8, 2.0)
    np.testing.assert_allclose(normal_modes(model), [np.sqrt(G / 0.8)], rtol=1e-13)
    inertia = 0.05
    physical = np.sqrt(2.0 * G * 0.8 / (2.0 * 0.8**2 + inertia))
    np.testing.assert_allclose(normal_modes(model, inertia), [physical], rtol=1e-13)


def test_tree_antisymmetric_mode_is_a_pendulum_on_a_still_joint():
    # A Y: a link to a joint, two equal pendulums below it. Swinging in opposition they
    # put no net horizontal force on the joint, which stays still: omega = sqrt(g / l).
    model = verlet.Model(
        positions=[[0, 0], [0, -0.6], [0, -1.0], [0, -1.0]],
        masses=[np.inf, 1.5, 0.4, 0.4],
        i=[0, 1, 1],
        j=[1, 2, 3],
    )
    freqs, shapes = normal_modes(model, shapes=True)
    assert np.all(np.diff(freqs) > 0)
    k = int(np.argmin(np.abs(freqs - np.sqrt(G / 0.4))))
    assert freqs[k] == pytest.approx(np.sqrt(G / 0.4), rel=1e-12)
    v = shapes[:, k]
    assert abs(v[0]) < 1e-12 * np.max(np.abs(v)) and v[1] == pytest.approx(-v[2], rel=1e-12)


def test_uniform_chain_modes_tend_to_the_bessel_zeros():
    # A hanging uniform chain of length L has omega_n = (j_{0,n} / 2) sqrt(g / L).
    continuous = jn_zeros(0, 3) / 2 * np.sqrt(G / 1.0)
    w = {n: normal_modes(verlet.chain(np.zeros(n), 1.0 / n, 1.0 / n))[:3] for n in (100, 200)}
    err = {n: w[n] / continuous - 1 for n in w}
    # Lumping the mass at the bobs is first order: measured -0.25/n; ratio 2 per halving.
    np.testing.assert_allclose(err[100] / err[200], 2.0, rtol=0.02)
    # Richardson's extrapolation leaves the O(1/n^2) part, 30x below the raw 1.2e-3:
    # measured 7e-6, 2e-5, 4e-5 for modes 1-3; bound 1e-4.
    assert np.max(np.abs(2 * err[200] - err[100])) < 1e-4


def test_modes_reject_models_without_a_hanging_equilibrium():
    with pytest.raises(ValueError, match=r"^wind: "):
        normal_modes(verlet.Model(positions=[[0, 0], [0, -1]], masses=[np.inf, 1], wind=[1, 0]))
    with pytest.raises(ValueError, match=r"^model: needs exactly one pinned"):
        normal_modes(verlet.grid(3, 1, 0.1, 0.1, pinned=[0, 2]))


def v_rope(
    lengths: np.ndarray,
    masses: np.ndarray,
    down: float,
    up: float,
    drag: float = 0.0,
    wind: tuple[float, float] = (0.0, 0.0),
) -> verlet.Model:
    """A rope pinned at both ends, laid out as a V: the first half of its links at the
    angle ``down`` below horizontal, the rest ``up`` above it; masses of the free bobs,
    ``wind`` the constant force on each [N]."""
    n = lengths.size
    half = n // 2
    ang = np.where(np.arange(n) < half, -down, up)
    steps = lengths[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    pos = np.vstack([[0.0, 0.0], np.cumsum(steps, 0)])
    return verlet.Model(
        positions=pos,
        masses=np.concatenate([[np.inf], masses, [np.inf]]),
        i=np.arange(n),
        j=np.arange(1, n + 1),
        rest=lengths,
        drag=drag,
        wind=wind,
        name="rope",
    )


def uniform_rope(
    links: int, span_fraction: float = 0.8, drag: float = 0.0, wind: float = 0.0
) -> verlet.Model:
    angle = np.arccos(span_fraction)
    lengths, masses = np.full(links, 1.0 / links), np.full(links - 1, 0.01)
    return v_rope(lengths, masses, angle, angle, drag, (wind, 0.0))


def _uneven_rope(drag: float) -> verlet.Model:
    rng = np.random.default_rng(11)
    return v_rope(rng.uniform(0.03, 0.08, 20), rng.uniform(0.005, 0.03, 19), 0.9, 0.3, drag)


ROPES = {
    "uniform-21-span0.8": lambda drag: uniform_rope(20, 0.8, drag),
    # 0.03 N sideways on 0.098 N of weight per bob: the rope leans by about 17 degrees.
    "uniform-in-side-wind": lambda drag: uniform_rope(20, 0.8, drag, wind=0.03),
    "uneven-masses-lengths-pins": _uneven_rope,
}


@pytest.mark.parametrize("case", list(ROPES), ids=list(ROPES))
def test_hanging_shape_is_where_a_damped_shake_rope_settles(case):
    model = ROPES[case](5.0)  # drag 5 /s: near critical for the slowest swing of the rope
    shape = hanging_shape(model)
    # Link lengths hold to rounding: positions are sums of unit tension directions.
    assert np.max(model.strain(shape)) < 1e-13
    # Shake's Gauss-Seidel on a rope between two pins needs up to 2100 (uniform) and 2700
    # (uneven) sweeps per step at tolerance 1e-13 (measured): the default cap of 1000
    # stops it at strains ~1e-8 and positions ~5e-9 m off.
    traj = verlet.simulate(
        model, 1 / 240, 2400, method="shake", tolerance=1e-13, iterations=5000, record_every=240
    )
    assert traj.info["converged"]
    # The brief's acceptance bar; measured 4e-13 m after 10 s (the decay is ~exp(-2.5 t)).
    assert np.max(np.abs(traj.positions[-1] - shape)) < 1e-6
    # The rope did move: the V start is far from the equilibrium.
    assert np.max(np.abs(traj.positions[0] - shape)) > 1e-2


def test_hanging_shape_holds_its_pins_and_follows_the_path_order():
    model = _uneven_rope(0.0)
    shape = hanging_shape(model)
    pins = np.flatnonzero(model.pinned)
    assert np.array_equal(shape[pins], model.positions[pins])
    assert np.array_equal(rope_path(model), np.arange(model.particle_count))
    # Every bob sits below the chord between the pins: a hanging rope sags.
    a, b = model.positions[pins]
    rel = shape[1:-1] - a
    side = (b - a)[0] * rel[:, 1] - (b - a)[1] * rel[:, 0]
    assert np.all(side < 0)


@pytest.mark.parametrize("rise", [0.0, 0.3], ids=["level-pins", "pins-0.3m-apart-in-height"])
def test_many_link_chain_approaches_the_catenary(rise):
    err = {}
    for n in (80, 160):
        angle = np.arccos(0.8)
        model = v_rope(np.full(n, 1.0 / n), np.full(n - 1, 0.01), angle, angle)
        pos = np.array(model.positions)
        pos[-1] = (0.8, rise)
        model = verlet.Model(
            positions=pos, masses=model.masses, i=model.i, j=model.j, rest=model.rest
        )
        arc = np.concatenate([[0.0], np.cumsum(model.rest)])
        err[n] = np.max(np.abs(hanging_shape(model) - catenary(0.8, 1.0, arc, rise=rise)))
    # Measured 5.5e-6 m at 160 links (level pins), shrinking as 1/n^2: bound 1e-5 m.
    assert err[160] < 1e-5
    np.testing.assert_allclose(err[80] / err[160], 4.0, rtol=0.05)


@pytest.mark.parametrize("rise", [0.0, -0.4], ids=["level", "second-pin-lower"])
def test_catenary_closes_on_the_pins_with_its_arc_length(rise):
    pts = catenary(1.1, 1.5, np.linspace(0, 1.5, 20001), rise=rise)
    np.testing.assert_allclose(pts[0], [0, 0], atol=1e-15)
    # The end point solves two transcendental equations to brentq's 1e-15.
    np.testing.assert_allclose(pts[-1], [1.1, rise], atol=1e-12)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    # Chords of 7.5e-5 m arcs are shorter than the arcs by O(h^2 kappa^2 / 24) ~ 1e-10.
    assert abs(seg.sum() - 1.5) < 1e-8
    assert np.all(pts[1:-1, 1] < np.maximum(0, rise))


HANGING_ERRORS = {
    "one-pin": (verlet.Model(positions=[[0, 0], [0.5, 0]], masses=[np.inf, 1]), "two pinned"),
    # Pins a rope length apart: a straight taut rope has no sagging equilibrium.
    "taut-straight": (verlet.grid(4, 1, 0.1, 0.1, pinned=[0, 3]), "not less than"),
    "too-short": (
        verlet.Model(
            positions=[[0, 0], [0.5, -0.1], [1.0, 0]],
            masses=[np.inf, 1, np.inf],
            i=[0, 1],
            j=[1, 2],
            rest=[0.5, 0.4],
        ),
        "not less than",
    ),
    "branching": (
        verlet.Model(
            positions=[[0, 0], [0.3, -0.3], [0.6, 0], [0.3, -0.6]],
            masses=[np.inf, 1, np.inf, 1],
            i=[0, 1, 1],
            j=[1, 2, 3],
        ),
        "one rope",
    ),
}


@pytest.mark.parametrize("case", list(HANGING_ERRORS), ids=list(HANGING_ERRORS))
def test_hanging_shape_errors_name_the_problem(case):
    model, message = HANGING_ERRORS[case]
    with pytest.raises(ValueError, match=f"^model: .*{message}"):
        hanging_shape(model)
