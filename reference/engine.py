"""The engine protocol every reference engine follows, and its shared validation.

An engine turns a `verlet.Model` into a `verlet.Trajectory`:

    engine.supports(model) -> bool
    engine.unsupported_reason(model) -> str | None
    engine.simulate(model, dt, steps, **settings) -> Trajectory

Settings are declared per engine as `Setting`s; `validate_settings` fills defaults and
rejects unknown names or values with an error that names them and lists the valid ones.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from reference.topology import Tree, tree_of
from verlet import Model, Trajectory

INT_MAX = 2**31 - 1  # the largest C int: the engines pass integer settings to C


class EngineError(ValueError):
    """Base of the errors an engine raises for bad input."""


class UnsupportedModel(EngineError):
    """The engine cannot represent this model; the message gives the reason."""


class SettingError(EngineError):
    """An unknown setting or a bad value; the message names it and lists the valid ones."""


@dataclass(frozen=True)
class Setting:
    """One engine setting.

    kind: ``int``, ``float``, ``bool`` or ``choice``; choices lists the valid values of
    a ``choice``; low / high bound numbers (inclusive; an ``int`` is also bounded by
    INT_MAX, the largest C int, since the engines hand their integers to C); unit for
    help texts. A default
    of None marks an optional setting: None (unset) is then a valid value.
    """

    name: str
    kind: str
    default: Any
    help: str
    choices: tuple[Any, ...] = ()
    low: float | None = None
    high: float | None = None
    unit: str = ""

    def coerce(self, engine: str, value: Any) -> Any:
        """Return ``value`` converted to this setting's kind, or raise SettingError."""
        where = f"{engine} setting {self.name}"
        if value is None and self.default is None:
            return None  # an optional setting left unset (the engine's own default)
        if self.kind == "choice":
            if value not in self.choices:
                valid = ", ".join(map(str, self.choices))
                raise SettingError(f"{where}: {value!r} is not one of {valid}")
            return value
        if self.kind == "bool":
            if isinstance(value, (bool, np.bool_)):
                return bool(value)
            if isinstance(value, str) and value.lower() in ("true", "false", "1", "0"):
                return value.lower() in ("true", "1")
            raise SettingError(f"{where}: {value!r} is not true or false")
        try:
            if isinstance(value, bool):
                raise TypeError
            if self.kind == "int":
                out: Any = int(value)
                if out != float(value):
                    raise ValueError
            else:
                out = float(value)
        except (TypeError, ValueError, OverflowError):
            raise SettingError(
                f"{where}: {value!r} is not a{'n' * (self.kind == 'int')} {self.kind}"
            ) from None
        if not np.isfinite(out):
            raise SettingError(f"{where}: {value!r} is not finite")
        if self.low is not None and out < self.low:
            raise SettingError(f"{where}: {value!r} is below the minimum {self.low}")
        if self.high is not None and out > self.high:
            raise SettingError(f"{where}: {value!r} is above the maximum {self.high}")
        if self.kind == "int" and out > INT_MAX:
            raise SettingError(f"{where}: {value!r} is above the maximum {INT_MAX} (a C int)")
        return out


# Settings that several engines share carry the same name and meaning.
RECORD_EVERY = Setting("record_every", "int", 1, "keep every k-th step", low=1)
SUBSTEPS = Setting("substeps", "int", 1, "substeps of dt / substeps per step", low=1)


def validate_settings(
    engine: str, spec: Mapping[str, Setting], settings: Mapping[str, Any]
) -> dict[str, Any]:
    """Defaults of ``spec`` updated by ``settings``, each value coerced and checked."""
    unknown = sorted(set(settings) - set(spec))
    if unknown:
        valid = ", ".join(sorted(spec)) or "none"
        raise SettingError(f"{engine}: unknown setting {unknown[0]!r}; valid settings: {valid}")
    out = {name: s.default for name, s in spec.items()}
    for name, value in settings.items():
        out[name] = spec[name].coerce(engine, value)
    return out


DIMENSION_NAMES = {2: "planar", 3: "3-D"}


def dimension_reason(dims: tuple[int, ...], model: Model) -> str | None:
    """Why ``model`` is not of one of the dimensions ``dims`` (2: planar, 3: 3-D), or None."""
    if model.dim in dims:
        return None
    kinds = " or ".join(f"{DIMENSION_NAMES[d]} model (d = {d})" for d in dims)
    return f"needs a {kinds}, the model has d = {model.dim}"


def compliance_reason(model: Model, what: str) -> str | None:
    """Why an engine whose constraints are rigid ``what`` (e.g. "pymunk PinJoints")
    cannot map ``model``: its first compliant constraint; None when every one is rigid."""
    soft = np.flatnonzero(model.compliance > 0)
    if soft.size == 0:
        return None
    k = int(soft[0])
    return (
        f"{what} are rigid; constraint {k} has compliance {model.compliance[k]} m/N "
        "(compliant constraints are not mapped)"
    )


def events_reason(model: Model, why: str = "") -> str | None:
    """Why an engine that applies no timeline cannot run ``model``: its events (and the
    engine's ``why``, what stands in the way), or None."""
    if not model.events:
        return None
    kinds = ", ".join(sorted({e.kind for e in model.events}))
    because = f": {why}" if why else ""
    count = len(model.events)
    return (
        f"applies no events during a run{because} (the model has {count} "
        f"event{'s' * (count != 1)}: {kinds})"
    )


def areas_reason(model: Model) -> str | None:
    """Why an engine without area / volume constraints cannot run ``model``: its first
    such constraint, or None when it has none."""
    if not model.areas:
        return None
    kind = "area" if model.dim == 2 else "volume"
    return (
        f"has no {kind} constraint over a closed {'ring' if model.dim == 2 else 'mesh'} "
        f"(the model has {len(model.areas)})"
    )


def limits_reason(model: Model, why: str = "") -> str | None:
    """Why an engine that maps no inequality constraint cannot run ``model``: its first
    constraint of kind max or min (and the engine's ``why``), or None."""
    if not model.has_limits:
        return None
    k = int(np.flatnonzero(model.kinds != "equal")[0])
    because = f": {why}" if why else ""
    return (
        f"maps no inequality distance constraints{because} (constraint {k} has kind "
        f"{str(model.kinds[k])!r})"
    )


def check_step(dt: float, steps: int) -> tuple[float, int]:
    """Validate a time step [s] and a step count, returning them as float and int."""
    try:
        dt_f = float(dt)
    except (TypeError, ValueError):
        raise EngineError(f"dt: {dt!r} is not a number") from None
    if not (np.isfinite(dt_f) and dt_f > 0):
        raise EngineError(f"dt: {dt!r} must be a finite time step > 0 [s]")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
        raise EngineError(f"steps: {steps!r} must be an integer >= 0")
    return dt_f, int(steps)


@runtime_checkable
class Engine(Protocol):
    """What the harness needs of an engine."""

    name: str
    settings_spec: Mapping[str, Setting]

    def supports(self, model: Model) -> bool: ...

    def unsupported_reason(self, model: Model) -> str | None: ...

    def simulate(self, model: Model, dt: float, steps: int, **settings: Any) -> Trajectory: ...


class EngineBase:
    """Shared plumbing: the dimension check, `supports` from `unsupported_reason`,
    settings validation.

    Subclasses set ``name``, ``settings_spec``, ``version``, ``dims`` (the model
    dimensions d the engine takes) and ``rigid`` (False when the engine's constraints are
    compliant: a spring sags by m g / k where a rigid link holds to rounding), and
    ``precision`` (the float type it holds its state in, "float64" unless it says),
    ``events`` (True when it applies a model's timeline at the steps `verlet.timeline`
    names; an engine that leaves it False refuses a model with events), ``areas`` (True
    when it holds a model's area / volume constraints; False refuses such a model),
    ``limits`` (True when it maps constraints of kind max / min; False refuses a model with
    one, saying ``limits_why``), and
    implement ``_unsupported_reason`` (called only for a model of one of ``dims``) and
    ``_simulate(model, dt, steps, settings)`` (settings already validated and complete,
    the model supported). docs/ENGINES.md walks through a new adapter.
    """

    name: str = "engine"
    version: str = "unknown"
    settings_spec: Mapping[str, Setting] = {}
    dims: tuple[int, ...] = (2, 3)
    rigid: bool = True
    precision: str = "float64"  # the float type of the engine's state (numpy's name)
    events: bool = False  # True: applies a model's timeline (`verlet.timeline`)
    events_why: str = ""  # when False: what in the engine's mapping stands in the way
    areas: bool = False  # True: holds a model's area / volume constraints (verlet.area)
    limits: bool = False  # True: maps inequality constraints (kinds max / min)
    limits_why: str = ""  # when False: what in the engine's mapping stands in the way

    def unsupported_reason(self, model: Model) -> str | None:
        """Why the engine cannot run ``model`` (its dimension first, then a timeline it
        does not apply, then area constraints it does not hold, then inequality
        constraints it does not map), or None."""
        return (
            dimension_reason(self.dims, model)
            or (None if self.events else events_reason(model, self.events_why))
            or (None if self.areas else areas_reason(model))
            or (None if self.limits else limits_reason(model, self.limits_why))
            or self._unsupported_reason(model)
        )

    def _unsupported_reason(self, model: Model) -> str | None:
        return None

    def preload(self) -> None:
        """Import the libraries a first run would import, so that worker processes forked
        afterwards inherit them (the runner calls it in its parent); the base has none."""

    def supports(self, model: Model) -> bool:
        return self.unsupported_reason(model) is None

    def settings_reason(
        self, model: Model, settings: Mapping[str, Any], dt: float | None = None
    ) -> str | None:
        """Why ``settings`` (validated, complete) cannot run on ``model`` (a rule across
        settings, or one that depends on the model), at the step ``dt`` [s] where given
        (a stability limit), or None; a model the engine cannot run at all is
        `unsupported_reason`'s, and this may return None for it. Checked when a spec is
        read, so that the run is refused before anything is written."""
        return None

    def simulate(self, model: Model, dt: float, steps: int, **settings: Any) -> Trajectory:
        dt, steps = check_step(dt, steps)
        full = validate_settings(self.name, self.settings_spec, settings)
        reason = self.unsupported_reason(model)
        if reason is not None:
            raise UnsupportedModel(f"{self.name}: {reason}")
        return self._simulate(model, dt, steps, full)

    def record(
        self, dt: float, steps: int, settings: Mapping[str, Any], **mapping: Any
    ) -> dict[str, Any]:
        """A run's settings record: engine, version, dt [s], steps, every setting
        (validated, defaults filled), then ``mapping`` (how the engine was set up; a key
        of both overrides the setting with the value actually used)."""
        return {
            "engine": self.name,
            "version": self.version,
            "dt": dt,
            "steps": steps,
            **settings,
            **mapping,
        }

    def _simulate(
        self, model: Model, dt: float, steps: int, settings: dict[str, Any]
    ) -> Trajectory:
        raise NotImplementedError


class TreeEngine(EngineBase):
    """An engine of planar trees of links hanging from one pinned particle (`tree_of`).

    The checks run in order: the dimension (d = 2), the tree, then the subclass's
    ``_tree_reason(model, tree)``; ``_simulate`` gets the tree from `tree`.
    """

    dims = (2,)

    def _unsupported_reason(self, model: Model) -> str | None:
        tree = tree_of(model)
        if isinstance(tree, str):
            return tree
        return self._tree_reason(model, tree)

    def _tree_reason(self, model: Model, tree: Tree) -> str | None:
        """Why the engine cannot run this tree of ``model``, or None."""
        return None

    def tree(self, model: Model) -> Tree:
        """The model's tree of links (`tree_of`); raises UnsupportedModel, naming the
        engine, for a model that is not one (never for one `simulate` accepted)."""
        tree = tree_of(model)
        if isinstance(tree, str):
            raise UnsupportedModel(f"{self.name}: {tree}")
        return tree
