"""`verlet-bench bench`: projection kernels, wall time per simulated second and cost at
equal accuracy on a pinned rope, printed as tables and written as JSON."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "bench"
HELP = (
    "Benchmark the rope: ns per constraint-iteration of each projection, wall seconds per "
    "simulated second of every engine, and each engine's cheapest configuration at equal "
    "accuracy (max strain < 1 %, 1-second position error < 1 cm)."
)
EXAMPLE = "verlet-bench bench --quick --json bench.json"
MIN_REPEATS = 5


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--quick",
        action="store_true",
        help="10 and 100 links only, a coarse search grid and a small search budget",
    )
    parser.add_argument("--json", help="JSON output file (default: bench.json in --out or cwd)")
    parser.add_argument("--out", help="folder for bench.json (default: the current folder)")
    parser.add_argument(
        "--repeats", help=f"repeats per timing, median taken (default {MIN_REPEATS}, min 5)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def _repeats(value: str | None) -> int:
    from verlet_bench.cli import UsageError

    if value is None:
        return MIN_REPEATS
    try:
        repeats = int(value)
    except ValueError:
        raise UsageError(f"--repeats: {value!r} is not an integer") from None
    if repeats < MIN_REPEATS:
        raise UsageError(f"--repeats: {value!r} must be at least {MIN_REPEATS} (medians of >= 5)")
    return repeats


def json_path(args: argparse.Namespace) -> Path:
    """Where the JSON goes; UsageError for a folder that is a file."""
    from verlet_bench.cli import UsageError

    if args.json is not None:
        path = Path(args.json)
        if path.is_dir():
            raise UsageError(f"--json: {args.json!r} is a folder, not a file")
        return path
    out = Path(args.out or ".")
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: {args.out!r} exists and is not a folder")
    return out / "bench.json"


def run(args: argparse.Namespace) -> int:
    import json
    from dataclasses import replace

    from experiments import bench
    from experiments.bench_text import goals, report

    repeats = _repeats(args.repeats)
    path = json_path(args)
    cfg = replace(bench.QUICK if args.quick else bench.BenchConfig(), repeats=repeats)

    def log(text: str) -> None:
        if not args.quiet:
            print(f"bench: {text}", file=sys.stderr, flush=True)

    result = bench.run_bench(cfg, log)
    result["goals"] = goals(result)
    result["command"] = "verlet-bench bench" + " --quick" * args.quick
    print(report(result))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2, default=float) + "\n")
    print(f"json: {path}")
    return 0
