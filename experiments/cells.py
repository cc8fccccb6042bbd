"""A cell: one run of one scenario on one engine (`Cell`), a cell as a spec group asks for
it (`Entry`), and the engine settings a cell records (`engine_settings`, defaults filled).

The key of a cell is derived from its whole configuration (docs/RESULTS.md), so two specs
that spell the same run differently share it.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any


class SpecError(ValueError):
    """A bad spec or cell description; the message is one line naming the key."""


def _freeze(mapping: Mapping[str, Any]) -> tuple[tuple[str, Any], ...]:
    return tuple(sorted(mapping.items()))


@dataclass(frozen=True)
class Cell:
    """One run: scenario + parameters, engine + settings, dt [s], duration [s].

    params, settings: sorted (name, value) pairs, defaults filled in (settings as the
    engine's `validate_settings` returns them, or as given when the engine cannot be
    imported). role: ``run`` (scored), ``truth`` (exact) or ``reference`` (a converged
    verlet run). truth: key of the cell this one is scored against, or a closed-form
    name, or None. repeats: timing repeats.
    """

    scenario: str
    params: tuple[tuple[str, Any], ...]
    engine: str
    settings: tuple[tuple[str, Any], ...]
    dt: float
    duration: float
    role: str = "run"
    truth: str | None = None
    repeats: int = 1

    @property
    def steps(self) -> int:
        return max(1, round(self.duration / self.dt))

    def config(self, group: str | None = None) -> dict[str, Any]:
        """The JSON-ready description; ``group`` is added when given (not part of the key)."""
        out: dict[str, Any] = {
            "scenario": self.scenario,
            "params": dict(self.params),
            "engine": self.engine,
            "settings": dict(self.settings),
            "dt": self.dt,
            "duration": self.duration,
            "steps": self.steps,
            "role": self.role,
            "truth": self.truth,
            "repeats": self.repeats,
        }
        if group is not None:
            out["group"] = group
        return out

    @property
    def key(self) -> str:
        """First 16 hex digits of sha256 of the canonical JSON config (group excluded)."""
        text = json.dumps(self.config(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    @staticmethod
    def from_config(config: Mapping[str, Any]) -> Cell:
        return Cell(
            scenario=config["scenario"],
            params=_freeze(config["params"]),
            engine=config["engine"],
            settings=_freeze(config["settings"]),
            dt=float(config["dt"]),
            duration=float(config["duration"]),
            role=config.get("role", "run"),
            truth=config.get("truth"),
            repeats=int(config.get("repeats", 1)),
        )


@dataclass(frozen=True)
class Entry:
    """A cell as a spec block (group) asks for it."""

    group: str
    cell: Cell


def engine_settings(engine: str, settings: Mapping[str, Any], where: str) -> dict[str, Any]:
    """``settings`` validated against the engine's spec, defaults filled; as given when
    the engine cannot be imported (its cells then fail with that reason)."""
    from reference import EngineError, get_engine, validate_settings

    try:
        eng = get_engine(engine)
    except EngineError:
        return dict(settings)
    out = validate_settings(engine, eng.settings_spec, {})
    for key, value in settings.items():
        try:
            out[key] = validate_settings(engine, eng.settings_spec, {key: value})[key]
        except EngineError as exc:
            raise SpecError(f"{where}.{key}: {exc}") from None
        except Exception as exc:  # a setting's own check failed unexpectedly
            raise SpecError(f"{where}.{key}: {value!r} is not a valid value ({exc})") from None
    return out
