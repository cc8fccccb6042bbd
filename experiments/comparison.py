"""Two results folders side by side (`verlet-bench compare A B`), in the manner of asv's
``compare`` and pytest-benchmark's ``compare``: two solver versions, two machines, a branch
against main.

Cells are matched by ``<group>/<cell key>`` (docs/RESULTS.md: the same spec gives the same
keys). Each accuracy metric of a cell both folders measured is judged by the regression
check's rules (`experiments.regression.compare`, A taking the baseline's place): ``same``
within the rule, ``worse`` or ``better`` beyond it, in the metric's direction
(`experiments.regression_rules.DIRECTIONS`); other engines' cells are informational and
never fail. Timings (``wall_per_sim_second``) are judged on the spread of each cell's
timing repeats (``info["walls"]`` of its cell file): ``slower`` only when B's fastest repeat
is slower than A's slowest, ``faster`` only when B's slowest beats A's fastest, otherwise
``inside the noise``; with one repeat on a side the spread is unknown. A timing fails only
under ``--fail-on wall_per_sim_second:RULE``: beyond the rule on the medians and not inside
the noise (the rule alone where the spread is unknown), and never on another engine's
(informational) cell.

A bad folder (missing, not a results folder, another format, being written, a missing,
truncated or unreadable table or cell file) is a `CompareError` whose one line names it.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import zipfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from experiments import regression as rg
from experiments.regression_rules import (
    IMPROVED,
    MISSING,
    NEW,
    OK,
    REGRESSED,
    TIMING,
    BaselineError,
    RegressionRule,
    parse_fail_on,
    parse_rule,
)
from experiments.store import (
    CELL_FILE,
    FORMAT,
    ResultsStore,
    compact,
    upgrade_message,
    whole_row,
)

FORMAT_VERSION = 1  # of the --json output (docs/COMPARE.md)
TIMED = "wall_per_sim_second"  # the timing compared (realtime_factor is its reciprocal)
WORDS = {OK: "same", IMPROVED: "better", REGRESSED: "worse", MISSING: "only in A", NEW: "only in B"}
SLOWER, FASTER, NOISE, UNKNOWN = "slower", "faster", "inside the noise", "spread unknown"
FAILED_IN_B, FIXED_IN_B, ONLY_A, ONLY_B = "failed in B", "fixed in B", "only in A", "only in B"
PROVENANCE = ("spec_name", "created", "git_commit", "git_dirty", "cpu", "cells", "command")
# the columns compare reads (by name: a folder may have more), of metrics.csv, failures.csv
METRIC_FIELDS = ("cell", "scenario", "params", "engine", "method", "dt", "settings", "group")
METRIC_FIELDS += ("metric", "value", "role", "duration")
FAILURE_FIELDS = ("cell", "group", "kind", "reason")
ROLES = ("run", "reference")  # the cells compared (truths are inputs, as in the check)


class CompareError(ValueError):
    """A folder or option compare cannot use; the message is one line naming it."""


# --- one folder -------------------------------------------------------------------------
@dataclass(frozen=True)
class Timing:
    """One cell's timing: ``value`` = wall_per_sim_second [s per simulated s] (the median
    of the repeats, as metrics.csv holds it); ``fastest``, ``slowest``: its fastest and
    slowest repeat on the same scale; ``repeats``: how many (0 when the cell file records
    none)."""

    value: float
    fastest: float
    slowest: float
    repeats: int


@dataclass(frozen=True)
class Folder:
    """A results folder as compare reads it: manifest.json, the compared cells by
    ``group/key`` (`experiments.regression.BaselineCell`, rules not yet set), the failed
    cells' reasons and the timings by ``group/key``."""

    root: Path
    manifest: Mapping[str, Any]
    cells: Mapping[str, rg.BaselineCell]
    failed: Mapping[str, str]
    timings: Mapping[str, Timing]


def _fail(side: str, root: Path, what: str) -> CompareError:
    return CompareError(f"{side} {str(root)!r}: {what}")


def _table(side: str, root: Path, name: str, columns: Iterable[str]) -> list[dict[str, str]]:
    """The rows of ``root/name``; CompareError when it is missing, truncated (a last line
    without its newline, a short row) or lacks a column."""
    path = root / name
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise _fail(side, root, f"{name} is missing (rerun its spec into it)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise _fail(side, root, f"{name} cannot be read ({exc})") from None
    if text and not text.endswith("\n"):
        raise _fail(side, root, f"{name} is truncated (its last line is cut)")
    try:
        reader = csv.DictReader(text.splitlines())
        rows = list(reader)
    except csv.Error as exc:
        raise _fail(side, root, f"{name} cannot be read ({exc})") from None
    absent = [c for c in columns if c not in (reader.fieldnames or ())]
    if absent:
        raise _fail(side, root, f"{name} has no column {absent[0]!r}")
    for n, row in enumerate(rows, start=2):
        if not whole_row(row):
            raise _fail(side, root, f"{name} line {n} has the wrong number of fields")
    return rows


def _walls(side: str, root: Path, key: str) -> list[float]:
    """The wall time [s] of each timing repeat of cells/<key>.npz (``info["walls"]``; []
    when the file records none); CompareError when the file cannot be read."""
    path = root / "cells" / f"{key}.npz"
    try:
        with np.load(path, allow_pickle=False) as z:
            info = json.loads(str(z["info"]))
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        why = f"{type(exc).__name__}: {exc}"
        raise _fail(side, root, f"cells/{key}.npz cannot be read ({why})") from None
    walls = info.get("walls") if isinstance(info, dict) else None
    if not isinstance(walls, list) or not all(isinstance(w, (int, float)) for w in walls):
        return []
    return [float(w) for w in walls]


def timing_of(value: float, walls: list[float]) -> Timing:
    """A `Timing` from the stored median ``value`` [s per simulated s] and the repeats'
    walls [s]: each wall scaled by value / median(walls) (the simulated seconds)."""
    median = float(np.median(walls)) if walls else math.nan
    if not walls or not math.isfinite(value) or not median > 0:
        return Timing(value, value, value, len(walls))
    scale = value / median
    return Timing(value, min(walls) * scale, max(walls) * scale, len(walls))


def open_folder(path: str | Path, side: str) -> Folder:
    """Read the results folder ``path`` (``side``: "A" or "B", for the messages);
    CompareError (one line) when it cannot be compared."""
    root = Path(path)
    if not root.exists():
        raise _fail(side, root, "does not exist")
    if not root.is_dir():
        raise _fail(side, root, "is not a folder")
    if not (root / "manifest.json").exists():
        raise _fail(side, root, "is not a results folder (no manifest.json; see docs/RESULTS.md)")
    try:
        manifest = json.loads((root / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise _fail(side, root, f"manifest.json cannot be read ({exc})") from None
    if not isinstance(manifest, dict):
        raise _fail(side, root, "manifest.json is not a JSON object")
    if manifest.get("format", 1) != FORMAT:
        raise CompareError(f"{side}: {upgrade_message(root, manifest.get('format', 1))}")
    if ResultsStore(root).busy():
        raise _fail(side, root, "a run is writing it right now (its .lock is held); wait for it")
    rows = _table(side, root, "metrics.csv", METRIC_FIELDS)
    _table(side, root, "failures.csv", FAILURE_FIELDS)
    cells_dir = root / "cells"
    names = [p.name for p in cells_dir.iterdir()] if cells_dir.is_dir() else []
    files = {name[:16] for name in names if CELL_FILE.match(name)}
    listed = {r["cell"] for r in rows}
    if files - listed:
        raise _fail(
            side,
            root,
            f"metrics.csv lists {len(files & listed)} of its {len(files)} cell files "
            "(truncated, or its run was killed): rerun its spec into it to rebuild the tables",
        )
    try:
        cells, failed = rg.measured_cells(root)
    except (KeyError, TypeError, ValueError) as exc:
        raise _fail(side, root, f"metrics.csv cannot be read ({exc!r})") from None
    walls = {key: _walls(side, root, key) for key in sorted(files)}  # every file read
    timings = {}
    for r in rows:
        if r["metric"] == TIMED and r["role"] in ROLES:
            try:
                value = float(r["value"])
            except ValueError:
                what = f"metrics.csv: {TIMED} of cell {r['cell']}: {r['value']!r} is not a number"
                raise _fail(side, root, what) from None
            if r["cell"] not in walls:
                raise _fail(side, root, f"cells/{r['cell']}.npz is missing (metrics.csv lists it)")
            timings[f"{r['group']}/{r['cell']}"] = timing_of(value, walls[r["cell"]])
    return Folder(root, manifest, cells, failed, timings)


# --- the comparison ----------------------------------------------------------------------
def parse_rules(items: Iterable[str]) -> tuple[dict[str, RegressionRule], RegressionRule | None]:
    """``--fail-on`` items -> (accuracy rules by metric, the timing rule or None). Accuracy
    metrics as `verlet-bench check` takes them; ``wall_per_sim_second:RULE`` for the
    timing. CompareError naming the item otherwise."""
    accuracy, timing = [], None
    for item in items:
        metric, _, text = str(item).partition(":")
        if metric.strip() not in TIMING:
            accuracy.append(item)
        elif metric.strip() != TIMED:
            raise CompareError(
                f"--fail-on {item!r}: {metric.strip()} is 1 / {TIMED}: use {TIMED}:RULE"
            )
        else:
            try:
                timing = parse_rule(text, TIMED)
            except BaselineError as exc:
                raise CompareError(f"--fail-on {item!r}: {exc}") from None
    try:
        return parse_fail_on(accuracy), timing
    except BaselineError as exc:
        raise CompareError(str(exc)) from None


def ratio(a: float | str | None, b: float | str | None) -> float | None:
    """B / A for two finite numbers (1 when both are 0), else None."""
    if not isinstance(a, float) or not isinstance(b, float):
        return None
    if not math.isfinite(a + b):
        return None
    if a == 0:
        return 1.0 if b == 0 else None
    return b / a


def timing_verdict(a: Timing, b: Timing) -> str:
    """SLOWER when B's fastest repeat is slower than A's slowest, FASTER when B's slowest
    is faster than A's fastest, NOISE when the ranges overlap, UNKNOWN when a side has
    fewer than two repeats (or a value is undefined)."""
    if min(a.repeats, b.repeats) < 2 or not math.isfinite(a.value + b.value):
        return UNKNOWN
    if b.fastest > a.slowest:
        return SLOWER
    if b.slowest < a.fastest:
        return FASTER
    return NOISE


@dataclass(frozen=True)
class TimingRow:
    """One cell's timings: A's and B's, B/A of the medians, the verdict; ``fails``: a
    ``--fail-on`` timing rule (``rule``, or "" for none) makes it exit 1 (never on an
    ``informational`` cell: another engine's)."""

    cell: str
    label: str
    a: Timing
    b: Timing
    ratio: float | None
    verdict: str
    rule: str
    informational: bool
    fails: bool


@dataclass(frozen=True)
class CellChange:
    """A cell that is not measured on both sides: ``kind`` ONLY_A, ONLY_B, FAILED_IN_B (A
    measured it, B's run failed: a regression unless informational) or FIXED_IN_B; ``reason``:
    the failed side's reason, or ""."""

    cell: str
    label: str
    kind: str
    reason: str
    informational: bool
    fails: bool


@dataclass(frozen=True)
class Result:
    """What compare found: metric rows (`experiments.regression.Row`, ``base`` = A and
    ``now`` = B), timing rows, cells not measured on both sides, provenance rows (field, A,
    B) and warnings. ``status``: 1 when something fails, else 0."""

    a: Folder
    b: Folder
    rows: tuple[rg.Row, ...]
    timings: tuple[TimingRow, ...]
    changes: tuple[CellChange, ...]
    provenance: tuple[tuple[str, str, str], ...]
    warnings: tuple[str, ...]

    @property
    def status(self) -> int:
        """1 when a row fails, or when A and B share no cell at all (nothing compared: the
        wrong folder, or a spec whose cells all changed, must not pass a CI job)."""
        failing = [*self.rows, *self.timings, *self.changes]
        return 1 if any(x.fails for x in failing) or self.nothing_compared else 0

    @property
    def nothing_compared(self) -> bool:
        return not self.rows and not self.timings and bool(self.a.cells or self.b.cells)

    def verdict_rows(self, verdict: str) -> list[rg.Row]:
        return [r for r in self.rows if r.verdict == verdict]

    @property
    def regressions(self) -> list[rg.Row]:
        """Rows worse beyond their rule, failing ones first."""
        return sorted(self.verdict_rows(REGRESSED), key=lambda r: not r.fails)

    def timing_rows(self, verdict: str) -> list[TimingRow]:
        return [t for t in self.timings if t.verdict == verdict]

    def summary(self) -> str:
        """One line: counts of each verdict and the outcome."""
        worse = [r for r in self.regressions if not r.informational]
        info = sum(r.informational for r in self.rows)
        changed = sum(r.informational and r.verdict != OK for r in self.rows)
        lost = sum(c.kind == FAILED_IN_B for c in self.changes)
        times = ", ".join(
            f"{len(self.timing_rows(v))} {v}" for v in (SLOWER, FASTER, NOISE, UNKNOWN)
        )
        only = [sum(c.kind == k for c in self.changes) for k in (ONLY_A, ONLY_B)]
        outcome = (
            "NOTHING COMPARED"
            if self.nothing_compared
            else "REGRESSED"
            if self.status
            else "no regression"
        )
        return (
            f"compare: {outcome}: {len(worse)} worse, "
            f"{len([r for r in self.verdict_rows(IMPROVED) if not r.informational])} better, "
            f"{len([r for r in self.verdict_rows(OK) if not r.informational])} same "
            f"({info} informational rows not counted, {changed} of them changed); "
            f"{lost} cells failed in B; "
            f"cells only in A {only[0]}, only in B {only[1]}; timings: {times}"
        )


def word(row: rg.Row) -> str:
    """The verdict as shown: same / better / worse, ``(info)`` on an informational row
    that changed."""
    text = WORDS[row.verdict]
    return f"{text} (info)" if row.informational and row.verdict != OK else text


def _provenance(a: Mapping[str, Any], b: Mapping[str, Any]) -> list[tuple[str, str, str]]:
    def show(value: Any) -> str:
        return "not recorded" if value is None else str(value)

    out = [(name, show(a.get(name)), show(b.get(name))) for name in PROVENANCE]
    va, vb = a.get("versions") or {}, b.get("versions") or {}
    for name in sorted(set(va) | set(vb)):
        out.append((f"versions.{name}", show(va.get(name)), show(vb.get(name))))
    return out


def _warnings(a: Folder, b: Folder, timings: list[TimingRow]) -> list[str]:
    ma, mb = a.manifest, b.manifest
    out = []
    if a.root.resolve() == b.root.resolve():
        out.append("A and B are the same folder: every value is compared with itself")
    if not any(i in b.cells for i in a.cells) and (a.cells or b.cells):
        out.append(
            "A and B share no cell (another spec, or every cell's configuration changed, e.g. "
            "its repeats): nothing was compared, and that fails the comparison"
        )
    if ma.get("cpu") != mb.get("cpu"):
        out.append(
            f"the machines differ (A: {ma.get('cpu')}, B: {mb.get('cpu')}): the timings compare "
            "machines as well as code, and the last bits of verlet's metrics may differ"
        )
    if compact(ma.get("spec")) != compact(mb.get("spec")):
        out.append(
            f"the specs differ (A: {ma.get('spec_name')!r}, B: {mb.get('spec_name')!r}): only "
            "the cells both ran are compared"
        )
    for side, m in (("A", ma), ("B", mb)):
        if m.get("git_dirty"):
            out.append(
                f"{side} ran from a working tree with uncommitted changes: its code is not "
                f"commit {m.get('git_commit')}'s"
            )
    unknown = sum(t.verdict == UNKNOWN for t in timings)
    if unknown:
        out.append(
            f"{unknown} timings have one repeat on a side: their spread is unknown "
            "(set repeats = 2 or more in the spec to tell a change from noise)"
        )
    return out


def _timing_row(
    ident: str, cell: rg.BaselineCell, a: Timing, b: Timing, rule: RegressionRule | None
) -> TimingRow:
    """The timing verdict of one cell; it fails only under a rule, on a cell that is not
    informational, beyond the rule on the medians and not inside the noise."""
    verdict = timing_verdict(a, b)
    fails = False
    if rule is not None and verdict in (SLOWER, UNKNOWN) and not cell.informational:
        fails = rule.judge(TIMED, a.value, b.value) == REGRESSED
    text = rule.text if rule is not None else ""
    r = ratio(a.value, b.value)
    return TimingRow(ident, cell.label, a, b, r, verdict, text, cell.informational, fails)


JUDGED = ("verlet",)  # engines whose cells can fail a comparison unless told otherwise


def judged_by(folder: Folder, judge: Iterable[str] | None) -> Folder:
    """``folder`` with its cells of the engines in ``judge`` compared by the rules (they
    can fail) and every other engine's informational; None: every engine judged."""
    names = None if judge is None else set(judge)

    def one(cell: rg.BaselineCell) -> rg.BaselineCell:
        engine = cell.config.get("engine")
        return dataclasses.replace(cell, informational=names is not None and engine not in names)

    return dataclasses.replace(folder, cells={i: one(c) for i, c in folder.cells.items()})


def compare_folders(
    a: Folder, b: Folder, fail_on: Iterable[str] = (), judge: Iterable[str] | None = JUDGED
) -> Result:
    """Compare B with A; ``fail_on``: ``METRIC:RULE`` items as `parse_rules` takes them;
    ``judge``: the engines whose cells can fail (`judged_by`; default verlet's, the solver
    under test, as the check does; None for all, e.g. a user's own engine between two of
    its versions)."""
    a, b = judged_by(a, judge), judged_by(b, judge)
    rules, timing_rule = parse_rules(fail_on)
    both = [i for i in a.cells if i in b.cells]
    base = rg.Baseline(
        spec=str(a.manifest.get("spec_name", "")),
        spec_sha256="",
        created=str(a.manifest.get("created", "")),
        commit=a.manifest.get("git_commit"),
        versions=a.manifest.get("versions") or {},
        cells=rg.with_rules({i: a.cells[i] for i in both}, None, rules),
    )
    judged = rg.compare(base, {i: b.cells[i] for i in both}, rules).rows
    rows = tuple(
        dataclasses.replace(r, fails=r.verdict == REGRESSED and not r.informational) for r in judged
    )
    changes: list[CellChange] = []
    for ident, cell in a.cells.items():
        if ident in b.failed:
            reason, info = b.failed[ident], cell.informational
            changes.append(CellChange(ident, cell.label, FAILED_IN_B, reason, info, not info))
        elif ident not in b.cells:
            changes.append(CellChange(ident, cell.label, ONLY_A, "", cell.informational, False))
    for ident, cell in b.cells.items():
        if ident in a.failed:
            reason = a.failed[ident]
            changes.append(
                CellChange(ident, cell.label, FIXED_IN_B, reason, cell.informational, False)
            )
        elif ident not in a.cells:
            changes.append(CellChange(ident, cell.label, ONLY_B, "", cell.informational, False))
    timings = [
        _timing_row(i, a.cells[i], a.timings[i], b.timings[i], timing_rule)
        for i in both
        if i in a.timings and i in b.timings
    ]
    return Result(
        a,
        b,
        rows,
        tuple(timings),
        tuple(changes),
        tuple(_provenance(a.manifest, b.manifest)),
        tuple(_warnings(a, b, timings)),
    )


# --- machine-readable ----------------------------------------------------------------------
def _value(value: float | str | None) -> float | str | None:
    return None if value is None else rg.encode(value)


def _timing(t: Timing) -> dict[str, Any]:
    return {
        "value": _value(t.value),
        "fastest": _value(t.fastest),
        "slowest": _value(t.slowest),
        "repeats": t.repeats,
    }


def to_json(result: Result) -> dict[str, Any]:
    """The result as strict JSON data (docs/COMPARE.md, "--json"): NaN and infinities as
    the strings "nan", "inf", "-inf"; a missing value or ratio as null."""
    return {
        "format": FORMAT_VERSION,
        "a": str(result.a.root),
        "b": str(result.b.root),
        "status": result.status,
        "summary": result.summary(),
        "warnings": list(result.warnings),
        "provenance": [{"field": f, "a": x, "b": y} for f, x, y in result.provenance],
        "metrics": [
            {
                "cell": r.cell,
                "label": r.label,
                "metric": r.metric,
                "a": _value(r.base),
                "b": _value(r.now),
                "ratio": _value(ratio(r.base, r.now)),
                "rule": r.rule,
                "verdict": WORDS[r.verdict],
                "informational": r.informational,
                "fails": r.fails,
            }
            for r in result.rows
        ],
        "timings": [
            {
                "cell": t.cell,
                "label": t.label,
                "metric": TIMED,
                "a": _timing(t.a),
                "b": _timing(t.b),
                "ratio": _value(t.ratio),
                "verdict": t.verdict,
                "rule": t.rule or None,
                "informational": t.informational,
                "fails": t.fails,
            }
            for t in result.timings
        ],
        "cells": [dataclasses.asdict(c) for c in result.changes],
    }
