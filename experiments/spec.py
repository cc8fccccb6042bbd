"""Experiment specs: TOML files (read with `tomllib`) that declare grids of cells.

A spec is a table with ``name`` (optional, default the file's stem), ``description``,
``timeout`` (seconds per cell, default 600) and a list ``grid`` of tables, each with

    group = "headline"             # the spec block's name, recorded with each cell
    scenario = "pendulum"          # a catalog name (experiments.scenarios)
    params = { amplitude = [10, 60] }   # scenario parameters: a value or a list (an axis)
    dt = "default"                 # or a time step: 0.004, "1/240", or a list of them
    duration = "default"           # or seconds, or a list
    repeats = 1                    # timing repeats (wall time = median)
    runs = [{ engine = "verlet", method = ["shake", "xpbd"] }, { engine = "*" }]

Each ``runs`` entry names an engine and its settings (a value or a list: an axis).
``engine = "*"`` stands for every registered engine not named in another entry of the
grid; its settings go only to the engines that accept them. The cells of a grid are
the product of every axis. Every key and value is checked before anything runs;
errors are one line naming the key (`SpecError`).
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import tomllib

from experiments.cells import Cell, Entry, SpecError, engine_settings
from experiments.scenarios import ScenarioError, check_params, make_scenario
from experiments.truth import run_cell

ROLES = ("run", "truth", "reference")
MAX_STEPS = 5_000_000
MAX_DURATION = 10_000.0
DEFAULT_TIMEOUT = 600.0
TOP_KEYS = ("name", "description", "timeout", "grid")
GRID_KEYS = ("group", "scenario", "params", "dt", "duration", "repeats", "runs")


@dataclass(frozen=True)
class Spec:
    """A parsed spec: name, description, per-cell timeout [s], entries in spec order."""

    name: str
    description: str
    timeout: float
    entries: tuple[Entry, ...]
    data: Mapping[str, Any]

    @property
    def cells(self) -> dict[str, Cell]:
        """Unique cells by key, in first-appearance order."""
        out: dict[str, Cell] = {}
        for e in self.entries:
            out.setdefault(e.cell.key, e.cell)
        return out


def parse_dt(value: Any, where: str = "dt") -> float:
    """A time step [s] from ``0.004``, ``"1/240"`` or ``"0.004"``; SpecError if not one."""
    try:
        if isinstance(value, bool):
            raise TypeError
        if isinstance(value, str):
            number = float(Fraction(value.strip()))
        else:
            number = float(value)
    except (TypeError, ValueError, ZeroDivisionError, OverflowError):
        raise SpecError(f"{where}: {value!r} is not a time step (use 1/240 or 0.004)") from None
    if not (0 < number <= 1.0):
        raise SpecError(f"{where}: {value!r} must be a time step in (0, 1] s")
    return number


def parse_duration(value: Any, where: str = "duration") -> float:
    """A duration [s] in (0, MAX_DURATION]."""
    try:
        if isinstance(value, bool):
            raise TypeError
        number = float(Fraction(value.strip())) if isinstance(value, str) else float(value)
    except (TypeError, ValueError, ZeroDivisionError, OverflowError):
        raise SpecError(f"{where}: {value!r} is not a number of seconds") from None
    if not (0 < number <= MAX_DURATION):
        raise SpecError(f"{where}: {value!r} must be in (0, {MAX_DURATION:g}] s")
    return number


def _axis(value: Any, where: str) -> list[Any]:
    """A grid axis: a list (non-empty, of scalars) or one scalar."""
    values = value if isinstance(value, list) else [value]
    if not values:
        raise SpecError(f"{where}: an empty list gives no cells")
    for v in values:
        if isinstance(v, (list, dict)):
            raise SpecError(f"{where}: {v!r} is not a single value")
    return values


def _grid(mapping: Mapping[str, Any], where: str) -> list[dict[str, Any]]:
    if not isinstance(mapping, Mapping):
        raise SpecError(f"{where}: {mapping!r} is not a table")
    keys = sorted(mapping)
    axes = [_axis(mapping[k], f"{where}.{k}") for k in keys]
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*axes)]


def accepted(engine: str, settings: Mapping[str, Any]) -> dict[str, Any]:
    """The subset of ``settings`` that ``engine`` has (all of them if it cannot be imported)."""
    from reference import EngineError, get_engine

    try:
        spec = get_engine(engine).settings_spec
    except EngineError:
        return {}
    return {k: v for k, v in settings.items() if k in spec}


def _runs(runs: Any, where: str) -> list[tuple[str, list[dict[str, Any]], bool]]:
    """(engine, settings combos, is_wildcard) per runs entry, wildcards expanded."""
    from reference import engine_names

    if not isinstance(runs, list) or not runs:
        raise SpecError(f"{where}: must be a non-empty list of {{ engine = ... }} tables")
    named: list[str] = []
    parsed = []
    for r, run in enumerate(runs):
        w = f"{where}[{r}]"
        if not isinstance(run, Mapping):
            raise SpecError(f"{w}: {run!r} is not a table")
        if "engine" not in run:
            raise SpecError(f'{w}.engine: missing (an engine name or "*")')
        name = run["engine"]
        valid = engine_names()
        if name != "*" and name not in valid:
            raise SpecError(f"{w}.engine: {name!r} is unknown; valid engines: {', '.join(valid)}")
        settings = {k: v for k, v in run.items() if k != "engine"}
        combos = _grid(settings, w)
        parsed.append((name, combos, w))
        if name != "*":
            named.append(name)
    out = []
    for name, combos, w in parsed:
        if name == "*":
            for other in engine_names():
                if other in named:
                    continue
                subset = [accepted(other, c) for c in combos]
                unique = list({json.dumps(s, sort_keys=True): s for s in subset}.values())
                out.append((other, [engine_settings(other, s, w) for s in unique], True))
        else:
            out.append((name, [engine_settings(name, c, w) for c in combos], False))
    return out


def _group_cells(grid: Mapping[str, Any], where: str) -> list[Entry]:
    for key in grid:
        if key not in GRID_KEYS:
            raise SpecError(f"{where}.{key}: unknown key; valid keys: {', '.join(GRID_KEYS)}")
    for key in ("group", "scenario", "runs"):
        if key not in grid:
            raise SpecError(f"{where}.{key}: missing")
    group = grid["group"]
    if not isinstance(group, str) or not group.strip():
        raise SpecError(f"{where}.group: {group!r} must be a non-empty string")
    scenario = grid["scenario"]
    if not isinstance(scenario, str):
        raise SpecError(f"{where}.scenario: {scenario!r} is not a scenario name")
    try:
        check_params(scenario, {})
    except ScenarioError as exc:
        raise SpecError(f"{where}.scenario: {exc}") from None
    repeats = grid.get("repeats", 1)
    if isinstance(repeats, bool) or not isinstance(repeats, int) or not 1 <= repeats <= 100:
        raise SpecError(f"{where}.repeats: {repeats!r} must be an integer in 1..100")
    params_list = _grid(grid.get("params", {}), f"{where}.params")
    dts = _axis(grid.get("dt", "default"), f"{where}.dt")
    durations = _axis(grid.get("duration", "default"), f"{where}.duration")
    dt_values = [None if d == "default" else parse_dt(d, f"{where}.dt") for d in dts]
    dur_values = [
        None if d == "default" else parse_duration(d, f"{where}.duration") for d in durations
    ]
    runs = _runs(grid["runs"], f"{where}.runs")
    entries = []
    for params in params_list:
        try:
            full = check_params(scenario, params)
            scen = make_scenario(scenario, full)
        except ScenarioError as exc:
            raise SpecError(f"{where}.params: {exc}") from None
        for dt, duration in itertools.product(dt_values, dur_values):
            dt_f = scen.dt if dt is None else dt
            dur_f = scen.duration if duration is None else duration
            if dur_f / dt_f > MAX_STEPS:
                raise SpecError(
                    f"{where}.duration: {dur_f:g} s at dt {dt_f:g} s is more than {MAX_STEPS} steps"
                )
            for engine, combos, _ in runs:
                for settings in combos:
                    for cell in run_cell(scen, engine, settings, dt_f, dur_f, repeats):
                        entries.append(Entry(group, cell))
    return entries


def parse_spec(data: Any, name: str = "spec") -> Spec:
    """A Spec from parsed TOML data; SpecError naming the key on any problem."""
    where = f"spec {name}"
    if not isinstance(data, Mapping):
        raise SpecError(f"{where}: the top level must be a table")
    for key in data:
        if key not in TOP_KEYS:
            raise SpecError(f"{where}: {key}: unknown key; valid keys: {', '.join(TOP_KEYS)}")
    spec_name = data.get("name", name)
    if not isinstance(spec_name, str) or not spec_name.strip() or "/" in spec_name:
        raise SpecError(f"{where}: name: {spec_name!r} must be a non-empty string without '/'")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise SpecError(f"{where}: description: {description!r} must be a string")
    timeout = data.get("timeout", DEFAULT_TIMEOUT)
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not timeout > 0:
        raise SpecError(f"{where}: timeout: {timeout!r} must be a number of seconds > 0")
    grids = data.get("grid")
    if not isinstance(grids, list) or not grids:
        raise SpecError(f"{where}: grid: missing or empty; add [[grid]] tables")
    entries: list[Entry] = []
    seen: set[tuple[str, str]] = set()
    for g, grid in enumerate(grids):
        label = grid.get("group") if isinstance(grid, Mapping) else None
        w = f"{where}: grid[{g}]" + (f" ({label})" if isinstance(label, str) else "")
        if not isinstance(grid, Mapping):
            raise SpecError(f"{w}: {grid!r} is not a table")
        for entry in _group_cells(grid, w):
            ident = (entry.group, entry.cell.key)
            if ident not in seen:
                seen.add(ident)
                entries.append(entry)
    return Spec(spec_name, description, float(timeout), tuple(entries), data)


def read_spec(path: str | Path) -> tuple[Spec, str]:
    """Read and parse a spec file; returns (spec, its text). SpecError if unreadable."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise SpecError(f"spec {p}: cannot be read ({reason})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"spec {p.name}: not valid TOML: {exc}") from None
    return parse_spec(data, p.stem), text


STANDARD = Path(__file__).resolve().parent / "specs" / "standard.toml"
