"""`verlet-bench report RESULTS_DIR [--out DIR] [--format png,svg,pdf]`: write the report
of a results folder."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "report"
HELP = "write index.html, report.md and figures/ for a results folder"
EXAMPLE = "verlet-bench report results/standard --out /tmp/standard-report --format png,svg"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("results_dir", metavar="RESULTS_DIR", help="a results folder")
    parser.add_argument(
        "--out", metavar="DIR", default=None, help="write the report here (default: RESULTS_DIR)"
    )
    add_format_argument(parser)


def add_format_argument(parser: argparse.ArgumentParser) -> None:
    """--format (shared with `run` and `suite`)."""
    parser.add_argument(
        "--format",
        metavar="FORMATS",
        default=None,
        help="figure file formats, comma-separated, of png, svg, pdf (default: those of the "
        "folder's previous report, else png); the PNG is always written (the page shows it) "
        "and links the SVG / PDF beside it",
    )


def parse_formats(text: str | None) -> tuple[str, ...] | None:
    """The --format value as formats, png first (None when not given: the report keeps the
    formats it wrote before); UsageError naming --format and the value."""
    from verlet_bench.cli import UsageError

    if text is None:
        return None

    try:
        from reports.naming import FORMATS
    except ImportError:  # no report package: no figures will be written (run says so)
        return ("png",)

    names = [n.strip().lower() for n in text.split(",") if n.strip()]
    if not names:
        raise UsageError(f"--format: {text!r} names no format; valid: {', '.join(FORMATS)}")
    for n in names:
        if n not in FORMATS:
            raise UsageError(
                f"--format: {n!r} is not a figure format (in {text!r}); valid: {', '.join(FORMATS)}"
            )
    return tuple(f for f in FORMATS if f == "png" or f in names)


def warn(line: str) -> None:
    """A problem of the results folder, on the terminal as well as in the pages."""
    print(f"verlet-bench: warning: {line}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    from verlet_bench.cli import UsageError
    from verlet_bench.preflight import check_writable

    formats = parse_formats(args.format)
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
        index = write_report(root, args.out, warn=warn, formats=formats)
    except ResultsError as exc:
        raise UsageError(str(exc)) from None
    print(index)
    return 0
