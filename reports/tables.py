"""The headline tables: one per scenario of the ``headline`` group, one row per engine.

A `Table` is plain data (text cells plus which are the best of their column), so the
HTML and the Markdown report show the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from reports.load import CellRecord, Results, distinct

HEADLINE = "headline"
ROUND_OFF = 1e-12  # errors below this are round-off: they tie for best


@dataclass(frozen=True)
class Column:
    """A metric shown as a column. better: ``low`` / ``high`` / ``abs`` (closest to 0)."""

    metric: str
    label: str
    unit: str
    better: str


COLUMNS: tuple[Column, ...] = (
    Column("max_position_error", "max position error", "m", "low"),
    Column("final_position_error", "final position error", "m", "low"),
    Column("period_error", "period error", "rel.", "abs"),
    Column("predictability_horizon", "predictable for", "s", "high"),
    Column("energy_error_max", "max energy error", "rel.", "low"),
    Column("energy_drift", "energy drift", "1/s", "abs"),
    Column("max_strain", "max strain", "rel.", "low"),
    Column("reversal_error", "time-reversal error", "m", "low"),
    Column("wall_per_sim_second", "wall time per sim. s", "s/s", "low"),
)

ENGINE_ORDER = ("verlet", "pymunk", "pybullet", "pybullet-p2p", "pybullet-cloth", "mujoco", "exact")


def fmt(value: float) -> str:
    """A number in 3 significant digits, scientific outside [1e-3, 1e4)."""
    if math.isnan(value):
        return "nan"
    if value == 0 or 1e-3 <= abs(value) < 1e4:
        return f"{value:.3g}"
    return f"{value:.2e}"


def fmt_dt(dt: float) -> str:
    """A time step [s] as ``1/240`` when it is one over an integer, else as ``0.004``."""
    if dt > 0 and abs(1 / dt - round(1 / dt)) < 1e-6 * (1 / dt):
        return f"1/{round(1 / dt)}"
    return f"{dt:.3g}"


def label_key(label: str) -> tuple[int, str]:
    engine = label.split(" ")[0]
    rank = ENGINE_ORDER.index(engine) if engine in ENGINE_ORDER else len(ENGINE_ORDER)
    return rank, label


@lru_cache(maxsize=256)
def _scenario(name: str, params_key: str) -> Any:
    import json

    from experiments.scenarios import ScenarioError, make_scenario

    try:
        return make_scenario(name, json.loads(params_key))
    except ScenarioError:
        return None


def scenario_of(cell: CellRecord) -> Any:
    """The catalog `Scenario` of ``cell`` (model, size, truth rule...), or None if the
    catalog no longer knows it."""
    return _scenario(cell.scenario, cell.params_key)


def scenario_title(cell: CellRecord, siblings: Sequence[CellRecord]) -> str:
    """``pendulum (amplitude 60 deg)``: the name plus the parameters that tell this
    instance from the others of the same scenario in ``siblings``."""
    same = [c for c in siblings if c.scenario == cell.scenario]
    varying = [k for k in cell.params if len({json_value(c.params.get(k)) for c in same}) > 1]
    if not varying:
        return cell.scenario
    units: dict[str, str] = {}
    try:
        from experiments.scenarios import scenario_type

        units = {p.name: p.unit for p in scenario_type(cell.scenario).params}
    except (ImportError, ValueError):
        pass
    parts = [f"{k} {cell.params[k]:g} {units.get(k, '')}".strip() for k in varying]
    return f"{cell.scenario} ({', '.join(parts)})"


def json_value(v: Any) -> str:
    return repr(v)


def slug(text: str) -> str:
    return "".join(ch if ch.isalnum() else "-" for ch in text.lower()).strip("-").replace("--", "-")


@dataclass(frozen=True)
class Row:
    """One engine's row: label, status text, the metric texts, the cell (None if absent)."""

    label: str
    status: str
    values: tuple[str, ...]
    best: tuple[bool, ...]
    cell: CellRecord | None


@dataclass(frozen=True)
class Table:
    """A scenario's headline table. columns: the metric columns that have a value."""

    title: str
    slug: str
    description: str
    scenario: str
    params_key: str
    dt: float | None
    duration: float | None
    truth: str
    columns: tuple[Column, ...]
    rows: tuple[Row, ...]
    truth_cell: CellRecord | None

    def meta(self, note_missing_truth: bool = False) -> list[str]:
        """The caption's parts: description, dt, simulated duration and the truth scored
        against (with ``note_missing_truth``, saying so when no truth trajectory is stored)."""
        meta = [self.description] if self.description else []
        if self.dt:
            meta.append(f"dt = {fmt_dt(self.dt)} s")
        if self.duration:
            meta.append(f"{self.duration:g} s simulated")
        if self.truth:
            missing = note_missing_truth and self.truth_cell is None
            have = " (no truth trajectory in these results)" if missing else ""
            meta.append(f"scored against: {self.truth}{have}")
        return meta


def status_text(cell: CellRecord) -> str:
    """``ok``, ``exploded at t = 0.633 s``, ``n/a: <reason>`` or ``failed (<kind>): ...``."""
    if cell.failure is not None:
        reason = cell.failure.reason or "no reason recorded"
        if cell.failure.kind == "unsupported":
            return f"n/a: {reason}"
        return f"failed ({cell.failure.kind}): {reason}"
    if cell.status == "exploded":
        t = cell.blew_up_at
        return f"exploded at t = {t:.3g} s" if t is not None else "exploded (energy or strain)"
    stab = cell.metrics.get("stability")
    return str(stab) if isinstance(stab, str) else "ok"


def headline_cells(results: Results) -> list[list[CellRecord]]:
    """The headline group split by scenario instance, in the suite's order. Failures
    without a group (older failures.csv) join the scenario they name when that engine
    has no headline row there yet."""
    cells = results.group(HEADLINE)
    keys = sorted(distinct((c.scenario, c.params_key) for c in cells), key=_catalog_order)
    out = []
    for key in keys:
        mine = [c for c in cells if (c.scenario, c.params_key) == key]
        have = {c.label for c in mine}
        for c in results.cells:
            if c.group == "" and c.failure is not None and (c.scenario, c.params_key) == key:
                if c.label not in have:
                    mine.append(c)
                    have.add(c.label)
        out.append(mine)
    return out


def _catalog_order(key: tuple[str, str]) -> tuple[int, str, tuple[float, ...]]:
    """Scenarios in the catalog's order, instances by their numeric parameters."""
    import json

    try:
        from experiments.scenarios import SCENARIOS

        rank = list(SCENARIOS).index(key[0]) if key[0] in SCENARIOS else len(SCENARIOS)
    except ImportError:
        rank = 0
    params = json.loads(key[1])
    nums = tuple(float(v) for _, v in sorted(params.items()) if isinstance(v, (int, float)))
    return rank, key[0], nums


def _best(values: list[float | None], better: str, usable: list[bool]) -> list[bool]:
    def score(v: float) -> float:
        if better == "high":
            return -v
        return max(abs(v) if better == "abs" else v, ROUND_OFF)

    scores = [score(v) for v, ok in zip(values, usable, strict=True) if ok and v is not None]
    if len(scores) < 2:
        return [False] * len(values)
    top = min(scores)
    tol = 1e-12 * max(1.0, abs(top))
    return [
        ok and v is not None and score(v) <= top + tol for v, ok in zip(values, usable, strict=True)
    ]


def headline_tables(results: Results) -> list[Table]:
    """One `Table` per headline scenario instance (see module docstring)."""
    groups = headline_cells(results)
    firsts = [g[0] for g in groups]
    tables = []
    for cells in groups:
        head = cells[0]
        scen = scenario_of(head)
        runs = [c for c in cells if not c.is_truth]
        truths = [c for c in cells if c.is_truth and c.path is not None]
        by_label: dict[str, CellRecord] = {}
        for c in sorted(runs, key=lambda c: (c.failure is not None, c.dt)):
            by_label.setdefault(c.label, c)
        ordered = [by_label[k] for k in sorted(by_label, key=label_key)]
        chaotic = bool(getattr(scen, "chaotic", True))
        columns = tuple(
            col
            for col in COLUMNS
            if any(c.value(col.metric) is not None for c in ordered)
            and (chaotic or col.metric != "predictability_horizon")  # the fair figure for chaos
        )
        usable = [c.status == "ok" for c in ordered]
        best_cols = [
            _best([c.value(col.metric) for c in ordered], col.better, usable) for col in columns
        ]
        rows = []
        for r, c in enumerate(ordered):
            texts = []
            for col in columns:
                v = c.value(col.metric)
                texts.append(fmt(v) if v is not None else "n/a" if c.failure else "-")
            rows.append(
                Row(
                    label=c.label,
                    status=status_text(c),
                    values=tuple(texts),
                    best=tuple(b[r] for b in best_cols),
                    cell=c,
                )
            )
        title = scenario_title(head, firsts)
        ok_dt = [c.dt for c in runs if c.failure is None] or [head.dt]
        tables.append(
            Table(
                title=title,
                slug=slug(title),
                description=getattr(scen, "description", "") if scen is not None else "",
                scenario=head.scenario,
                params_key=head.params_key,
                dt=ok_dt[0] if ok_dt else None,
                duration=next((c.duration for c in runs if c.duration), None),
                truth=getattr(scen, "truth", "") if scen is not None else "",
                columns=columns,
                rows=tuple(rows),
                truth_cell=truths[0] if truths else None,
            )
        )
    return tables


@dataclass(frozen=True)
class FailureLine:
    """Cells that failed the same way, one line: scenario, engine label, kind, reason,
    the time steps [s] and groups involved, and how many cells."""

    scenario: str
    label: str
    kind: str
    reason: str
    dts: tuple[float, ...]
    groups: tuple[str, ...]
    count: int


def failure_lines(results: Results) -> list[FailureLine]:
    """Every cell without a trajectory, cells failing alike merged into one line."""
    merged: dict[tuple[str, str, str, str], list[CellRecord]] = {}
    for c in results.cells:
        if c.failure is not None:
            merged.setdefault((c.scenario, c.label, c.failure.kind, c.failure.reason), []).append(c)
    return [
        FailureLine(
            scenario=k[0],
            label=k[1],
            kind=k[2],
            reason=k[3],
            dts=tuple(sorted({c.dt for c in v}, reverse=True)),
            groups=tuple(sorted({g for c in v for g in c.groups})),
            count=len(v),
        )
        for k, v in sorted(merged.items(), key=lambda kv: (kv[0][0], label_key(kv[0][1])))
    ]
