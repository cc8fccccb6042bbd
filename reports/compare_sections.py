"""A comparison of two results folders (`experiments.comparison.Result`) as formatted
sections, the same for the terminal, compare.md and compare.html: regressions first, then
timings beyond the noise, improvements, what is unchanged, cells only in one folder and the
two folders' provenance side by side."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from experiments.comparison import (
    FAILED_IN_B,
    FASTER,
    FIXED_IN_B,
    NOISE,
    ONLY_A,
    ONLY_B,
    SLOWER,
    UNKNOWN,
    Result,
    Timing,
    TimingRow,
    ratio,
    word,
)
from experiments.regression import Row
from experiments.regression_rules import IMPROVED, OK

METRIC_COLUMNS = ("cell", "metric", "A", "B", "B/A", "rule", "verdict")
TIMING_COLUMNS = (
    "cell",
    "A [s/s]",
    "A fastest to slowest",
    "B [s/s]",
    "B fastest to slowest",
    "B/A",
    "verdict",
)
METRIC_NUMBERS = (2, 3, 4)  # A, B, B/A
FAILS, INFO = "fails", "info"  # a row's mark: it fails the exit status / it is informational


@dataclass(frozen=True)
class Section:
    """One table: ``key`` (its HTML id), ``title``, ``columns``, ``rows`` (strings, one per
    column), ``marks`` (per row: FAILS, INFO or ""), ``empty``: what to say without rows,
    ``numeric``: the indices of the columns that hold numbers."""

    key: str
    title: str
    columns: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    marks: tuple[str, ...]
    empty: str
    numeric: tuple[int, ...] = ()  # the columns that hold numbers (aligned right)


def value_text(value: float | str | None, other: float | str | None = None) -> str:
    """A value at 6 significant digits, at full precision where ``other`` differs from it
    only beyond those (a last-bit change); "-" when absent."""
    if value is None:
        return "-"
    if isinstance(value, str):
        return value
    short = f"{value:.6g}"
    if isinstance(other, float) and other != value and f"{other:.6g}" == short:
        return repr(value)
    return short


def ratio_text(r: float | None) -> str:
    """B / A: ``1`` when equal, ``1+2.3e-10`` when within 1 % of 1 (where 4 digits would
    round it to 1), else 4 digits."""
    if r is None or math.isnan(r):
        return "-"
    if r == 1:
        return "1"
    if abs(r - 1) < 1e-2:
        return f"1{r - 1:+.2g}"
    return f"{r:.4g}"


def metric_row(r: Row) -> tuple[str, ...]:
    return (
        r.label,
        r.metric,
        value_text(r.base, r.now),
        value_text(r.now, r.base),
        ratio_text(ratio(r.base, r.now)),
        r.rule,
        word(r),
    )


def _spread(t: Timing) -> str:
    if t.repeats < 2:
        return f"{t.repeats} repeat"
    return f"{t.fastest:.3g} to {t.slowest:.3g} ({t.repeats})"


def timing_word(t: TimingRow) -> str:
    """The timing verdict, with the rule that made it fail; ``(info)`` on another engine's
    cell beyond the noise."""
    if t.fails:
        return f"{t.verdict}, beyond {t.rule}"
    return f"{t.verdict} (info)" if t.informational and t.verdict in (SLOWER, FASTER) else t.verdict


def timing_row(t: TimingRow) -> tuple[str, ...]:
    return (
        t.label,
        f"{t.a.value:.3g}",
        _spread(t.a),
        f"{t.b.value:.3g}",
        _spread(t.b),
        ratio_text(t.ratio),
        timing_word(t),
    )


def _mark(fails: bool, informational: bool) -> str:
    return FAILS if fails else (INFO if informational else "")


def regressions(result: Result) -> Section:
    rows, marks = [], []
    for r in result.regressions:
        rows.append(metric_row(r))
        marks.append(_mark(r.fails, r.informational))
    for c in result.changes:
        if c.kind == FAILED_IN_B:
            failed = f"failed: {c.reason}"
            rows.append((c.label, "(the cell)", "measured", failed, "-", "-", c.kind))
            marks.append(_mark(c.fails, c.informational))
    order = sorted(range(len(rows)), key=lambda k: marks[k] != FAILS)  # failing rows first
    return Section(
        "regressions",
        "Regressions: B worse than A beyond the rule",
        METRIC_COLUMNS,
        tuple(rows[k] for k in order),
        tuple(marks[k] for k in order),
        "No value is worse in B than the rule allows.",
        METRIC_NUMBERS,
    )


def timings(result: Result) -> Section:
    shown = result.timing_rows(SLOWER) + result.timing_rows(FASTER)
    shown += [t for t in result.timings if t.fails and t not in shown]
    shown.sort(key=lambda t: (not t.fails, t.verdict != SLOWER))
    return Section(
        "timings",
        "Timings beyond the noise (wall_per_sim_second)",
        TIMING_COLUMNS,
        tuple(timing_row(t) for t in shown),
        tuple(_mark(t.fails, t.informational) for t in shown),
        "No timing differs beyond the spread of its repeats.",
        (1, 2, 3, 4, 5),
    )


def improvements(result: Result) -> Section:
    better = result.verdict_rows(IMPROVED)
    rows = [metric_row(r) for r in better]
    marks = [_mark(False, r.informational) for r in better]
    for c in result.changes:
        if c.kind == FIXED_IN_B:
            failed = f"failed: {c.reason}"
            rows.append((c.label, "(the cell)", failed, "measured", "-", "-", c.kind))
            marks.append(_mark(False, c.informational))
    return Section(
        "improvements",
        "Improvements: B better than A beyond the rule",
        METRIC_COLUMNS,
        tuple(rows),
        tuple(marks),
        "No value is better in B beyond its rule.",
        METRIC_NUMBERS,
    )


def unchanged_line(result: Result) -> str:
    """How much is the same: values within their rule, timings inside the noise."""
    counted = [r for r in result.rows if not r.informational]
    info = [r for r in result.rows if r.informational]
    noise, unknown = len(result.timing_rows(NOISE)), len(result.timing_rows(UNKNOWN))
    cells = len({r.cell for r in result.rows})
    ratios = [t.ratio for t in result.timings if t.ratio is not None and t.ratio > 0]
    mean = ""
    if ratios:
        from scipy.stats import gmean

        mean = f", B/A {gmean(ratios):.3g} in the geometric mean over {len(ratios)} cells"
    return (
        f"Of the {cells} cells both folders measured, "
        f"{sum(r.verdict == OK for r in counted)} of {len(counted)} values are the same "
        f"within their rule (and {sum(r.verdict == OK for r in info)} of {len(info)} "
        f"informational values); timings: {noise} inside the noise, {unknown} with an "
        f"unknown spread (one repeat){mean}."
    )


def only_in_one(result: Result) -> Section:
    rows = [(c.label, c.kind) for c in result.changes if c.kind in (ONLY_A, ONLY_B)]
    return Section(
        "only",
        "Cells only in one folder",
        ("cell", "where"),
        tuple(rows),
        tuple("" for _ in rows),
        "Both folders hold the same cells.",
    )


def provenance(result: Result) -> Section:
    rows = [(f, a, b, "" if a == b else "differs") for f, a, b in result.provenance]
    return Section(
        "provenance",
        "Provenance (manifest.json of each folder)",
        ("field", "A", "B", ""),
        tuple(rows),
        tuple("" for _ in rows),
        "",
    )


def all_sections(result: Result) -> list[Section]:
    """Every section, in page order."""
    return [
        regressions(result),
        timings(result),
        improvements(result),
        only_in_one(result),
        provenance(result),
    ]


def text_table(columns: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """Rows as aligned plain-text lines (two spaces between columns), the header first."""
    widths = [max([len(c)] + [len(r[i]) for r in rows]) for i, c in enumerate(columns)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return [fmt.format(*columns).rstrip()] + [fmt.format(*r).rstrip() for r in rows]
