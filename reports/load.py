"""Read a results folder (docs/RESULTS.md) into tidy, frozen structures for the report.

Each cell file is opened once, and only what the worker stored is read: metrics, series,
player frames, the model's bonds and pins, the run's label and what its scenario was. The
report never simulates, never rebuilds a model from the catalogue and never recomputes a
stored metric, so re-reporting an old folder shows what its runs produced.

Robust by design: a missing ``metrics.csv`` / ``failures.csv`` / ``manifest.json``, a cell
file that cannot be read, or a malformed row becomes a line in ``Results.problems``, never
an exception; a failed or exploded cell is a `CellRecord` with a status, not a gap. A
folder of another format is a `FormatError` whose one line says how to re-run it.
"""

from __future__ import annotations

import csv
import json
import math
import zipfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from experiments.store import FORMAT, upgrade_message, whole_row

FAILURE_KINDS = ("unsupported", "error", "crash", "timeout")


class ResultsError(ValueError):
    """The folder is not a results folder at all; the message names it."""


class ReportError(ResultsError):
    """The report cannot be written where it was asked to go; the message is one line."""


@dataclass(frozen=True)
class Failure:
    """One row of failures.csv: a cell that produced no trajectory.

    kind: one of FAILURE_KINDS (``unsupported`` is shown as "n/a"); reason: one line.
    """

    kind: str
    reason: str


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


def _read_csv(path: Path, problems: list[str]) -> list[dict[str, str]]:
    if not path.exists():
        problems.append(f"{path.name}: missing")
        return []
    try:
        with path.open(newline="") as fh:
            reader = csv.DictReader(fh)
            rows = []
            for row in reader:
                if not whole_row(row):  # cut short, or fields added
                    got = sum(v is not None for k, v in row.items() if k is not None)
                    problems.append(
                        f"{path.name} line {reader.line_num}: {got} of its "
                        f"{len(reader.fieldnames or ())} fields (truncated?): the row is left out"
                    )
                    continue
                rows.append(row)
            return rows
    except (OSError, csv.Error, UnicodeDecodeError) as exc:
        problems.append(f"{path.name}: cannot be read ({exc})")
        return []


@dataclass(frozen=True, eq=False)
class CellRecord:
    """One cell of the results folder: its configuration, what was scored and its outcome.

    params, settings: the cell's config (JSON objects). dt [s]; duration [s] or None when
    unknown. group: the first spec group that asked for the cell; groups: all of them (a
    cell two groups share is run once and listed under both). role: ``run``, ``truth``
    (exact) or ``reference`` (a converged run); truth_key: the cell it is scored against.
    metrics: metric name -> value (float, or a word such as the ``stability`` verdict), as
    the worker stored them. meta: the run's label, variant, effective iterations and what
    the scenario was (description, truth, chaotic, size, drag, dimension, parameter units).
    series: ``times`` (s,) [s] and the stored series (``tip`` (s, 2) [m], ``error`` [m],
    ``energy``, ``strain``); frames: ``times`` (f,) [s], ``positions`` (f, n, 2) [m];
    bonds: (m, 2) particle indices; pinned: indices of pinned particles at t = 0;
    releases: (time [s], particle) of each pin the timeline lets go. failure: set when
    the cell produced no trajectory (then series and frames are empty).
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
    failure: Failure | None = None
    duration: float | None = None
    role: str = ""
    truth_key: str = ""
    meta: Mapping[str, Any] = field(default_factory=dict)
    series: Mapping[str, np.ndarray] = field(default_factory=dict)
    frames: Mapping[str, np.ndarray] = field(default_factory=dict)
    bonds: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), int))
    pinned: tuple[int, ...] = ()
    wall_seconds: float = math.nan
    releases: tuple[tuple[float, int], ...] = ()

    @property
    def release_time(self) -> float | None:
        """When [s] the model's timeline first lets a pin go (its ``model_events``), or None."""
        return self.releases[0][0] if self.releases else None

    @property
    def label(self) -> str:
        """Engine + variant as the run was named (``verlet shake``, ``mujoco rk4``)."""
        return str(self.meta.get("label") or self.engine)

    @property
    def iterations(self) -> int:
        """The solver iterations the run used (0 for engines without the setting)."""
        return int(self.meta.get("iterations", self.settings.get("iterations", 0)) or 0)

    @property
    def scene(self) -> Mapping[str, Any]:
        """What the scenario was when the cell ran (experiments.execute.scenario_meta)."""
        return self.meta.get("scenario", {}) or {}

    @property
    def has_trajectory(self) -> bool:
        return self.failure is None and "times" in self.series

    @property
    def params_key(self) -> str:
        """The scenario parameters as canonical JSON: identifies a scenario instance."""
        return json.dumps(dict(self.params), sort_keys=True)

    def value(self, metric: str) -> float | None:
        """A numeric metric, or None when absent, non-numeric or NaN."""
        v = self.metrics.get(metric)
        if isinstance(v, (int, float)) and not isinstance(v, bool) and not math.isnan(v):
            return float(v)
        return None

    @property
    def blew_up_at(self) -> float | None:
        """Time [s] the run blew up, or None."""
        return self.value("blew_up_at")

    @property
    def is_truth(self) -> bool:
        """Exact and DAE truths, converged references: what runs are scored against or
        checked by."""
        return self.engine == "exact" or self.role in ("truth", "reference")

    @property
    def status(self) -> str:
        """``ok``, ``exploded`` or the failure kind."""
        if self.failure is not None:
            return self.failure.kind
        if self.blew_up_at is not None or self.metrics.get("stability") == "exploded":
            return "exploded"
        return "ok"


@dataclass(frozen=True, eq=False)
class Results:
    """A results folder read into memory, each cell file read once.

    root: the folder. manifest: manifest.json (empty when missing). cells: one record per
    cell of cells/, failures.csv and the .fail.json records. derived: the rows of
    metrics.csv across cells (``observed_order``, ``converged_ratio``), as the run wrote
    them. problems: what could not be read, one line each.
    """

    root: Path
    manifest: Mapping[str, Any]
    cells: tuple[CellRecord, ...]
    problems: tuple[str, ...]
    derived: tuple[Mapping[str, str], ...] = ()

    def group(self, name: str) -> list[CellRecord]:
        """The cells of one spec group (docs/RESULTS.md ``group``), in file order."""
        return [c for c in self.cells if name in c.groups]

    @property
    def group_names(self) -> list[str]:
        """Every group, in the order of the spec (first appearance among the cells for
        groups the manifest does not list)."""
        spec = self.manifest.get("spec")
        order: list[str] = []
        if isinstance(spec, Mapping) and isinstance(spec.get("grid"), list):
            order = [g.get("group") for g in spec["grid"] if isinstance(g, Mapping)]
        have = distinct(g for c in self.cells for g in sorted(c.groups))
        known = [g for g in distinct(order) if g in have]
        return known + [g for g in have if g not in known]

    @property
    def labels(self) -> list[str]:
        """Every engine + variant label in the folder, sorted."""
        return sorted({c.label for c in self.cells})

    def cell(self, key: str) -> CellRecord | None:
        for c in self.cells:
            if c.key == key:
                return c
        return None

    def truth_for(self, cell: CellRecord) -> CellRecord | None:
        """The stored truth cell ``cell`` was scored against, or None (no truth, a truth
        that is not a cell, or one that failed)."""
        named = self.cell(cell.truth_key) if cell.truth_key else None
        return named if named is not None and named.has_trajectory else None

    def orders(self, group: str) -> list[Mapping[str, str]]:
        """The ``observed_order`` rows metrics.csv holds for ``group``."""
        return [r for r in self.derived if r["metric"] == "observed_order" and r["group"] == group]

    @property
    def all_problems(self) -> list[str]:
        return list(self.problems)


class FormatError(ResultsError):
    """The folder was written in another format; the message says how to re-run it."""


def constraint_note(settings_used: Mapping[str, Any]) -> str:
    """How the run's engine held the constraints its joint trees leave out (loops, a second
    pin), as its settings record says: MuJoCo's equalities with their softness (``loops``,
    and the connect equalities that hold its pins where ``pins_mapping`` says so),
    pybullet's point-to-point closing rods (``closing_rods``), pybullet-p2p's rod bodies
    (``rods`` = body), pybullet's cloth springs
    (their stiffness, the springs beyond the model's constraints, a planar model run in
    3-D), Newton's springs and how its solver relaxes them (``solver``); "" for a tree or
    a solver that holds every constraint alike."""
    loops = settings_used.get("loops")
    held = settings_used.get("pins_mapping")
    parts = [
        text
        for text, shown in (
            (loops, isinstance(loops, str) and loops and not loops.startswith("none")),
            (held, isinstance(held, str) and held.startswith("connect")),
        )
        if shown
    ]
    if parts:
        return "; ".join(str(p) for p in parts)
    rods = settings_used.get("closing_rods")
    if isinstance(rods, int) and rods > 0:
        return (
            f"{rods} closing rods joined by point-to-point constraints (erp "
            f"{settings_used.get('erp')}, {settings_used.get('numSolverIterations')} solver "
            "iterations)"
        )
    if settings_used.get("rods") == "body":  # pybullet-p2p: every constraint a rod body
        masses = settings_used.get("rod_mass")
        count = f" ({len(masses)})" if isinstance(masses, list) else ""
        return (
            f"every constraint a rod body{count}, two point masses at its ends (rod_share "
            f"{settings_used.get('rod_share')}), between point-mass spheres, "
            f"point-to-point at both ends (erp {settings_used.get('erp')}, "
            f"{settings_used.get('numSolverIterations')} solver iterations)"
        )
    if settings_used.get("rods") == "sphere":  # pybullet-p2p: rods carried by the spheres
        inertia = settings_used.get("inertia")
        each = f"{inertia:.3g} kg m^2" if isinstance(inertia, (int, float)) else "per link"
        return (
            f"each rod fixed in its sphere (inertia {each}): scored against the exact "
            "rigid-link chain of that inertia; energy of the point masses (the spheres' spin "
            "left out)"
        )
    stiffness = settings_used.get("springElasticStiffness")
    if isinstance(stiffness, (int, float)):  # pybullet's cloth: every constraint a spring
        mapping = settings_used.get("mapping")
        extra = mapping.get("springs_without_constraint") if isinstance(mapping, dict) else None
        count = sum(extra.values()) if isinstance(extra, dict) else 0
        parts = [
            f"every constraint a spring of {stiffness:.4g} N/m "
            f"({settings_used.get('stiffness_from', 'set')})"
        ]
        if count:
            parts.append(f"{count} springs the model has no constraint for (the mesh diagonals)")
        if settings_used.get("planar"):
            parts.append(str(settings_used["planar"]))
        return "; ".join(parts)
    solver = settings_used.get("solver")
    if solver in ("SolverXPBD", "SolverVBD"):  # Newton: every constraint a spring
        ke = str(settings_used.get("spring_ke", "1 / compliance"))
        how = (
            "relaxed in Jacobi passes (each pass sums every spring's correction: Newton's "
            "SolverXPBD has no relaxation factor for springs, as it has for tetrahedra, "
            "contacts and joints), where verlet's xpbd sweeps them Gauss-Seidel: on a "
            "cloth's many springs per particle the passes overshoot (README, Newton)"
            if solver == "SolverXPBD"
            else "backward-Euler steps by colour-by-colour vertex block descent (damps; a "
            "spring stiff against its particle's inertia overshoots)"
        )
        return f"every constraint a spring of ke = {ke}, {how}"
    return ""


def float32_floor(settings_used: Mapping[str, Any]) -> float | None:
    """The float32 floor [m] a float32 engine's run measured (its rounding twin), or None
    (a float64 engine, or a run without the twin)."""
    if settings_used.get("precision") != "float32":
        return None
    floor = settings_used.get("float32_floor")
    if isinstance(floor, (int, float)) and math.isfinite(floor):
        return float(floor)
    return None


def _read_cell_file(path: Path) -> dict[str, Any]:
    """Everything of one cell file the report draws (not its full trajectory), in one open.
    Raises OSError / ValueError / KeyError / EOFError / BadZipFile for a broken file,
    FormatError for a file of another format."""
    with np.load(path, allow_pickle=False) as z:
        names = set(z.files)
        if "format" not in names:
            raise FormatError(upgrade_message(path.parent.parent, 1))
        fmt = int(z["format"])
        if fmt != FORMAT:
            raise FormatError(upgrade_message(path.parent.parent, fmt))
        i, j = np.asarray(z["model_i"], int), np.asarray(z["model_j"], int)
        if "model_sides" in names:  # the bonds drawn are the equalities, not the limits
            rigid = np.asarray(z["model_sides"], int) == 0
            i, j = i[rigid], j[rigid]
        masses = np.asarray(z["model_masses"], float)
        series = {n.removeprefix("series_"): z[n] for n in names if n.startswith("series_")}
        frames = {n.removeprefix("frames_"): z[n] for n in names if n.startswith("frames_")}
        meta = _json(str(z["meta"]))
        if "settings_used" in names:
            used = _json(str(z["settings_used"]))
            if note := constraint_note(used):
                meta = {**meta, "constraints": note}
            if used.get("precision") == "float32":  # the floor only where the twin ran
                meta = {**meta, "precision": "float32", "device": str(used.get("device", "?"))}
                if (floor := float32_floor(used)) is not None:
                    meta["float32_floor"] = floor
        return {
            "config": _json(str(z["config"])),
            "metrics": _json(str(z["metrics"])),
            "meta": meta,
            "wall_seconds": float(z["wall_seconds"]),
            "series": {k: np.asarray(v) for k, v in series.items()},
            "frames": {k: np.asarray(v) for k, v in frames.items()},
            "bonds": np.stack([i, j], axis=1),
            "pinned": tuple(int(k) for k in np.flatnonzero(np.isinf(masses))),
            "releases": _releases(z["model_events"]) if "model_events" in names else (),
        }


def _releases(events: np.ndarray) -> tuple[tuple[float, int], ...]:
    """(time [s], particle) of each release in a cell's ``model_events`` (e, 4): rows of
    time, kind (0 release), index, mass (experiments.store)."""
    rows = np.asarray(events, float).reshape(-1, 4)
    return tuple((float(r[0]), int(r[2])) for r in rows if int(r[1]) == 0)


def _from_config(config: Mapping[str, Any]) -> dict[str, Any]:
    truth = config.get("truth")
    duration = config.get("duration")
    return {
        "scenario": str(config.get("scenario", "?")),
        "params": dict(config.get("params", {})),
        "engine": str(config.get("engine", "?")),
        "settings": dict(config.get("settings", {})),
        "dt": float(config.get("dt", math.nan)),
        "group": str(config.get("group", "") or ""),
        "duration": float(duration) if duration is not None else None,
        "role": str(config.get("role", "") or ""),
        "truth_key": truth if isinstance(truth, str) else "",
    }


def _from_row(row: Mapping[str, str]) -> dict[str, Any]:
    return {
        "scenario": row["scenario"],
        "params": _json(row.get("params", "")),
        "engine": row["engine"],
        "settings": _json(row.get("settings", "")),
        "dt": float(row["dt"]) if row.get("dt") else math.nan,
        "group": row.get("group", "") or "",
    }


def load_results(root: Path | str) -> Results:
    """Read the results folder ``root``: every cell file once, failures.csv, the derived
    rows and group lists of metrics.csv, manifest.json. Raises ResultsError when ``root``
    is not a results folder, FormatError when it was written in another format."""
    root = Path(root)
    if not root.is_dir():
        raise ResultsError(f"results folder: {str(root)!r} is not a directory")
    parts = ("manifest.json", "metrics.csv", "failures.csv", "cells")
    if not any((root / p).exists() for p in parts):
        if (root / "bench.json").is_file():  # `bench --out` into a folder of its own
            raise ResultsError(
                f"results folder: {str(root)!r} holds a bench.json and no results of `run` or "
                "`suite` (the report shows the bench beside them); the bench's own page: "
                f"verlet-bench bench --markdown {str(root / 'bench.json')!r}"
            )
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
    if manifest and manifest.get("format") != FORMAT:
        raise FormatError(upgrade_message(root, manifest.get("format", 1)))

    records: dict[str, dict[str, Any]] = {}
    cells_dir = root / "cells"
    for path in sorted(cells_dir.glob("[0-9a-f]*.npz")) if cells_dir.is_dir() else []:
        try:
            data = _read_cell_file(path)
        except FormatError:
            raise
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            problems.append(f"cells/{path.name}: cannot be read ({type(exc).__name__}: {exc})")
            continue
        records[path.stem] = {**_from_config(data.pop("config")), **data}

    groups: dict[str, set[str]] = {k: {r["group"]} for k, r in records.items()}
    derived: list[dict[str, str]] = []
    listed: set[str] = set()
    for n, row in enumerate(_read_csv(root / "metrics.csv", problems), start=2):
        try:
            if not row.get("dt"):  # a row across cells (observed_order, ...)
                derived.append(dict(row))
                continue
            listed.add(row["cell"])
            if row["cell"] in records:
                groups[row["cell"]].add(row["group"])
        except (KeyError, TypeError) as exc:
            problems.append(f"metrics.csv line {n}: cannot be read ({exc!r})")
    unlisted = [k for k in records if k not in listed]
    if unlisted and (root / "metrics.csv").exists():
        problems.append(
            f"metrics.csv lists {len(records) - len(unlisted)} of the {len(records)} cells "
            "with a trajectory (truncated?): their values come from the cell files, but "
            "observed-order rows and other groups of the unlisted ones may be missing"
        )

    for n, row in enumerate(_read_csv(root / "failures.csv", problems), start=2):
        try:
            key = row["cell"]
            if key in records and "failure" not in records[key]:
                continue  # a trajectory supersedes an older failure
            rec = records.setdefault(key, _from_row(row))
            rec["failure"] = Failure(kind=row["kind"], reason=row.get("reason", "") or "")
            if row.get("label"):  # the name the run was given (the row has no cell file)
                rec["meta"] = {"label": row["label"]}
            groups.setdefault(key, set()).add(row.get("group", "") or rec["group"])
        except (KeyError, ValueError, TypeError) as exc:
            problems.append(f"failures.csv line {n}: cannot be read ({exc!r})")

    cells = tuple(
        CellRecord(key=key, groups=frozenset(groups.get(key, set()) - {""}), **rec)
        for key, rec in records.items()
    )
    return Results(root, manifest, cells, tuple(problems), tuple(derived))


def distinct(values: Iterable[Any]) -> list[Any]:
    """The values in first-seen order, each once."""
    seen: dict[Any, None] = {}
    for v in values:
        seen.setdefault(v, None)
    return list(seen)
