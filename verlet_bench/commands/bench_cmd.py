"""`verlet-bench bench`: projection kernels, wall time per simulated second and cost at
equal accuracy on a pinned rope (and cost at equal accuracy on the cloth), printed as
tables and written as JSON; with ``--markdown BENCH_JSON``, no run: docs/BENCH.md's text
from a written bench.json."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "bench"
HELP = (
    "Benchmark the rope: ns per constraint-iteration of each projection, wall seconds per "
    "simulated second of every built-in engine (plug-ins are not benched), and each one's "
    "cheapest configuration at equal "
    "accuracy (max strain < 1 %, 1-second position error < 1 cm); then the same search on "
    "the cloth (planar nets of 10x10, 30x30 and 100x100 particles)."
)
EXAMPLE = "verlet-bench bench --quick --json bench.json"
# docs/BENCH.md is this command's output, never edited by hand
MARKDOWN_EXAMPLE = "verlet-bench bench --markdown bench.json > docs/BENCH.md"
MIN_REPEATS = 5
# one repeat of the 1000-link timing tables is about 190 s (measured): 101 are 5 hours
MAX_REPEATS = 101


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--quick",
        action="store_true",
        help="10 and 100 links and the 10x10 cloth only, a coarse search grid and a small "
        "search budget",
    )
    parser.add_argument(
        "--json",
        metavar="FILE",
        help="JSON output file (default: bench.json in --out or cwd); '-' prints it on stdout "
        "(the text then goes to stderr; docs/JSON.md)",
    )
    parser.add_argument("--out", help="folder for bench.json (default: the current folder)")
    parser.add_argument(
        "--repeats",
        help=f"repeats of the timing tables at every size (default 11 and 3 at 1000 links, "
        f"--quick 7; {MIN_REPEATS} to {MAX_REPEATS})",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    parser.add_argument(
        "--markdown",
        metavar="BENCH_JSON",
        help=f"run nothing: print docs/BENCH.md from a bench.json ({MARKDOWN_EXAMPLE})",
    )


def _repeats(value: str | None) -> int | None:
    """The --repeats value, None when not given (the configuration's own)."""
    from verlet_bench.cli import UsageError

    if value is None:
        return None
    try:
        repeats = int(value)
    except ValueError:
        raise UsageError(f"--repeats: {value!r} is not an integer") from None
    if repeats < MIN_REPEATS:
        raise UsageError(f"--repeats: {value!r} must be at least {MIN_REPEATS} (medians of >= 5)")
    if repeats > MAX_REPEATS:
        raise UsageError(
            f"--repeats: {value!r} must be at most {MAX_REPEATS} (each repeat of the full "
            "bench's timing tables takes minutes)"
        )
    return repeats


def json_path(args: argparse.Namespace) -> Path:
    """Where the JSON goes; UsageError for a folder that is a file, or one that cannot
    take a file (the bench writes its JSON after the whole run: a bad path fails first)."""
    from verlet_bench.cli import UsageError

    if args.json is not None:
        path = Path(args.json)
        if path.is_dir():
            raise UsageError(f"--json: {args.json!r} is a folder, not a file")
        _probe_folder(path.absolute().parent, "--json")
        return path
    out = Path(args.out or ".")
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: {args.out!r} exists and is not a folder")
    _probe_folder(out.absolute(), "--out")
    return out / "bench.json"


def _probe_folder(folder: Path, option: str) -> None:
    """UsageError unless a file can be made in ``folder`` (one is made and removed), or,
    where it does not exist yet, its nearest existing parent is a writable folder."""
    import tempfile

    from verlet_bench.cli import UsageError
    from verlet_bench.preflight import check_writable

    check_writable(folder, option)
    if folder.is_dir():
        try:
            with tempfile.NamedTemporaryFile(dir=folder, prefix=".probe-"):
                pass
        except OSError as exc:
            raise UsageError(
                f"{option}: {str(folder)!r} cannot take a file ({exc.strerror or exc})"
            ) from None


def read_result(value: str) -> dict:
    """The bench result in the JSON file ``value``; UsageError naming --markdown if it is
    missing or not a bench.json."""
    import json

    from verlet_bench.cli import UsageError

    path = Path(value)
    if not path.is_file():
        raise UsageError(f"--markdown: {value!r} is not a file")
    try:
        result = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise UsageError(f"--markdown: {value!r} is not JSON ({err})") from None
    if not isinstance(result, dict):
        raise UsageError(f"--markdown: {value!r} is not a bench.json (not a JSON object)")
    for key in ("machine", "config", "kernels", "speed", "accuracy", "goals"):
        if key not in result:
            raise UsageError(f"--markdown: {value!r} is not a bench.json (no {key!r} field)")
    return result


def run(args: argparse.Namespace) -> int:
    import json
    from dataclasses import replace

    from experiments import bench
    from experiments.bench_config import QUICK, BenchConfig
    from experiments.bench_text import report
    from experiments.store import atomic_write

    if args.markdown is not None:
        from experiments.bench_doc import markdown
        from verlet_bench.cli import UsageError

        if args.json is not None:
            raise UsageError("--json: --markdown runs nothing and prints Markdown; drop one")

        result = read_result(args.markdown)
        try:
            text = markdown(result)
        except (KeyError, TypeError, ValueError, IndexError) as err:  # a field mistyped or cut
            raise UsageError(
                f"--markdown: {args.markdown!r} is not a bench.json this version can read "
                f"({type(err).__name__}: {err})"
            ) from None
        print(text, end="")
        return 0
    repeats = _repeats(args.repeats)
    path = None if args.json == "-" else json_path(args)  # None: the result on stdout
    cfg = QUICK if args.quick else BenchConfig()
    if repeats is not None:
        cfg = replace(cfg, repeats=repeats, link_repeats=())

    def log(text: str) -> None:
        if not args.quiet:
            print(f"bench: {text}", file=sys.stderr, flush=True)

    result = bench.run_bench(cfg, log)
    result["command"] = (
        "verlet-bench bench"
        + " --quick" * args.quick
        + (f" --repeats {repeats}" if repeats is not None else "")
    )
    if path is None:
        from verlet_bench.json_output import document, emit

        print(report(result), file=sys.stderr)
        fields = {k: v for k, v in result.items() if k != "command"}
        emit(document(NAME, 0, argv=result["command"], **fields))
        return 0
    print(report(result))
    path.parent.mkdir(parents=True, exist_ok=True)
    data = (json.dumps(result, indent=2, default=float) + "\n").encode()
    atomic_write(path, lambda fh: fh.write(data), ".json")  # a kill leaves no half file
    print(f"json: {path}")
    return 0
