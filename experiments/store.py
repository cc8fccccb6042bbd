"""The results folder (docs/RESULTS.md): atomic cell files, metrics.csv, failures.csv,
manifest.json. Everything in metrics.csv and failures.csv is rebuilt from cells/."""

from __future__ import annotations

import csv
import datetime as dt_module
import hashlib
import json
import os
import platform
import subprocess
import tempfile
from collections import defaultdict
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from experiments.cells import Cell, Entry
from experiments.metrics import METRICS, observed_order
from experiments.scenarios import scenario_type

METRIC_COLUMNS = (
    "cell",
    "scenario",
    "params",
    "engine",
    "method",
    "dt",
    "substeps",
    "iterations",
    "settings",
    "group",
    "metric",
    "value",
    "unit",
    "role",
    "truth",
    "truth_cell",
    "duration",
)
FAILURE_COLUMNS = (
    "cell",
    "scenario",
    "params",
    "engine",
    "settings",
    "dt",
    "kind",
    "reason",
    "group",
)
FAILURE_KINDS = ("unsupported", "error", "crash", "timeout")
TIMING_METRICS = ("wall_per_sim_second", "realtime_factor")
MIN_LADDER = 3  # dt values needed for an observed_order row


def compact(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


def _atomic_write(path: Path, write: Any, suffix: str) -> None:
    """Write through ``write(fileobj)`` to a temporary file beside ``path``, then rename."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=suffix)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class ResultsStore:
    """A results folder at ``root``: cells/<key>.npz, cells/<key>.fail.json and the tables."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.cells_dir = self.root / "cells"

    def prepare(self) -> None:
        self.cells_dir.mkdir(parents=True, exist_ok=True)

    def cell_path(self, key: str) -> Path:
        return self.cells_dir / f"{key}.npz"

    def failure_path(self, key: str) -> Path:
        return self.cells_dir / f"{key}.fail.json"

    # cells ---------------------------------------------------------------------------
    def write_cell(
        self,
        cell: Cell,
        group: str,
        times: np.ndarray,
        positions: np.ndarray,
        velocities: np.ndarray | None,
        *,
        wall_seconds: float,
        blew_up_at: float | None,
        settings_used: Mapping[str, Any],
        info: Mapping[str, Any],
        metrics: Mapping[str, Any],
    ) -> Path:
        """Write one finished cell atomically; removes a failure record of the same key."""
        arrays: dict[str, np.ndarray] = {
            "times": np.asarray(times, float),
            "positions": np.asarray(positions, float),
            "config": np.array(json.dumps(cell.config(group), sort_keys=True)),
            "settings_used": np.array(json.dumps(settings_used, sort_keys=True, default=str)),
            "info": np.array(json.dumps(info, sort_keys=True, default=str)),
            "metrics": np.array(json.dumps(metrics, sort_keys=True)),
            "wall_seconds": np.array(float(wall_seconds)),
            "blew_up_at": np.array(np.nan if blew_up_at is None else float(blew_up_at)),
        }
        if velocities is not None:
            arrays["velocities"] = np.asarray(velocities, float)
        path = self.cell_path(cell.key)
        self.prepare()
        _atomic_write(path, lambda fh: np.savez(fh, **arrays), ".npz")
        self.failure_path(cell.key).unlink(missing_ok=True)
        return path

    def write_failure(self, cell: Cell, group: str, kind: str, reason: str) -> None:
        record = {"config": cell.config(group), "kind": kind, "reason": reason}
        text = json.dumps(record, sort_keys=True).encode()
        self.prepare()
        _atomic_write(self.failure_path(cell.key), lambda fh: fh.write(text), ".json")

    def read_cell(self, key: str) -> dict[str, Any]:
        """The arrays of cells/<key>.npz, JSON fields decoded."""
        with np.load(self.cell_path(key), allow_pickle=False) as data:
            out: dict[str, Any] = {k: data[k] for k in data.files}
        for k in ("config", "settings_used", "info", "metrics"):
            out[k] = json.loads(str(out[k]))
        return out

    def read_metrics(self, key: str) -> dict[str, Any] | None:
        path = self.cell_path(key)
        if not path.exists():
            return None
        with np.load(path, allow_pickle=False) as data:
            return json.loads(str(data["metrics"]))

    def read_failure(self, key: str) -> dict[str, Any] | None:
        path = self.failure_path(key)
        if not path.exists():
            return None
        return json.loads(path.read_text())

    def finished(self, key: str) -> bool:
        """True when the cell need not run again: a trajectory, or an ``unsupported`` record
        (errors, crashes and timeouts are retried on resume)."""
        if self.cell_path(key).exists():
            return True
        failure = self.read_failure(key)
        return failure is not None and failure["kind"] == "unsupported"

    def entries(self) -> list[Entry]:
        """Every cell in cells/ (trajectories and failure records) under the group that
        produced it: enough to rebuild metrics.csv and failures.csv without the spec."""
        out = []
        for path in sorted(self.cells_dir.glob("*.npz")):
            with np.load(path, allow_pickle=False) as data:
                config = json.loads(str(data["config"]))
            out.append(Entry(config.get("group", ""), Cell.from_config(config)))
        for path in sorted(self.cells_dir.glob("*.fail.json")):
            config = json.loads(path.read_text())["config"]
            if not self.cell_path(path.name.split(".")[0]).exists():
                out.append(Entry(config.get("group", ""), Cell.from_config(config)))
        return out

    # tables --------------------------------------------------------------------------
    def metric_rows(self, entries: Iterable[Entry]) -> list[dict[str, str]]:
        """Rows of metrics.csv for ``entries`` (finished cells only), derived rows included."""
        rows: list[dict[str, str]] = []
        cache: dict[str, dict[str, Any] | None] = {}
        for entry in entries:
            key = entry.cell.key
            if key not in cache:
                cache[key] = self.read_metrics(key)
            metrics = cache[key]
            if metrics is None:
                continue
            base = _row_base(entry.cell, entry.group)
            for name in sorted(metrics):
                rows.append({**base, "metric": name, **_value(name, metrics[name])})
        rows += _order_rows(rows) + _converged_rows(rows)
        rows.sort(key=_sort_key)
        return rows

    def failure_rows(self, entries: Iterable[Entry]) -> list[dict[str, str]]:
        rows = []
        for entry in entries:
            if self.cell_path(entry.cell.key).exists():
                continue
            failure = self.read_failure(entry.cell.key)
            if failure is None:
                continue
            c = entry.cell
            rows.append(
                {
                    "cell": c.key,
                    "scenario": c.scenario,
                    "params": compact(dict(c.params)),
                    "engine": c.engine,
                    "settings": compact(dict(c.settings)),
                    "dt": repr(c.dt),
                    "kind": failure["kind"],
                    "reason": failure["reason"],
                    "group": entry.group,
                }
            )
        rows.sort(
            key=lambda r: (
                r["scenario"],
                r["params"],
                r["engine"],
                r["settings"],
                float(r["dt"]),
                r["group"],
            )
        )
        return rows

    def write_tables(self, entries: Iterable[Entry]) -> tuple[int, int]:
        """Write metrics.csv and failures.csv atomically; returns their row counts."""
        entries = list(entries)
        metric_rows = self.metric_rows(entries)
        failure_rows = self.failure_rows(entries)
        for name, columns, rows in (
            ("metrics.csv", METRIC_COLUMNS, metric_rows),
            ("failures.csv", FAILURE_COLUMNS, failure_rows),
        ):
            self._write_csv(self.root / name, columns, rows)
        return len(metric_rows), len(failure_rows)

    @staticmethod
    def _write_csv(path: Path, columns: tuple[str, ...], rows: list[dict[str, str]]) -> None:
        import io

        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        data = buf.getvalue().encode()
        _atomic_write(path, lambda fh: fh.write(data), ".csv")

    def write_manifest(self, manifest: Mapping[str, Any]) -> None:
        data = json.dumps(manifest, indent=2, sort_keys=True, default=str).encode()
        _atomic_write(self.root / "manifest.json", lambda fh: fh.write(data), ".json")


def _truth_label(cell: Cell) -> str:
    """Which truth a run is scored against: exact, exact-rigid-link, converged,
    hanging-shape (+ converged for the motion) or closed-form; empty for truths."""
    if cell.role != "run" or cell.truth is None:
        return ""
    if cell.truth in ("exact-rigid-link", "closed-form"):
        return cell.truth
    return scenario_type(cell.scenario).truth


def _row_base(cell: Cell, group: str) -> dict[str, str]:
    settings = dict(cell.settings)

    def pick(name: str) -> str:
        return str(settings[name]) if name in settings else ""

    truth_cell = cell.truth if cell.truth not in (None, "exact-rigid-link", "closed-form") else ""
    return {
        "cell": cell.key,
        "scenario": cell.scenario,
        "params": compact(dict(cell.params)),
        "engine": cell.engine,
        "method": pick("method"),
        "dt": repr(cell.dt),
        "substeps": pick("substeps"),
        "iterations": pick("iterations"),
        "settings": compact(settings),
        "group": group,
        "role": cell.role,
        "truth": _truth_label(cell),
        "truth_cell": truth_cell or "",
        "duration": repr(cell.duration),
    }


def _value(name: str, value: Any) -> dict[str, str]:
    unit = METRICS.get(name, ("", ""))[0]
    if isinstance(value, str):
        return {"value": value, "unit": unit}
    return {"value": repr(float(value)), "unit": unit}


def _sort_key(row: Mapping[str, str]) -> tuple[Any, ...]:
    dt = float(row["dt"]) if row["dt"] else -1.0
    return (
        row["scenario"],
        row["params"],
        row["engine"],
        row["settings"],
        dt,
        row["metric"],
        row["group"],
        row["cell"],
    )


def _order_rows(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    """observed_order per (group, scenario, params, engine, settings, duration) over >= 3 dt
    values of max_position_error, exploded cells left out."""
    exploded = {r["cell"] for r in rows if r["metric"] == "stability" and r["value"] == "exploded"}
    ladders: dict[tuple[str, ...], list[dict[str, str]]] = defaultdict(list)
    for r in rows:
        if r["metric"] == "max_position_error" and r["role"] == "run" and r["cell"] not in exploded:
            ident = (
                r["group"],
                r["scenario"],
                r["params"],
                r["engine"],
                r["settings"],
                r["duration"],
            )
            ladders[ident].append(r)
    out = []
    for members in ladders.values():
        dts = [float(r["dt"]) for r in members]
        if len(set(dts)) < MIN_LADDER:
            continue
        slope = observed_order(dts, [float(r["value"]) for r in members])
        keys = sorted(r["cell"] for r in members)
        ident = "order-" + hashlib.sha256(",".join(keys).encode()).hexdigest()[:10]
        out.append(
            {
                **members[0],
                "cell": ident,
                "dt": "",
                "metric": "observed_order",
                **_value("observed_order", slope),
                "truth_cell": ";".join(keys),
            }
        )
    return out


def _converged_rows(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    """converged_ratio of each reference cell (per group): its error estimate over the
    smallest max_position_error of the runs in that group scored against it."""
    best: dict[tuple[str, str], float] = {}
    for r in rows:
        if r["metric"] == "max_position_error" and r["truth_cell"] and r["role"] == "run":
            ident = (r["group"], r["truth_cell"])
            best[ident] = min(best.get(ident, np.inf), float(r["value"]))
    out = []
    for r in rows:
        if r["metric"] != "reference_error_estimate":
            continue
        err = best.get((r["group"], r["cell"]))
        if err is None:
            continue
        ratio = float(r["value"]) / err if err > 0 else float("inf")
        out.append({**r, "metric": "converged_ratio", **_value("converged_ratio", ratio)})
    return out


def versions() -> dict[str, str | None]:
    from importlib import metadata

    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in ("numpy", "scipy", "numba", "pymunk", "pybullet", "mujoco", "verlet-bench"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return f"{line.split(':', 1)[1].strip()} ({os.cpu_count()} cores)"
    except OSError:
        pass
    return f"{platform.processor() or platform.machine()} ({os.cpu_count()} cores)"


def git_commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def manifest(
    spec_data: Mapping[str, Any], spec_name: str, spec_text: str, command: str, cells: int
) -> dict[str, Any]:
    return {
        "spec": spec_data,
        "spec_name": spec_name,
        "spec_text": spec_text,
        "command": command,
        "created": dt_module.datetime.now(dt_module.timezone.utc).isoformat(timespec="seconds"),
        "versions": versions(),
        "cpu": cpu_name(),
        "git_commit": git_commit(),
        "cells": cells,
    }
