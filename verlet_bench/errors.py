"""The command line's user error: printed as one line, exit status 2 (`verlet_bench.cli`)."""

from __future__ import annotations


class UsageError(Exception):
    """A user error: printed as one line, exit status 2."""
