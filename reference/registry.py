"""Engines by name, each imported only when first asked for."""

from __future__ import annotations

import importlib

from reference.engine import Engine, EngineError

# name -> "module:class"; the module is imported on first use.
ENGINES: dict[str, str] = {
    "verlet": "reference.verlet_engine:VerletEngine",
    "exact": "reference.exact_engine:ExactEngine",
    "dae": "reference.dae_engine:DaeEngine",
    "pymunk": "reference.pymunk_engine:PymunkEngine",
    "pybullet": "reference.pybullet_engine:PybulletEngine",
    "pybullet-p2p": "reference.pybullet_p2p_engine:PybulletP2PEngine",
    "mujoco": "reference.mujoco_engine:MujocoEngine",
    "pybullet-cloth": "reference.pybullet_cloth_engine:PybulletClothEngine",
}

_cache: dict[str, Engine] = {}


class UnknownEngine(EngineError):
    """No engine of that name."""


def engine_names() -> list[str]:
    return list(ENGINES)


def get_engine(name: str) -> Engine:
    """The engine called ``name``. Raises UnknownEngine (listing the valid names) or
    EngineError with one line when the engine's package cannot be imported."""
    if name not in ENGINES:
        raise UnknownEngine(f"engine: {name!r} is unknown; valid engines: {', '.join(ENGINES)}")
    if name not in _cache:
        module, cls = ENGINES[name].split(":")
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:
            raise EngineError(f"engine {name}: cannot be imported ({exc})") from None
        _cache[name] = getattr(mod, cls)()
    return _cache[name]
