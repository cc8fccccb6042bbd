"""`verlet-bench report RESULTS_DIR [--out DIR]`: write the report of a results folder."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "report"
HELP = "write index.html, report.md and figures/ for a results folder"
EXAMPLE = "verlet-bench report results/standard --out /tmp/standard-report"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("results_dir", metavar="RESULTS_DIR", help="a results folder")
    parser.add_argument(
        "--out", metavar="DIR", default=None, help="write the report here (default: RESULTS_DIR)"
    )


def warn(line: str) -> None:
    """A problem of the results folder, on the terminal as well as in the pages."""
    print(f"verlet-bench: warning: {line}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    from verlet_bench.cli import UsageError
    from verlet_bench.preflight import check_writable

    root = Path(args.results_dir)
    if not root.is_dir():
        raise UsageError(f"RESULTS_DIR: {str(root)!r} is not a directory")
    if args.out is not None and Path(args.out).exists() and not Path(args.out).is_dir():
        raise UsageError(f"--out: {args.out!r} exists and is not a directory")
    target = Path(args.out) if args.out is not None else root
    check_writable(target, "--out" if args.out is not None else "RESULTS_DIR", ("figures",))

    from experiments.store import ResultsStore
    from reports import write_report
    from reports.load import ResultsError

    if ResultsStore(root).busy():
        raise UsageError(
            f"RESULTS_DIR: {str(root)!r} is being written by a verlet-bench run; its report "
            "follows when it finishes (or run this again then)"
        )

    try:
        index = write_report(root, args.out, warn=warn)
    except ResultsError as exc:
        raise UsageError(str(exc)) from None
    print(index)
    return 0
