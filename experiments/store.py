"""The results folder (docs/RESULTS.md): atomic cell files, metrics.csv, failures.csv,
manifest.json. Everything in metrics.csv and failures.csv is rebuilt from cells/."""

from __future__ import annotations

import csv
import datetime as dt_module
import fcntl
import functools
import hashlib
import json
import math
import os
import platform
import re
import subprocess
import tempfile
import zipfile
from collections import defaultdict
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from experiments.cells import Cell, Entry
from experiments.labels import label_of, variant_of
from experiments.metrics import METRICS, observed_order
from experiments.scenarios import SCENARIO_GROUP, ScenarioError, make_scenario, scenario_type
from experiments.scoring import Scored
from verlet import Model, Trajectory
from verlet.model import EVENT_KINDS

FORMAT = 2  # the results folder's format (docs/RESULTS.md, "Format versions")
MODEL_ARRAYS = (
    "positions",
    "velocities",
    "masses",
    "i",
    "j",
    "rest",
    "compliance",
    "gravity",
    "wind",
)
METRIC_COLUMNS = (
    "cell",
    "scenario",
    "params",
    "engine",
    "variant",
    "method",
    "dt",
    "substeps",
    "iterations",
    "settings",
    "group",
    "metric",
    "value",
    "category",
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
    "label",
)
FAILURE_KINDS = ("unsupported", "error", "crash", "timeout")
TIMING_METRICS = ("wall_per_sim_second", "realtime_factor")
MIN_LADDER = 3  # dt values needed for an observed_order row


def upgrade_message(root: Path, found: Any) -> str:
    """The one line for a results folder of another format: what to do about it."""
    return (
        f"results folder {str(root)!r} has format {found}; this verlet-bench reads format "
        f"{FORMAT}: re-run its spec into a new folder (the spec is the 'spec_text' of its "
        "manifest.json), e.g. verlet-bench suite SPEC.toml --out NEW"
    )


def folder_format(root: Path) -> Any:
    """The format a results folder's manifest.json names (1 when it names none), or None
    when the folder has no readable manifest."""
    try:
        data = json.loads((Path(root) / "manifest.json").read_text())
    except (OSError, ValueError):
        return None
    return data.get("format", 1) if isinstance(data, dict) else None


def compact(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


TEMP_PREFIX = ".tmp-"  # temporary files: never read, removed when a writer starts
CELL_FILE = re.compile(r"^[0-9a-f]{16}\.npz$")
FAIL_FILE = re.compile(r"^[0-9a-f]{16}\.fail\.json$")
BROKEN = (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile)  # a file read fails


def _file_mode() -> int:
    """0o666 less the process's umask: what open() would give a new file."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write(path: Path, write: Any, suffix: str) -> None:
    """Write through ``write(fileobj)`` to a temporary file beside ``path``, then rename.
    The file gets the mode the umask gives (mkstemp's own is 0600)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=TEMP_PREFIX, suffix=suffix)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _file_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class StoreError(RuntimeError):
    """The results folder cannot be written by this run; the message is one line."""


LOCK_NAME = ".lock"  # flock'ed by the run writing the folder
OWNED = ("manifest.json", "metrics.csv", "failures.csv", "cells", LOCK_NAME)


class ResultsStore:
    """A results folder at ``root``: cells/<key>.npz, cells/<key>.fail.json and the tables."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self._previous: dict[str, Any] | None = None  # the manifest a run replaced
        self.cells_dir = self.root / "cells"

    def prepare(self) -> None:
        self.cells_dir.mkdir(parents=True, exist_ok=True)

    @contextmanager
    def writing(self, manifest: Mapping[str, Any]) -> Iterator[ResultsStore]:
        """Own the folder for one run of the spec ``manifest`` describes, or raise
        StoreError (one line) before anything is written: the folder must be writable, not
        locked by another run, not hold another spec's results, not be another format and
        not be a non-empty folder of other files. Holds the folder's lock (``.lock``,
        flock) until the block ends, removes temporary files a killed writer left and
        writes the manifest."""
        where = str(self.root)
        lock = self.root / LOCK_NAME
        made_lock = not lock.exists()
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, _file_mode())
        except OSError as exc:
            raise StoreError(f"--out {where!r}: cannot write there ({exc.strerror})") from None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise StoreError(
                    f"--out {where!r}: another verlet-bench run is writing this folder; "
                    "wait for it to finish or choose another --out"
                ) from None
            try:
                self._previous = self._check_owner(manifest)
            except StoreError:
                if made_lock:  # refused: leave the folder as it was
                    lock.unlink(missing_ok=True)
                raise
            self.remove_temporaries()
            self.prepare()
            self.write_manifest(with_history(manifest, self._previous))
            yield self  # a file-system fault during the run propagates as the OSError
        finally:
            os.close(fd)  # releases the lock

    def keep_previous_manifest(self) -> None:
        """Put back the manifest this run replaced (call it while `writing`): a run that
        computed no cell (everything already done) must not pass itself off as the one
        that made them."""
        if self._previous is not None:
            self.write_manifest(self._previous)

    def busy(self) -> bool:
        """True when a run holds the folder's lock (it is being written right now)."""
        try:
            fd = os.open(self.root / LOCK_NAME, os.O_RDWR)
        except OSError:
            return False  # no lock file, or one this process may not open: nobody writes
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return False
        except BlockingIOError:
            return True
        finally:
            os.close(fd)

    def _check_owner(self, manifest: Mapping[str, Any]) -> dict[str, Any] | None:
        """StoreError unless the folder is new, empty, or holds this same spec's results;
        the folder's manifest (None for a new or empty folder)."""
        where = str(self.root)
        found = folder_format(self.root)
        if (self.root / "manifest.json").exists():
            if found is None:
                raise StoreError(
                    f"--out {where!r}: its manifest.json cannot be read; choose another --out"
                )
            if found != FORMAT:
                raise StoreError(upgrade_message(self.root, found))
            old = json.loads((self.root / "manifest.json").read_text())
            if compact(_cells_part(old.get("spec"))) != compact(_cells_part(manifest.get("spec"))):
                raise StoreError(
                    f"--out {where!r} holds the results of another spec "
                    f"({old.get('spec_name')!r}, another grid); a folder belongs to one "
                    "spec: choose another --out"
                )
            return old if isinstance(old, dict) else None
        others = sorted(p.name for p in self.root.iterdir() if p.name not in OWNED)
        if others or self.cells_dir.exists():
            shown = ", ".join(others[:3]) or "cells/"
            raise StoreError(
                f"--out {where!r} is not empty and holds no results (no manifest.json; "
                f"it has {shown}): choose a new or empty folder"
            )
        return None

    def cell_path(self, key: str) -> Path:
        return self.cells_dir / f"{key}.npz"

    def failure_path(self, key: str) -> Path:
        return self.cells_dir / f"{key}.fail.json"

    # cells ---------------------------------------------------------------------------
    def write_cell(
        self,
        cell: Cell,
        group: str,
        traj: Trajectory,
        scored: Scored,
        *,
        model: Model,
        wall_seconds: float,
        info: Mapping[str, Any],
        meta: Mapping[str, Any],
    ) -> Path:
        """Write one finished cell atomically (its arrays and everything scored from them,
        docs/RESULTS.md); removes a failure record of the same key."""
        arrays: dict[str, np.ndarray] = {
            "format": np.array(FORMAT),
            "times": np.asarray(traj.times, float),
            "positions": np.asarray(traj.positions, float),
            "config": np.array(json.dumps(cell.config(group), sort_keys=True)),
            "settings_used": np.array(json.dumps(traj.settings, sort_keys=True, default=str)),
            "info": np.array(json.dumps(info, sort_keys=True, default=str)),
            "metrics": np.array(json.dumps(scored.metrics, sort_keys=True)),
            "meta": np.array(json.dumps(meta, sort_keys=True)),
            "wall_seconds": np.array(float(wall_seconds)),
            "blew_up_at": np.array(np.nan if traj.blew_up_at is None else float(traj.blew_up_at)),
        }
        if traj.velocities is not None:
            arrays["velocities"] = np.asarray(traj.velocities, float)
        for name in MODEL_ARRAYS:
            arrays[f"model_{name}"] = np.asarray(getattr(model, name))
        arrays["model_drag"] = np.array(float(model.drag))
        if model.has_limits:  # each constraint's side: 0 equal, +1 max, -1 min (verlet.limits)
            arrays["model_sides"] = model.sides
        if model.events:  # the timeline: rows (time [s], kind, index, mass [kg] or NaN)
            arrays["model_events"] = np.array(
                [
                    [e.time, EVENT_KINDS.index(e.kind), e.index, e.mass or np.nan]
                    for e in model.events
                ]
            )
        for k, con in enumerate(model.areas):  # area / volume constraints (verlet.area)
            arrays[f"model_area{k}_indices"] = np.asarray(con.indices, np.int64)
            arrays[f"model_area{k}"] = np.array([con.target, con.compliance])
        for name, values in scored.series.items():
            arrays[f"series_{name}"] = np.asarray(values, float)
        for name, values in scored.frames.items():
            arrays[f"frames_{name}"] = np.asarray(values, float)
        path = self.cell_path(cell.key)
        self.prepare()
        atomic_write(path, lambda fh: np.savez(fh, **arrays), ".npz")
        self.failure_path(cell.key).unlink(missing_ok=True)
        return path

    def write_failure(self, cell: Cell, group: str, kind: str, reason: str) -> None:
        record = {"config": cell.config(group), "kind": kind, "reason": reason}
        text = json.dumps(record, sort_keys=True).encode()
        self.prepare()
        atomic_write(self.failure_path(cell.key), lambda fh: fh.write(text), ".json")

    def read_trajectory(self, key: str) -> tuple[np.ndarray, np.ndarray] | None:
        """(times (k,) [s], positions (k, n, d) [m]) of cells/<key>.npz, or None when the
        cell has no readable trajectory."""
        path = self.cell_path(key)
        if not path.exists():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                return np.asarray(data["times"], float), np.asarray(data["positions"], float)
        except BROKEN:
            return None

    def read_metrics(self, key: str) -> dict[str, Any] | None:
        """The cell's stored metrics, or None when it has no readable cell file."""
        path = self.cell_path(key)
        if not path.exists():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                return json.loads(str(data["metrics"]))
        except BROKEN:
            return None

    def read_failure(self, key: str) -> dict[str, Any] | None:
        """The cell's failure record, or None when there is none or it cannot be read."""
        path = self.failure_path(key)
        if not path.exists():
            return None
        try:
            record = json.loads(path.read_text())
            return record if isinstance(record, dict) and "kind" in record else None
        except (OSError, ValueError):
            return None

    def cell_is_whole(self, key: str) -> bool:
        """True when cells/<key>.npz exists and every array in it reads (CRC checked): a
        truncated or corrupt file is not a finished cell."""
        try:
            with np.load(self.cell_path(key), allow_pickle=False) as data:
                for name in data.files:
                    data[name]
            return True
        except BROKEN:
            return False

    def finished(self, key: str) -> bool:
        """True when the cell need not run again: a whole trajectory file, or a readable
        ``unsupported`` record (errors, crashes and timeouts are retried on resume; a cell
        that cannot be read whole is run again)."""
        if self.cell_path(key).exists() and self.cell_is_whole(key):
            return True
        failure = self.read_failure(key)
        return failure is not None and failure["kind"] == "unsupported"

    def remove_temporaries(self) -> int:
        """Delete the temporary files a killed writer left (TEMP_PREFIX in the folder and
        cells/); call it only while holding the folder's lock. Returns how many."""
        count = 0
        for folder in (self.root, self.cells_dir):
            for path in folder.glob(f"{TEMP_PREFIX}*") if folder.is_dir() else []:
                path.unlink(missing_ok=True)
                count += 1
        return count

    def entries(self) -> list[Entry]:
        """Every cell in cells/ (whole trajectory files and readable failure records) under
        the group that produced it: enough to rebuild metrics.csv and failures.csv."""
        out = []
        have: set[str] = set()
        names = sorted(p.name for p in self.cells_dir.iterdir()) if self.cells_dir.is_dir() else []
        for name in names:
            if not CELL_FILE.match(name):
                continue
            try:
                with np.load(self.cells_dir / name, allow_pickle=False) as data:
                    config = json.loads(str(data["config"]))
            except BROKEN:
                continue
            have.add(name[:16])
            out.append(Entry(config.get("group", ""), Cell.from_config(config)))
        for name in names:
            if FAIL_FILE.match(name) and name[:16] not in have:
                record = self.read_failure(name[:16])
                if record is not None and isinstance(record.get("config"), dict):
                    config = record["config"]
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
                    "label": label_of(c.engine, dict(c.settings)),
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
        atomic_write(path, lambda fh: fh.write(data), ".csv")

    def write_manifest(self, manifest: Mapping[str, Any]) -> None:
        data = json.dumps(manifest, indent=2, sort_keys=True, default=str).encode()
        atomic_write(self.root / "manifest.json", lambda fh: fh.write(data), ".json")


# Spec fields that change no cell: a rerun with another timeout or description resumes the
# folder (the manifest's history keeps the earlier values); any other change is another spec.
NOT_CELLS = ("timeout", "description")


def _cells_part(spec: Any) -> Any:
    """The part of a spec that decides its cells: all but NOT_CELLS."""
    return {k: v for k, v in spec.items() if k not in NOT_CELLS} if isinstance(spec, dict) else spec


@functools.lru_cache(maxsize=256)
def _scenario_truth(name: str, params: tuple[tuple[str, Any], ...]) -> str:
    """The truth of the scenario ``name`` built with ``params`` (a parameter may change
    it: a released rope's, a ragdoll's with limits), or its catalogue entry's where it
    cannot be built here."""
    try:
        return make_scenario(name, dict(params)).truth
    except ScenarioError:
        return scenario_type(name).truth


def _truth_label(cell: Cell) -> str:
    """Which truth a run (or a cross-checking reference) is scored against: exact,
    exact-rigid-link, dae, hanging-shape (+ the DAE for the motion) or closed-form;
    empty for truths."""
    if cell.role == "truth" or cell.truth is None:
        return ""
    if cell.truth in ("exact-rigid-link", "closed-form"):
        return cell.truth
    return _scenario_truth(cell.scenario, tuple(cell.params))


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
        "variant": variant_of(cell.engine, settings),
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


def row_value(row: Mapping[str, str]) -> float | str:
    """A metrics.csv row's value, as `_value` wrote it: the ``category`` word of a
    categorical metric, else the number in ``value`` (a word there: a folder written before
    the ``category`` column; an empty ``value`` is NaN)."""
    if row.get("category"):
        return row["category"]
    try:
        return float(row["value"]) if row["value"].strip() else math.nan
    except ValueError:
        return row["value"]


def whole_row(row: Mapping[str | None, str | None]) -> bool:
    """Whether a `csv.DictReader` row has exactly its header's fields: a row cut short (a
    truncated copy) has None values, one with extra fields a None key."""
    return None not in row and None not in row.values()


def _value(name: str, value: Any) -> dict[str, str]:
    """The ``value`` (numbers only), ``category`` (words only) and ``unit`` columns."""
    unit = METRICS.get(name, ("", ""))[0]
    if isinstance(value, str):
        return {"value": "", "category": value, "unit": unit}
    return {"value": repr(float(value)), "category": "", "unit": unit}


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
    exploded = {
        r["cell"] for r in rows if r["metric"] == "stability" and r["category"] == "exploded"
    }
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
    smallest max_position_error of the runs in that group scored against the truth it
    cross-checks (against the reference itself in a folder of format 2 before the DAE)."""
    best: dict[tuple[str, str], float] = {}
    for r in rows:
        if r["metric"] == "max_position_error" and r["truth_cell"] and r["role"] == "run":
            ident = (r["group"], r["truth_cell"])
            best[ident] = min(best.get(ident, np.inf), float(r["value"]))
    out = []
    for r in rows:
        if r["metric"] != "reference_error_estimate":
            continue
        err = best.get((r["group"], r["truth_cell"] or r["cell"]))
        if err is None:
            continue
        ratio = float(r["value"]) / err if err > 0 else float("inf")
        out.append({**r, "metric": "converged_ratio", **_value("converged_ratio", ratio)})
    return out


def versions() -> dict[str, str | None]:
    from importlib import metadata

    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in (
        "numpy",
        "scipy",
        "numba",
        "pymunk",
        "pybullet",
        "mujoco",
        "newton",
        "warp-lang",
        "verlet-bench",
    ):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return {**out, **installed_plugins()}


def installed_plugins() -> dict[str, str]:
    """The versions of the installed distributions that provide engine or scenario
    plug-ins (entry points), by distribution name."""
    from reference.plugins import distributions
    from reference.registry import ENGINE_GROUP

    return distributions((ENGINE_GROUP, "engine"), (SCENARIO_GROUP, "scenario"))


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return f"{line.split(':', 1)[1].strip()} ({os.cpu_count()} cores)"
    except OSError:
        pass
    return f"{platform.processor() or platform.machine()} ({os.cpu_count()} cores)"


def _git(*args: str) -> str | None:
    """stdout of ``git args`` in this package's checkout, or None (no git, not a checkout)."""
    try:
        out = subprocess.run(
            ["git", *args],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


def git_commit() -> str | None:
    out = _git("rev-parse", "HEAD")
    return out.strip() or None if out is not None else None


def git_dirty() -> bool | None:
    """Whether the checkout has uncommitted changes to tracked files (then git_commit is
    not the code that ran); None outside a git checkout."""
    out = _git("status", "--porcelain", "--untracked-files=no")
    return None if out is None else bool(out.strip())


# Environment variables that change what a run computes or how fast (numba's JIT, threads
# and bounds checks, Warp's device and cache, BLAS threads): recorded in the manifest.
ENVIRONMENT_PREFIXES = ("NUMBA_", "WARP_", "CUDA_VISIBLE_DEVICES", "VERLET_BENCH_")
ENVIRONMENT_NAMES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def environment() -> dict[str, str]:
    """The set environment variables of ENVIRONMENT_PREFIXES / ENVIRONMENT_NAMES, sorted."""
    return {
        k: v
        for k, v in sorted(os.environ.items())
        if k in ENVIRONMENT_NAMES or k.startswith(ENVIRONMENT_PREFIXES)
    }


def manifest(
    spec_data: Mapping[str, Any],
    spec_name: str,
    spec_text: str,
    command: str,
    cells: int,
    options: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """manifest.json of one run (docs/RESULTS.md). ``options``: every command-line choice
    that changes results or timings and is not in the spec (the worker count, the Dask
    scheduler)."""
    return {
        "format": FORMAT,
        "spec": spec_data,
        "spec_name": spec_name,
        "spec_text": spec_text,
        "command": command,
        "created": dt_module.datetime.now(dt_module.timezone.utc).isoformat(timespec="seconds"),
        "versions": versions(),
        "cpu": cpu_name(),
        "git_commit": git_commit(),
        "git_dirty": git_dirty(),
        "cells": cells,
        "options": dict(options or {}),
        "environment": environment(),
    }


HISTORY_FIELDS = ("created", "command", "git_commit", "git_dirty", "options", "environment")


def with_history(new: Mapping[str, Any], old: Mapping[str, Any] | None) -> dict[str, Any]:
    """``new`` with ``history``: the earlier runs into the same folder (a resumed run),
    oldest first, each with HISTORY_FIELDS of its manifest, so cells made under another
    commit or worker count are not passed off as this run's."""
    history: list[Any] = []
    if isinstance(old, Mapping):
        earlier = old.get("history")
        history = list(earlier) if isinstance(earlier, list) else []
        history.append({k: old.get(k) for k in HISTORY_FIELDS})
    return {**new, "history": history}
