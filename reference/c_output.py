"""Silencing what an engine's C code prints on a file descriptor (a connect banner, a
missing-driver warning), which Python's own redirection cannot reach."""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def c_output_muted(fd: int = 1) -> Iterator[None]:
    """Send the process's C-level output on file descriptor ``fd`` (1: stdout, 2: stderr)
    to /dev/null meanwhile."""
    (sys.stdout if fd == 1 else sys.stderr).flush()
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        ctypes.CDLL(None).fflush(None)  # drop what C stdio buffered while muted
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)
