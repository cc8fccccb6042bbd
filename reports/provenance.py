"""What the manifest says about how the results were made, as (label, text) pairs for the
footers of both pages: the commit and whether the tree was dirty, the command-line options
that change results or timings, the environment variables that do, and every earlier run
into the same folder (a resumed run mixes their cells)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def commit_text(m: Mapping[str, Any]) -> str:
    """``abc123…`` / ``abc123… with uncommitted changes`` / ``not recorded``."""
    commit = m.get("git_commit")
    if not commit:
        return "not recorded (not a git checkout)" if "git_commit" in m else "not recorded"
    dirty = m.get("git_dirty")
    if dirty is True:
        return f"{commit} with uncommitted changes (the code that ran is not this commit's)"
    return f"{commit} (clean)" if dirty is False else str(commit)


def options_text(options: Any) -> str:
    if not isinstance(options, Mapping):
        return "not recorded"
    parts = []
    if options.get("scheduler"):
        parts.append(f"Dask scheduler {options['scheduler']}")
    if options.get("workers") is not None:
        n = options["workers"]
        parts.append(f"{n} worker process{'es' if n != 1 else ''}")
    return ", ".join(parts) or "defaults"


def environment_text(env: Any) -> str:
    if not isinstance(env, Mapping):
        return "not recorded"
    return ", ".join(f"{k}={v}" for k, v in env.items()) or "none of the variables that matter set"


def history_text(history: Any) -> str:
    """One phrase per earlier run: when, at which commit, with which options."""
    if not isinstance(history, list) or not history:
        return ""
    runs = []
    for h in history:
        if not isinstance(h, Mapping):
            continue
        commit = str(h.get("git_commit") or "?")[:12] + (" dirty" if h.get("git_dirty") else "")
        runs.append(f"{h.get('created', '?')} at {commit}, {options_text(h.get('options'))}")
    return "; ".join(runs)


def provenance(m: Mapping[str, Any]) -> list[tuple[str, str]]:
    """(label, text) pairs, in page order; earlier runs only when there were any."""
    pairs = [
        ("git commit", commit_text(m)),
        ("options", options_text(m.get("options"))),
        ("environment", environment_text(m.get("environment"))),
    ]
    earlier = history_text(m.get("history"))
    if earlier:
        pairs.append(("earlier runs into this folder (their cells are kept)", earlier))
    return pairs
