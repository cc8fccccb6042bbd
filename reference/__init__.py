"""Reference engines behind one protocol, and the exact truth, all built from a Model."""

from __future__ import annotations

import importlib
from typing import Any

from reference.engine import (
    Engine,
    EngineBase,
    EngineError,
    Setting,
    SettingError,
    UnsupportedModel,
    validate_settings,
)
from reference.registry import (
    ENGINES,
    TRUTH_ENGINES,
    UnknownEngine,
    engine_names,
    get_engine,
    tested_engine_names,
)

__all__ = [
    "ENGINES",
    "TRUTH_ENGINES",
    "Engine",
    "EngineBase",
    "EngineError",
    "Setting",
    "SettingError",
    "UnknownEngine",
    "UnsupportedModel",
    "engine_names",
    "get_engine",
    "hanging_shape",
    "normal_modes",
    "pendulum_period",
    "tested_engine_names",
    "validate_settings",
]

# The closed forms need scipy; import them on first use so `import reference` stays light.
_LAZY = {
    name: "reference.closed_forms" for name in ("hanging_shape", "normal_modes", "pendulum_period")
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'reference' has no attribute {name!r}")
