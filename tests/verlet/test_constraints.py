"""Projection properties: pins, mass splitting, momentum, tolerance, XPBD, damping, drag."""

from __future__ import annotations

import numpy as np
import pytest

import verlet
from tests.verlet.conftest import cloth, overflowing_bond
from verlet.projections import constraint_accelerations


@pytest.mark.parametrize("method", ["jakobsen", "shake", "xpbd"])
def test_pinned_particle_never_moves(method):
    # acceptance 5: inverse mass 0 means no correction ever reaches it: bit-identical
    model = verlet.chain(np.radians([80.0, 30.0, -20.0]), 0.4, [1.0, 3.0, 0.2])
    traj = verlet.simulate(model, 1 / 120, 600, method=method)
    assert np.array_equal(traj.positions[:, 0], np.broadcast_to(model.positions[0], (601, 2)))


@pytest.mark.parametrize("method", ["jakobsen", "shake", "xpbd"])
def test_heavy_particle_moves_100_times_less(method):
    # acceptance 5: corrections split by inverse mass w_i / (w_i + w_j): displacements of a
    # free 1 kg / 100 kg pair under a constraint differ by exactly the mass ratio (zero
    # gravity, stretched 10 % at rest: only the projection moves them).
    model = verlet.Model(
        positions=[[0.0, 0.0], [1.1, 0.0]],
        masses=[1.0, 100.0],
        i=[0],
        j=[1],
        rest=[1.0],
        gravity=[0.0, 0.0],
    )
    traj = verlet.simulate(model, 0.01, 1, method=method, iterations=1)
    moved = np.linalg.norm(traj.positions[1] - model.positions, axis=1)
    assert moved[0] / moved[1] == pytest.approx(100.0, rel=1e-9)


@pytest.mark.parametrize("method", ["jakobsen", "shake", "xpbd"])
def test_projection_keeps_the_centre_of_mass(method):
    # acceptance 5: internal corrections are equal and opposite momenta: the centre of mass of
    # a free pair moves on its free-flight path (rounding only: the two-step recurrence
    # accumulates about steps^2 * eps relative, 4e-12 for 200 steps).
    model = verlet.Model(
        positions=[[0.0, 0.0], [0.7, 0.9]],
        masses=[2.0, 0.5],
        i=[0],
        j=[1],
        rest=[1.0],
        velocities=[[1.0, -2.0], [-3.0, 5.0]],
    )
    traj = verlet.simulate(model, 1 / 100, 200, method=method)
    m = model.masses
    com = (traj.positions * m[None, :, None]).sum(1) / m.sum()
    v_com = (model.velocities * m[:, None]).sum(0) / m.sum()
    t = traj.times[:, None]
    expected = (model.positions * m[:, None]).sum(0) / m.sum() + v_com * t
    expected = expected + 0.5 * model.gravity * t**2
    np.testing.assert_allclose(com, expected, rtol=1e-11, atol=1e-12)


@pytest.mark.parametrize("tolerance", [1e-6, 1e-10, 1e-13], ids=["1e-6", "1e-10", "1e-13"])
def test_shake_holds_every_constraint_to_the_tolerance(tolerance):
    # acceptance 6: the loop ends only on a sweep that finds every |r^2 - L^2| / (2 L^2)
    # below the tolerance and changes nothing, so every recorded step satisfies it.
    model = verlet.chain(np.radians(np.linspace(90, 10, 10)), 0.1, 0.1)
    traj = verlet.simulate(model, 1 / 240, 480, method="shake", tolerance=tolerance)
    seg = traj.positions[:, model.j] - traj.positions[:, model.i]
    rel = np.abs((seg**2).sum(-1) - model.rest**2) / (2 * model.rest**2)
    assert rel.max() < tolerance
    assert traj.info["converged"]
    assert traj.info["iterations_used"].max() >= 1


def test_shake_reports_non_convergence():
    # a cap of 1 sweep cannot hold a 10-link whip to 1e-13: the trajectory says so
    model = verlet.chain(np.radians(np.full(10, 90.0)), 0.1, 0.1)
    traj = verlet.simulate(model, 1 / 60, 60, method="shake", tolerance=1e-13, iterations=1)
    assert not traj.info["converged"]


def test_xpbd_with_zero_compliance_equals_jakobsen():
    # acceptance 7: with compliance 0 and one iteration the XPBD update is the same
    # projection (lambda starts at 0 each substep); only rounding differs (1e-12 m).
    model = verlet.chain(np.radians(np.linspace(90, 0, 8)), 0.2, [0.3, 1.0] * 4)
    a = verlet.simulate(model, 1 / 240, 480, method="jakobsen", iterations=1)
    b = verlet.simulate(model, 1 / 240, 480, method="xpbd", iterations=1)
    np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-12)


@pytest.mark.parametrize("substeps", [1, 4], ids=["1-substep", "4-substeps"])
def test_xpbd_compliance_stretch_matches_hookes_law(substeps):
    # acceptance 7: a hanging mass on a compliant constraint settles at the stretch
    # m g compliance (XPBD's fixed point is the static equilibrium, independent of h);
    # within 1 % per the issue, after damping the oscillation out.
    m, c = 2.0, 1e-3
    model = verlet.Model(
        positions=[[0.0, 0.0], [0.0, -1.0]],
        masses=[np.inf, m],
        i=[0],
        j=[1],
        rest=[1.0],
        compliance=[c],
        drag=5.0,
    )
    traj = verlet.simulate(model, 1 / 240, 2400, method="xpbd", iterations=1, substeps=substeps)
    stretch = np.linalg.norm(traj.positions[-1, 1]) - 1.0
    assert stretch == pytest.approx(m * 9.81 * c, rel=0.01)


@pytest.mark.parametrize("damping", [0.99, 0.95], ids=["0.99", "0.95"])
def test_damping_decays_speed_by_the_factor_per_step(damping):
    # acceptance 8: the tutorial's factor multiplies the implicit velocity each step; with no
    # force the step displacement shrinks by exactly that factor (rounding: 1e-12 relative)
    model = verlet.Model(
        positions=[[0.0, 0.0]], masses=[1.0], velocities=[[2.0, 1.0]], gravity=[0.0, 0.0]
    )
    traj = verlet.simulate(model, 0.01, 50, method="jakobsen", damping=damping)
    steps = np.linalg.norm(np.diff(traj.positions[:, 0], axis=0), axis=1)
    np.testing.assert_allclose(steps[1:] / steps[:-1], damping, rtol=1e-12)


def test_linear_drag_decays_velocity_exactly_per_step():
    # drag r multiplies the implicit velocity by exp(-r h) each step (no gravity): the step
    # displacement shrinks by that factor, to rounding
    r, h = 2.0, 1 / 60
    model = verlet.Model(
        positions=[[0.0, 0.0]], masses=[1.0], velocities=[[3.0, 0.0]], drag=r, gravity=[0.0, 0.0]
    )
    traj = verlet.simulate(model, h, 120, method="jakobsen")
    steps = np.diff(traj.positions[:, 0, 0])
    np.testing.assert_allclose(steps[1:] / steps[:-1], np.exp(-r * h), rtol=1e-12)


def test_linear_drag_terminal_velocity():
    # falling under drag the recurrence settles at g h / (1 - exp(-r h)) (its fixed point),
    # within r h / 2 = 1.7 % of the continuous g / r
    r, h = 2.0, 1 / 60
    model = verlet.Model(positions=[[0.0, 0.0]], masses=[1.0], drag=r)
    traj = verlet.simulate(model, h, 1200, method="jakobsen")
    v_end = (traj.positions[-1, 0, 1] - traj.positions[-2, 0, 1]) / h
    assert v_end == pytest.approx(-9.81 * h / (1 - np.exp(-r * h)), rel=1e-9)
    assert v_end == pytest.approx(-9.81 / r, rel=r * h / 2 * 1.05)


def test_wind_is_a_force_per_particle():
    # wind [N] accelerates each particle by wind / m; exact under Verlet (constant force), to
    # the recurrence's rounding (steps^2 * eps, 1e-12 relative for 100 steps)
    model = verlet.Model(
        positions=[[0.0, 0.0], [5.0, 0.0]], masses=[1.0, 4.0], wind=[2.0, 0.0], gravity=[0.0, 0.0]
    )
    traj = verlet.simulate(model, 0.01, 100, method="jakobsen")
    t = traj.times[-1]
    np.testing.assert_allclose(
        traj.positions[-1, :, 0] - model.positions[:, 0],
        0.5 * np.array([2.0, 0.5]) * t**2,
        rtol=1e-11,
    )


def test_non_finite_state_stops_the_run_without_raising():
    # an enormous step on a stiff compliant bond overflows; the run ends with blew_up_at
    model = overflowing_bond()
    traj = verlet.simulate(model, 10.0, 100, method="jakobsen")
    assert traj.blew_up_at is not None
    assert np.all(np.isfinite(traj.positions))
    assert traj.times.size == round(traj.blew_up_at / 10.0)


def test_explicit_euler_constraint_accelerations_keep_every_distance():
    # the accelerations of rigid distances satisfy r . (a_j - a_i) + |v_j - v_i|^2 = 0
    # (the second derivative of |r|^2 / 2); on the taut 3x3 cloth (condition number
    # 3.9e3) the solve meets it to the tolerance it is given, relative to 1 + max |acc|
    model = cloth()
    free = ~model.pinned[:, None]
    v = np.random.default_rng(1).normal(0.0, 0.5, model.positions.shape) * free
    acc = np.where(free, model.gravity + model.wind * model.inverse_masses[:, None], 0.0)
    out = np.empty_like(acc)
    # writable copies, the kernel's usual argument types (read-only ones compile anew)
    w, ci, cj, x = (a.copy() for a in (model.inverse_masses, model.i, model.j, model.positions))
    assert constraint_accelerations(x, v, acc, w, ci, cj, 1e-12, out)
    residual = np.einsum("cd,cd->c", x[cj] - x[ci], out[cj] - out[ci])
    residual += ((v[cj] - v[ci]) ** 2).sum(-1)
    assert np.abs(residual).max() / model.rest.min() < 1e-12 * (1 + np.abs(acc).max())


def test_explicit_euler_stops_loudly_when_no_constrained_motion_exists():
    # a bead moving sideways on a taut string between two pins: the two bonds would need
    # opposite pulls along one line (r . a = -|v|^2 on one, +|v|^2 on the other), so no
    # acceleration meets both and the first step fails instead of going on
    model = verlet.Model(
        positions=[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]],
        velocities=[[0.0, 0.0], [0.0, 1.0], [0.0, 0.0]],
        masses=[np.inf, 1.0, np.inf],
        i=[0, 1],
        j=[1, 2],
    )
    traj = verlet.simulate(model, 1 / 60, 10, method="shake", integrator="euler")
    assert traj.blew_up_at == pytest.approx(1 / 60)
    assert traj.times.size == 1
