"""The `verlet-bench` command line: one module per subcommand in verlet_bench.commands.

Each command module defines NAME, HELP, EXAMPLE, ``add_arguments(parser)`` and
``run(args) -> int``, and may define EXIT (its exit statuses other than EXIT_USAGE's, shown
in its ``--help`` with EXIT_USAGE); it imports heavy packages (numba, engines) inside ``run`` only,
so ``verlet-bench --help`` answers fast.
"""

from __future__ import annotations

import argparse
import atexit
import gc
import importlib
import signal
import sys
import textwrap

from verlet_bench.errors import UsageError  # re-exported: the commands raise it

COMMANDS = ("list", "run", "suite", "report", "check", "compare", "bench")
EXIT_USAGE = (
    "2 a user error (one line naming the option or field; nothing written), 130 interrupted "
    "(Ctrl-C), 143 terminated (SIGTERM)"
)
RESUMING = ("run", "suite")  # commands whose interrupted run keeps its finished cells
RESUME_NOTE = ": finished cells kept, rerun to resume"


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Fills ``{max_cells}``-style placeholders of help texts with the defaults of
    `experiments.spec.Limits`, imported only when a help text is shown."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = super()._get_help_string(action) or ""
        if "{max_" in text:
            from verlet_bench.preflight import limit_defaults

            text = text.format(**limit_defaults())
        return text


class _ParseError(SystemExit):
    """argparse's own usage error (exit 2), with its message for a ``--json`` document."""

    def __init__(self, message: str) -> None:
        super().__init__(2)
        self.message = message


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        print(f"verlet-bench: error: {message}", file=sys.stderr)
        raise _ParseError(message)


def _load(name: str):  # type: ignore[no-untyped-def]
    try:
        return importlib.import_module(f"verlet_bench.commands.{name}_cmd")
    except ModuleNotFoundError as exc:
        if exc.name == f"verlet_bench.commands.{name}_cmd":
            return None
        raise


def _version() -> str:
    """The installed distribution's version (pyproject.toml's), or "unknown" when the
    package runs from a source tree without being installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("verlet-bench")
    except PackageNotFoundError:
        return "unknown"


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="verlet-bench",
        description="Validate and compare position-based (Verlet) physics against "
        "pymunk, pybullet, MuJoCo and exact solutions.",
        epilog="example: verlet-bench run pendulum --set amplitude=60 --dt 1/240",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        mod = _load(name)
        if mod is None:
            continue
        p = sub.add_parser(
            mod.NAME,
            help=mod.HELP.replace("%", "%%"),  # argparse %-formats help strings
            description=mod.HELP,
            epilog=f"example: {mod.EXAMPLE}\n\n"
            + textwrap.fill(
                f"exit status: {getattr(mod, 'EXIT', '0 done')}, {EXIT_USAGE}"
                + (RESUME_NOTE if mod.NAME in RESUMING else ""),
                width=88,
                subsequent_indent="  ",
            ),
            formatter_class=_Formatter,
        )
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM (from `timeout`, a batch scheduler, `docker stop`): handled as Ctrl-C is,
    so the tables are written and the run can be resumed."""


def _terminate(signum: int, frame: object) -> None:
    raise Terminated


# what an interrupted command leaves behind, where it writes anything
_KEPT = {
    "run": "; finished cells are kept, rerun to resume",
    "suite": "; finished cells are kept, rerun to resume",
    "check": "; the check did not finish, no verdict (rerun it: a check starts afresh)",
    "bench": "; nothing written (the bench writes its JSON at the end of a run)",
}


def main(argv: list[str] | None = None) -> int:
    if argv is None:  # the program itself (not a call from Python): its exit is the process's
        # every object frozen out of the collector before the interpreter's teardown, whose
        # collections otherwise scan what the engines' libraries left (2 s after Newton)
        atexit.register(gc.freeze)
    parser = build_parser()
    given = sys.argv[1:] if argv is None else list(argv)
    try:
        args = parser.parse_args(given)
    except _ParseError as exc:  # under --json, the error is a document too
        if any(a == "--json" or a.startswith("--json=") for a in given):
            from verlet_bench.json_output import document, emit

            command = next((a for a in given if a in COMMANDS), "")
            emit(document(command, 2, error=exc.message))
        raise
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return int(args._run(args) or 0)
    except UsageError as exc:
        print(f"verlet-bench: error: {exc}", file=sys.stderr)
        from verlet_bench.json_output import document, emit, wants_json

        if wants_json(args):
            emit(document(args.command, 2, error=str(exc)))
        return 2
    except BrokenPipeError:  # e.g. `verlet-bench list | head`
        sys.stderr.close()
        return 0
    except OSError as exc:  # a file-system fault the checks up front could not foresee
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"verlet-bench: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        name = "terminated" if isinstance(exc, Terminated) else "interrupted"
        print(f"verlet-bench: {name}{_KEPT.get(args.command, '')}", file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    # Run through the importable module, so that commands raising
    # verlet_bench.cli.UsageError are caught by the same class (not __main__'s copy).
    from verlet_bench.cli import main as entry

    sys.exit(entry())
