"""Open a results folder from Python: tidy records of every metric, the failed cells, the
manifest, one cell's trajectory, and a pandas DataFrame when pandas is installed.

    >>> from verlet_bench import open_results
    >>> res = open_results("results/standard")
    >>> [(r.label, r.value) for r in res.records(group="headline", metric="max_strain")]
    >>> df = res.dataframe()        # needs pandas (not a dependency of verlet-bench)
    >>> df[df.metric == "max_position_error"].groupby("label").value.min()

The records are metrics.csv's rows (docs/RESULTS.md), typed: numbers as floats (``value``),
words as ``category`` (``stability``: stable / stretched / exploded), JSON columns as dicts,
and every metric with its unit. Nothing is recomputed: this reads what the runs stored.
A folder written before the ``variant`` and ``category`` columns reads the same (the
variant is then derived from the settings, as the runs named it).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Iterator, Mapping
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from experiments.labels import variant_of
from experiments.metrics import METRICS
from experiments.store import METRIC_COLUMNS, row_value, whole_row

__all__ = ["Failed", "MetricRecord", "ResultsFolder", "ResultsFolderError", "open_results"]


class ResultsFolderError(ValueError):
    """Not a results folder, or metrics.csv cannot be read; the message names the file."""


@dataclass(frozen=True)
class MetricRecord:
    """One (cell, group, metric) of a results folder.

    value: the number (NaN where undefined, inf for a reversal run that blew up), None for
    a categorical metric; category: its word (``stability``), None for numbers. unit: the
    metric's unit (``m``, ``s``, ``1``, ``1/s``, ``s/s``, ``category``). dt, duration [s]
    (dt None for rows across cells, such as ``observed_order``). variant: the engine's
    numerical variant (verlet's method and solver, MuJoCo's integrator; empty for engines
    with one scheme); label: engine and variant as the report names the run. substeps,
    iterations: the settings where the engine has them, else None.
    """

    cell: str
    scenario: str
    params: Mapping[str, Any]
    engine: str
    variant: str
    label: str
    method: str
    dt: float | None
    substeps: int | None
    iterations: int | None
    settings: Mapping[str, Any]
    group: str
    metric: str
    value: float | None
    category: str | None
    unit: str
    role: str
    truth: str
    truth_cell: str
    duration: float | None


@dataclass(frozen=True)
class Failed:
    """A cell without a trajectory (failures.csv): kind ``unsupported``, ``error``,
    ``crash`` or ``timeout``, with its one-line reason; dt [s]."""

    cell: str
    scenario: str
    params: Mapping[str, Any]
    engine: str
    label: str
    settings: Mapping[str, Any]
    dt: float
    group: str
    kind: str
    reason: str


def _optional_int(text: str) -> int | None:
    return int(text) if text.strip() else None


def _optional_float(text: str) -> float | None:
    return float(text) if text.strip() else None


def _record(row: Mapping[str, str]) -> MetricRecord:
    settings = json.loads(row["settings"]) if row["settings"] else {}
    if "variant" in row:
        variant = row["variant"]
    else:
        variant = variant_of(row["engine"], settings)
    read = row_value(row)  # a word (categorical, or in `value` before `category`) or a number
    value, category = (None, read) if isinstance(read, str) else (read, None)
    unit = row.get("unit") or METRICS.get(row["metric"], ("", ""))[0]
    if category is not None and not unit:
        unit = "category"
    return MetricRecord(
        cell=row["cell"],
        scenario=row["scenario"],
        params=json.loads(row["params"]) if row["params"] else {},
        engine=row["engine"],
        variant=variant,
        label=f"{row['engine']} {variant}" if variant else row["engine"],
        method=row["method"],
        dt=_optional_float(row["dt"]),
        substeps=_optional_int(row["substeps"]),
        iterations=_optional_int(row["iterations"]),
        settings=settings,
        group=row["group"],
        metric=row["metric"],
        value=value,
        category=category,
        unit=unit,
        role=row["role"],
        truth=row["truth"],
        truth_cell=row["truth_cell"],
        duration=_optional_float(row["duration"]),
    )


def _failed(row: Mapping[str, str]) -> Failed:
    settings = json.loads(row["settings"]) if row["settings"] else {}
    return Failed(
        cell=row["cell"],
        scenario=row["scenario"],
        params=json.loads(row["params"]) if row["params"] else {},
        engine=row["engine"],
        label=row.get("label") or row["engine"],
        settings=settings,
        dt=float(row["dt"]),
        group=row["group"],
        kind=row["kind"],
        reason=row["reason"],
    )


def _rows(path: Path, required: tuple[str, ...]) -> Iterator[tuple[int, dict[str, str]]]:
    """The rows of a CSV file with its line numbers; ResultsFolderError naming the file and
    line when a column is missing or a row is cut short (a truncated copy)."""
    try:
        with path.open(newline="") as fh:
            reader = csv.DictReader(fh)
            missing = [c for c in required if c not in (reader.fieldnames or ())]
            if missing:
                raise ResultsFolderError(f"{path}: no column {missing[0]!r} (see docs/RESULTS.md)")
            for row in reader:
                if not whole_row(row):
                    raise ResultsFolderError(
                        f"{path} line {reader.line_num}: {len(row)} fields where the header "
                        "has another count (a truncated or edited file?)"
                    )
                yield reader.line_num, row
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ResultsFolderError(f"{path}: cannot be read ({exc})") from None


# the columns a metrics.csv must have: all, but those added later (read when present)
LATER_COLUMNS = ("variant", "category")
RECORD_COLUMNS = tuple(c for c in METRIC_COLUMNS if c not in LATER_COLUMNS)
FAILED_COLUMNS = ("cell", "scenario", "params", "engine", "settings", "dt", "group", "kind")


@dataclass(frozen=True)
class ResultsFolder:
    """A results folder read from its tables. root: the folder; manifest: manifest.json
    (empty when missing); metrics: every `MetricRecord`; failures: every `Failed` cell;
    problems: what did not add up (e.g. cell files metrics.csv does not list), one line
    each."""

    root: Path
    manifest: Mapping[str, Any]
    metrics: tuple[MetricRecord, ...]
    failures: tuple[Failed, ...]
    problems: tuple[str, ...]

    def records(self, **where: Any) -> list[MetricRecord]:
        """The metric records whose fields equal every ``where`` value, e.g.
        ``records(group="headline", metric="max_position_error", engine="verlet")``."""
        names = {f.name for f in fields(MetricRecord)}
        unknown = sorted(set(where) - names)
        if unknown:
            raise TypeError(f"records(): no field {unknown[0]!r}; fields: {', '.join(names)}")
        return [r for r in self.metrics if all(getattr(r, k) == v for k, v in where.items())]

    def dicts(self) -> list[dict[str, Any]]:
        """Every metric record as a plain dict (JSON-ready but for NaN and inf)."""
        return [asdict(r) for r in self.metrics]

    def dataframe(self) -> Any:
        """The metric records as a pandas DataFrame (a column per `MetricRecord` field;
        ``value`` is float, ``category`` text, ``substeps`` and ``iterations`` nullable
        integers). Needs pandas; ImportError says so."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError(
                "ResultsFolder.dataframe() needs pandas (pip install pandas); "
                "records() and dicts() do not"
            ) from None
        columns = [f.name for f in fields(MetricRecord)]
        frame = pd.DataFrame(self.dicts(), columns=columns)
        frame["value"] = frame["value"].astype(float)
        for name in ("substeps", "iterations"):  # integers with gaps: pandas' nullable kind
            frame[name] = frame[name].astype("Int64")
        return frame

    def trajectory(self, cell: str) -> dict[str, np.ndarray]:
        """One cell's stored run: ``times (k,)`` [s], ``positions (k, n, d)`` [m] and, when the
        engine gave them, ``velocities (k, n, d)`` [m/s]. ResultsFolderError when the cell has
        no readable file. ``cell`` is a cell key, or ``group/key`` as compare and check
        name cells."""
        path = self.root / "cells" / f"{cell.rpartition('/')[2]}.npz"
        try:
            with np.load(path, allow_pickle=False) as data:
                names = [n for n in ("times", "positions", "velocities") if n in data.files]
                return {n: np.array(data[n]) for n in names}
        except (OSError, ValueError, KeyError, EOFError) as exc:
            raise ResultsFolderError(f"{path}: cannot be read ({exc})") from None


def open_results(root: str | Path) -> ResultsFolder:
    """Read the results folder ``root`` (docs/RESULTS.md) from its metrics.csv, failures.csv
    and manifest.json. Raises ResultsFolderError (one line naming the file) when ``root`` is
    not a results folder or metrics.csv is unreadable or cut short."""
    root = Path(root)
    if not (root / "metrics.csv").is_file():
        raise ResultsFolderError(f"{root}: no metrics.csv (not a results folder?)")
    problems: list[str] = []
    manifest: dict[str, Any] = {}
    try:
        manifest = json.loads((root / "manifest.json").read_text())
    except FileNotFoundError:
        problems.append("manifest.json: missing")
    except (OSError, ValueError) as exc:
        problems.append(f"manifest.json: cannot be read ({exc})")
    records = []
    for line, row in _rows(root / "metrics.csv", RECORD_COLUMNS):
        try:
            records.append(_record(row))
        except (ValueError, TypeError) as exc:
            raise ResultsFolderError(f"{root / 'metrics.csv'} line {line}: {exc}") from None
    failures: list[Failed] = []
    if (root / "failures.csv").is_file():
        for line, row in _rows(root / "failures.csv", FAILED_COLUMNS):
            try:
                failures.append(_failed(row))
            except (ValueError, TypeError) as exc:
                raise ResultsFolderError(f"{root / 'failures.csv'} line {line}: {exc}") from None
    else:
        problems.append("failures.csv: missing")
    listed = {r.cell for r in records}
    files = {p.stem for p in (root / "cells").glob("[0-9a-f]*.npz")}
    if files - listed:
        problems.append(
            f"metrics.csv lists {len(files & listed)} of the {len(files)} cell files "
            "(rebuilt by the next run or suite on this folder)"
        )
    return ResultsFolder(root, manifest, tuple(records), tuple(failures), tuple(problems))
