"""Fixtures shared by the engine tests."""

from __future__ import annotations

import pytest

from reference.engine import EngineBase


@pytest.fixture(scope="module")
def engine(request: pytest.FixtureRequest) -> EngineBase:
    """One instance of the test module's ``ENGINE_TYPE`` for all its tests (a pybullet
    engine owns a private physics client: one per module, not one per test)."""
    return request.module.ENGINE_TYPE()
