"""The tables: one per scenario instance of every group, one row per run configuration.

A `Table` is plain data (text cells plus which are the best of their column), so the
HTML and the Markdown report show the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from reports.load import CellRecord, Results
from reports.naming import (
    fmt,
    fmt_dt,
    instances,
    label_key,
    scenario_title,
    slug,
)
from reports.views import axis_value, line_name, run_axes

HEADLINE = "headline"
ROUND_OFF = 1e-12  # errors below this are round-off: they tie for best
# a cross-check vouches for the truth where its own error estimate is this many times below
# the best run's error (the bench's rule for its references)
VOUCH = 10.0


@dataclass(frozen=True)
class Column:
    """A metric shown as a column. better: ``low`` / ``high`` / ``abs`` (closest to 0) /
    ``none`` (no best: a ratio the reader judges)."""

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
    Column("release_error_before", "max error, 0.1 s before release", "m", "low"),
    Column("release_error_after", "max error, 0.1 s after release", "m", "low"),
    Column("release_error_ratio", "error after / before release", "1", "none"),
    Column("max_strain", "max strain", "rel.", "low"),
    Column("limit_pierce", "limit pierced by", "rel.", "low"),
    Column("reversal_error", "time-reversal error", "m", "low"),
    Column("wall_per_sim_second", "wall time per sim. s", "s/s", "low"),
)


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
    group: str = HEADLINE
    dts: tuple[float, ...] = ()
    # the converged references checked by the truth: one per dt of the runs, finest first
    cross_checks: tuple[CellRecord, ...] = ()
    # (label, reason) of each configuration whose engine cannot express the scenario: said
    # in one line under the table instead of a row of n/a
    not_run: tuple[tuple[str, str], ...] = ()

    def has_column(self, metric: str) -> bool:
        """Whether the table shows ``metric`` (some run has it)."""
        return any(c.metric == metric for c in self.columns)

    @property
    def not_run_line(self) -> str:
        """``n/a here: <label>: <reason>; ...``, or "" when every engine could run it."""
        if not self.not_run:
            return ""
        return "n/a here: " + "; ".join(f"{label}: {why}" for label, why in self.not_run)

    @property
    def constraint_notes(self) -> list[str]:
        """One line per run whose engine held some constraints by other means than its
        joints (equalities, point-to-point rods), with the strain they allowed in the run:
        soft constraints show here, beside the table's max strain column; one per float32
        run, with the rounding floor it measured (`precision_note`); and one where the
        model's drag makes the energy columns a loss rather than an error."""
        notes: dict[str, list[str]] = {}  # note -> the rows it is said of, in order
        for row in self.rows:
            c = row.cell
            note = c.meta.get("constraints") if c is not None else None
            if note:
                strain = c.value("max_strain")
                held = f"; max strain in this run {fmt(strain)}" if strain is not None else ""
                notes.setdefault(f"{note}{held}", []).append(row.label)
            if c is not None and c.meta.get("unconverged"):
                notes.setdefault(str(c.meta["unconverged"]), []).append(row.label)
            if c is not None and c.meta.get("precision") == "float32":
                notes.setdefault(precision_note(c, row.status), []).append(row.label)
        out = [f"{'; '.join(labels)}: {note}" for note, labels in notes.items()]
        drag = next((float(r.cell.scene.get("drag") or 0.0) for r in self.rows if r.cell), 0.0)
        if drag > 0 and any(
            r.cell and r.cell.value(m) is not None for r in self.rows for m in ENERGY_METRICS
        ):
            out.append(
                f"energy columns: the model's drag ({drag:g} /s) removes energy, so they show "
                "that loss (the same for every run that follows the motion), not an error; "
                "no best is marked there"
            )
        return out

    def meta(self, note_missing_truth: bool = False) -> list[str]:
        """The caption's parts: description, dt, simulated duration, the truth scored
        against (with ``note_missing_truth``, saying so when no truth trajectory is stored)
        and the cross-check's distance to it."""
        meta = [self.description] if self.description else []
        if self.dt:
            meta.append(f"dt = {fmt_dt(self.dt)} s")
        elif self.dts:
            meta.append(f"dt = {', '.join(fmt_dt(d) for d in self.dts)} s")
        if self.duration:
            meta.append(f"{self.duration:g} s simulated")
        if self.truth:
            missing = note_missing_truth and self.truth_cell is None
            have = " (no truth trajectory in these results)" if missing else ""
            truth = self.truth_cell
            ends = truth.blew_up_at if truth is not None and truth.role == "truth" else None
            if ends is not None:  # the runs are scored up to there
                why = truth.meta.get("stopped")
                have = f" (it stops at {ends:.4g} s{': ' + why if why else ''}; runs scored before)"
            events = truth.meta.get("limit_events") if truth is not None else None
            if events is not None:  # whether the limits engaged at all
                have += f" ({events} limit engagements and releases)"
            meta.append(f"scored against: {self.truth}{have}")
        checks = [c for c in self.cross_checks if c.value("truth_distance") is not None]
        if checks:
            method = checks[0].settings.get("method", "shake")
            each = ", ".join(
                f"{fmt(c.value('truth_distance'))} m at dt = {fmt_dt(c.dt)} s" for c in checks
            )
            loose = self.loose_cross_check(checks)
            what = f"verlet {method}" if loose else f"converged verlet {method}"
            meta.append(f"cross-check: {what} from the truth: {each}")
            if loose:
                meta.append(loose)
        return meta

    def loose_cross_check(self, checks: list[CellRecord]) -> str:
        """A warning when a cross-check's own error estimate (`reference_error_estimate`)
        is not VOUCH times below the best run's max position error: it then cannot vouch
        for the truth at the errors the table ranks. "" otherwise."""
        errors = [r.cell.value("max_position_error") for r in self.rows if r.cell is not None]
        finite = [e for e in errors if e is not None and np.isfinite(e) and e > 0]
        if not finite:
            return ""
        best = min(finite)
        for c in checks:
            est = c.value("reference_error_estimate")
            if est is not None and est * VOUCH > best:
                return (
                    f"but its own error estimate ({fmt(est)} m at dt = {fmt_dt(c.dt)} s) is "
                    f"not {VOUCH:g}x below the best run's error ({fmt(best)} m): it does not "
                    "vouch for the truth at the errors ranked here"
                )
        return ""


def _unsupported(cell: CellRecord) -> bool:
    return cell.failure is not None and cell.failure.kind == "unsupported"


def _reason(cell: CellRecord) -> str:
    """An unsupported cell's reason without its repeated ``engine:`` prefix."""
    reason = (cell.failure.reason if cell.failure else "") or "no reason recorded"
    prefix = f"{cell.engine}: "
    return reason[len(prefix) :] if reason.startswith(prefix) else reason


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


def _best(values: list[float | None], better: str, usable: list[bool]) -> list[bool]:
    if better == "none":
        return [False] * len(values)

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
    """One `Table` per scenario instance of every group: a row per run configuration
    (engine + variant, and the axes the group varies, e.g. ``verlet shake, dt 1/120``)."""
    tables = []
    for group in results.group_names:
        parts = instances(results, group)
        firsts = [p[0] for p in parts]
        for cells in parts:
            tables.append(_table(group, cells, firsts))
    return tables


def _table(group: str, cells: list[CellRecord], firsts: list[CellRecord]) -> Table:
    head = cells[0]
    runs = [c for c in cells if not c.is_truth]
    # the truth before a reference that cross-checks it (the DAE truth of the cloths)
    truths = sorted(
        (c for c in cells if c.is_truth and c.has_trajectory), key=lambda c: c.role != "truth"
    )
    axes = run_axes(runs)

    by_name: dict[str, CellRecord] = {}
    for c in sorted(runs, key=lambda c: (c.failure is not None, c.dt)):
        by_name.setdefault(line_name(c, axes), c)

    def order(n: str) -> tuple[Any, ...]:
        c = by_name[n]
        return (label_key(c.label), *(_axis_sort(a, c) for a in axes))

    everything = [(n, by_name[n]) for n in sorted(by_name, key=order)]
    ordered = [(n, c) for n, c in everything if not _unsupported(c)]
    not_run = tuple((n, _reason(c)) for n, c in everything if _unsupported(c))
    chaotic = bool(head.scene.get("chaotic", True)) if head.scene else True
    columns = tuple(
        col
        for col in COLUMNS
        if any(c.value(col.metric) is not None for _, c in ordered)
        and (chaotic or col.metric != "predictability_horizon")  # the fair figure for chaos
    )
    usable = [c.status == "ok" for _, c in ordered]
    scene0 = next((c.scene for c in cells if c.scene), {})
    damped = isinstance(scene0.get("drag"), (int, float)) and scene0["drag"] > 0
    best_cols = [
        # with drag the energy falls by design: the least change is not the most correct
        [False] * len(ordered)
        if damped and col.metric in ENERGY_METRICS
        else _best([c.value(col.metric) for _, c in ordered], col.better, usable)
        for col in columns
    ]
    rows = []
    for r, (n, c) in enumerate(ordered):
        texts = []
        # a floor says what rounding is worth only where the run held together: an
        # exploded or stretched run's twin diverges with it
        floor = c.meta.get("float32_floor") if status_text(c) == "stable" else None
        for col in columns:
            v = c.value(col.metric)
            text = fmt(v) if v is not None else "n/a" if c.failure else "-"
            if col.metric in FLOOR_METRICS and _near_floor(v, floor):
                text += FLOOR_MARK
            texts.append(text)
        rows.append(Row(n, status_text(c), tuple(texts), tuple(b[r] for b in best_cols), c))
    title = scenario_title(head, firsts)
    scene = next((c.scene for c in cells if c.scene), {})
    # the dt of the runs that ran, else of those asked for (not a reference's)
    dts = sorted({c.dt for c in runs if c.failure is None} or {c.dt for c in runs} or {head.dt})
    return Table(
        title=title,
        slug=slug(f"{group}-{title}"),
        description=str(scene.get("description", "")),
        scenario=head.scenario,
        params_key=head.params_key,
        dt=dts[0] if len(dts) == 1 else None,
        duration=next((c.duration for c in runs if c.duration), None),
        truth=str(scene.get("truth", "")),
        columns=columns,
        rows=tuple(rows),
        not_run=not_run,
        truth_cell=truths[0] if truths else None,
        group=group,
        dts=tuple(dts),
        cross_checks=tuple(
            sorted((c for c in truths if c.role == "reference"), key=lambda c: c.dt)
        ),
    )


FLOOR_MARK = "†"  # a float32 run's position error within FLOOR_FACTOR x its rounding floor
FLOOR_FACTOR = 3.0
ENERGY_METRICS = ("energy_error_max", "energy_drift")  # no best where drag removes energy
FLOOR_METRICS = ("max_position_error", "final_position_error")  # [m], like the floor


def precision_note(cell: CellRecord, status: str) -> str:
    """What a float32 run's rounding is worth, for the line under its table: its floor
    (the rounding twin's distance) where the run is stable; an unstable run's twin
    diverges with it, and that is said instead; a run without the twin says so, with its
    device."""
    floor, device = cell.meta.get("float32_floor"), cell.meta.get("device", "?")
    if floor is None:
        return (
            f"float32 on {device}; this run's rounding floor was not measured "
            "(rounding_twin off; the headline tables give it, run with its twin)"
        )
    if status != "stable":
        return (
            f"float32 on {device}: its rounding twin ends {fmt(floor)} m away, but the run "
            f"is {status.split(' ', 1)[0]}: that is its own divergence, not a rounding floor"
        )
    return (
        f"float32 on {device}: rounding alone moves this run by {floor:.2g} m (its twin "
        f"translated by 0.123 x the model's size); {FLOOR_MARK} marks a position error within "
        f"{FLOOR_FACTOR:g}x of that, rounding rather than the solver"
    )


def _near_floor(value: float | None, floor: Any) -> bool:
    """A position error [m] within FLOOR_FACTOR x a float32 run's rounding floor [m]."""
    return (
        isinstance(value, (int, float))
        and isinstance(floor, (int, float))
        and value <= FLOOR_FACTOR * floor
    )


def _axis_sort(axis: str, cell: CellRecord) -> Any:
    v = axis_value(axis, cell)
    return (0, v, "") if isinstance(v, (int, float)) else (1, 0.0, str(v))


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
