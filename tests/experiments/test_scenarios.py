"""The scenario catalog: valid models, validated parameters, the declared truth."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.scenarios import SCENARIOS, TRUTHS, ScenarioError, check_params, make_scenario


@pytest.mark.parametrize("name", list(SCENARIOS), ids=list(SCENARIOS))
def test_every_scenario_starts_on_its_constraints(name):
    scen = make_scenario(name)
    model = scen.model
    if model.constraint_count:
        assert model.strain(model.positions).max() < 1e-12  # built exactly; round-off only
    assert scen.truth in TRUTHS
    assert scen.dt > 0 and scen.duration > 0 and scen.size > 0


def test_pendulum_amplitude_is_in_degrees():
    scen = make_scenario("pendulum", {"amplitude": 90})
    assert np.allclose(scen.model.positions[1], [1.0, 0.0], atol=1e-15)


def test_hanging_rope_ends_on_its_pins_with_the_asked_slack():
    scen = make_scenario("hanging-rope", {"particles": 10, "span": 0.7, "slack": 0.3})
    pos = scen.model.positions
    assert np.allclose(pos[[0, -1]], [[0, 0], [0.7, 0]], atol=1e-12)
    assert np.sum(scen.model.rest) == pytest.approx(1.0, rel=1e-14)


def test_cloth_top_row_is_not_taut():
    scen = make_scenario("cloth", {"width": 5, "sag": 0.1})
    pins = scen.model.positions[scen.model.pinned]
    assert np.linalg.norm(pins[1] - pins[0]) == pytest.approx(0.9 * 4 * 0.1, rel=1e-12)


@pytest.mark.parametrize(
    ("name", "params", "named"),
    [
        ("pendulum", {"amplitude": "abc"}, "amplitude"),
        ("pendulum", {"ampl": 3}, "ampl"),
        ("pendulum", {"length": -1}, "length"),
        ("chain", {"links": 2.5}, "links"),
        ("rope", {"particles": True}, "particles"),
        ("cloth", {"wind": float("nan")}, "wind"),
    ],
    ids=["not-a-number", "unknown", "below-min", "not-integer", "bool", "nan"],
)
def test_bad_parameters_name_the_key(name, params, named):
    with pytest.raises(ScenarioError, match=named):
        check_params(name, params)


def test_unknown_scenario_lists_the_valid_ones():
    with pytest.raises(ScenarioError, match="valid scenarios: pendulum"):
        make_scenario("pendullum")
