"""numba's on-disk cache, made to notice an edit of any kernel a cached kernel calls.

numba keys a cached function on its own source file only: ``run_trajectory`` (in
``kernels.py``) compiled with the projections of ``projections.py`` inlined stays cached
after ``projections.py`` changes, and a solver edit would silently run the old code (the
very edit ``verlet-bench check`` is there to judge). This module registers two cache
locators, first in numba's list, for functions defined in this project's packages: they
store the cache where numba would (``$NUMBA_CACHE_DIR`` when set, else ``__pycache__``
beside the source) and stamp it with a hash of the function's own file and every module
of the ``verlet`` package, so that an edit of either recompiles. Importing ``verlet``
registers them before any kernel is decorated.

`compile_lock` makes processes that start together (a suite's workers, a test session's
workers and the subprocesses they start) compile a kernel once between them: the first
compiles and writes the cache while the others wait, then load it (about 1.5 s instead of
a 25 s compile each, which on 2 cores had four processes compiling side by side).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from numba.core import caching

PACKAGE = Path(__file__).resolve().parent
PROJECT = PACKAGE.parent
PACKAGES = ("verlet", "reference", "experiments", "reports")


def kernel_sources() -> list[Path]:
    """The modules whose kernels may be inlined into any project kernel, sorted."""
    return sorted(PACKAGE.glob("*.py"))


def sources_digest(own_file: str | Path) -> str:
    """sha256 (hex) of ``own_file`` and every ``verlet`` module, each name and content."""
    h = hashlib.sha256()
    for path in sorted({Path(own_file).resolve(), *kernel_sources()}):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def _ours(py_file: str) -> bool:
    path = Path(py_file).resolve()
    return path.parent.parent == PROJECT and path.parent.name in PACKAGES


class _Stamped:
    """Mixin for numba's locators: only this project's files, stamped by `sources_digest`."""

    _py_file: str

    def get_source_stamp(self) -> Any:
        return sources_digest(self._py_file)

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        if not _ours(py_file):
            return None  # not ours: numba's own locators decide
        return super().from_function(py_func, py_file)  # type: ignore[misc]


class ProjectKernelLocator(_Stamped, caching.InTreeCacheLocator):
    """numba's in-tree locator (``__pycache__`` beside the source), stamped."""


class ProjectUserDirLocator(_Stamped, caching.UserProvidedCacheLocator):
    """numba's ``NUMBA_CACHE_DIR`` locator (it applies when that is set), stamped."""


@contextlib.contextmanager
def compile_lock(dispatcher: Any) -> Iterator[None]:
    """Hold an exclusive lock (a file beside the kernel's cache) around the first call of
    ``dispatcher`` in this process, so that a compile is done once and the other processes
    load its cache. No lock once it has a compiled signature, and none where the cache
    folder is not writable or the platform has no ``fcntl`` (the compile then goes ahead
    unlocked, as numba's own does)."""
    try:
        if dispatcher.signatures:
            raise LookupError  # compiled (or loaded) already in this process
        folder = Path(dispatcher._cache._cache_path)
    except (LookupError, AttributeError):
        yield
        return
    with file_lock(folder / f"{dispatcher.__name__}.compile-lock"):
        yield


def is_cached(dispatcher: Any) -> bool | None:
    """Whether numba's cache holds a compiled signature of ``dispatcher`` for today's
    sources (its index names one), None where that cannot be told (no cache)."""
    try:
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:  # numba's private layout: a new version may move it
        return None


@contextlib.contextmanager
def file_lock(path: Path) -> Iterator[None]:
    """Hold an exclusive ``fcntl`` lock on the file ``path`` (created, with its folder),
    for a compile done once across processes; no lock where the folder is not writable or
    the platform has no ``fcntl``."""
    try:
        import fcntl

        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_CREAT | os.O_RDWR)
    except (ImportError, OSError):
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing releases the lock


def register() -> None:
    """Put the two locators first in numba's list, in numba's own order (once)."""
    classes = caching.CacheImpl._locator_classes
    for locator in (ProjectKernelLocator, ProjectUserDirLocator):  # ends user-dir first
        if locator not in classes:
            classes.insert(0, locator)


register()
