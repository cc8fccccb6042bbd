"""Regression checks of accuracy metrics against a stored baseline (`verlet-bench check`).

A baseline file ``experiments/baselines/<spec name>.json`` holds, for each cell of a
regression spec (keyed ``<group>/<cell key>``, see docs/RESULTS.md) and each accuracy
metric, the stored value and the tolerance rule, plus the package versions, CPU and git
commit that produced it. `compare` judges a results folder's metrics.csv against it, one
`Row` per (cell, metric), in the manner of pytest-benchmark's ``RegressionCheck`` and
asv's ``compare``, for accuracy instead of speed.

Rules (text form, as in ``--fail-on METRIC:RULE``): ``5%`` (no worse than 5 % of the
baseline), ``rel=1e-9`` (no worse than 1e-9 of |baseline|), ``abs=1e-12`` (no worse than
1e-12 in the metric's unit), ``rank`` (stability: stable < stretched < exploded). A change
beyond the tolerance in the good direction is ``improved``, not a failure.

Which way is worse: errors, strain, drift and energy error when larger in magnitude;
predictability_horizon, observed_order and blew_up_at (NaN = never) when smaller;
energy_left_1s either way; a NaN where the baseline had a number is worse. Timing metrics
(wall_per_sim_second, realtime_factor) are never compared.

Defaults: verlet cells ``rel=1e-9`` (their metrics are bit-identical across runs on one
machine), plus an absolute floor for the errors scored against a truth (DEFAULTS: the
truth's own reproducibility), stability ``rank``; other engines' cells are informational
(rule ``5%``, reported, never failing). ``rel=F,abs=A`` combines both: A + F |baseline|.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from experiments.store import TIMING_METRICS as TIMING

FORMAT = 1
BASELINES = Path(__file__).resolve().parent / "baselines"
DEFAULT_RULE = "rel=1e-9"
# Errors against an exact-engine truth: the truth itself is reproducible only to ~1e-9 m
# (DOP853 at rtol = atol = 1e-12 under another step sequence, tests/reference/test_exact.py),
# and an error metric moves by at most as much as its truth does. observed_order: 1e-9 m
# on the smallest ladder error (2.5e-4 m, shake at dt = 1/240) tilts a 3-point slope over
# a factor 4 in dt by at most 1e-9 / (2.5e-4 ln 2) = 6e-6.
TRUTH_ERROR_RULE = "rel=1e-9,abs=1e-9"
DEFAULTS = {
    "max_position_error": TRUTH_ERROR_RULE,
    "rms_position_error": TRUTH_ERROR_RULE,
    "final_position_error": TRUTH_ERROR_RULE,
    "observed_order": "rel=1e-9,abs=1e-5",
}
INFO_RULE = "5%"
RANKS = {"stable": 0, "stretched": 1, "exploded": 2}
LOWER, HIGHER, EITHER, RANKED = "lower", "higher", "either", "ranked"
DIRECTIONS = {
    "max_position_error": LOWER,
    "rms_position_error": LOWER,
    "final_position_error": LOWER,
    "period_error": LOWER,
    "energy_error_max": LOWER,
    "energy_drift": LOWER,
    "energy_left_1s": EITHER,
    "max_strain": LOWER,
    "predictability_horizon": HIGHER,
    "reversal_error": LOWER,
    "stability": RANKED,
    "blew_up_at": HIGHER,
    "observed_order": HIGHER,
    "reference_error_estimate": LOWER,
    "converged_ratio": LOWER,
}
OK, IMPROVED, REGRESSED, MISSING, NEW = "ok", "improved", "REGRESSED", "missing", "new"
TOP_FIELDS = {
    "format": int,
    "spec": str,
    "spec_sha256": str,
    "created": str,
    "commit": (str, type(None)),
    "versions": dict,
    "cells": dict,
}
CELL_FIELDS = {"label": str, "informational": bool, "metrics": dict}
METRIC_FIELDS = {"value": (int, float, str), "rule": str}


class BaselineError(ValueError):
    """A malformed baseline file, metric name or rule; the message is one line naming it."""


def compared_metrics() -> list[str]:
    """The metric names a baseline may hold: every metric of `experiments.metrics` but timing."""
    from experiments.metrics import METRICS

    return [m for m in METRICS if m not in TIMING]


def direction(metric: str) -> str:
    return DIRECTIONS.get(metric, EITHER)


# --- rules -------------------------------------------------------------------------------
@dataclass(frozen=True)
class RegressionRule:
    """A tolerance: ``limit(base)`` is how much worse than ``base`` a value may be."""

    text: str

    def limit(self, base: float) -> float:
        raise NotImplementedError

    def judge(self, metric: str, base: float | str, now: float | str) -> str:
        """ok / improved / REGRESSED for a numeric metric's baseline and current value."""
        b, n = float(base), float(now)
        if metric == "blew_up_at":  # NaN = it never blew up: the best value
            b, n = (math.inf if math.isnan(x) else x for x in (b, n))
        if b == n or (math.isnan(b) and math.isnan(n)):
            return OK
        worse = _worsening(direction(metric), b, n)
        if math.isnan(worse) or worse == math.inf:
            return REGRESSED
        if worse == -math.inf:
            return IMPROVED
        limit = self.limit(b)
        if worse > limit:
            return REGRESSED
        if worse < -limit and direction(metric) != EITHER:
            return IMPROVED
        return OK


def _worsening(way: str, b: float, n: float) -> float:
    """How much worse ``n`` is than ``b`` (negative: better); a NaN value is the worst."""
    if way == EITHER:
        return abs(n - b)
    if math.isnan(n):
        return math.inf
    if math.isnan(b):
        return -math.inf
    return abs(n) - abs(b) if way == LOWER else b - n


@dataclass(frozen=True)
class RelativeRule(RegressionRule):
    """``rel=F``: no worse than F |baseline|."""

    fraction: float = 0.0

    def limit(self, base: float) -> float:
        return self.fraction * abs(base)


@dataclass(frozen=True)
class PercentageRule(RelativeRule):
    """``P%``: no worse than P % of |baseline| (pytest-benchmark's ``mean:5%``)."""


@dataclass(frozen=True)
class AbsoluteRule(RegressionRule):
    """``abs=A``: no worse than A, in the metric's unit."""

    amount: float = 0.0

    def limit(self, base: float) -> float:
        return self.amount


@dataclass(frozen=True)
class RankRule(RegressionRule):
    """``rank``: a categorical verdict, worse when it moves later in RANKS."""

    def judge(self, metric: str, base: float | str, now: float | str) -> str:
        b, n = RANKS[str(base)], RANKS[str(now)]
        return OK if b == n else (REGRESSED if n > b else IMPROVED)


@dataclass(frozen=True)
class CombinedRule(RegressionRule):
    """``rel=F,abs=A``: no worse than A + F |baseline| (as numpy.isclose combines them)."""

    parts: tuple[RegressionRule, ...] = ()

    def limit(self, base: float) -> float:
        return sum(p.limit(base) for p in self.parts)


RULE_HELP = "use 5%, rel=1e-9, abs=1e-12, rel=1e-9,abs=1e-9, or rank for stability"


def _numeric_rule(text: str, whole: str) -> RegressionRule:
    m = re.fullmatch(r"(?:(rel|abs)=)?([^%=]+)(%?)", text)
    if not m or bool(m.group(1)) == bool(m.group(3)):
        raise BaselineError(f"rule {whole!r} is not a rule ({RULE_HELP})")
    try:
        number = float(m.group(2))
    except ValueError:
        raise BaselineError(f"rule {whole!r}: {m.group(2)!r} is not a number") from None
    if not (math.isfinite(number) and number >= 0):
        raise BaselineError(f"rule {whole!r}: the tolerance must be a finite number >= 0")
    if m.group(3):
        return PercentageRule(text, number / 100)
    if m.group(1) == "rel":
        return RelativeRule(text, number)
    return AbsoluteRule(text, number)


def parse_rule(text: str, metric: str | None = None) -> RegressionRule:
    """A rule from its text; BaselineError when it is not one (or does not fit ``metric``)."""
    if not isinstance(text, str):
        raise BaselineError(f"rule {text!r} is not a string ({RULE_HELP})")
    t = text.strip()
    rule: RegressionRule
    if t == "rank":
        rule = RankRule("rank")
    elif "," in t:
        rule = CombinedRule(t, tuple(_numeric_rule(p.strip(), text) for p in t.split(",")))
    else:
        rule = _numeric_rule(t, text)
    if metric is not None and (metric == "stability") != isinstance(rule, RankRule):
        need = "rank" if metric == "stability" else "a numeric rule (5%, rel=, abs=)"
        raise BaselineError(f"rule {text!r} does not fit metric {metric}: it needs {need}")
    return rule


def check_metric(name: str) -> str:
    """``name`` if a baseline may hold it; BaselineError naming it otherwise."""
    if name in TIMING:
        raise BaselineError(f"metric {name!r} is a timing metric: timing is never compared")
    valid = compared_metrics()
    if name not in valid:
        raise BaselineError(f"metric {name!r} is unknown; valid metrics: {', '.join(valid)}")
    return name


def parse_fail_on(items: Iterable[str]) -> dict[str, RegressionRule]:
    """``["max_position_error:5%", ...]`` -> {metric: rule}; BaselineError naming the item."""
    out: dict[str, RegressionRule] = {}
    for item in items:
        metric, sep, text = str(item).partition(":")
        if not sep:
            raise BaselineError(f"--fail-on {item!r}: expected METRIC:RULE, e.g. energy_drift:5%")
        try:
            out[check_metric(metric.strip())] = parse_rule(text, metric.strip())
        except BaselineError as exc:
            raise BaselineError(f"--fail-on {item!r}: {exc}") from None
    return out


def default_rule(metric: str, informational: bool) -> RegressionRule:
    if metric == "stability":
        return RankRule("rank")
    return parse_rule(INFO_RULE if informational else DEFAULTS.get(metric, DEFAULT_RULE))


# --- values ------------------------------------------------------------------------------
def encode(value: float | str) -> float | str:
    """A JSON-safe value: finite floats as numbers, NaN / inf and words as strings."""
    if isinstance(value, str):
        return value
    return value if math.isfinite(value) else repr(float(value))


def decode(metric: str, value: Any, where: str) -> float | str:
    if metric == "stability":
        if value not in RANKS:
            raise BaselineError(f"{where}: {value!r} is not one of {', '.join(RANKS)}")
        return str(value)
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise BaselineError(f"{where}: {value!r} is not a number")
    if isinstance(value, str) and value not in ("nan", "inf", "-inf"):
        raise BaselineError(f"{where}: {value!r} is not a number (nan, inf or -inf as text)")
    return float(value)


# --- baselines ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Stored:
    value: float | str
    rule: RegressionRule


@dataclass(frozen=True)
class BaselineCell:
    label: str
    informational: bool
    metrics: Mapping[str, Stored]
    config: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Baseline:
    """A parsed baseline file: the spec it belongs to and its cells by ``group/key``."""

    spec: str
    spec_sha256: str
    created: str
    commit: str | None
    versions: Mapping[str, Any]
    cells: Mapping[str, BaselineCell]


def baseline_path(spec_name: str, directory: str | Path | None = None) -> Path:
    return Path(directory if directory is not None else BASELINES) / f"{spec_name}.json"


def _fields(obj: Any, fields: Mapping[str, Any], where: str) -> dict[str, Any]:
    """``obj`` if it is a JSON object holding every field with the listed type."""
    if not isinstance(obj, dict):
        raise BaselineError(f"{where}: {obj!r} is not a JSON object")
    for key, kind in fields.items():
        if key not in obj:
            raise BaselineError(f"{where}: field {key!r} is missing")
        kinds = kind if isinstance(kind, tuple) else (kind,)
        value = obj[key]
        if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
            names = " or ".join(k.__name__ for k in kinds)
            raise BaselineError(f"{where}: field {key!r}: {value!r} is not {names}")
    return obj


def _at(where: str, function: Any, *args: Any) -> Any:
    """``function(*args)``, its BaselineError prefixed with ``where``."""
    try:
        return function(*args)
    except BaselineError as exc:
        raise BaselineError(f"{where}: {exc}") from None


def parse_baseline(data: Any, where: str) -> Baseline:
    """A Baseline from decoded JSON; BaselineError naming the file and field otherwise."""
    top = _fields(data, TOP_FIELDS, where)
    if top["format"] != FORMAT:
        raise BaselineError(f"{where}: format {top['format']!r} is not {FORMAT}")
    cells: dict[str, BaselineCell] = {}
    for ident, entry in top["cells"].items():
        w = f"{where}: cells[{ident!r}]"
        _fields(entry, CELL_FIELDS, w)
        metrics: dict[str, Stored] = {}
        for name, stored in entry["metrics"].items():
            wm = f"{w}.metrics[{name!r}]"
            _at(wm, check_metric, name)
            rule = _at(wm, parse_rule, _fields(stored, METRIC_FIELDS, wm)["rule"], name)
            metrics[name] = Stored(decode(name, stored["value"], f"{wm}.value"), rule)
        config = entry.get("config")
        info = entry["informational"]
        cells[ident] = BaselineCell(entry["label"], info, metrics, config if config else {})
    return Baseline(
        top["spec"], top["spec_sha256"], top["created"], top["commit"], top["versions"], cells
    )


def load_baseline(path: str | Path, spec_name: str | None = None) -> Baseline | None:
    """The baseline at ``path`` (None if there is no file); BaselineError if malformed or
    made for another spec."""
    p = Path(path)
    if not p.exists():
        return None
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise BaselineError(f"baseline {p}: cannot be read ({exc})") from None
    except json.JSONDecodeError as exc:
        raise BaselineError(f"baseline {p}: not valid JSON: {exc}") from None
    base = parse_baseline(data, f"baseline {p}")
    if spec_name is not None and base.spec != spec_name:
        raise BaselineError(f"baseline {p}: spec {base.spec!r} is not {spec_name!r}")
    return base


def baseline_json(
    measured: Mapping[str, BaselineCell], spec: str, spec_sha256: str, provenance: Mapping[str, Any]
) -> str:
    """The text of a baseline file (strict JSON, sorted keys) for the measured cells."""
    cells = {
        ident: {
            "label": c.label,
            "informational": c.informational,
            "config": dict(c.config),
            "metrics": {
                name: {"value": encode(s.value), "rule": s.rule.text}
                for name, s in sorted(c.metrics.items())
            },
        }
        for ident, c in sorted(measured.items())
    }
    data = {"format": FORMAT, "spec": spec, "spec_sha256": spec_sha256, **provenance}
    data["cells"] = cells
    return json.dumps(data, indent=1, sort_keys=True, allow_nan=False) + "\n"


# --- comparison ----------------------------------------------------------------------------
def same(a: float | str | None, b: float | str | None) -> bool:
    """Equal values (NaN equals NaN)."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


@dataclass(frozen=True)
class Row:
    """One (cell, metric) verdict. ``fails``: it makes the check exit 1."""

    cell: str
    label: str
    metric: str
    base: float | str | None
    now: float | str | None
    rule: str
    verdict: str
    informational: bool
    fails: bool


@dataclass(frozen=True)
class Comparison:
    """Every row of a check; ``new_cells``: the measured cells that have no baseline."""

    rows: tuple[Row, ...]
    new_cells: tuple[str, ...]

    @property
    def failed(self) -> bool:
        return any(r.fails for r in self.rows)

    def count(self, verdict: str) -> int:
        return sum(r.verdict == verdict and not r.informational for r in self.rows)

    def summary(self) -> str:
        words = ", ".join(f"{self.count(v)} {v}" for v in (OK, IMPROVED, REGRESSED, MISSING, NEW))
        info = sum(r.informational for r in self.rows)
        status = "FAILED" if self.failed else "passed"
        return f"check {status}: {words} ({info} informational rows not counted)"


def with_rules(
    cells: Mapping[str, BaselineCell],
    old: Baseline | None,
    fail_on: Mapping[str, RegressionRule],
) -> dict[str, BaselineCell]:
    """Measured cells whose metrics carry the rule to use: --fail-on, else the stored rule,
    else the default."""
    out = {}
    for ident, cell in cells.items():
        stored = old.cells[ident].metrics if old is not None and ident in old.cells else {}
        metrics = {}
        for name, s in cell.metrics.items():
            rule = fail_on.get(name) or (stored[name].rule if name in stored else None)
            metrics[name] = Stored(s.value, rule or default_rule(name, cell.informational))
        out[ident] = BaselineCell(cell.label, cell.informational, metrics, cell.config)
    return out


def _judge(name: str, old: Stored | None, now: Stored | None) -> tuple[str, str]:
    """(verdict, rule text) of one metric."""
    if old is not None and now is not None:
        return now.rule.judge(name, old.value, now.value), now.rule.text
    if old is not None:
        return MISSING, old.rule.text
    assert now is not None
    return NEW, now.rule.text


def compare(
    baseline: Baseline | None,
    measured: Mapping[str, BaselineCell],
    fail_on: Mapping[str, RegressionRule] | None = None,
) -> Comparison:
    """Judge every (cell, metric) of ``measured`` (cells by ``group/key``) and of
    ``baseline``. Rules: ``fail_on``, then the baseline's, then the defaults. A cell
    without a baseline is ``new`` and fails; a new metric of a baselined cell is ``new``
    and does not; a baselined value not measured (the cell failed) is ``missing``."""
    cells = with_rules(measured, baseline, fail_on or {})
    stored = dict(baseline.cells) if baseline is not None else {}
    rows: list[Row] = []
    for ident in list(cells) + [i for i in stored if i not in cells]:
        now_cell, old_cell = cells.get(ident), stored.get(ident)
        cell = now_cell or old_cell
        assert cell is not None
        olds = old_cell.metrics if old_cell else {}
        nows = now_cell.metrics if now_cell else {}
        for name in sorted(set(olds) | set(nows)):
            old, now = olds.get(name), nows.get(name)
            verdict, rule = _judge(name, old, now)
            unbased = verdict == NEW and old_cell is None  # fails, informational or not
            fails = unbased or (verdict in (REGRESSED, MISSING) and not cell.informational)
            base_value = old.value if old else None
            now_value = now.value if now else None
            rows.append(
                Row(
                    ident,
                    cell.label,
                    name,
                    base_value,
                    now_value,
                    rule,
                    verdict,
                    cell.informational,
                    fails,
                )
            )
    new_cells = tuple(ident for ident in cells if ident not in stored)
    return Comparison(tuple(rows), new_cells)
