"""Model validation (acceptance 9) and the builders."""

from __future__ import annotations

import numpy as np
import pytest

import verlet
from verlet import Model, ModelError

BASE = dict(
    positions=[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], masses=[np.inf, 1.0, 1.0], i=[0, 1], j=[1, 2]
)


def make(**change):
    return Model(**{**BASE, **change})


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(masses=[np.inf, -1.0, 1.0]), "masses: particle 1 has mass -1.0"),
        (dict(masses=[np.inf, np.nan, 1.0]), "masses: particle 1 has mass nan"),
        (dict(masses=[np.inf, 0.0, 1.0]), "masses: particle 1 has mass 0.0"),
        (dict(rest=[1.0, 0.0]), "rest: constraint 1 has rest length 0.0; must be > 0"),
        (dict(rest=[-2.0, 1.0]), "rest: constraint 0 has rest length -2.0"),
        (dict(j=[1, 3]), "j: constraint 1 refers to particle 3, out of range 0..2"),
        (dict(i=[-1, 1]), "i: constraint 0 refers to particle -1, out of range 0..2"),
        (dict(i=[0, 2], j=[1, 2]), "i, j: constraint 1 joins particle 2 to itself"),
        (dict(masses=[1.0, 1.0]), "masses: shape (2,) disagrees with 3 particles"),
        (dict(j=[1]), "j: shape (1,) disagrees with i (2,)"),
        (dict(rest=[1.0]), "rest: shape (1,) disagrees with 2 constraints"),
        (dict(velocities=[[0.0, 0.0]]), "velocities: shape (1, 2) disagrees with positions"),
        (
            dict(positions=[[0.0, 0.0], [np.nan, 0.0], [2.0, 0.0]]),
            "positions: particle 1 is not finite",
        ),
        (dict(positions=[[0.0, 0.0, 0.0, 0.0]] * 3), "positions: dimension d must be 2 or 3"),
        (dict(gravity=[0.0, -9.81, 0.0]), "gravity: shape (3,) disagrees with dimension 2"),
        (dict(compliance=[0.0, -1.0]), "compliance: constraint 1 has compliance -1.0"),
        (dict(drag=-0.5), "drag: -0.5; must be a finite rate >= 0"),
        # issue 11 point 13: refused, not truncated to an index or read as a number
        (dict(i=[0, 0.9]), "i: constraint 1 has index 0.9, not an integer"),
        (dict(i=[0], j=[0.5]), "j: constraint 0 has index 0.5, not an integer"),
        (dict(i=["a", "b"]), "i: ['a', 'b'] is not an array of integer indices"),
        (dict(j=[True, False]), "j: [True, False] is not an array of integer indices"),
        (dict(drag="lots"), "drag: 'lots' is not a number"),
        (dict(drag=True), "drag: True is not a number"),
        (dict(masses=["1", "1", "1"]), "masses: ['1', '1', '1'] is not an array of numbers"),
    ],
    ids=[
        "negative-mass",
        "nan-mass",
        "zero-mass",
        "zero-rest",
        "negative-rest",
        "index-too-large",
        "index-negative",
        "self-constraint",
        "mass-shape",
        "ij-shape",
        "rest-shape",
        "velocity-shape",
        "nan-position",
        "bad-dimension",
        "gravity-shape",
        "negative-compliance",
        "negative-drag",
        "float-index",
        "float-index-j",
        "string-index",
        "bool-index",
        "string-drag",
        "bool-drag",
        "string-masses",
    ],
)
def test_model_error_names_field_and_value(change, message):
    with pytest.raises(ModelError) as err:
        make(**change)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_integral_float_indices_are_read_as_indices():
    assert make(i=[0.0, 1.0], j=np.array([1.0, 2.0])).i.tolist() == [0, 1]


def test_rest_lengths_default_to_initial_distances():
    model = make(positions=[[0.0, 0.0], [3.0, 4.0], [3.0, 5.5]])
    np.testing.assert_array_equal(model.rest, [5.0, 1.5])


def test_model_is_immutable():
    model = make()
    with pytest.raises(ValueError):
        model.positions[0, 0] = 1.0
    with pytest.raises(AttributeError):
        model.drag = 1.0  # type: ignore[misc]


def test_chain_builder_places_bobs_and_velocities():
    # bob k at the sum of its links; velocity of a link rotating at omega is omega x r
    model = verlet.chain([np.pi / 2, 0.0], [1.0, 0.5], 2.0, angular_velocities=[1.0, 0.0])
    np.testing.assert_allclose(model.positions, [[0, 0], [1, 0], [1, -0.5]], atol=1e-15)
    np.testing.assert_allclose(model.velocities[1], [0.0, 1.0], atol=1e-15)
    assert model.pinned.tolist() == [True, False, False]


def test_grid_builder_counts_constraints():
    cloth = verlet.grid(4, 3, 0.1, 0.01, pinned=[0, 3], shear=True)
    # structural: 3 rows x 3 + 4 cols x 2 = 17; shear: 2 x (3 x 2) = 12
    assert cloth.constraint_count == 29
    assert cloth.pinned.sum() == 2
    np.testing.assert_allclose(cloth.rest[:17], 0.1)


@pytest.mark.parametrize(
    "settings, message",
    [
        (dict(method="rk4"), "method: 'rk4' is not one of jakobsen, shake, xpbd"),
        (dict(iterations=0), "iterations: 0 must be an integer >= 1"),
        (dict(substeps=1.5), "substeps: 1.5 must be an integer >= 1"),
        (dict(damping=1.5), "damping: 1.5 must be a factor in (0, 1]"),
        (dict(integrator="leapfrog"), "integrator: 'leapfrog' is not one of"),
        (
            dict(integrator="yoshida4", method="jakobsen"),
            "integrator: 'yoshida4' needs method shake, not 'jakobsen'",
        ),
        (
            dict(integrator="yoshida4", method="xpbd"),
            "integrator: 'yoshida4' needs method shake, not 'xpbd'",
        ),
        (dict(tolerance=0.0), "tolerance: 0.0 must be a number in (0, 1)"),
        (dict(tolerance="1e-3"), "tolerance: '1e-3' must be a number in (0, 1)"),
        (dict(damping=True), "damping: True must be a factor in (0, 1]"),
        (dict(previous_positions="abc"), "previous_positions: 'abc' is not an array of numbers"),
        (dict(dt="abc"), "dt: 'abc' must be a finite time step > 0 [s]"),
        (dict(dt=True), "dt: True must be a finite time step > 0 [s]"),
        (dict(steps="10"), "steps: '10' must be an integer >= 0"),
        (dict(steps=2.5), "steps: 2.5 must be an integer >= 0"),
        (dict(model="a model"), "model: str is not a verlet.Model"),
    ],
    ids=[
        "method",
        "iterations",
        "substeps",
        "damping",
        "integrator",
        "yoshida4-jakobsen",
        "yoshida4-xpbd",
        "tolerance",
        "string-tolerance",
        "bool-damping",
        "string-previous",
        "string-dt",
        "bool-dt",
        "string-steps",
        "float-steps",
        "not-a-model",
    ],
)
def test_solver_settings_are_validated(settings, message):
    call = {"model": make(), "dt": 0.01, "steps": 10, **settings}
    with pytest.raises(verlet.SolverSettingError) as err:
        verlet.simulate(**call)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_trajectory_records_settings():
    traj = verlet.simulate(make(), 0.01, 10, method="jakobsen", iterations=3, record_every=5)
    assert traj.times.tolist() == [0.0, 0.05, 0.1]
    assert traj.settings["method"] == "jakobsen" and traj.settings["iterations"] == 3
    assert traj.settings["engine"] == "verlet" and traj.wall_seconds >= 0
