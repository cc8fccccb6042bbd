"""The direct (Newton) SHAKE solve, tridiagonal on chains and dense on other graphs, and
the coloured Gauss-Seidel ordering."""

from __future__ import annotations

import numpy as np
import pytest

import verlet
from verlet.ordering import chain_order, color_order


def relative_constraint_error(model: verlet.Model, traj: verlet.Trajectory) -> np.ndarray:
    seg = traj.positions[:, model.j] - traj.positions[:, model.i]
    return np.abs((seg**2).sum(-1) - model.rest**2) / (2 * model.rest**2)


@pytest.mark.slow
def test_direct_shake_holds_a_1000_link_rope_at_every_step():
    # issue 7 acceptance 2: every constraint to 1e-10 at every recorded step. The rope is
    # tilted 10 degrees and stepped at h = 1/3840: Stormer-SHAKE is explicit in the
    # transverse waves (omega_max h < 2 with omega_max ~ 2 sqrt(T / (m l^2)) ~ 6e3 rad/s
    # at the pivot), so 1/240 s without substeps is beyond any solver's reach.
    n = 1000
    model = verlet.chain(np.full(n, np.radians(10.0)), 1.0 / n, 1.0 / n)
    traj = verlet.simulate(
        model,
        1 / 240,
        240,
        method="shake",
        solver="direct",
        substeps=16,
        iterations=50,
        tolerance=1e-10,
    )
    assert traj.blew_up_at is None
    assert traj.info["converged"]
    assert relative_constraint_error(model, traj).max() < 1e-10
    # Newton converges quadratically: a handful of iterations per substep (measured 2)
    assert traj.info["iterations_used"].max() <= 5


def test_direct_shake_stops_where_newton_fails_beyond_the_stability_limit():
    # the same rope at h = 1/240 s (omega_max h ~ 25 >> 2): the direct solve stops
    # converging within two steps (measured: 3 iterations, then the cap of 50 exceeded),
    # and the run ends there as blown up instead of stepping a second of garbage
    n = 1000
    model = verlet.chain(np.full(n, np.radians(10.0)), 1.0 / n, 1.0 / n)
    traj = verlet.simulate(model, 1 / 240, 240, method="shake", solver="direct", iterations=50)
    assert traj.blew_up_at is not None and traj.blew_up_at <= 2 / 240 + 1e-12
    assert len(traj.times) <= 3 and np.all(np.isfinite(traj.positions))
    assert not traj.info["converged"]
    assert traj.info["iterations_used"][-1] == 51  # the cap + 1: not converged


def test_direct_shake_equals_gauss_seidel_shake():
    # both solve the same SHAKE equations to 1e-13; on a short chain where Gauss-Seidel
    # converges, the trajectories agree to the accumulated tolerance (1e-9 m over 2 s)
    model = verlet.chain(
        np.radians([80.0, 60.0, 30.0, 10.0]), [0.3, 0.2, 0.2, 0.3], [1.0, 0.5, 2.0, 1.0]
    )
    a = verlet.simulate(model, 1 / 240, 480, method="shake", tolerance=1e-13, iterations=10**5)
    b = verlet.simulate(
        model, 1 / 240, 480, method="shake", tolerance=1e-13, solver="direct", iterations=50
    )
    np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-9)


def test_direct_shake_handles_a_rope_pinned_at_both_ends_with_shuffled_constraints():
    # the solver reorders and orients constraints along the chain itself; a pinned-pinned
    # sagging rope with constraints given in a scrambled order and orientation holds to
    # the tolerance at every step
    n = 12
    t = np.linspace(0, 1, n)
    x = np.stack([t, -0.3 * t * (1 - t)], 1)
    perm = np.random.default_rng(3).permutation(n - 1)
    i, j = np.arange(n - 1)[perm], np.arange(1, n)[perm]
    flip = perm % 2 == 0
    i, j = np.where(flip, j, i), np.where(flip, i, j)
    masses = np.full(n, 0.1)
    masses[[0, -1]] = np.inf
    model = verlet.Model(positions=x, masses=masses, i=i, j=j)
    traj = verlet.simulate(model, 1 / 240, 240, method="shake", solver="direct", iterations=50)
    assert traj.info["converged"]
    assert relative_constraint_error(model, traj).max() < 1e-10


def test_direct_shake_on_a_net_equals_converged_gauss_seidel():
    # a sheet (nodes of 2 to 4 constraints, a loop round every cell: no chains) hung from
    # one corner, swinging and folding. While Gauss-Seidel converges (the first 0.15 s),
    # the dense Newton solve and the sweeps meet the same SHAKE equations to 1e-13, so
    # the trajectories agree to the accumulated tolerance (1e-9 m)
    sheet = verlet.grid(4, 4, 0.1, 0.05, pinned=[0])
    kw = dict(method="shake", tolerance=1e-13)
    a = verlet.simulate(sheet, 1 / 240, 36, iterations=10**5, **kw)
    b = verlet.simulate(sheet, 1 / 240, 240, solver="direct", iterations=50, **kw)
    assert a.info["converged"]
    np.testing.assert_allclose(a.positions, b.positions[:37], rtol=0, atol=1e-9)
    # then the fold brings constraints nearly in line: 10^5 sweeps no longer reach 1e-13
    # (measured at t = 0.196 s), while Newton, quadratic, needs a few iterations a step
    # all second long (measured at most 4)
    assert b.blew_up_at is None and b.info["converged"]
    assert b.info["iterations_used"].max() <= 6
    assert verlet.simulate(sheet, 1 / 240, 60, iterations=10**5, **kw).blew_up_at is not None


def test_direct_shake_holds_a_closed_ring():
    # a loop of 8 links hung from one particle: one cycle, so no chain order exists
    k = np.arange(8)
    x = 0.2 * np.stack([np.sin(2 * np.pi * k / 8), np.cos(2 * np.pi * k / 8)], 1)
    masses = np.full(8, 0.1)
    masses[0] = np.inf
    ring = verlet.Model(positions=x, masses=masses, i=k, j=(k + 1) % 8)
    traj = verlet.simulate(ring, 1 / 240, 480, method="shake", solver="direct", iterations=50)
    assert traj.blew_up_at is None and traj.info["converged"]
    assert relative_constraint_error(ring, traj).max() < 1e-10  # the tolerance, 1e-10


def test_direct_solve_refuses_a_net_too_large_for_a_dense_solve():
    cloth = verlet.grid(16, 16, 0.1, 0.1, pinned=[0])  # 480 constraints, no chains
    with pytest.raises(verlet.SolverSettingError, match="m = 480 is above 400"):
        verlet.simulate(cloth, 0.01, 1, method="shake", solver="direct")


def test_chain_order_links_consecutive_constraints():
    i, j = chain_order(np.array([2, 0, 1]), np.array([3, 1, 2]), 4)
    assert list(zip(i, j, strict=True)) == [(0, 1), (1, 2), (2, 3)]
    assert chain_order(np.array([0, 1, 2]), np.array([1, 2, 0]), 3) is None  # a loop


@pytest.mark.parametrize(
    "model, colors",
    [
        (verlet.chain(np.zeros(9), 0.1, 0.1), 2),
        (verlet.grid(5, 4, 0.1, 0.1), 4),
    ],
    ids=["chain-2-colours", "grid-4-colours"],
)
def test_coloring_separates_neighbours(model, colors):
    perm, k = color_order(model.i, model.j, model.particle_count)
    assert k == colors
    ci, cj = model.i[perm], model.j[perm]
    # consecutive constraints of one colour never share a particle
    boundaries = 0
    for c in range(len(perm) - 1):
        shares = {ci[c], cj[c]} & {ci[c + 1], cj[c + 1]}
        boundaries += bool(shares)
    assert boundaries <= k - 1


def cloth_model() -> verlet.Model:
    cloth = verlet.grid(6, 5, 0.1, 0.05, pinned=[0, 5], shear=True)
    # a crumpled start: every particle nudged, so the first projection has work to do
    rng = np.random.default_rng(7)
    return verlet.Model(
        positions=cloth.positions
        + rng.normal(0, 0.01, cloth.positions.shape) * ~cloth.pinned[:, None],
        masses=cloth.masses,
        i=cloth.i,
        j=cloth.j,
        rest=cloth.rest,
    )


def test_colored_gauss_seidel_converges_to_the_same_solution():
    # issue 7 acceptance 3: SHAKE's equations (corrections along the previous bonds) have one
    # solution near the prediction; sequential and coloured Gauss-Seidel sweeps both converge
    # to it, so the runs agree to the tolerance (1e-13 relative, 1e-10 m after 20 steps).
    cloth = cloth_model()
    kw = dict(method="shake", tolerance=1e-13, iterations=10**5)
    a = verlet.simulate(cloth, 1 / 60, 20, ordering="sequential", **kw)
    b = verlet.simulate(cloth, 1 / 60, 20, ordering="colored", **kw)
    assert a.info["converged"] and b.info["converged"]
    np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-10)


def test_colored_jakobsen_converges_to_the_same_projection():
    # the tutorial's relaxation run to convergence from a crumpled cloth: both orders satisfy
    # every constraint (1e-12) and land on the same point (measured 4e-15 of the corrections
    # apart; the bound 1e-10 m is rounding with a wide margin)
    cloth = cloth_model()
    a = verlet.simulate(cloth, 1 / 60, 1, method="jakobsen", iterations=5000)
    b = verlet.simulate(cloth, 1 / 60, 1, method="jakobsen", iterations=5000, ordering="colored")
    for traj in (a, b):
        assert cloth.strain(traj.positions[-1]).max() < 1e-12
    np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-10)


def test_dependent_constraints_fail_the_direct_solve_and_say_so():
    # a square with both diagonals: 6 constraints on 4 particles, one more than a rigid
    # planar square needs, so J W J^T is singular (rank 5): the step fails at once, and
    # the run says why; Gauss-Seidel sweeps, which need no inverse, hold it
    x = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, -0.1], [0.0, -0.1]])
    square = verlet.Model(
        positions=x, masses=[np.inf, 1, 1, 1], i=[0, 1, 2, 3, 0, 1], j=[1, 2, 3, 0, 2, 3]
    )
    traj = verlet.simulate(square, 1 / 240, 20, method="shake", solver="direct", iterations=50)
    assert traj.blew_up_at == pytest.approx(1 / 240)
    assert "dependent constraints" in traj.info["failure"]
    stepper = verlet.Stepper(square, 1 / 240, method="shake", solver="direct", iterations=50)
    with pytest.raises(verlet.SolverFailure, match="dependent constraints"):
        stepper.step(5)
    swept = verlet.simulate(square, 1 / 240, 20, method="shake", iterations=1000)
    assert swept.blew_up_at is None and swept.info["converged"]
