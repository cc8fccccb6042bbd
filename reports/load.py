"""Read a results folder (docs/RESULTS.md) into tidy, frozen structures for the report.

Robust by design: a missing ``metrics.csv`` / ``failures.csv`` / ``manifest.json``, a cell
file that cannot be read, or a malformed row becomes a line in ``Results.problems``, never
an exception; a failed or exploded cell is a `CellRecord` with a status, not a gap.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

FAILURE_KINDS = ("unsupported", "error", "crash", "timeout")


class ResultsError(ValueError):
    """The folder is not a results folder at all; the message names it."""


@dataclass(frozen=True)
class Failure:
    """One row of failures.csv: a cell that produced no trajectory.

    kind: one of FAILURE_KINDS (``unsupported`` is shown as "n/a"); reason: one line.
    """

    kind: str
    reason: str


def variant_of(engine: str, settings: Mapping[str, Any]) -> str:
    """The engine's variant that changes its numerics: verlet's method (and a non-Verlet
    integrator), MuJoCo's integrator; empty for engines with a single scheme."""
    if engine == "verlet":
        method = str(settings.get("method", "shake"))
        integrator = str(settings.get("integrator", "verlet"))
        return method if integrator == "verlet" else f"{integrator}+{method}"
    if engine == "mujoco" and "integrator" in settings:
        return str(settings["integrator"]).lower()
    return ""


def label_of(engine: str, settings: Mapping[str, Any]) -> str:
    """Engine + variant, e.g. ``verlet shake``, ``mujoco rk4``, ``pymunk``: the key of the
    report's colour palette and of the rows of every table."""
    variant = variant_of(engine, settings)
    return f"{engine} {variant}" if variant else engine


def iterations_of(engine: str, settings: Mapping[str, Any]) -> int:
    """The solver iterations a run used: its ``iterations`` setting, verlet's 0 read as the
    method's default (verlet.DEFAULT_ITERATIONS); 0 when the engine has no such setting."""
    it = int(settings.get("iterations", 0) or 0)
    if engine == "verlet" and it == 0:
        from verlet import DEFAULT_ITERATIONS

        return int(DEFAULT_ITERATIONS.get(str(settings.get("method", "shake")), 0))
    return it


def _number(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text


def _json(text: str) -> dict[str, Any]:
    if not text:
        return {}
    value = json.loads(text)
    return value if isinstance(value, dict) else {}


@dataclass(frozen=True, eq=False)
class CellRecord:
    """One cell of the results folder: its configuration, scalar metrics and outcome.

    params, settings: the cell's config (JSON objects). dt [s]; duration [s] or None when
    unknown. group: the first spec group that asked for the cell; groups: all of them (a
    cell two groups share is run once and listed under both). role: ``run``, ``truth``
    (exact) or ``reference`` (a converged run); truth_key: the cell it is scored against.
    metrics: metric name -> value (float, or a word such as the ``stability`` verdict);
    units: metric name -> unit. failure: set when the cell produced no trajectory.
    path: the ``cells/<key>.npz`` file, or None.
    """

    key: str
    scenario: str
    params: Mapping[str, Any]
    engine: str
    settings: Mapping[str, Any]
    dt: float
    group: str
    groups: frozenset[str] = frozenset()
    metrics: Mapping[str, float | str] = field(default_factory=dict)
    units: Mapping[str, str] = field(default_factory=dict)
    failure: Failure | None = None
    path: Path | None = None
    duration: float | None = None
    config: Mapping[str, Any] = field(default_factory=dict)
    npz_blew_up_at: float | None = None
    role: str = ""
    truth_key: str = ""

    @property
    def label(self) -> str:
        return label_of(self.engine, self.settings)

    @property
    def iterations(self) -> int:
        return iterations_of(self.engine, self.settings)

    @property
    def params_key(self) -> str:
        """The scenario parameters as canonical JSON: identifies a scenario instance."""
        return json.dumps(dict(self.params), sort_keys=True)

    def value(self, metric: str) -> float | None:
        """A numeric metric, or None when absent, non-numeric or NaN."""
        v = self.metrics.get(metric)
        if isinstance(v, float) and not math.isnan(v):
            return v
        return None

    @property
    def blew_up_at(self) -> float | None:
        """Time [s] the run blew up, from the ``blew_up_at`` metric or the cell file."""
        v = self.value("blew_up_at")
        if v is not None:
            return v
        return self.npz_blew_up_at

    @property
    def is_truth(self) -> bool:
        """Exact solutions and cells the spec marks as the truth (a converged reference)."""
        role = self.role or str(self.config.get("role", ""))
        return self.engine == "exact" or role in ("truth", "reference")

    @property
    def status(self) -> str:
        """``ok``, ``exploded`` or the failure kind."""
        if self.failure is not None:
            return self.failure.kind
        if self.blew_up_at is not None or self.metrics.get("stability") == "exploded":
            return "exploded"
        return "ok"


@dataclass(frozen=True)
class CellData:
    """The arrays of one ``cells/<key>.npz``.

    times: shape (k,) [s]; positions: shape (k, n, d) [m]; velocities: shape (k, n, d)
    [m/s] or None; wall_seconds [s]; blew_up_at [s] or None.
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None
    config: Mapping[str, Any]
    settings_used: Mapping[str, Any]
    info: Mapping[str, Any]
    wall_seconds: float
    blew_up_at: float | None


def _scalar(arr: np.ndarray) -> float | None:
    v = float(np.asarray(arr).reshape(-1)[0]) if np.asarray(arr).size else math.nan
    return None if math.isnan(v) else v


def load_cell(path: Path) -> CellData:
    """Read one cell file. Raises OSError / ValueError / KeyError for a broken file."""
    with np.load(path, allow_pickle=False) as z:
        names = set(z.files)

        def text(name: str) -> dict[str, Any]:
            return _json(str(z[name])) if name in names else {}

        vel = z["velocities"] if "velocities" in names else None
        if vel is not None and vel.shape != z["positions"].shape:
            vel = None
        return CellData(
            times=np.asarray(z["times"], float),
            positions=np.asarray(z["positions"], float),
            velocities=None if vel is None else np.asarray(vel, float),
            config=text("config"),
            settings_used=text("settings_used"),
            info=text("info"),
            wall_seconds=float(z["wall_seconds"]) if "wall_seconds" in names else math.nan,
            blew_up_at=_scalar(z["blew_up_at"]) if "blew_up_at" in names else None,
        )


def _read_csv(path: Path, problems: list[str]) -> list[dict[str, str]]:
    if not path.exists():
        problems.append(f"{path.name}: missing")
        return []
    try:
        with path.open(newline="") as fh:
            return list(csv.DictReader(fh))
    except (OSError, csv.Error, UnicodeDecodeError) as exc:
        problems.append(f"{path.name}: cannot be read ({exc})")
        return []


@dataclass(frozen=True, eq=False)
class Results:
    """A results folder read into memory (trajectories stay on disk: `data`).

    root: the folder. manifest: manifest.json (empty when missing). cells: every cell of
    metrics.csv, failures.csv and cells/, one record each. problems: what could not be read.
    """

    root: Path
    manifest: Mapping[str, Any]
    cells: tuple[CellRecord, ...]
    problems: tuple[str, ...]

    def group(self, name: str) -> list[CellRecord]:
        """The cells of one spec group (docs/RESULTS.md ``group``), in file order."""
        return [c for c in self.cells if name in c.groups]

    @cached_property
    def labels(self) -> list[str]:
        """Every engine + variant label in the folder, sorted."""
        return sorted({c.label for c in self.cells})

    def data(self, cell: CellRecord) -> CellData | None:
        """The trajectory of ``cell``, or None when it has none or its file is unreadable."""
        if cell.path is None:
            return None
        cache: dict[str, CellData | None] = self.__dict__.setdefault("_data_cache", {})
        if cell.key not in cache:
            try:
                cache[cell.key] = load_cell(cell.path)
            except (OSError, ValueError, KeyError) as exc:
                self.__dict__.setdefault("_late_problems", []).append(
                    f"cells/{cell.key}.npz: cannot be read ({exc})"
                )
                cache[cell.key] = None
        return cache[cell.key]

    def truth_for(self, cell: CellRecord) -> CellRecord | None:
        """The truth ``cell`` is scored against: the cell its config names (``truth`` as a
        key), else an exact/reference cell of the same scenario, parameters and dt with a
        trajectory (default settings preferred, then the longest)."""
        named = cell.truth_key or cell.config.get("truth")
        if isinstance(named, str) and named:
            for c in self.cells:
                if c.key == named and c.path is not None:
                    return c
        same = [
            c
            for c in self.cells
            if c.is_truth
            and c.path is not None
            and c.key != cell.key
            and c.scenario == cell.scenario
            and c.params_key == cell.params_key
        ]
        if not same:
            return None

        def rank(c: CellRecord) -> tuple[float, float, float]:
            inertia = float(c.settings.get("link_inertia", 0.0) or 0.0)
            return (abs(c.dt - cell.dt) / cell.dt, inertia != 0.0, -(c.duration or 0.0))

        return min(same, key=rank)

    @property
    def all_problems(self) -> list[str]:
        return [*self.problems, *self.__dict__.get("_late_problems", [])]


def _row_config(row: Mapping[str, str]) -> tuple[dict[str, Any], dict[str, Any]]:
    return _json(row.get("params", "")), _json(row.get("settings", ""))


def load_results(root: Path | str) -> Results:
    """Read the results folder ``root``. Raises ResultsError only when ``root`` is not a
    folder or holds none of manifest.json, metrics.csv, failures.csv, cells/."""
    root = Path(root)
    if not root.is_dir():
        raise ResultsError(f"results folder: {str(root)!r} is not a directory")
    parts = ("manifest.json", "metrics.csv", "failures.csv", "cells")
    if not any((root / p).exists() for p in parts):
        raise ResultsError(
            f"results folder: {str(root)!r} holds none of {', '.join(parts)} (see docs/RESULTS.md)"
        )
    problems: list[str] = []
    manifest: dict[str, Any] = {}
    if (root / "manifest.json").exists():
        try:
            manifest = json.loads((root / "manifest.json").read_text())
        except (OSError, ValueError) as exc:
            problems.append(f"manifest.json: cannot be read ({exc})")
    else:
        problems.append("manifest.json: missing")

    by_key: dict[str, dict[str, Any]] = {}

    def entry(key: str) -> dict[str, Any]:
        return by_key.setdefault(key, {"metrics": {}, "units": {}, "groups": set()})

    def common(e: dict[str, Any], row: Mapping[str, str]) -> None:
        if "scenario" not in e:
            params, settings = _row_config(row)
            e.update(
                scenario=row["scenario"],
                params=params,
                engine=row["engine"],
                settings=settings,
                dt=float(row["dt"]) if row.get("dt") else math.nan,
                group=row.get("group", "") or "",
            )
        if row.get("group"):
            e["groups"].add(row["group"])
        for col, name in (("role", "role"), ("truth_cell", "truth_key")):
            if row.get(col):
                e[name] = row[col]
        if row.get("duration"):
            e["duration"] = float(row["duration"])

    for n, row in enumerate(_read_csv(root / "metrics.csv", problems), start=2):
        try:
            if not row.get("dt"):  # a row across cells (observed_order): not a cell
                continue
            e = entry(row["cell"])
            common(e, row)
            e["metrics"][row["metric"]] = _number(row["value"])
            e["units"][row["metric"]] = row.get("unit", "") or ""
        except (KeyError, ValueError, TypeError) as exc:
            problems.append(f"metrics.csv line {n}: cannot be read ({exc!r})")

    for n, row in enumerate(_read_csv(root / "failures.csv", problems), start=2):
        try:
            e = entry(row["cell"])
            common(e, row)
            e["failure"] = Failure(kind=row["kind"], reason=row.get("reason", "") or "")
        except (KeyError, ValueError, TypeError) as exc:
            problems.append(f"failures.csv line {n}: cannot be read ({exc!r})")

    cells_dir = root / "cells"
    for path in sorted(cells_dir.glob("*.npz")) if cells_dir.is_dir() else []:
        key = path.stem
        try:
            with np.load(path, allow_pickle=False) as z:
                config = _json(str(z["config"]))
                blew = _scalar(z["blew_up_at"]) if "blew_up_at" in z.files else None
        except (OSError, ValueError, KeyError) as exc:
            problems.append(f"cells/{path.name}: cannot be read ({exc})")
            continue
        e = entry(key)
        e["path"] = path
        e["config"] = config
        e["npz_blew_up_at"] = blew
        e.setdefault("scenario", str(config.get("scenario", "?")))
        e.setdefault("params", dict(config.get("params", {})))
        e.setdefault("engine", str(config.get("engine", "?")))
        e.setdefault("settings", dict(config.get("settings", {})))
        e.setdefault("dt", float(config.get("dt", math.nan)))
        if not e.get("group"):
            e["group"] = str(config.get("group", "") or "")
        if e["group"]:
            e["groups"].add(e["group"])
        if config.get("role") and not e.get("role"):
            e["role"] = str(config["role"])
        if isinstance(config.get("truth"), str) and not e.get("truth_key"):
            e["truth_key"] = config["truth"]
        if config.get("duration") is not None:
            e["duration"] = float(config["duration"])

    cells = tuple(
        CellRecord(key=key, **{**e, "groups": frozenset(e["groups"])})
        for key, e in by_key.items()
        if "scenario" in e
    )
    return Results(root=root, manifest=manifest, cells=cells, problems=tuple(problems))


def distinct(values: Iterable[Any]) -> list[Any]:
    """The values in first-seen order, each once."""
    seen: dict[Any, None] = {}
    for v in values:
        seen.setdefault(v, None)
    return list(seen)
