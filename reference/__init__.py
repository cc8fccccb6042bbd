"""Reference engines behind one protocol, and the exact truth, all built from a Model."""

from reference.closed_forms import hanging_shape, normal_modes, pendulum_period
from reference.engine import (
    Engine,
    EngineBase,
    EngineError,
    Setting,
    SettingError,
    UnsupportedModel,
    validate_settings,
)
from reference.registry import ENGINES, UnknownEngine, engine_names, get_engine

__all__ = [
    "ENGINES",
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
    "validate_settings",
]
