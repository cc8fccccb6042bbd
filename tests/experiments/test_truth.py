"""Truths: which cell scores which, and the converged references that cross-check them."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.scenarios import make_scenario
from experiments.truth import RIGID_LINK, closed_form_positions, run_cell

pytestmark = pytest.mark.usefixtures("private_truth_cache")


def test_p2p_is_scored_against_the_rigid_link_truth():
    (cell,) = run_cell(make_scenario("pendulum"), "pybullet-p2p", {}, 1 / 240, 1.0)
    assert cell.truth == RIGID_LINK


def test_a_run_and_its_exact_truth_share_dt_duration_and_sampling():
    truth, run = run_cell(make_scenario("chain"), "pymunk", {"record_every": 2}, 1 / 120, 1.0)
    assert truth.engine == "exact" and truth.role == "truth" and run.truth == truth.key
    assert (truth.dt, truth.duration) == (run.dt, run.duration)
    assert dict(truth.settings)["record_every"] == 2


def test_the_cloth_reference_runs_at_a_quarter_dt_on_the_same_samples():
    _, ref, _ = run_cell(make_scenario("cloth"), "verlet", {"record_every": 1}, 1 / 240, 1.0)
    assert ref.role == "reference" and ref.dt == pytest.approx(1 / 960, rel=1e-15)
    assert dict(ref.settings)["record_every"] == 4 and dict(ref.settings)["method"] == "shake"


@pytest.mark.parametrize("scenario", ["cloth", "cloth-3d", "hanging-rope"])
def test_dae_truth_scores_the_run_and_the_converged_reference_cross_checks_it(scenario):
    scen = make_scenario(scenario)
    truth, ref, run = run_cell(scen, "pymunk", {"record_every": 2}, 1 / 120, 1.0)
    assert truth.engine == "dae" and truth.role == "truth"
    assert run.truth == truth.key and ref.truth == truth.key  # both against the DAE
    assert (truth.dt, truth.duration) == (run.dt, run.duration)
    assert dict(truth.settings)["record_every"] == 2
    # the DAE asked for by name (as engine = "*" does) is that truth cell, run once
    (named,) = run_cell(scen, "dae", dict(truth.settings), 1 / 120, 1.0)
    assert named.key == truth.key


def test_the_dae_on_an_exact_scenario_is_a_scored_run():
    truth, run = run_cell(make_scenario("chain"), "dae", {"record_every": 1}, 1 / 120, 1.0)
    assert truth.engine == "exact" and run.role == "run" and run.truth == truth.key


def test_the_projectile_closed_form_is_the_parabola():
    scen = make_scenario("projectile", {"speed": 10.0, "angle": 90.0})
    times = np.array([0.0, 1.0, 2.0])
    pos = closed_form_positions(scen, times)[:, 0]
    assert np.allclose(pos[:, 1], 10.0 * times - 0.5 * 9.81 * times**2, atol=1e-12)
    assert np.allclose(pos[:, 0], 0.0, atol=1e-12)  # cos(90 deg) = 6e-17


def test_a_net_too_large_for_the_dense_solve_is_cross_checked_by_sweeps():
    # 6 x 6 cloth: 60 constraints, the dense direct solve; 15 x 15: 420 > DENSE_MAX (400)
    from experiments.truth import cross_check_cell

    for size, solver in ((6, "direct"), (15, "gauss-seidel")):
        scen = make_scenario("cloth", {"width": size, "height": size})
        cell = cross_check_cell(scen, scen.dt, scen.duration, 1)
        assert dict(cell.settings)["solver"] == solver, size


@pytest.mark.parametrize(
    ("scenario", "params", "method"),
    [
        ("soft-body", {}, "shake"),
        ("soft-body-3d", {}, "shake"),
        ("soft-body", {"area_compliance": 1e-3}, "xpbd"),
    ],
    ids=["ring", "icosahedron", "compliant-area"],
)
def test_a_soft_body_is_cross_checked_by_shake_springs_or_else_xpbd(scenario, params, method):
    # the area kernel has no direct solve: shake's sweeps with the compliant edges as
    # spring forces (second order, stable at dt / 16: substeps of 2.6e-4 s against limits
    # of 3.2 and 2.0 ms); a compliant area only xpbd takes
    from experiments.truth import cross_check_cell

    scen = make_scenario(scenario, params)
    cell = cross_check_cell(scen, scen.dt, scen.duration, 1)
    settings = dict(cell.settings)
    assert settings["method"] == method and settings["solver"] == "gauss-seidel"
    assert cell.dt == pytest.approx(scen.dt / 16, rel=1e-15)
