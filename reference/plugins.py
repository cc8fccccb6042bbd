"""Names a user's own package adds: plug-ins found through an entry-point group, and the
``module:Name`` form that names an object directly (docs/ENGINES.md, "Your own engine as a
plug-in").

A `Catalog` holds the names of one kind (engines or scenarios): the built-in names, the
entry points of its group (read once per process with `importlib.metadata`) and any
``module:Name`` text. A plug-in named like a built-in leaves the name to the built-in (a
warning says so); a name two distributions' entry points claim is refused, never resolved
by a guess. Every problem is a `PluginError` of one line naming the plug-in, its entry
point and its distribution, or the ``module:Name`` text; the callers add the field it was
given in.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any

_DOTTED = re.compile(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*")


class PluginError(ValueError):
    """A plug-in or ``module:Name`` that cannot be used; the message is one line."""


@dataclass(frozen=True)
class PluginEntry:
    """Where a name's object comes from.

    name: the name it is asked for by. target: ``module:attribute``. kind: ``engine`` or
    ``scenario``. distribution, version: the installed distribution of an entry point;
    empty for a ``module:Name`` text, which is its own target.
    """

    name: str
    target: str
    kind: str
    distribution: str = ""
    version: str = ""

    def where(self) -> str:
        """The plug-in as a message names it."""
        if not self.distribution:
            return repr(self.target)
        return (
            f"plug-in {self.kind} {self.name!r} (entry point {self.name} = {self.target} "
            f"of {self.distribution} {self.version})"
        )

    def origin(self) -> str:
        """Where it comes from, for `verlet-bench list`."""
        if not self.distribution:
            return f"imported from {self.target}"
        return f"plug-in from {self.distribution} {self.version}"


def one_line(exc: BaseException) -> str:
    """``exc`` as ``Type: message`` on one line."""
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def is_target(name: str) -> bool:
    """True when ``name`` is meant as ``module:Name`` (it has a colon)."""
    return ":" in name


def load_target(entry: PluginEntry) -> Any:
    """The object ``entry.target`` names (``module:attr``, the attribute may be dotted);
    PluginError naming the entry when the text is not of that form, the module cannot be
    imported (whatever it raises) or has no such attribute."""
    module, sep, attr = entry.target.partition(":")
    if not (sep and _DOTTED.fullmatch(module) and _DOTTED.fullmatch(attr)):
        raise PluginError(
            f"{entry.where()} is not of the form module:Name (one colon between a dotted "
            "module and a dotted attribute, e.g. my_pkg.solver:MyEngine)"
        )
    try:
        obj: Any = importlib.import_module(module)
    except Exception as exc:  # the plug-in's own import may raise anything
        raise PluginError(
            f"{entry.where()} cannot be imported: module {module!r} ({one_line(exc)})"
        ) from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise PluginError(f"{entry.where()}: {module!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    return obj


def describe(obj: Any) -> str:
    """What ``obj`` is, for a wrong-type message: ``the module posixpath``, ``an int``."""
    if isinstance(obj, type):
        return f"the class {obj.__module__}.{obj.__qualname__}"
    kind = type(obj).__name__
    name = getattr(obj, "__name__", None)
    if name is not None:
        return f"the {kind} {name}"
    return f"{'an' if kind[:1].lower() in 'aeiou' else 'a'} {kind}"


# the entry points of each group, read once per process (a scan of sys.path takes ~20 ms);
# forked workers inherit it, other processes read their own
_found: dict[str, tuple[PluginEntry, ...]] = {}


def distributions(*groups: tuple[str, str]) -> dict[str, str]:
    """The versions of the distributions that provide entry points of ``groups`` ((group,
    kind) pairs), by distribution name: what a results folder records of its plug-ins."""
    return {e.distribution: e.version for group in groups for e in entry_points_of(*group)}


def entry_points_of(group: str, kind: str) -> tuple[PluginEntry, ...]:
    """The entry points of ``group`` installed in this process's path, read once."""
    if group not in _found:
        found = []
        for ep in entry_points(group=group):
            dist = getattr(ep, "dist", None)
            name, version = (dist.name, dist.version) if dist is not None else ("unnamed", "?")
            found.append(PluginEntry(ep.name, ep.value, kind, name, version))
        _found[group] = tuple(found)
    return _found[group]


@dataclass(frozen=True)
class Catalog:
    """The names of one kind: built-ins, an entry-point group's plug-ins, ``module:Name``.

    kind: the word of every message (``engine``, ``scenario``). group: the entry-point
    group. builtins: returns the built-in names (read at each call, in order).
    """

    kind: str
    group: str
    builtins: Callable[[], Iterable[str]]

    def _claims(self) -> dict[str, list[PluginEntry]]:
        claims: dict[str, list[PluginEntry]] = {}
        for entry in entry_points_of(self.group, self.kind):
            claims.setdefault(entry.name, []).append(entry)
        return claims

    def plugins(self) -> dict[str, PluginEntry]:
        """The plug-ins that own their names, by name (in the order they were found)."""
        builtin = set(self.builtins())
        return {
            name: found[0]
            for name, found in self._claims().items()
            if len(found) == 1 and name not in builtin
        }

    def problems(self) -> dict[str, str]:
        """Why each name claimed twice is not a plug-in's, by name (one line each): a
        built-in's name stays the built-in's, two plug-ins of one name are both refused."""
        builtin = set(self.builtins())
        out = {}
        for name, found in self._claims().items():
            if name in builtin:
                out[name] = (
                    f"{found[0].where()} has the name of a built-in {self.kind}: the built-in "
                    f"runs under that name (rename the entry point, or name the object as "
                    f"{found[0].target})"
                )
            elif len(found) > 1:
                others = ", ".join(f"{e.distribution} {e.version}" for e in found[1:])
                out[name] = (
                    f"{found[0].where()} is also claimed by {others}: refused (name one of "
                    f"them as module:Name)"
                )
        return out

    def names(self) -> list[str]:
        """Every usable name: the built-ins, then the plug-ins."""
        return [*self.builtins(), *self.plugins()]

    def find(self, name: str) -> PluginEntry | None:
        """What to load for ``name``: None for a built-in, else its entry point (or the
        ``module:Name`` text as its own target). PluginError, the line without the field,
        for a name claimed twice or one that names nothing."""
        if name in set(self.builtins()):  # a plug-in of the same name is ignored, said once
            return None
        problem = self.problems().get(name)
        if problem is not None:
            raise PluginError(problem)
        plugin = self.plugins().get(name)
        if plugin is not None:
            return plugin
        if is_target(name):
            return PluginEntry(name, name, self.kind)
        valid = ", ".join(self.names())
        raise PluginError(
            f"{name!r} is unknown; valid {self.kind}s: {valid} (or module:Name of your own)"
        )

    def origin(self, name: str) -> str:
        """Where ``name`` comes from, for `verlet-bench list`: empty for a built-in (or a
        name that names nothing usable), else e.g. ``plug-in from my-engines 1.0``."""
        try:
            entry = self.find(name)
        except PluginError:
            return ""
        return "" if entry is None else entry.origin()

    def load(self, entry: PluginEntry, check: Callable[[Any], str | None]) -> Any:
        """The object ``entry`` names, once ``check`` (the reason it is of the wrong
        type, or None) accepts it; PluginError naming the entry otherwise."""
        obj = load_target(entry)
        reason = check(obj)
        if reason is not None:
            raise PluginError(f"{entry.where()} is {describe(obj)}, {reason}")
        return obj
