"""Checks the CLI makes before any work: limits given on the command line, folders it will
write into, and the Dask scheduler. Each failure is a `UsageError` (one line, exit 2)."""

from __future__ import annotations

import argparse
import os
import re
from pathlib import Path
from typing import Any

SIZE_UNITS = {
    "": 1,
    "B": 1,
    "KB": 10**3,
    "MB": 10**6,
    "GB": 10**9,
    "TB": 10**12,
    "KIB": 2**10,
    "MIB": 2**20,
    "GIB": 2**30,
    "TIB": 2**40,
}
_SIZE = re.compile(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([A-Za-z]*)\s*")


def add_limit_arguments(parser: argparse.ArgumentParser) -> None:
    """--max-cells, --max-steps, --max-memory (shared by `run` and `suite`); the help
    texts' defaults are filled in by the CLI's formatter (`limit_defaults`)."""
    parser.add_argument(
        "--max-cells", metavar="N", help="refuse a spec of more cells (default: {max_cells})"
    )
    parser.add_argument(
        "--max-steps",
        metavar="N",
        help="refuse a cell of more steps x substeps (default: {max_steps})",
    )
    parser.add_argument(
        "--max-memory",
        metavar="SIZE",
        help="refuse a cell recording more positions and velocities than this, e.g. 64GiB "
        "(default: half the physical memory, {max_memory})",
    )


def limit_defaults() -> dict[str, str]:
    """The defaults of `experiments.spec.Limits` as help texts show them."""
    from experiments.spec import Limits

    lim = Limits()
    memory = f"{lim.max_memory / 2**30:.3g}GiB"
    return {"max_cells": str(lim.max_cells), "max_steps": str(lim.max_steps), "max_memory": memory}


def parse_size(text: str, option: str) -> int:
    """Bytes from ``64GiB``, ``500MB`` or ``1e9``; UsageError naming the option."""
    from verlet_bench.errors import UsageError

    match = _SIZE.fullmatch(text)
    unit = match.group(2).upper() if match else ""
    if match is None or unit not in SIZE_UNITS:
        units = ", ".join(u for u in SIZE_UNITS if u)
        raise UsageError(f"{option}: {text!r} is not a size (a number and one of {units})")
    size = float(match.group(1)) * SIZE_UNITS[unit]
    if not 1 <= size < 2**63:
        raise UsageError(f"{option}: {text!r} must be at least 1 byte")
    return int(size)


def parse_count(text: str, option: str) -> int:
    """A positive integer; UsageError naming the option."""
    from verlet_bench.errors import UsageError

    try:
        value = int(text)
    except ValueError:
        raise UsageError(f"{option}: {text!r} is not an integer") from None
    if value < 1:
        raise UsageError(f"{option}: {text!r} must be at least 1")
    return value


def limits(args: argparse.Namespace) -> Any:
    """The `experiments.spec.Limits` of the command line (defaults where not given)."""
    from experiments.spec import Limits

    lim = Limits()
    return Limits(
        max_cells=lim.max_cells
        if args.max_cells is None
        else parse_count(args.max_cells, "--max-cells"),
        max_steps=lim.max_steps
        if args.max_steps is None
        else parse_count(args.max_steps, "--max-steps"),
        max_memory=lim.max_memory
        if args.max_memory is None
        else parse_size(args.max_memory, "--max-memory"),
    )


def _access(path: Path) -> bool:
    effective = os.access in os.supports_effective_ids
    return os.access(path, os.W_OK | os.X_OK, effective_ids=effective)


def check_writable(path: Path, option: str, subfolders: tuple[str, ...] = ()) -> None:
    """UsageError unless the folder ``path`` (and its existing ``subfolders``) can be
    written, or, when it does not exist, created: its nearest existing parent writable."""
    from verlet_bench.errors import UsageError

    if path.exists():
        if not path.is_dir():
            raise UsageError(f"{option}: {str(path)!r} exists and is not a folder")
        for folder in (path, *(path / s for s in subfolders)):
            if folder.is_dir() and not _access(folder):
                raise UsageError(f"{option}: {str(folder)!r} is not writable (permission denied)")
        return
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not _access(parent):
        raise UsageError(
            f"{option}: {str(path)!r} cannot be created ({str(parent)!r} is not a writable folder)"
        )


def check_scheduler(address: str) -> None:
    """UsageError unless the Dask scheduler at ``address`` answers (connects, then closes)."""
    from experiments.cluster import ClusterError, connect
    from verlet_bench.errors import UsageError

    try:
        client = connect(address)
    except ClusterError as exc:
        raise UsageError(str(exc)) from None
    client.close()
