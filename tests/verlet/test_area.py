"""Area (2-D) and volume (3-D) constraints: geometry, validation and the solver at rest."""

from __future__ import annotations

import numpy as np
import pytest

import verlet
from verlet.area import AreaConstraint, cross, gradient, measure

G = 9.81


def ellipse_ring(n: int, a: float, b: float) -> np.ndarray:
    """n points (n, 2) [m] counter-clockwise on an ellipse of semi-axes a, b, from the top."""
    theta = np.pi / 2 + 2 * np.pi * np.arange(n) / n
    return np.stack([a * np.cos(theta), b * np.sin(theta)], axis=1)


# a tetrahedron (origin, e_x, e_y, e_z) and its faces turning counter-clockwise from outside
TETRA = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
TETRA_FACES = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def perturbed(case: str, ring_size: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A shape off symmetry, positions and its ring or faces: an ellipse ring of
    ``ring_size`` (semi-axes 0.4, 0.3 m) moved by 5 cm noise, or the tetrahedron by 10 cm."""
    rng = np.random.default_rng(seed)
    if case == "ring":
        ring = ellipse_ring(ring_size, 0.4, 0.3) + 0.05 * rng.standard_normal((ring_size, 2))
        return ring, np.arange(ring_size)
    return TETRA + 0.1 * rng.standard_normal((4, 3)), TETRA_FACES


def test_the_cross_product_is_numpys():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(2, 7, 20, 3))
    # the same products and differences as numpy's, in the same order: equal to rounding
    np.testing.assert_allclose(cross(a, b), np.cross(a, b), rtol=0, atol=1e-15)
    np.testing.assert_allclose(cross(a[0, 0], b), np.cross(a[0, 0], b), rtol=0, atol=1e-15)


def test_measures_match_their_closed_forms():
    # a regular n-gon of circumradius r has area n r^2 sin(2 pi / n) / 2; the unit
    # corner tetrahedron has volume 1/6; reversing the order flips the sign
    ring = ellipse_ring(12, 0.5, 0.5)
    idx = np.arange(12)
    assert measure(ring, idx) == pytest.approx(6 * 0.25 * np.sin(np.pi / 6), rel=1e-14)
    assert measure(ring, idx[::-1]) == pytest.approx(-measure(ring, idx), rel=1e-14)
    assert measure(TETRA, TETRA_FACES) == pytest.approx(1 / 6, rel=1e-14)
    shifted = TETRA + np.array([3.0, -2.0, 5.0])  # the origin's tetrahedra cancel on a closed mesh
    assert measure(shifted, TETRA_FACES) == pytest.approx(1 / 6, rel=1e-12)


@pytest.mark.parametrize("case", ["ring", "mesh"])
def test_gradient_matches_a_central_difference(case):
    # central differences are exact for a measure quadratic (ring) or cubic (mesh) in
    # each coordinate up to a h^2 third-derivative term, zero for the ring, 1e-12 for h = 1e-6
    x, idx = perturbed(case, 9, seed=3)
    x = np.vstack([x, [[7.0] * x.shape[1]]])  # a particle off the shape: gradient 0
    h = 1e-6
    fd = np.zeros_like(x)
    for p in range(x.shape[0]):
        for q in range(x.shape[1]):
            up, down = x.copy(), x.copy()
            up[p, q] += h
            down[p, q] -= h
            fd[p, q] = (measure(up, idx) - measure(down, idx)) / (2 * h)
    assert np.max(np.abs(gradient(x, idx) - fd)) < 1e-9


def _ring_model(areas: tuple, d: int = 2) -> verlet.Model:
    pos = ellipse_ring(6, 0.3, 0.2) if d == 2 else TETRA
    n = pos.shape[0]
    return verlet.Model(positions=pos, masses=np.ones(n), areas=areas)


@pytest.mark.parametrize(
    ("areas", "d", "message"),
    [
        pytest.param(AreaConstraint([0, 1]), 2, "not a list", id="not-a-tuple"),
        pytest.param(("ring",), 2, "not a verlet.AreaConstraint", id="not-a-constraint"),
        pytest.param((AreaConstraint([0, 1]),), 2, "ring of >= 3 indices", id="two-indices"),
        pytest.param((AreaConstraint([0, 1, 9]),), 2, "particle 9, out of range", id="range"),
        pytest.param((AreaConstraint([0, 1, 2, 1]),), 2, "repeats a particle", id="repeat"),
        pytest.param((AreaConstraint([0.5, 1, 2]),), 2, "not integer", id="float-index"),
        pytest.param((AreaConstraint([0, 1, 2]),), 3, ">= 4 triangles", id="ring-in-3d"),
        pytest.param((AreaConstraint(TETRA_FACES),), 2, "ring of >= 3", id="mesh-in-2d"),
        pytest.param((AreaConstraint([0, 1, 2], target=0.0),), 2, "target 0.0", id="target"),
        pytest.param(
            (AreaConstraint([0, 1, 2], compliance=-1.0),), 2, "compliance -1.0", id="compliance"
        ),
        pytest.param(
            (AreaConstraint([[0, 1, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]),),
            3,
            "triangle repeats",
            id="degenerate-triangle",
        ),
        pytest.param(
            (AreaConstraint(TETRA_FACES[[0, 1, 2, 2]]),), 3, "not a closed", id="open-mesh"
        ),
        pytest.param(
            (AreaConstraint(np.r_[TETRA_FACES[:3], [[1, 3, 2]]]),),
            3,
            "consistently oriented",
            id="flipped-face",
        ),
    ],
)
def test_bad_areas_are_refused_in_one_line_naming_the_field(areas, d, message):
    with pytest.raises(verlet.ModelError, match=message) as err:
        _ring_model(areas, d)
    assert str(err.value).startswith("areas:") and "\n" not in str(err.value)


def test_a_ring_enclosing_nothing_is_refused():
    line = np.stack([np.linspace(0, 1, 4), np.zeros(4)], axis=1)
    with pytest.raises(verlet.ModelError, match="areas: constraint 0 encloses nothing"):
        verlet.Model(positions=line, masses=np.ones(4), areas=(AreaConstraint([0, 1, 2, 3]),))


def test_the_target_defaults_to_the_initial_measure():
    model = _ring_model((AreaConstraint(np.arange(6)),))
    assert model.areas[0].target == measure(model.positions, np.arange(6))
    assert _ring_model(()).areas == ()


def _soft_ring(area_compliance: float, n: int = 6) -> verlet.Model:
    """n particles of 1 kg on an ellipse, edges of compliance 1e-3 m/N, its area held
    rigid (0) or compliant [m^4/J]."""
    return verlet.Model(
        positions=ellipse_ring(n, 0.3, 0.2),
        masses=np.ones(n),
        i=np.arange(n),
        j=np.roll(np.arange(n), -1),
        compliance=np.full(n, 1e-3),
        areas=(AreaConstraint(np.arange(n), compliance=area_compliance),),
    )


@pytest.mark.parametrize(
    ("settings", "area_compliance", "message"),
    [
        pytest.param(
            {"integrator": "euler"}, 0.0, "integrator: 'euler' does not project area", id="euler"
        ),
        pytest.param(
            {"solver": "direct"}, 0.0, "solver: 'direct' does not project area", id="direct"
        ),
        pytest.param(
            {"method": "shake"},
            1e-3,
            "method: 'shake' holds area constraints rigid; area constraint 0 has compliance 0.001",
            id="shake-compliant-area",
        ),
        pytest.param(
            {"method": "jakobsen"},
            1e-3,
            "method: 'jakobsen' holds area constraints rigid; area constraint 0 has compliance",
            id="jakobsen-compliant-area",
        ),
    ],
)
def test_the_solver_refuses_what_its_area_kernel_does_not_run(settings, area_compliance, message):
    # compliant edges are spring forces for jakobsen and shake (verlet.springs); a
    # compliant area they would project rigid, another model: refused in one line
    model = _soft_ring(area_compliance)
    with pytest.raises(verlet.SolverSettingError) as err:
        verlet.check_settings(model, **settings)
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_compliant_edges_beside_a_rigid_area_run_shake_and_jakobsen_as_springs():
    # the soft body's own mix: the edges are springs, the area is projected; refused
    # before (a rigid-edged ring is another model), accepted now
    for method in ("shake", "jakobsen"):
        verlet.check_settings(_soft_ring(0.0), method=method)


def _hanging_ring(n: int, edge_compliance: float, area_compliance: float) -> verlet.Model:
    pos = ellipse_ring(n, 0.2, 0.15)
    masses = np.full(n, 0.01)
    masses[0] = np.inf
    return verlet.Model(
        positions=pos,
        masses=masses,
        i=np.arange(n),
        j=np.roll(np.arange(n), -1),
        compliance=np.full(n, edge_compliance),
        areas=(AreaConstraint(np.arange(n), compliance=area_compliance),),
        drag=4.0,
    )


SETTLE = {"dt": 1 / 240, "steps": 2400, "method": "xpbd", "iterations": 100}


def test_a_ring_under_a_rigid_area_constraint_at_rest_keeps_its_area():
    # rigid area, compliant edges, settled by drag (10 s, decay e^-40): at rest XPBD's
    # fixed point meets C = 0 exactly; each iteration ends with the area projected, whose
    # remainder is second order in the last correction: measured 0.0, bound 1e-12
    model = _hanging_ring(12, 1e-3, 0.0)
    traj = verlet.simulate(model, **SETTLE)
    area = measure(traj.positions[-1], model.areas[0].indices)
    assert abs(area / model.areas[0].target - 1) < 1e-12
    assert np.max(np.abs(traj.positions[-1] - traj.positions[-2])) < 1e-9  # at rest


def test_shake_holds_a_rigid_area_to_its_tolerance_at_every_step():
    # rigid edges and area: shake iterates until the area's relative error is below its
    # tolerance (1e-10; its last correction only shrinks it): the bound plus rounding
    n = 12
    model = verlet.Model(
        positions=ellipse_ring(n, 0.2, 0.1),
        masses=np.r_[np.inf, np.full(n - 1, 0.01)],
        i=np.arange(n),
        j=np.roll(np.arange(n), -1),
        areas=(AreaConstraint(np.arange(n)),),
    )
    traj = verlet.simulate(model, 1 / 240, 60, method="shake", iterations=5000)
    assert traj.blew_up_at is None
    area = measure(traj.positions, model.areas[0].indices)
    assert np.max(np.abs(area / model.areas[0].target - 1)) < 1e-10 + 1e-14
    assert np.max(model.strain(traj.positions)) < 1e-10 + 1e-14


def _balance(model: verlet.Model, x: np.ndarray) -> tuple[float, float]:
    """(residual, gravity term) [J] of the stationary energy along the scaling
    x -> pin + (1 + e)(x - pin): sum m g (y - y_pin) + sum_e (l - l0) l / c_e
    + 2 A (A - A0) / c_A = 0 at rest (A scales as (1 + e)^2)."""
    free = ~model.pinned
    pin = x[model.pinned][0]
    gravity = float(np.sum(model.masses[free] * G * (x[free, 1] - pin[1])))
    length = np.linalg.norm(x[model.j] - x[model.i], axis=1)
    edges = float(np.sum((length - model.rest) * length / model.compliance))
    con = model.areas[0]
    area = float(measure(x, con.indices))
    return gravity + edges + 2 * area * (area - con.target) / con.compliance, gravity


def test_a_compliant_ring_settles_where_pressure_balances_gravity_and_edges():
    # XPBD's rest state meets the balance only as h -> 0: it applies each multiplier along
    # the gradient of the moment, not of the end state (the primal residual XPBD drops),
    # a bias of compliant distances too once bonds turn (measured: a compliant V between
    # two pins is off by 0.32 % of m g at h = 1/240, 0.09 % at 1/480). Here the residual
    # is 7.3e-5 of the gravity term at h = 1/240 and 3.6e-5 at 1/480: it must shrink at
    # least 0.6x as h halves (measured 0.50) and be below 1e-3; the ring is squeezed
    model = _hanging_ring(12, 1e-3, 0.05)
    residual = []
    for steps in (2400, 4800):  # 10 s, settled by drag (decay e^-40)
        x = verlet.simulate(model, **{**SETTLE, "dt": 10 / steps, "steps": steps}).positions[-1]
        r, gravity = _balance(model, x)
        residual.append(r / gravity)
    assert measure(x, model.areas[0].indices) < model.areas[0].target
    assert abs(residual[1]) < 0.6 * abs(residual[0])
    assert abs(residual[0]) < 1e-3


def test_a_compliant_hanging_chain_stretches_each_link_by_compliance_times_weight_below():
    # at rest link k carries the weight of the particles below it, and XPBD's static
    # equilibrium is exact at convergence on a straight chain (its bonds do not turn
    # within a step): stretch_k = c m g (n - k); settled by drag
    # (10 s, e^-50) with 200 sweeps; measured 1e-12 relative, bound 1e-9
    n, c, m = 6, 2e-3, 0.05
    y = -0.1 * np.arange(n + 1)
    model = verlet.Model(
        positions=np.stack([np.zeros(n + 1), y], axis=1),
        masses=np.r_[np.inf, np.full(n, m)],
        i=np.arange(n),
        j=np.arange(1, n + 1),
        compliance=np.full(n, c),
        drag=5.0,
    )
    traj = verlet.simulate(model, 1 / 240, 2400, method="xpbd", iterations=200)
    length = np.linalg.norm(np.diff(traj.positions[-1], axis=0), axis=1)
    expected = c * m * G * (n - np.arange(n))
    assert np.max(np.abs((length - model.rest) / expected - 1)) < 1e-9


@pytest.mark.parametrize("case", ["ring", "mesh"])
def test_the_kernels_geometry_is_the_numpy_one(case):
    # the solver's numba measure and gradient (over `packed` rows) against the numpy
    # functions checked above: the same sums in another order, equal to round-off
    from verlet.area import measure_gradient, packed

    x, idx = perturbed(case, 7, seed=5)
    corners, ptr, _, _ = packed((AreaConstraint(idx, 1.0),))
    grad = np.zeros_like(x)
    value = measure_gradient(x, corners, ptr[0], ptr[1], grad)
    assert value == pytest.approx(float(measure(x, idx)), rel=1e-13)
    assert np.max(np.abs(grad - gradient(x, idx))) < 1e-14


def test_xpbd_holds_a_rigid_volume_while_a_soft_mesh_swings():
    # a tetrahedron with compliant edges hanging from a vertex, its volume rigid: each
    # iteration ends with the volume projected, leaving a remainder second order in the
    # last correction (measured 3e-13 relative over 0.5 s), bound 1e-9
    model = verlet.Model(
        positions=0.2 * TETRA,
        masses=[np.inf, 0.01, 0.01, 0.01],
        i=[0, 0, 0, 1, 1, 2],
        j=[1, 2, 3, 2, 3, 3],
        compliance=np.full(6, 1e-3),
        areas=(AreaConstraint(TETRA_FACES),),
    )
    traj = verlet.simulate(model, 1 / 240, 120, method="xpbd", iterations=20)
    volume = measure(traj.positions, TETRA_FACES)
    assert np.max(np.abs(volume / model.areas[0].target - 1)) < 1e-9
    assert np.max(np.abs(traj.positions[-1] - model.positions)) > 1e-2  # it swings
