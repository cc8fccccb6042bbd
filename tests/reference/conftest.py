"""Fixtures shared by the engine tests."""

from __future__ import annotations

from typing import Any

import pytest

import verlet
from experiments.scenarios import hanging_rope
from reference.engine import EngineBase
from tests.reference.helpers import SOFTNESS


@pytest.fixture(scope="module")
def engine(request: pytest.FixtureRequest) -> EngineBase:
    """One instance of the test module's ``ENGINE_TYPE`` for all its tests (a pybullet
    engine owns a private physics client: one per module, not one per test)."""
    return request.module.ENGINE_TYPE()


@pytest.fixture(scope="module")
def settled(request: pytest.FixtureRequest) -> tuple[verlet.Model, dict[str, Any]]:
    """The hanging rope and the test module's ``ENGINE``'s runs of it for 20 s at 1/240 s
    (its drag of 2/s leaves e^-20 of the motion), by SOFTNESS name: (settings, trajectory);
    the module's ``SETTLED_SETTINGS`` (if any) are given to every run."""
    model = hanging_rope().model
    engine = request.module.ENGINE
    extra = getattr(request.module, "SETTLED_SETTINGS", {})
    return model, {
        k: (s, engine.simulate(model, 1 / 240, 4800, **s, **extra)) for k, s in SOFTNESS.items()
    }
