"""Regression checks of accuracy metrics against a stored baseline (`verlet-bench check`).

A baseline file ``experiments/baselines/<spec name>.json`` holds, for each cell of a
regression spec (keyed ``<group>/<cell key>``, see docs/RESULTS.md) and each accuracy
metric, the stored value and the tolerance rule, plus the package versions, CPU and git
commit that produced it. `measured_cells` reads a results folder's metrics.csv into cells
and `compare` judges them against it, one `Row` per (cell, metric), in the manner of
pytest-benchmark's ``RegressionCheck`` and asv's ``compare``, for accuracy instead of speed.

The rules (their text form, which way each metric is worse, the defaults) are in
`experiments.regression_rules`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from experiments.regression_rules import (
    IMPROVED,
    MISSING,
    NEW,
    OK,
    RANKS,
    REGRESSED,
    TIMING,
    BaselineError,
    RegressionRule,
    check_metric,
    default_rule,
    parse_rule,
)
from experiments.store import row_value

FORMAT = 1
BASELINES = Path(__file__).resolve().parent / "baselines"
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
    for ident, cell in base.cells.items():
        check_config(cell.config, f"baseline {p}: cells[{ident!r}].config")
    return base


def check_config(config: Mapping[str, Any], where: str) -> None:
    """BaselineError unless ``config`` (a baseline cell's, possibly empty) names a known
    scenario with valid parameters, a registered engine and settings that engine has."""
    from experiments.scenarios import ScenarioError, check_params
    from reference import EngineError, get_engine, validate_settings
    from reference.registry import engine_problem

    if not config:
        return
    scenario, engine = config.get("scenario"), config.get("engine")
    try:
        check_params(str(scenario), dict(config.get("params") or {}))
    except ScenarioError as exc:
        raise BaselineError(f"{where}.scenario: {exc}") from None
    problem = engine_problem(engine) if isinstance(engine, str) else f"{engine!r} is unknown"
    if problem is not None:
        raise BaselineError(f"{where}.engine: {problem}")
    try:
        spec = get_engine(engine).settings_spec
    except EngineError:
        return  # an engine that cannot be imported: its cells fail and show as missing
    try:
        validate_settings(engine, spec, dict(config.get("settings") or {}))
    except EngineError as exc:
        raise BaselineError(f"{where}.settings: {exc}") from None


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


# --- a results folder as measured cells ---------------------------------------------------
def _dt_text(dt: str) -> str:
    from fractions import Fraction

    if not dt:
        return "dt ladder"
    value = float(dt)
    frac = Fraction(value).limit_denominator(1_000_000)
    if frac.numerator == 1 and abs(float(frac) - value) <= 1e-12 * value:
        return f"dt=1/{frac.denominator}"
    return f"dt={value:g}"


def cell_label(row: Mapping[str, str], defaults: Callable[[str], Mapping[str, Any]]) -> str:
    """A readable cell name: group, scenario (non-default parameters), engine:method,
    non-default settings, dt, duration."""
    from experiments.scenarios import check_params

    base = check_params(row["scenario"], {})
    params = json.loads(row["params"])
    changed = [f"{k}={v:g}" for k, v in sorted(params.items()) if base.get(k) != v]
    scen = row["scenario"] + (f"({','.join(changed)})" if changed else "")
    engine = row["engine"] + (f":{row['method']}" if row["method"] else "")
    extra = ["reference"] if row["role"] == "reference" else []
    if row["role"] != "reference":
        settings, spec = json.loads(row["settings"]), defaults(row["engine"])
        extra = [
            f"{k}={v}" for k, v in sorted(settings.items()) if k != "method" and spec.get(k) != v
        ]
    duration = f"{float(row['duration']):g}s"
    return " ".join([f"{row['group']}:", scen, engine, *extra, _dt_text(row["dt"]), duration])


def measured_cells(root: Path) -> tuple[dict[str, Any], dict[str, str]]:
    """(cells by ``group/key`` as `BaselineCell`s without rules, failed cells' reasons) of
    a results folder: runs and references, every compared metric."""
    import csv

    from reference import EngineError, get_engine

    def defaults(engine: str) -> dict[str, Any]:
        try:
            return {k: s.default for k, s in get_engine(engine).settings_spec.items()}
        except EngineError:
            return {}

    placeholder = parse_rule("rel=0")  # the rules are filled in by `with_rules`
    heads: dict[str, tuple[str, bool, dict[str, Any]]] = {}
    values: dict[str, dict[str, Stored]] = {}
    with open(root / "metrics.csv", newline="") as fh:
        for row in csv.DictReader(fh):
            if row["role"] not in ("run", "reference") or row["metric"] in TIMING:
                continue
            ident = f"{row['group']}/{row['cell']}"
            if ident not in heads:
                config: dict[str, Any] = {k: row[k] for k in ("scenario", "engine", "role")}
                config.update({k: float(row[k]) if row[k] else None for k in ("dt", "duration")})
                config["params"] = json.loads(row["params"])
                config["settings"] = json.loads(row["settings"])
                heads[ident] = (cell_label(row, defaults), row["engine"] != "verlet", config)
                values[ident] = {}
            value = row_value(row)
            values[ident][row["metric"]] = Stored(value, placeholder)
    cells = {i: BaselineCell(lab, info, values[i], cfg) for i, (lab, info, cfg) in heads.items()}
    failed = {}
    with open(root / "failures.csv", newline="") as fh:
        for row in csv.DictReader(fh):
            if row["kind"] != "unsupported":
                failed[f"{row['group']}/{row['cell']}"] = f"{row['kind']}: {row['reason']}"
    return cells, failed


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
