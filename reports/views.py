"""Which views a group gets, from what varies among its runs, not from its name.

An *axis* is something a group's runs differ in: ``dt``, ``iterations``, ``substeps``,
``setting:<name>`` (an engine setting that is not part of the run's label), or
``param:<name>`` (a scenario parameter). The engine + variant label is not an axis: it
names the lines. The views:

- ``dt``: observed order (error vs dt, the fitted slope as metrics.csv stores it) and
  work-precision (error vs wall time per simulated second);
- ``iterations`` or ``substeps``: strain and error ladders;
- two of dt, iterations, substeps and the settings: a stability map;
- a scenario parameter: the metrics against the parameter.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations
from typing import Any

from reports.load import CellRecord, Results, distinct
from reports.naming import fmt_dt, instances, slug

STEP_AXES = ("dt", "iterations", "substeps")
MIN_LADDER = 3  # dt values of an observed-order fit (experiments.store.MIN_LADDER)
IGNORED_SETTINGS = ("record_every",)  # changes the samples stored, not the physics


def axis_value(axis: str, cell: CellRecord) -> Any:
    """The value of ``axis`` in ``cell``: dt [s], iterations and substeps as ints, a
    setting's or a parameter's value."""
    if axis == "dt":
        return cell.dt
    if axis == "iterations":
        return cell.iterations
    if axis == "substeps":
        return int(cell.settings.get("substeps", 1) or 1)
    kind, _, name = axis.partition(":")
    source = cell.settings if kind == "setting" else cell.params
    return source.get(name)


def axis_name(axis: str) -> str:
    return axis.partition(":")[2] or axis


def axis_text(axis: str, cell: CellRecord) -> str:
    """``dt 1/120``, ``iterations 5``, ``damping 0.99``, ``amplitude 30 deg``."""
    v = axis_value(axis, cell)
    if axis == "dt":
        return f"dt {fmt_dt(v)}"
    unit = ""
    if axis.startswith("param:"):
        unit = str((cell.scene.get("units") or {}).get(axis_name(axis), ""))
    text = f"{v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v)
    return f"{axis_name(axis)} {text} {unit}".strip()


def axis_label(axis: str, cells: Sequence[CellRecord]) -> str:
    """An axis title with its unit: ``time step dt [s]``, ``amplitude [deg]``."""
    if axis == "dt":
        return "time step dt [s]"
    if axis in ("iterations", "substeps"):
        return f"{axis} per step"
    unit = ""
    if axis.startswith("param:") and cells:
        unit = str((cells[0].scene.get("units") or {}).get(axis_name(axis), ""))
    return f"{axis_name(axis)} [{unit}]" if unit else axis_name(axis)


def run_axes(runs: Sequence[CellRecord], params: bool = False) -> list[str]:
    """The axes that vary among ``runs`` for at least one engine + variant label (a value
    that only differs between labels, such as each method's default iterations, names no
    axis); scenario parameters only with ``params`` (a table is one instance already)."""

    def varies(axis: str) -> bool:
        by_label: dict[str, set[str]] = {}
        for c in runs:
            by_label.setdefault(c.label, set()).add(repr(axis_value(axis, c)))
        return any(len(v) > 1 for v in by_label.values())

    names = sorted({k for c in runs for k in c.settings} - {"iterations", "substeps"})
    axes = [a for a in STEP_AXES if varies(a)]
    axes += [f"setting:{n}" for n in names if n not in IGNORED_SETTINGS and varies(f"setting:{n}")]
    if params:
        keys = sorted({k for c in runs for k in c.params})
        axes += [f"param:{k}" for k in keys if varies(f"param:{k}")]
    return axes


def line_name(cell: CellRecord, axes: Sequence[str]) -> str:
    """The run's label plus its values of ``axes``: one line of a view. An axis the run's
    engine has no value for (a setting of another engine) is left out."""
    extra = ", ".join(axis_text(a, cell) for a in axes if axis_value(a, cell) is not None)
    return f"{cell.label}, {extra}" if extra else cell.label


@dataclass(frozen=True)
class View:
    """One figure of a group. kind: ``order``, ``work``, ``ladder``, ``map`` or
    ``param``; axes: the axes it plots (one, or two for a map); rest: the other varying
    axes (they split its lines); panels: the cells of each panel (a scenario instance)."""

    group: str
    kind: str
    axes: tuple[str, ...]
    rest: tuple[str, ...]
    panels: tuple[tuple[CellRecord, ...], ...]

    @property
    def name(self) -> str:
        """The figure's file stem: group, kind and axes."""
        return slug(f"{self.group}-{self.kind}-{'-'.join(axis_name(a) for a in self.axes)}")


def group_views(results: Results, group: str) -> list[View]:
    """The views of one group (the module docstring's rules)."""
    cells = [c for c in results.group(group) if not c.is_truth]
    if not cells:
        return []
    parts = [tuple(c for c in p if not c.is_truth) for p in instances(results, group)]
    parts = [p for p in parts if p]
    within = distinct(a for p in parts for a in run_axes(p))
    scenarios = distinct(c.scenario for c in cells)
    by_scenario = {s: [c for c in cells if c.scenario == s] for s in scenarios}
    params = distinct(
        a
        for runs in by_scenario.values()
        for a in run_axes(runs, params=True)
        if a.startswith("param:")
    )
    views: list[View] = []

    def rest(*used: str) -> tuple[str, ...]:
        return tuple(a for a in within if a not in used)

    if "dt" in within:
        ladder = max(len({c.dt for c in p}) for p in parts)
        if ladder >= MIN_LADDER:  # an order fit needs three time steps (experiments.store)
            views.append(View(group, "order", ("dt",), rest("dt"), tuple(parts)))
        views.append(View(group, "work", ("dt",), rest("dt"), tuple(parts)))
    for axis in ("iterations", "substeps"):
        if axis in within:
            views.append(View(group, "ladder", (axis,), rest(axis), tuple(parts)))
    for pair in combinations(within, 2):
        views.append(View(group, "map", pair, rest(*pair), tuple(parts)))
    for axis in params:
        name = axis_name(axis)
        panels = tuple(
            tuple(runs)
            for runs in by_scenario.values()
            if len({repr(c.params.get(name)) for c in runs}) > 1
        )
        views.append(View(group, "param", (axis,), tuple(within), panels))
    return views


def all_views(results: Results) -> list[View]:
    return [v for g in results.group_names for v in group_views(results, g)]
