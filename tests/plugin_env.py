"""Plug-in packages installed for the tests: pip installs them into a temporary ``--target``
folder (no network, no change to the environment), which `visible` puts on this process's
path (forked suite workers inherit it) and `environment` on a subprocess's.

The example package (examples/plugin, built by flit_core, the project's test extra) is
installed once per process, for the contract tests and the plug-in tests alike.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import importlib
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

from experiments import scenarios
from reference import plugins, registry

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "plugin"


@functools.cache
def install(*sources: Path) -> Path:
    """A temporary folder (removed when the process exits) with the packages at
    ``sources`` installed by pip, offline and without their dependencies."""
    target = Path(tempfile.mkdtemp(prefix="verlet-bench-plugins-"))
    atexit.register(shutil.rmtree, target, True)
    flags = ["--quiet", "--no-deps", "--no-build-isolation", "--no-index"]
    flags += ["--disable-pip-version-check", "--target", str(target)]
    done = subprocess.run(
        [sys.executable, "-m", "pip", "install", *flags, *map(str, sources)],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:  # e.g. flit_core missing: pip install -e ".[test]"
        raise RuntimeError(f"pip cannot install {sources}: {done.stderr.strip()}")
    return target


def example() -> Path:
    """The folder the example plug-in package is installed in."""
    return install(EXAMPLE)


_found: dict[tuple[Path, ...], dict[str, tuple[plugins.PluginEntry, ...]]] = {}


@contextlib.contextmanager
def visible(*targets: Path) -> Iterator[None]:
    """The packages in ``targets`` importable and their entry points found, with empty
    registries of loaded plug-ins; on exit sys.path, the entry points found and the
    plug-ins loaded are as before (built-in engines created meanwhile are kept)."""
    path, found = list(sys.path), dict(plugins._found)
    engines, kinds = dict(registry._cache), dict(scenarios._plugins)
    sys.path[:0] = [str(t) for t in targets]
    plugins._found.clear()
    if targets in _found:  # the entry points of these folders, read once (~20 ms a scan)
        plugins._found.update(_found[targets])
    else:
        importlib.invalidate_caches()
        plugins.entry_points_of(registry.ENGINE_GROUP, "engine")
        plugins.entry_points_of(scenarios.SCENARIO_GROUP, "scenario")
        _found[targets] = dict(plugins._found)
    try:
        yield
    finally:
        sys.path[:] = path
        plugins._found.clear()
        plugins._found.update(found)
        for name in set(registry._cache) - set(engines) - set(registry.ENGINES):
            del registry._cache[name]
        scenarios._plugins.clear()
        scenarios._plugins.update(kinds)


def environment(*targets: Path) -> dict[str, str]:
    """This process's environment with ``targets`` and the project on PYTHONPATH: a
    subprocess then finds the plug-ins and runs this checkout's code."""
    paths = [*map(str, targets), str(ROOT)]
    if os.environ.get("PYTHONPATH"):
        paths.append(os.environ["PYTHONPATH"])
    return {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
