"""The engine protocol, settings validation, the registry and the tree reader."""

from __future__ import annotations

import numpy as np
import pytest

import verlet
from reference import Engine, SettingError, UnknownEngine, engine_names, get_engine
from reference.engine import Setting, validate_settings
from reference.topology import tree_of

SPEC = {
    "iterations": Setting("iterations", "int", 10, "sweeps", low=1),
    "erp": Setting("erp", "float", 0.2, "error reduction", low=0.0, high=1.0),
    "integrator": Setting("integrator", "choice", "rk4", "integrator", ("euler", "rk4")),
    "cap": Setting("cap", "float", None, "optional cap"),
}


@pytest.mark.parametrize("name", engine_names())
def test_every_registered_engine_follows_the_protocol(name):
    engine = get_engine(name)
    assert isinstance(engine, Engine)
    assert engine.name == name
    assert all(isinstance(s, Setting) for s in engine.settings_spec.values())


@pytest.mark.parametrize(
    "settings, message",
    [
        ({"iterationz": 3}, "unknown setting 'iterationz'; valid settings: cap, erp, integrator"),
        ({"iterations": 0}, "setting iterations: 0 is below the minimum 1"),
        ({"iterations": 2.5}, "setting iterations: 2.5 is not an int"),
        ({"iterations": float("inf")}, "setting iterations: inf is not an int"),
        ({"erp": "high"}, "setting erp: 'high' is not a float"),
        ({"erp": 1.5}, "setting erp: 1.5 is above the maximum 1.0"),
        ({"integrator": "rk45"}, "setting integrator: 'rk45' is not one of euler, rk4"),
    ],
    ids=[
        "unknown",
        "below-min",
        "fractional-int",
        "infinite-int",
        "not-a-number",
        "above-max",
        "bad-choice",
    ],
)
def test_settings_errors_name_the_setting_and_value(settings, message):
    with pytest.raises(SettingError, match=message.replace("(", r"\(")):
        validate_settings("demo", SPEC, settings)


def test_defaults_fill_in_and_optional_settings_may_stay_unset():
    out = validate_settings("demo", SPEC, {"iterations": "7", "cap": None})
    assert out == {"iterations": 7, "erp": 0.2, "integrator": "rk4", "cap": None}


def test_unknown_engine_lists_the_valid_ones():
    with pytest.raises(UnknownEngine, match="valid engines: verlet, exact"):
        get_engine("bullet")


@pytest.mark.parametrize(
    "model, reason",
    [
        (verlet.grid(3, 3, 0.1, 0.1, pinned=[0]), "needs a tree (8 constraints for 9 particles)"),
        (
            verlet.Model(positions=[[0, 0], [1, 0]], masses=[1.0, 1.0], i=[0], j=[1]),
            "needs exactly one pinned particle as the root, the model has 0",
        ),
        (
            verlet.Model(
                positions=[[0, 0], [1, 0]], masses=[np.inf, 1.0], i=[0], j=[1], compliance=[1e-3]
            ),
            "needs rigid links",
        ),
    ],
    ids=["cloth", "no-pin", "compliant"],
)
def test_tree_of_says_why_not(model, reason):
    got = tree_of(model)
    assert isinstance(got, str) and reason in got


def test_tree_of_orders_parents_first():
    # a Y: root 0 -> 1 -> {2, 3}, constraints listed leaves first
    model = verlet.Model(
        positions=[[0, 0], [0, -1], [-1, -2], [1, -2]],
        masses=[np.inf, 1, 1, 1],
        i=[1, 1, 0],
        j=[3, 2, 1],
    )
    tree = tree_of(model)
    assert not isinstance(tree, str)
    assert tree.order.tolist() == [1, 3, 2] and tree.parent.tolist() == [0, 1, 1]
    assert tree.parent_link.tolist() == [-1, 0, 0] and not tree.is_serial
