"""Engines by name, each imported only when first asked for: the built-ins (`ENGINES`),
the plug-ins of the entry-point group `ENGINE_GROUP`, and any ``module:Name`` of an
`EngineBase` subclass (`reference.plugins`; docs/ENGINES.md)."""

from __future__ import annotations

import importlib
from typing import Any

from reference.c_output import c_output_muted
from reference.engine import Engine, EngineBase, EngineError
from reference.plugins import Catalog, PluginError, one_line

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

ENGINE_GROUP = "verlet_bench.engines"  # entry points: name = "module:Class"
CATALOG = Catalog("engine", ENGINE_GROUP, lambda: ENGINES)

_cache: dict[str, Engine] = {}


class UnknownEngine(EngineError):
    """No usable engine of that name: unknown, a bad ``module:Name``, a plug-in that cannot
    be loaded or whose name is claimed twice. A user error; ``why`` is the line without
    the field."""

    def __init__(self, why: str) -> None:
        super().__init__(f"engine: {why}")
        self.why = why


def engine_names() -> list[str]:
    """The built-in engines, then the installed plug-ins (not the ``module:Name`` ones)."""
    return CATALOG.names()


def tested_engine_names() -> list[str]:
    """The registered engines under test: every engine but the truths."""
    return [name for name in engine_names() if name not in TRUTH_ENGINES]


def _engine_class(obj: Any) -> str | None:
    if isinstance(obj, type) and issubclass(obj, EngineBase):
        return None
    return "not a subclass of reference.engine.EngineBase"


def _load(name: str) -> Engine:
    """A new instance of the engine ``name``; UnknownEngine or EngineError if none."""
    try:
        entry = None if name in ENGINES else CATALOG.find(name)
    except PluginError as exc:
        raise UnknownEngine(str(exc)) from None
    if entry is None:
        module, cls = ENGINES[name].split(":")
        try:
            with c_output_muted(1), c_output_muted(2):  # pybullet prints its build time
                mod = importlib.import_module(module)
        except ImportError as exc:
            raise EngineError(f"engine {name}: cannot be imported ({exc})") from None
        return getattr(mod, cls)()
    try:
        cls = CATALOG.load(entry, _engine_class)
    except PluginError as exc:
        raise UnknownEngine(str(exc)) from None
    try:
        engine = cls()
        engine.name = name  # records, messages and cells name it as it was asked for
    except Exception as exc:  # the plug-in's own constructor may raise anything
        raise UnknownEngine(f"{entry.where()} cannot be created ({one_line(exc)})") from None
    return engine


def get_engine(name: str) -> Engine:
    """The engine called ``name``: a built-in (always, even where a plug-in claims its
    name: the truths and cross-checks name built-ins), a plug-in or ``module:Name``.
    Raises UnknownEngine (one line: listing the valid names, or naming the plug-in and its
    entry point) or EngineError with one line when a built-in's package cannot be
    imported."""
    if name not in _cache:
        _cache[name] = _load(name)
    return _cache[name]


def engine_problem(name: str) -> str | None:
    """Why ``name``, as a user gave it, names no usable engine (one line, without the
    field), or None. A name two plug-ins claim is refused here, so that a spec never runs
    one of them by a guess; a plug-in named like a built-in leaves the name to the built-in
    (`plugin_warnings` says so); a built-in whose package is missing is usable (its cells
    fail and say why)."""
    problem = CATALOG.problems().get(name)
    if problem is not None and name not in ENGINES:  # a built-in's name stays the built-in's
        return problem
    try:
        get_engine(name)
    except UnknownEngine as exc:
        return exc.why
    except EngineError:
        return None
    return None
