"""The DAE's compiled multipliers (reference.dae_kernel) against LAPACK's."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.scenarios import make_scenario
from reference import dae_area, dae_area_kernel, dae_kernel, dae_system
from verlet.area import gradient, measure


def banded(a: np.ndarray, u: int) -> np.ndarray:
    """LAPACK's upper banded storage (u + 1, m) of the symmetric matrix a (m, m)."""
    m = a.shape[0]
    ab = np.zeros((u + 1, m))
    for j in range(m):
        for i in range(max(0, j - u), j + 1):
            ab[u + i - j, j] = a[i, j]
    return ab


@pytest.mark.parametrize("m, u", [(1, 0), (7, 0), (20, 1), (30, 4), (12, 11)], ids=str)
def test_the_banded_cholesky_solves_as_numpys_dense_solve(m, u):
    rng = np.random.default_rng(m + u)
    lower = np.tril(np.triu(rng.normal(size=(m, m)), -u))  # bandwidth u: L L^T has it
    a = lower @ lower.T + m * np.eye(m)  # positive definite, condition number ~10
    b = rng.normal(size=m)
    x = b.copy()
    assert dae_kernel.cholesky_solve(banded(a, u), x)
    # backward stable: error about the condition number times rounding
    np.testing.assert_allclose(x, np.linalg.solve(a, b), rtol=0, atol=1e-12)


def test_a_matrix_that_is_not_positive_definite_is_refused():
    a = np.array([[1.0, 2.0], [2.0, 1.0]])  # eigenvalues 3 and -1
    assert not dae_kernel.cholesky_solve(banded(a, 1), np.ones(2))


@pytest.mark.parametrize("name", ["hanging-rope", "cloth", "cloth-3d", "ragdoll", "rope"])
def test_the_accelerations_are_lapacks(name):
    model = make_scenario(name).model
    system = dae_system.build(model)
    rng = np.random.default_rng(5)
    x = model.positions
    v = np.where(model.pinned[:, None], 0.0, rng.normal(scale=0.3, size=x.shape))
    a_free = system.accel - system.drag * v
    ri, rj = system.ri, system.rj
    r, u = x[rj] - x[ri], v[rj] - v[ri]
    b = -(np.einsum("kd,kd->k", u, u) + np.einsum("kd,kd->k", r, a_free[rj] - a_free[ri]))
    lam = dae_system.factor_solve(system, r, b)  # LAPACK's dpbsv
    expected = a_free + system.w[:, None] * (system.ET @ (lam[:, None] * r))
    got = dae_system.accelerations(system, x, v)
    g = system.gram
    gram = np.zeros((r.shape[0],) * 2)
    pairs = g.weight * np.einsum("kd,kd->k", r[g.rows], r[g.cols])
    gram[g.rows, g.cols] = pairs
    gram[g.cols, g.rows] = pairs
    # the same factorization, unblocked, summing in another order: the multipliers apart
    # by their rounding times the condition number of J W J^T (4e3 on the straight
    # 50-link rope), the accelerations by that of the largest constraint force w lambda r
    force = np.abs(lam[:, None] * r).max() * system.w.max()
    bound = 10 * np.finfo(float).eps * np.linalg.cond(gram) * force
    assert np.abs(got - expected).max() <= bound


# --- area and volume rows (reference.dae_area_kernel) ---------------------------------------
AREA_MODELS = {
    "ring-soft-edges": ("soft-body", {}),
    "ring-rigid-edges": ("soft-body", {"edge_compliance": 0.0}),
    "icosahedron": ("soft-body-3d", {}),
}


def _perturbed(name: str):
    """A soft body's DAE system, its positions moved off the rest shape and velocities
    random (seeded): a state where every term of the solve matters."""
    scenario, params = AREA_MODELS[name]
    model = make_scenario(scenario, params).model
    system = dae_system.build(model)
    rng = np.random.default_rng(7)
    x = model.positions + 0.01 * rng.standard_normal(model.positions.shape)
    v = np.where(model.pinned[:, None], 0.0, rng.standard_normal(model.positions.shape))
    return system, x, v


@pytest.mark.parametrize("name", AREA_MODELS)
def test_the_area_rows_second_derivative_is_the_measures(name):
    # measure(x + t v) is a polynomial of degree 2 (ring) or 3 (mesh) in t, so
    # m(1) + m(-1) - 2 m(0) is its second derivative at t = 0 exactly (odd terms cancel)
    system, x, v = _perturbed(name)
    (con,) = system.rigid_areas
    corners, ptr = system.area_rows
    second = measure(x + v, con.indices) + measure(x - v, con.indices) - 2 * measure(x, con.indices)
    got = dae_area_kernel.quadratic(x, v, corners, ptr[0], ptr[1])
    assert got == pytest.approx(float(second), rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("name", AREA_MODELS)
def test_the_area_accelerations_are_numpys_dense_solve(name):
    system, x, v = _perturbed(name)
    free = system.accel - system.drag * v
    want = dae_area.constrained_accelerations(
        x, v, free, system.w, system.ri, system.rj, system.rigid_areas
    )
    got = np.array(free)
    assert dae_area_kernel.area_accelerations(
        x, v, got, system.w, system.ri, system.rj, *system.area_rows
    )
    # two solves of one SPD system (LU against Cholesky): apart by rounding, 1e-13 of
    # the largest acceleration (measured: 1e-16 to 7e-16 of it)
    assert np.abs(got - want).max() <= 1e-13 * np.abs(want).max()
    # and the rows are held: J a = -v^T H v for the area
    (con,) = system.rigid_areas
    lhs = float(np.sum(gradient(x, con.indices) * got))
    corners, ptr = system.area_rows
    quad = dae_area_kernel.quadratic(x, v, corners, ptr[0], ptr[1])
    assert abs(lhs + quad) <= 1e-12 * max(1.0, abs(quad))
