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
"""

from __future__ import annotations

import hashlib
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


def register() -> None:
    """Put the two locators first in numba's list, in numba's own order (once)."""
    classes = caching.CacheImpl._locator_classes
    for locator in (ProjectKernelLocator, ProjectUserDirLocator):  # ends user-dir first
        if locator not in classes:
            classes.insert(0, locator)


register()
