"""`verlet-bench check [SPEC]`: run a regression spec and compare it with its baseline.

Exit status: 0 when every compared value holds (improvements included), 1 on a
regression, a missing value, or a cell without a baseline (the command that creates it is
printed), 2 on a usage error (unknown spec, malformed baseline, bad --fail-on rule).
``--update`` rewrites the baseline from this run and prints what changed. The rules and
defaults are in `experiments.regression_rules`; how to use it in CI: docs/CHECK.md.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import os
import shlex
import shutil
import tempfile
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

NAME = "check"
HELP = (
    "Run the regression spec (default: experiments/specs/regression.toml) and compare its "
    "accuracy metrics with the stored baseline; exit 1 on a regression."
)
EXAMPLE = "verlet-bench check --fail-on max_position_error:rel=0.01 --quiet"
SPECS = Path(__file__).resolve().parents[2] / "experiments" / "specs"  # beside verlet_bench
DEFAULT_SPEC = SPECS / "regression.toml"
COLUMNS = ("cell", "metric", "baseline", "now", "change", "verdict")
EXIT = "0 every value holds, 1 a regression, a missing value or a cell without a baseline"


class CheckError(ValueError):
    """A bad SPEC or --out; the message is one line naming it."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "spec",
        nargs="?",
        metavar="SPEC",
        help="a spec file or a name in experiments/specs (default: regression)",
    )
    parser.add_argument(
        "--baselines", metavar="DIR", help="baseline folder (default: experiments/baselines)"
    )
    add_fail_on(parser)
    parser.add_argument(
        "--update", action="store_true", help="rewrite the baseline from this run, show the diff"
    )
    parser.add_argument("--out", metavar="DIR", help="keep the results here (a new folder)")
    parser.add_argument("--workers", help="worker processes (default: the core count)")
    parser.add_argument("--quiet", action="store_true", help="only the rows that are not ok")
    from verlet_bench.json_output import add_json_flag

    add_json_flag(parser)


def add_fail_on(parser: argparse.ArgumentParser, more: str = "") -> None:
    """``--fail-on METRIC:RULE`` (repeatable, into ``args.fail_on``); ``more``: what else
    the command's rules take, appended to the help."""
    parser.add_argument(
        "--fail-on",
        dest="fail_on",
        action="append",
        default=[],
        metavar="METRIC:RULE",
        help="override a metric's rule: 5%%, rel=1e-9, abs=1e-12 or rank (repeatable)" + more,
    )


def resolve_spec(spec: str | Path | None) -> Path:
    """The spec file: a path, or a name in experiments/specs; CheckError naming it."""
    if spec is None:
        return DEFAULT_SPEC
    path = Path(spec)
    if path.is_file():
        return path
    named = SPECS / f"{spec}.toml"
    if named.is_file():
        return named
    known = ", ".join(sorted(p.stem for p in SPECS.glob("*.toml")))
    raise CheckError(f"SPEC: {str(spec)!r} is not a file nor a spec name ({known})")


# --- the check --------------------------------------------------------------------------
@dataclass(frozen=True)
class Outcome:
    """What a check did: exit status, the comparison (None for --update), printed lines."""

    status: int
    comparison: Any
    lines: tuple[str, ...]
    results: Path | None


def show(value: float | str | None) -> str:
    if value is None:
        return "-"
    return value if isinstance(value, str) else f"{value:.6g}"


def change(base: float | str | None, now: float | str | None) -> str:
    """Relative change (absolute when the baseline is 0), or ``old -> new``."""
    from experiments.regression import same

    if base is None or now is None:
        return "-"
    if same(base, now):
        return "0"
    if isinstance(base, float) and isinstance(now, float) and math.isfinite(base + now):
        return f"{100 * (now - base) / abs(base):+.3g}%" if base != 0 else f"{now - base:+.3g}"
    return f"{show(base)} -> {show(now)}"


def verdict_text(row: Any) -> str:
    """The verdict as shown: an informational row that is not ok says so."""
    return f"{row.verdict} (info)" if row.informational and row.verdict != "ok" else row.verdict


def table(rows: Iterable[Any], new_cells: Iterable[str] = ()) -> list[str]:
    """The comparison table, one line per `Row`, columns COLUMNS; a cell without a baseline
    (listed in ``new_cells``) gets one line."""
    rows = list(rows)
    unbased = set(new_cells)
    sizes: dict[str, int] = {}
    for r in rows:
        sizes[r.cell] = sizes.get(r.cell, 0) + 1
    body = []
    for r in rows:
        if r.cell not in unbased:
            cols = (show(r.base), show(r.now), change(r.base, r.now), verdict_text(r))
            body.append((r.label, r.metric, *cols))
        elif r.cell in sizes:
            body.append((r.label, f"({sizes.pop(r.cell)} metrics)", "-", "-", "-", r.verdict))
    widths = [max([len(c)] + [len(b[i]) for b in body]) for i, c in enumerate(COLUMNS)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return [fmt.format(*COLUMNS).rstrip()] + [fmt.format(*b).rstrip() for b in body]


def diff(old: Any, new: Mapping[str, Any]) -> list[tuple[str, str]]:
    """What an update changes: (kind, line) per (cell, metric), kind ``changed`` (the line
    says ``old -> new``, and any rule change), ``added`` or ``removed``."""
    from experiments.regression import same

    before = dict(old.cells) if old is not None else {}
    out = []
    for ident in sorted(set(before) | set(new)):
        a, b = before.get(ident), new.get(ident)
        label = (b or a).label
        am = a.metrics if a else {}
        bm = b.metrics if b else {}
        for name in sorted(set(am) | set(bm)):
            x, y = am.get(name), bm.get(name)
            if x is not None and y is not None:
                if same(x.value, y.value) and x.rule.text == y.rule.text:
                    continue
                kind, text = "changed", _changed(x.value, y.value)
                if x.rule.text != y.rule.text:
                    text += f" (rule {x.rule.text} -> {y.rule.text})"
            elif x is not None:
                kind, text = "removed", f"removed (was {show(x.value)})"
            else:
                kind, text = "added", f"added {show(y.value)} ({y.rule.text})"
            out.append((kind, f"{label}  {name}: {text}"))
    return out


def _changed(old: float | str, new: float | str) -> str:
    """``old -> new`` at 6 digits, or at full precision when those would look equal (a
    last-bit change, such as another CPU's libm gives a chaotic cell)."""
    if show(old) == show(new) and isinstance(old, float) and isinstance(new, float):
        return f"{old!r} -> {new!r}"
    return f"{show(old)} -> {show(new)}"


def _command(spec: str | Path | None, baselines: str | Path | None, extra: list[str]) -> str:
    parts = ["verlet-bench", "check"] + ([str(spec)] if spec is not None else [])
    parts += ["--baselines", str(baselines)] if baselines is not None else []
    return " ".join(shlex.quote(p) for p in parts + extra)


def check(
    spec: str | Path | None = None,
    baselines: str | Path | None = None,
    fail_on: Iterable[str] = (),
    *,
    update: bool = False,
    out: str | Path | None = None,
    workers: int | None = None,
    quiet: bool = False,
    echo: Callable[[str], None] = print,
) -> Outcome:
    """Run ``spec`` and compare it with (or, with ``update``, write) its baseline.

    Raises CheckError, SpecError or BaselineError (one line) for a usage error, before
    anything runs; every check runs the solver afresh in a new results folder (``out``,
    kept, or a temporary one). ``echo`` gets each line printed.
    """
    from experiments import regression as rg
    from experiments.regression_rules import parse_fail_on
    from experiments.spec import read_spec

    path = resolve_spec(spec)
    the_spec, text = read_spec(path)
    rules = parse_fail_on(fail_on)
    if baselines is not None and Path(baselines).exists() and not Path(baselines).is_dir():
        raise CheckError(f"--baselines: {str(baselines)!r} is not a folder")
    if out is not None and Path(out).exists():
        if not Path(out).is_dir() or any(Path(out).iterdir()):
            raise CheckError(f"--out: {str(out)!r} exists and is not an empty folder")
    target = rg.baseline_path(the_spec.name, baselines)
    _writable(target, out, update)
    lines: list[str] = []

    def say(line: str) -> None:
        lines.append(line)
        echo(line)

    try:
        old = rg.load_baseline(target, the_spec.name)
    except rg.BaselineError as exc:
        if not update:
            raise
        say(f"replacing an unreadable baseline ({exc})")
        old = None
    command = _command(spec, baselines, ["--update"] if update else [])
    cells, failed = _run(the_spec, text, command, out, workers, quiet, say)
    kept = Path(out) if out is not None else None
    digest = hashlib.sha256(text.encode()).hexdigest()
    for ident, reason in sorted(failed.items()):
        say(f"{ident}: {reason}")
    if update:
        status = _update(target, old, cells, failed, rules, the_spec.name, digest, command, say)
        return Outcome(status, None, tuple(lines), kept)
    comparison = rg.compare(old, cells, rules)
    shown = [r for r in comparison.rows if r.verdict != rg.OK] if quiet else comparison.rows
    if shown:
        for line in table(shown, comparison.new_cells):
            say(line)
    if old is not None and old.spec_sha256 != digest:
        say(f"note: {path.name} changed since the baseline was made (commit {old.commit})")
    fix = _command(spec, baselines, ["--update"])
    if comparison.new_cells:
        say(f"no baseline for {len(comparison.new_cells)} cells; create it with: {fix}")
    stale = [i for i in (old.cells if old is not None else {}) if i not in cells | failed]
    if stale:
        say(
            f"{len(stale)} baseline cells are no longer in the spec (missing); "
            f"drop them with: {fix}"
        )
    say(comparison.summary())
    return Outcome(1 if comparison.failed else 0, comparison, tuple(lines), kept)


def _writable(target: Path, out: str | Path | None, update: bool) -> None:
    """CheckError unless --out and, with ``update``, the baseline's folder can be written."""
    from verlet_bench.cli import UsageError
    from verlet_bench.preflight import check_writable

    try:
        if update:
            check_writable(target.parent, "--baselines")
            if target.exists() and not os.access(target, os.W_OK):
                raise CheckError(f"--baselines: {str(target)!r} is not writable")
        if out is not None:
            check_writable(Path(out), "--out")
    except UsageError as exc:
        raise CheckError(str(exc)) from None


def _run(
    spec: Any,
    text: str,
    command: str,
    out: str | Path | None,
    workers: int | None,
    quiet: bool,
    say: Callable[[str], None],
) -> tuple[dict[str, Any], dict[str, str]]:
    """Run every cell of ``spec`` into ``out`` (or a temporary folder, removed after);
    the measured cells and failed cells of `experiments.regression.measured_cells`."""
    from experiments import regression as rg
    from verlet_bench.commands.run_cmd import run_spec

    root = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="verlet-bench-check-"))
    try:
        summary = run_spec(spec, root, text, command, workers, quiet)
        if not quiet:
            say(f"{spec.name}: {summary.line()}")
        return rg.measured_cells(root)
    finally:
        if out is None:
            shutil.rmtree(root, ignore_errors=True)


def _update(
    target: Path,
    old: Any,
    cells: dict[str, Any],
    failed: dict[str, str],
    rules: Mapping[str, Any],
    spec_name: str,
    digest: str,
    command: str,
    say: Callable[[str], None],
) -> int:
    """Write the baseline file from ``cells`` and say what changed; 1 (nothing written)
    when a cell failed."""
    from experiments import regression as rg
    from experiments.store import cpu_name, git_commit, versions

    if failed:
        say(f"--update: {len(failed)} cells failed; baseline {target} not written")
        return 1
    new = rg.with_rules(cells, old, rules)
    provenance = {
        "created": _now(),
        "commit": git_commit(),
        "versions": versions(),
        "cpu": cpu_name(),
        "command": command,
    }
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(rg.baseline_json(new, spec_name, digest, provenance))
    changes = diff(old, new)
    for _, line in changes:
        say(line)
    values = sum(len(c.metrics) for c in new.values())
    kinds = [k for k, _ in changes]
    counts = ", ".join(f"{kinds.count(k)} {k}" for k in ("changed", "added", "removed"))
    say(f"baseline {target}: {len(new)} cells, {values} values; {counts}")
    return 0


def _now() -> str:
    import datetime

    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def check_document(outcome: Outcome) -> dict[str, Any]:
    """The ``--json`` document of `check` (docs/JSON.md): one object per compared (cell,
    metric) with the baseline and measured values, the rule and the verdict; the cells
    without a baseline; the printed lines (the summary last)."""
    from verlet_bench.json_output import document

    rows = []
    if outcome.comparison is not None:
        for r in outcome.comparison.rows:
            rows.append(
                {
                    "cell": r.cell,
                    "label": r.label,
                    "metric": r.metric,
                    "baseline": r.base,
                    "now": r.now,
                    "change": change(r.base, r.now),
                    "rule": r.rule,
                    "verdict": r.verdict,
                    "informational": r.informational,
                    "fails": r.fails,
                }
            )
    new_cells = outcome.comparison.new_cells if outcome.comparison is not None else ()
    return document(
        NAME,
        outcome.status,
        updated=outcome.comparison is None,
        rows=rows,
        new_cells=new_cells,
        results=outcome.results,
        lines=outcome.lines,
    )


def run(args: argparse.Namespace) -> int:
    import sys

    from experiments.regression import BaselineError
    from experiments.spec import SpecError
    from verlet_bench.cli import UsageError
    from verlet_bench.commands.run_cmd import parse_workers
    from verlet_bench.json_output import emit, wants_json

    workers = parse_workers(args.workers)
    as_json = wants_json(args)
    try:
        outcome = check(
            args.spec,
            args.baselines,
            args.fail_on,
            update=args.update,
            out=args.out,
            workers=workers,
            quiet=args.quiet,
            echo=(lambda line: print(line, file=sys.stderr)) if as_json else print,
        )
    except (CheckError, SpecError, BaselineError) as exc:
        raise UsageError(str(exc)) from None
    if as_json:
        emit(check_document(outcome))
    return outcome.status
