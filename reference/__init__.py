"""Reference engines behind one protocol, and the exact truth, all built from a Model."""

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
    "validate_settings",
]
