"""`verlet-bench compare A B`: two results folders side by side, cell by cell.

Prints the regressions first, then timings beyond the noise, improvements, what is unchanged,
cells only in one folder and the two manifests' provenance; ``--out DIR`` also writes
compare.md and compare.html there (nothing is written without it); ``--json`` prints the
result as JSON instead (docs/COMPARE.md). The comparison is `experiments.comparison`; the
rules are the regression check's (`experiments.regression_rules`).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from verlet_bench.commands.check_cmd import add_fail_on
from verlet_bench.json_output import add_json_flag

if TYPE_CHECKING:
    from experiments.comparison import Result

NAME = "compare"
HELP = (
    "Compare two results folders (A, then B) cell by cell: each metric's two values, B/A and "
    "a verdict by the regression rules; timings against the spread of their repeats; exit 1 "
    "when B regressed."
)
EXAMPLE = "verlet-bench compare results/main results/branch --out results/compare"
EXIT = (
    "0 no regression, 1 a value worse than its rule or a cell that failed in B (timings only "
    "with --fail-on wall_per_sim_second:RULE)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("a", metavar="A", help="the results folder to compare against (before)")
    parser.add_argument("b", metavar="B", help="the results folder judged (after)")
    add_fail_on(parser, "; wall_per_sim_second:RULE makes a slower timing fail")
    parser.add_argument(
        "--out", metavar="DIR", help="write compare.md and compare.html here (default: print only)"
    )
    add_json_flag(parser)  # the fields: docs/COMPARE.md, "--json"
    parser.add_argument(
        "--all", action="store_true", help="also list the values and timings that are the same"
    )
    parser.add_argument(
        "--judge",
        metavar="ENGINES",
        default="verlet",
        help="comma-separated engines whose cells can fail the comparison, or 'all' (default: "
        "verlet; the others are informational: shown, never failing)",
    )


def terminal_lines(result: Result, everything: bool = False) -> list[str]:
    """What the terminal shows: the regressions first, the summary line last; with
    ``everything``, also every unchanged value and every timing."""
    from experiments.comparison import TIMED
    from experiments.regression_rules import OK
    from reports import compare_sections as cs

    lines: list[str] = []
    for section in cs.all_sections(result):
        if section.key == "provenance":
            rows = [r[:3] for r in section.rows if r[3] or not r[0].startswith("versions.")]
            lines += ["", f"{section.title}, versions where they differ:"]
            lines += cs.text_table(section.columns[:3], rows)
            continue
        lines += ["", f"{section.title}:"]
        lines += cs.text_table(section.columns, section.rows) if section.rows else [section.empty]
        if section.key == "improvements":
            lines += ["", cs.unchanged_line(result)]
    if everything:
        same = [cs.metric_row(r) for r in result.rows if r.verdict == OK]
        lines += ["", "Values the same within their rule:"]
        lines += cs.text_table(cs.METRIC_COLUMNS, same)
        lines += ["", f"Every timing ({TIMED}):"]
        lines += cs.text_table(cs.TIMING_COLUMNS, [cs.timing_row(t) for t in result.timings])
    lines += [""] + [f"warning: {w}" for w in result.warnings]
    lines.append(result.summary())
    return lines[1:]


def command_line(args: argparse.Namespace) -> str:
    """The command as a user would type it (the pages' footer)."""
    parts = ["verlet-bench", "compare", args.a, args.b]
    parts += [f"--fail-on={item}" for item in args.fail_on]
    parts += ["--out", args.out] if args.out else []
    parts += ["--judge", args.judge] if args.judge != "verlet" else []
    return " ".join(shlex.quote(str(p)) for p in parts)


def judge_names(text: str) -> tuple[str, ...] | None:
    """The --judge engines (None for 'all'); UsageError for an empty list."""
    from verlet_bench.cli import UsageError

    if text.strip() == "all":
        return None
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise UsageError(f"--judge: {text!r} names no engine (or 'all')")
    return names


def run(args: argparse.Namespace) -> int:
    from experiments.comparison import CompareError, compare_folders, open_folder, to_json
    from reports.compare_pages import check_out, write_pages
    from reports.load import ReportError
    from verlet_bench.cli import UsageError
    from verlet_bench.preflight import check_writable

    out = Path(args.out) if args.out else None
    try:
        a, b = open_folder(args.a, "A"), open_folder(args.b, "B")
        if out is not None:
            check_writable(out, "--out")
            check_out(out)
        result = compare_folders(a, b, args.fail_on, judge_names(args.judge))
    except (CompareError, ReportError) as exc:
        raise UsageError(str(exc)) from None
    command = command_line(args)
    written = None
    if out is not None:  # first: a fault there is a usage error, before any output
        try:
            written = write_pages(result, out, command)
        except OSError as exc:
            raise UsageError(f"--out: {str(out)!r}: {exc.strerror or exc}") from None
    if args.json:
        from verlet_bench.json_output import document, emit

        fields = {k: v for k, v in to_json(result).items() if k != "format"}
        emit(document(NAME, result.status, **fields))
    else:
        print("\n".join(terminal_lines(result, args.all)))
    if written is not None:
        md, page = written
        print(f"wrote {md} and {page}", file=sys.stderr if args.json else sys.stdout)
    return result.status
