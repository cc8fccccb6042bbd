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
    "mujoco-flex": "reference.mujoco_flex_engine:MujocoFlexEngine",
    "pybullet-cloth": "reference.pybullet_cloth_engine:PybulletClothEngine",
    "newton-xpbd": "reference.newton_xpbd_engine:NewtonXpbdEngine",
    "newton-vbd": "reference.newton_vbd_engine:NewtonVbdEngine",
}

# The truths judge the engines and are not among them: `engine = "*"` in a spec and `run`
# without --engines leave them out (each scored cell gets its truth cell on its own, and a
# truth named explicitly still runs as an engine).
TRUTH_ENGINES: tuple[str, ...] = ("exact", "dae")

_cache: dict[str, Engine] = {}


class UnknownEngine(EngineError):
    """No engine of that name."""


def engine_names() -> list[str]:
    return list(ENGINES)


def tested_engine_names() -> list[str]:
    """The registered engines under test: every engine but the truths."""
    return [name for name in ENGINES if name not in TRUTH_ENGINES]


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
