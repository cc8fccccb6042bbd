"""The tolerance rules of the regression check (`experiments.regression`): their text form,
which way each metric is worse, and the defaults.

Rules (text form, as in ``--fail-on METRIC:RULE``): ``5%`` (no worse than 5 % of the
baseline), ``rel=1e-9`` (no worse than 1e-9 of |baseline|), ``abs=1e-12`` (no worse than
1e-12 in the metric's unit), ``rank`` (stability: stable < stretched < exploded). A change
beyond the tolerance in the good direction is ``improved``, not a failure.

Which way is worse: errors, strain, drift and energy error when larger in magnitude;
predictability_horizon, observed_order and blew_up_at (NaN = never) when smaller;
energy_left_1s either way; a NaN where the baseline had a number is worse. Timing metrics
(wall_per_sim_second, realtime_factor) are never in a baseline nor compared by the check;
`verlet-bench compare` (experiments.comparison) judges wall_per_sim_second on its spread.

Defaults: verlet cells ``rel=1e-9`` (their metrics are bit-identical across runs on one
machine), plus an absolute floor for the errors scored against a truth (DEFAULTS: the
truth's own reproducibility), stability ``rank``; other engines' cells are informational
(rule ``5%``, reported, never failing). ``rel=F,abs=A`` combines both: A + F |baseline|.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from dataclasses import dataclass

from experiments.store import TIMING_METRICS as TIMING

DEFAULT_RULE = "rel=1e-9"
# Errors against an exact-engine truth: the truth itself is reproducible only to ~1e-9 m
# (DOP853 at rtol = atol = 1e-12 under another step sequence, tests/reference/test_exact.py),
# and an error metric moves by at most as much as its truth does. observed_order: 1e-9 m
# on the smallest ladder error (2.5e-4 m, shake at dt = 1/240) tilts a 3-point slope over
# a factor 4 in dt by at most 1e-9 / (2.5e-4 ln 2) = 6e-6. truth_distance (the converged
# verlet reference's distance from the DAE truth) moves with the truth the same way.
TRUTH_ERROR_RULE = "rel=1e-9,abs=1e-9"
DEFAULTS = {
    "max_position_error": TRUTH_ERROR_RULE,
    "rms_position_error": TRUTH_ERROR_RULE,
    "final_position_error": TRUTH_ERROR_RULE,
    "truth_distance": TRUTH_ERROR_RULE,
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
    "truth_distance": LOWER,
    "wall_per_sim_second": LOWER,  # timings: judged only by `verlet-bench compare`
    "realtime_factor": HIGHER,
}
OK, IMPROVED, REGRESSED, MISSING, NEW = "ok", "improved", "REGRESSED", "missing", "new"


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
