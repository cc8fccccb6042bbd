"""An on-disk cache of exact solutions, keyed by everything that determines them.

A cached truth is one ``.npz`` file named by the sha256 of the model's arrays, the
sampling (dt, steps, record_every), the solver tolerances, the engine's own parameters
and a version constant of the equations. The folder is ``$VERLET_BENCH_CACHE`` or
``~/.cache/verlet-bench/truth``. Files are written to a temporary name and renamed, so
a reader never sees half a file; an unreadable file counts as a miss.

Truths that differ only in where they are sampled (a dt sweep of one model over one
duration) form a `Family`: the one solved with the finest sampling serves the coarser
ones, which are its samples (``<family key>.family`` lists the members stored).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from reference.engine import RECORD_EVERY, Setting
from verlet import Model, Trajectory
from verlet.kernel_cache import file_lock
from verlet.model import EVENT_KINDS

CACHE_ENV = "VERLET_BENCH_CACHE"

# the settings every cached DOP853 truth takes (exact, dae)
RTOL = Setting("rtol", "float", 1e-12, "DOP853 relative tolerance", low=2.3e-14, high=0.1)
ATOL = Setting("atol", "float", 1e-12, "DOP853 absolute tolerance", low=1e-16, high=0.1)
CACHE = Setting("cache", "bool", True, "serve and store solutions in the truth cache")


def truth_settings(**own: Setting) -> dict[str, Setting]:
    """A cached DOP853 truth's settings: rtol, atol, the engine's ``own``, cache and
    record_every, in that order."""
    return {"rtol": RTOL, "atol": ATOL, **own, "cache": CACHE, "record_every": RECORD_EVERY}


def cache_dir() -> Path:
    """The cache folder (not created here)."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env).expanduser()
    return Path.home() / ".cache" / "verlet-bench" / "truth"


def _model_arrays(model: Model) -> dict[str, np.ndarray]:
    """The arrays a truth depends on; the timeline and the area constraints only when
    there are some (so the keys of models without them are those they always had)."""
    events = {}
    for k, con in enumerate(model.areas):
        events[f"area{k}"] = np.asarray(con.indices, np.float64).ravel()
        events[f"area{k}_target_compliance"] = np.array([con.target, con.compliance])
    if model.events:
        kinds = {kind: float(code) for code, kind in enumerate(EVENT_KINDS)}
        events["events"] = np.array(
            [[e.time, kinds[e.kind], float(e.index), e.mass or 0.0] for e in model.events]
        )
    return {
        **events,
        "positions": model.positions,
        "velocities": model.velocities,
        "masses": model.masses,
        "i": model.i,
        "j": model.j,
        "rest": model.rest,
        "compliance": model.compliance,
        "gravity": model.gravity,
        "wind": model.wind,
        "drag": np.array([model.drag]),
    }


def truth_key(model: Model, params: Mapping[str, float | int | str | bool]) -> str:
    """sha256 hex digest of the model's arrays and ``params`` (e.g. dt, steps, rtol)."""
    h = hashlib.sha256()
    for name, arr in _model_arrays(model).items():
        a = np.ascontiguousarray(arr)
        h.update(f"{name}:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes())
    for name in sorted(params):
        value = params[name]
        text = float(value).hex() if isinstance(value, float) else repr(value)
        h.update(f"{name}={text};".encode())
    return h.hexdigest()


def run_params(dt: float, steps: int, settings: Mapping[str, Any]) -> dict[str, Any]:
    """The key parameters every DOP853 truth shares: dt [s], steps, record_every, rtol,
    atol (from the engine's validated ``settings``)."""
    keys = ("record_every", "rtol", "atol")
    return {"dt": dt, "steps": steps, **{k: settings[k] for k in keys}}


def cache_path(key: str) -> Path:
    return cache_dir() / f"{key}.npz"


def load(key: str) -> dict[str, np.ndarray] | None:
    """The arrays stored under ``key``, or None when absent or unreadable."""
    path = cache_path(key)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            return {name: data[name] for name in data.files}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None


def store(key: str, arrays: Mapping[str, np.ndarray]) -> Path:
    """Write ``arrays`` under ``key`` atomically (temporary file, then rename)."""
    folder = cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    path = cache_path(key)
    fd, tmp = tempfile.mkstemp(prefix=f".{key[:16]}-", suffix=".npz.tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


@dataclass(frozen=True)
class Family:
    """The truths that are samplings of one solve: the same model, solver settings and end
    time, sampled every ``spacing`` [s] (dt x record_every). A member is served from a
    stored member whose spacing divides its own (the ODE's steps do not depend on where
    it is sampled, so that is the same solution, sampled there).

    key: `truth_key` of the model and every parameter but the sampling (the end time in).
    samples: how many samples the member has (steps // record_every + 1).
    subsample: (a finer member's arrays, its stride k) -> this member's arrays.
    """

    key: str
    spacing: float
    samples: int
    subsample: Callable[[Mapping[str, np.ndarray], int], dict[str, np.ndarray]]


def _family_index(family: Family) -> Path:
    return cache_dir() / f"{family.key}.family"


def _from_family(family: Family) -> dict[str, np.ndarray] | None:
    """A member's arrays from the finest stored member that samples it, or None. Each line
    of the family's index is ``spacing.hex() samples key``; a cut or foreign line is
    skipped, and so is a member whose file is gone."""
    try:
        lines = _family_index(family).read_text().splitlines()
    except (OSError, UnicodeDecodeError):
        return None
    found = []
    for line in lines:
        parts = line.split()
        try:
            spacing, samples, key = float.fromhex(parts[0]), int(parts[1]), parts[2]
        except (IndexError, ValueError, OverflowError):
            continue
        stride = round(family.spacing / spacing) if spacing > 0 else 0
        same_grid = stride >= 1 and abs(stride * spacing - family.spacing) <= 1e-9 * spacing
        if same_grid and samples - 1 == (family.samples - 1) * stride:
            found.append((spacing, stride, key))
    for _, stride, key in sorted(found):
        data = load(key)
        if data is not None:
            return family.subsample(data, stride)
    return None


def solved(
    key: str,
    use_cache: bool,
    solve: Callable[[], dict[str, np.ndarray]],
    family: Family | None = None,
) -> tuple[dict[str, np.ndarray], bool]:
    """The arrays stored under ``key`` when ``use_cache`` and present, else those of a
    finer member of ``family``, else ``solve()``'s (stored under ``key``, and listed in the
    family, when ``use_cache``); and whether they came from the cache. The members of a
    family are solved under one lock, so that a member asked for while a finer one is
    being solved waits for it instead of solving beside it."""
    data = load(key) if use_cache else None
    if data is not None:
        return data, True
    if not use_cache:
        return solve(), False
    if family is None:
        data = solve()
        store(key, data)
        return data, False
    with file_lock(cache_dir() / f".{family.key[:32]}.lock"):
        data = load(key)
        if data is not None:
            return data, True
        data = _from_family(family)
        served = data is not None
        if data is None:
            data = solve()
        store(key, data)
        index = _family_index(family)
        with contextlib.suppress(OSError, UnicodeDecodeError):
            listed = index.is_file() and key in index.read_text()  # a member solved again
            if not listed:
                with open(index, "a") as fh:
                    # one write (O_APPEND), after a newline: a line cut by a kill stays apart
                    fh.write(f"\n{family.spacing.hex()} {family.samples} {key}\n")
    return data, served


def trajectory_of(
    data: Mapping[str, np.ndarray], settings: dict[str, Any], info: dict[str, Any]
) -> Trajectory:
    """The Trajectory of a truth's arrays: ``times``, ``positions``, ``velocities``,
    ``wall_seconds`` and ``failed_at`` (NaN when the run went through)."""
    failed = float(data["failed_at"])
    return Trajectory(
        times=data["times"],
        positions=data["positions"],
        velocities=data["velocities"],
        wall_seconds=float(data["wall_seconds"]),
        settings=settings,
        blew_up_at=None if np.isnan(failed) else failed,
        info=info,
    )
