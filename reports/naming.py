"""Names and numbers as the report writes them: number and time-step formats, slugs, the
engines' order, scenario titles and the scenario instances of a group. Shared by the tables
(`reports.tables`) and the views (`reports.views`)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

from reports.load import CellRecord, Results, distinct

FORMATS = ("png", "svg", "pdf")  # the figure file formats (`--format`); the page shows the PNG

ENGINE_ORDER = (
    "verlet",
    "pymunk",
    "pybullet",
    "pybullet-p2p",
    "pybullet-cloth",
    "mujoco",
    "mujoco-flex",
    "dae",
    "exact",
)


def fmt(value: float) -> str:
    """A number in 3 significant digits, scientific outside [1e-3, 1e4)."""
    if math.isnan(value):
        return "nan"
    if value == 0 or 1e-3 <= abs(value) < 1e4:
        return f"{value:.3g}"
    return f"{value:.2e}"


def fmt_dt(dt: float) -> str:
    """A time step [s] as ``1/240`` when it is one over an integer, else as ``0.004``."""
    if dt > 0 and abs(1 / dt - round(1 / dt)) < 1e-6 * (1 / dt):
        return f"1/{round(1 / dt)}"
    return f"{dt:.3g}"


def label_key(label: str) -> tuple[int, str]:
    engine = label.split(" ")[0]
    rank = ENGINE_ORDER.index(engine) if engine in ENGINE_ORDER else len(ENGINE_ORDER)
    return rank, label


def scenario_title(cell: CellRecord, siblings: Sequence[CellRecord]) -> str:
    """``pendulum (amplitude 60 deg)``: the name plus the parameters that tell this
    instance from the others of the same scenario in ``siblings`` (units as the run
    stored them)."""
    same = [c for c in siblings if c.scenario == cell.scenario]
    varying = [k for k in cell.params if len({json_value(c.params.get(k)) for c in same}) > 1]
    if not varying:
        return cell.scenario
    units = cell.scene.get("units", {}) or {}
    parts = [f"{k} {cell.params[k]:g} {units.get(k, '')}".strip() for k in varying]
    return f"{cell.scenario} ({', '.join(parts)})"


def json_value(v: Any) -> str:
    return repr(v)


def slug(text: str) -> str:
    return "".join(ch if ch.isalnum() else "-" for ch in text.lower()).strip("-").replace("--", "-")


def instances(results: Results, group: str) -> list[list[CellRecord]]:
    """The cells of ``group`` split by scenario instance (scenario + parameters), scenarios
    in the order of the spec's grids, instances by their numeric parameters."""
    cells = results.group(group)
    order = scenario_order(results)
    keys = distinct((c.scenario, c.params_key) for c in cells)

    def rank(key: tuple[str, str]) -> tuple[int, str, tuple[float, ...]]:
        params = json.loads(key[1])
        nums = tuple(float(v) for _, v in sorted(params.items()) if isinstance(v, (int, float)))
        return order.get(key[0], len(order)), key[0], nums

    return [[c for c in cells if (c.scenario, c.params_key) == k] for k in sorted(keys, key=rank)]


def scenario_order(results: Results) -> dict[str, int]:
    """Scenario name -> its rank in the spec's grids (as the manifest records the spec)."""
    spec = results.manifest.get("spec")
    grids = spec.get("grid", []) if isinstance(spec, dict) else []
    names = [g.get("scenario") for g in grids if isinstance(g, dict)]
    return {name: k for k, name in enumerate(distinct(n for n in names if isinstance(n, str)))}


def release_name(group: str) -> str:
    """The name of the release figure of ``group``: ``release`` for the standard group of
    that name, ``{group}-release`` for any other group with a released pin."""
    return "release" if group == "release" else f"{slug(group)}-release"
