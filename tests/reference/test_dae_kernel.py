"""The DAE's compiled multipliers (reference.dae_kernel) against LAPACK's."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.scenarios import make_scenario
from reference import dae_kernel, dae_system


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
