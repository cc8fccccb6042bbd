"""`verlet-bench suite [SPEC.toml]`: run an experiment spec (default: the standard suite)."""

from __future__ import annotations

import argparse
import shlex

NAME = "suite"
HELP = (
    "Run an experiment spec (TOML; default: the standard comparison suite) into a results "
    "folder and write the report. Rerunning skips finished cells."
)
EXAMPLE = (
    "verlet-bench suite --out results/standard --workers 2\n"
    "         verlet-bench suite --scheduler tcp://10.0.0.5:8786 --out /shared/results/standard"
)
EXIT = (
    "0 done (failed cells are listed in failures.csv), 1 the report failed or, with "
    "--strict, a cell failed"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from verlet_bench.commands.run_cmd import add_common

    parser.add_argument(
        "spec", nargs="?", help="an experiment spec (default: experiments/specs/standard.toml)"
    )
    add_common(parser, "results/<spec name>")
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="send the cells to this Dask distributed scheduler (e.g. tcp://host:8786) "
        "instead of local processes; the results folder must be on a disk the workers share",
    )


def run(args: argparse.Namespace) -> int:
    from experiments.cluster import ClusterError
    from experiments.spec import STANDARD, SpecError, read_spec
    from verlet_bench.cli import UsageError
    from verlet_bench.commands.report_cmd import parse_formats
    from verlet_bench.commands.run_cmd import check_common, execute, warn_plugins
    from verlet_bench.json_output import wants_json
    from verlet_bench.preflight import check_scheduler, limits

    formats = parse_formats(args.format)
    try:
        spec, text = read_spec(args.spec or STANDARD, limits(args))
    except SpecError as exc:
        raise UsageError(str(exc)) from None
    out, workers = check_common(args, f"results/{spec.name}")
    warn_plugins()
    if args.scheduler is not None:
        check_scheduler(args.scheduler)  # before the results folder is made
    parts = ["verlet-bench", "suite"] + ([args.spec] if args.spec else [])
    parts += ["--out", str(out)]
    if args.scheduler:
        parts += ["--scheduler", args.scheduler]
    if args.workers is not None:
        parts += ["--workers", args.workers]
    if args.format is not None:
        parts += ["--format", args.format]
    command = " ".join(shlex.quote(p) for p in parts)
    try:
        return execute(
            spec,
            out,
            text,
            command,
            workers,
            args.quiet,
            not args.no_report,
            args.scheduler,
            args.strict,
            json_name=NAME if wants_json(args) else None,
            formats=formats,
        )
    except ClusterError as exc:
        raise UsageError(str(exc)) from None
