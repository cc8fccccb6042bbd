"""Experiment specs: TOML files (read with `tomllib`) that declare grids of cells.

A spec is a table with ``name`` (optional, default the file's stem), ``description``,
``timeout`` (seconds per cell, default 600) and a list ``grid`` of tables, each with

    group = "headline"             # the spec block's name, recorded with each cell
    scenario = "pendulum"          # a catalog name (experiments.scenarios) or module:Name
    params = { amplitude = [10, 60] }   # scenario parameters: a value or a list (an axis)
    dt = "default"                 # or a time step: 0.004, "1/240", or a list of them
    duration = "default"           # or seconds, or a list
    repeats = 1                    # timing repeats (wall time = median)
    runs = [{ engine = "verlet", method = ["shake", "xpbd"] }, { engine = "*" }]

Each ``runs`` entry names an engine (a registered name, a plug-in's, or ``module:Name``
of an engine class: docs/ENGINES.md) and its settings (a value or a list: an axis).
``engine = "*"`` stands for every registered engine under test not named in another entry
of the grid (the truths, `reference.TRUTH_ENGINES`, are left out: every scored cell gets
its truth cell anyway); its settings go only to the engines that accept them. The cells
of a grid are the product of every axis. Every key and value is checked before anything runs;
errors are one line naming the key (`SpecError`). A setting under ``engine = "*"`` that
none of the engines it stands for has is an error (a typo), named with the similar
settings and the engines that have them.

The duration must be a whole number of time steps: ``duration / dt`` within 1e-9 of an
integer (relative), else the spec is refused, naming both and the nearest durations that
fit. The run is thus exactly the recorded duration.

Before any cell is built the work is estimated against `Limits`: the cell count, the
steps of each cell (times its ``substeps``) and the bytes of the positions and
velocities it records (``(steps // record_every + 1) * particles * dimensions * 2 * 8``).
A spec over a limit is refused naming it; raise it deliberately with `Limits` (the CLI's
``--max-cells``, ``--max-steps``, ``--max-memory``).
"""

from __future__ import annotations

import difflib
import itertools
import json
import math
import os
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
MAX_CELLS = 20_000
MAX_DURATION = 10_000.0
DEFAULT_TIMEOUT = 600.0
TOP_KEYS = ("name", "description", "timeout", "grid")
GRID_KEYS = ("group", "scenario", "params", "dt", "duration", "repeats", "runs")


def physical_memory() -> int:
    """The machine's physical memory [bytes]."""
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


@dataclass(frozen=True)
class Limits:
    """What a spec may ask for, checked before anything runs.

    max_cells: cells of the whole spec; max_steps: steps x substeps of one cell;
    max_memory: bytes of the positions and velocities one cell records (default: half the
    physical memory, leaving the other half to the engines and the other workers).
    """

    max_cells: int = MAX_CELLS
    max_steps: int = MAX_STEPS
    max_memory: int = physical_memory() // 2


def _off_grid(t: float, dt: float, least: int) -> str | None:
    """None when ``t`` [s] is a whole number of steps of ``dt`` [s]; else the nearest
    times of at least ``least`` steps that are, e.g. ``0.5 s or 0.504166667 s``."""
    steps = t / dt
    if abs(steps - round(steps)) <= 1e-9 * max(1.0, steps):
        return None
    fits = [k * dt for k in (math.floor(steps), math.ceil(steps)) if k >= least]
    return " or ".join(f"{d:.9g} s" for d in fits)


def check_whole_steps(dt: float, duration: float, where: str) -> None:
    """SpecError unless ``duration`` is a whole number of steps of ``dt``."""
    near = _off_grid(duration, dt, 1)
    if near is None:
        return
    raise SpecError(
        f"{where}: {duration:g} s is not a whole number of steps of dt {dt:g} s; "
        f"nearest durations that fit: {near}"
    )


def check_events_in_run(model: Any, dt: float, duration: float, where: str) -> None:
    """SpecError unless every event of the model's timeline happens inside the run (before
    its end) and on its step grid (a multiple of dt: the converged reference at dt / 16
    and every engine then change the system at the same time)."""
    for e in model.events:
        if e.time >= duration - 1e-9 * dt:
            raise SpecError(
                f"{where}: the {e.kind} at {e.time:g} s is not before the end of the run "
                f"({duration:g} s): it would never happen"
            )
        near = _off_grid(e.time, dt, 0)
        if near is not None:
            raise SpecError(
                f"{where}: the {e.kind} at {e.time:g} s is not on the step grid of dt "
                f"{dt:g} s; nearest times that fit: {near}"
            )


def _recorded_bytes(cell: Cell, particles: int, dims: int) -> int:
    """Bytes of the positions and velocities ``cell`` records (float64)."""
    every = int(dict(cell.settings).get("record_every", 1) or 1)
    return (cell.steps // every + 1) * particles * dims * 2 * 8


def _check_settings(
    scen: Any, engine: str, settings: Mapping[str, Any], where: str, dt: float | None = None
) -> None:
    """SpecError where ``engine`` would refuse ``settings`` on the scenario's model (a
    rule across settings or one of the model's size; with ``dt`` [s] a stability limit),
    so a run is refused before anything is written; an engine that cannot be imported
    says so in its cell."""
    from reference import EngineError, get_engine
    from reference.engine import validate_settings

    try:
        eng = get_engine(engine)
    except EngineError:
        return
    full = validate_settings(eng.name, eng.settings_spec, dict(settings))
    reason = eng.settings_reason(scen.model, full, dt)
    if reason is not None:
        raise SpecError(f"{where}: {engine} on {scen.name}: {reason}")


def _check_cell(cell: Cell, particles: int, dims: int, limits: Limits, where: str) -> None:
    """SpecError if ``cell`` needs more steps or memory than ``limits`` allow."""
    substeps = int(dict(cell.settings).get("substeps", 1) or 1)
    work = cell.steps * substeps
    if work > limits.max_steps:
        steps = f"{cell.steps}" if cell.steps < 10**12 else f"{cell.steps:.3g}"
        what = f"{steps} steps x substeps {substeps}" if substeps > 1 else f"{steps} steps"
        raise SpecError(
            f"{where}: {cell.engine} at dt {cell.dt:g} s for {cell.duration:g} s is {what}, "
            f"above the limit of {limits.max_steps} (raise it with --max-steps)"
        )
    size = _recorded_bytes(cell, particles, dims)
    if size > limits.max_memory:
        raise SpecError(
            f"{where}: {cell.engine} would record {size / 2**30:.3g} GiB of positions and "
            f"velocities ({cell.steps} steps, {particles} particles), above the limit of "
            f"{limits.max_memory / 2**30:.3g} GiB; set record_every or raise --max-memory"
        )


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


def setting_names(engine: str) -> set[str]:
    """The setting names of ``engine`` (none when it cannot be built)."""
    from reference import EngineError, get_engine

    try:
        return set(get_engine(engine).settings_spec)
    except EngineError:
        return set()


def _check_wildcard(combos: list[dict[str, Any]], engines: list[str], where: str) -> None:
    """SpecError for a setting of ``engine = "*"`` that none of ``engines`` has, naming
    the similar settings and the engines that have them."""
    from reference import engine_names

    given = {k for c in combos for k in c}
    for key in sorted(given):
        if any(key in setting_names(e) for e in engines):
            continue
        every = {e: setting_names(e) for e in engine_names()}
        known = sorted(set().union(*every.values()))
        similar = difflib.get_close_matches(key, known, n=3, cutoff=0.6)
        hint = "; ".join(f"{m} ({', '.join(e for e in every if m in every[e])})" for m in similar)
        raise SpecError(
            f"{where}.{key}: no engine of {', '.join(engines) or 'none'} has this setting"
            + (f"; similar: {hint}" if hint else "")
        )


def _runs(runs: Any, where: str) -> list[tuple[str, list[dict[str, Any]], bool]]:
    """(engine, settings combos, is_wildcard) per runs entry, wildcards expanded."""
    from reference import tested_engine_names
    from reference.registry import engine_problem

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
        if not isinstance(name, str):
            raise SpecError(f'{w}.engine: {name!r} is not an engine name (or "*")')
        problem = None if name == "*" else engine_problem(name)
        if problem is not None:
            raise SpecError(f"{w}.engine: {problem}")
        settings = {k: v for k, v in run.items() if k != "engine"}
        combos = _grid(settings, w)
        parsed.append((name, combos, w))
        if name != "*":
            named.append(name)
    out = []
    # "*": every engine under test that can be used (a plug-in that cannot be loaded is a
    # warning of `run` and `suite`, not an error row re-run at every resume)
    usable = [e for e in tested_engine_names() if engine_problem(e) is None]
    for name, combos, w in parsed:
        if name == "*":
            _check_wildcard(combos, [e for e in usable if e not in named], w)
            for other in usable:
                if other in named:
                    continue
                subset = [accepted(other, c) for c in combos]
                unique = list({json.dumps(s, sort_keys=True): s for s in subset}.values())
                out.append((other, [engine_settings(other, s, w) for s in unique], True))
        else:
            out.append((name, [engine_settings(name, c, w) for c in combos], False))
    return out


def _group_cells(grid: Mapping[str, Any], where: str, limits: Limits, before: int) -> list[Entry]:
    """The entries of one grid table; ``before``: cells of the grids before it."""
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
    count = len(params_list) * len(dt_values) * len(dur_values) * sum(len(c) for _, c, _ in runs)
    if before + count > limits.max_cells:
        raise SpecError(
            f"{where}: {before + count} cells, above the limit of {limits.max_cells} "
            "(raise it with --max-cells)"
        )
    entries = []
    for params in params_list:
        try:
            full = check_params(scenario, params)
            scen = make_scenario(scenario, full)
        except ScenarioError as exc:
            raise SpecError(f"{where}.params: {exc}") from None
        particles, dims = scen.model.positions.shape
        for dt, duration in itertools.product(dt_values, dur_values):
            dt_f = scen.dt if dt is None else dt
            dur_f = scen.duration if duration is None else duration
            check_whole_steps(dt_f, dur_f, f"{where}.duration")
            check_events_in_run(scen.model, dt_f, dur_f, f"{where}.params")
            for engine, combos, _ in runs:
                for settings in combos:
                    # settings the engine refuses on this model at this dt
                    _check_settings(scen, engine, settings, f"{where}.runs", dt_f)
                    for cell in run_cell(scen, engine, settings, dt_f, dur_f, repeats):
                        _check_cell(cell, particles, dims, limits, where)
                        entries.append(Entry(group, cell))
    return entries


def parse_spec(data: Any, name: str = "spec", limits: Limits | None = None) -> Spec:
    """A Spec from parsed TOML data; SpecError naming the key on any problem, or the limit
    of ``limits`` (default `Limits()`) that it exceeds."""
    limits = Limits() if limits is None else limits
    where = f"spec {name}"
    if not isinstance(data, Mapping):
        raise SpecError(f"{where}: the top level must be a table")
    for key in data:
        if key not in TOP_KEYS:
            raise SpecError(f"{where}: {key}: unknown key; valid keys: {', '.join(TOP_KEYS)}")
    spec_name = data.get("name", name)
    bad_name = not isinstance(spec_name, str) or spec_name.strip() in ("", ".", "..")
    if bad_name or "/" in spec_name or "\\" in spec_name or "\0" in spec_name:
        # the name is the default results folder (results/<name>): never a path
        raise SpecError(
            f"{where}: name: {spec_name!r} must be a folder name (not '.', '..', no '/')"
        )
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
        for entry in _group_cells(grid, w, limits, len(entries)):
            ident = (entry.group, entry.cell.key)
            if ident not in seen:
                seen.add(ident)
                entries.append(entry)
    return Spec(spec_name, description, float(timeout), tuple(entries), data)


def read_spec(path: str | Path, limits: Limits | None = None) -> tuple[Spec, str]:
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
    return parse_spec(data, p.stem, limits), text


STANDARD = Path(__file__).resolve().parent / "specs" / "standard.toml"
