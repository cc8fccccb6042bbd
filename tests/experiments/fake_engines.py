"""Test-only engines that misbehave on purpose: a segfault, a hang, an exception."""

from __future__ import annotations

import os
import signal
import time
from typing import Any

from reference import EngineBase
from verlet import Model, Trajectory


class SegfaultEngine(EngineBase):
    """Kills its own process with SIGSEGV, as a crashing C extension would."""

    name = "segfault"
    version = "test"

    def _simulate(
        self, model: Model, dt: float, steps: int, settings: dict[str, Any]
    ) -> Trajectory:
        os.kill(os.getpid(), signal.SIGSEGV)
        raise AssertionError("unreachable")


class HangEngine(EngineBase):
    """Never returns within a test's patience."""

    name = "hang"
    version = "test"

    def _simulate(
        self, model: Model, dt: float, steps: int, settings: dict[str, Any]
    ) -> Trajectory:
        time.sleep(60)
        raise AssertionError("unreachable")


class SlowEngine(EngineBase):
    """Sleeps past a test's short per-cell deadline (4 s), then fails."""

    name = "slow"
    version = "test"

    def _simulate(
        self, model: Model, dt: float, steps: int, settings: dict[str, Any]
    ) -> Trajectory:
        time.sleep(4)
        raise RuntimeError("too late")


class RaiseEngine(EngineBase):
    """Raises an ordinary exception with a two-line message."""

    name = "raise"
    version = "test"

    def _simulate(
        self, model: Model, dt: float, steps: int, settings: dict[str, Any]
    ) -> Trajectory:
        raise RuntimeError("solver diverged\nat step 3")


class PlanarOnlyEngine(EngineBase):
    """Supports nothing with more than two particles."""

    name = "tiny"
    version = "test"

    def unsupported_reason(self, model: Model) -> str | None:
        if model.particle_count > 2:
            return f"needs at most 2 particles, the model has {model.particle_count}"
        return None


FAKE = {
    "segfault": "tests.experiments.fake_engines:SegfaultEngine",
    "hang": "tests.experiments.fake_engines:HangEngine",
    "raise": "tests.experiments.fake_engines:RaiseEngine",
    "tiny": "tests.experiments.fake_engines:PlanarOnlyEngine",
    "slow": "tests.experiments.fake_engines:SlowEngine",
}
