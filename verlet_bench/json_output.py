"""``--json``: one JSON document on stdout instead of text, for scripts and CI.

Every document is an object with ``command`` (the subcommand), ``format`` (FORMAT, raised
when a field changes meaning) and ``exit_status`` (the process's). While a command runs
with ``--json`` its text output goes to stderr, so stdout holds the document alone. A usage
error prints its one line on stderr as always and the document ``{"command", "format",
"exit_status": 2, "error": line}`` on stdout. Numbers that JSON cannot hold are written as
``null`` (NaN: undefined) and the strings ``"inf"`` / ``"-inf"``. The fields of each
command: docs/JSON.md.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import sys
from collections.abc import Iterator, Mapping
from typing import Any, TextIO

FORMAT = 1
HELP = (
    "print one JSON document on stdout instead of text (fields: docs/JSON.md); the text "
    "goes to stderr"
)


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help=HELP)


def wants_json(args: argparse.Namespace) -> bool:
    """Whether the command was asked for JSON on stdout: ``--json``, or ``bench --json -``
    (``bench --json FILE`` names a file instead)."""
    return getattr(args, "json", None) in (True, "-")


def plain(value: Any) -> Any:
    """``value`` as JSON-ready data: dataclasses and mappings as objects, tuples and sets
    as arrays, paths as text, NaN as None, infinities as ``"inf"`` / ``"-inf"``."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        items = sorted(value) if isinstance(value, (set, frozenset)) else value
        return [plain(v) for v in items]
    if isinstance(value, bool) or value is None or isinstance(value, (int, str)):
        return value
    if isinstance(value, float):
        if math.isnan(value):
            return None
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return value
    if hasattr(value, "item"):  # numpy scalars
        return plain(value.item())
    return str(value)


def document(command: str, exit_status: int, **fields: Any) -> dict[str, Any]:
    return {"command": command, "format": FORMAT, "exit_status": exit_status, **plain(fields)}


def emit(doc: Mapping[str, Any], stream: TextIO | None = None) -> None:
    """Write the document (strict JSON: no NaN) and a newline."""
    out = stream if stream is not None else sys.stdout
    out.write(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    out.flush()


@contextlib.contextmanager
def text_to_stderr(enabled: bool) -> Iterator[TextIO]:
    """While enabled, what the command prints goes to stderr; yields the real stdout (where
    the document goes)."""
    stdout = sys.stdout
    if not enabled:
        yield stdout
        return
    with contextlib.redirect_stdout(sys.stderr):
        yield stdout
