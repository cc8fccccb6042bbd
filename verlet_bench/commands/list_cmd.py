"""`verlet-bench list`: scenarios, engines and metrics, with parameters, settings and units."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

NAME = "list"
HELP = (
    "List the scenarios (parameters, defaults), engines (settings) and metrics (units), "
    "plug-ins marked with the distribution they come from."
)
EXAMPLE = "verlet-bench list"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from verlet_bench.json_output import add_json_flag

    add_json_flag(parser)


def _number(value: object) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def lines() -> list[str]:
    """The text of `verlet-bench list`, one string per line: `catalog` as text."""
    from experiments import metrics

    data = catalog()
    out = ["SCENARIOS  (set parameters with: verlet-bench run SCENARIO --set KEY=VALUE)"]
    for scen in data["scenarios"]:
        if not scen["available"]:
            out.append(f"  {scen['name']}: unavailable ({scen['error']})")
            continue
        flags = ", chaotic" if scen["chaotic"] else ""
        out.append(
            f"  {scen['name']}: {scen['description']}; default dt {scen['dt']:.6g} s, "
            f"duration {scen['duration']:g} s, truth {scen['truth']}{flags}"
            + (f"  [{scen['plugin']}]" if scen["plugin"] else "")
        )
        for p in scen["params"]:
            unit = f" [{p['unit']}]" if p["unit"] else ""
            bounds = f" ({_number(p['low'])} .. {_number(p['high'])})"
            out.append(f"      {p['name']} = {_number(p['default'])}{unit}  {p['help']}{bounds}")
    out.append("")
    out.append("ENGINES  (settings apply only to the engines that have them)")
    for engine in data["engines"]:
        if not engine["available"]:
            out.append(f"  {engine['name']}: unavailable ({engine['error']})")
            continue
        origin = engine["plugin"]
        version = f"version {engine['version']}" + (f"; {origin}" if origin else "")
        out.append(f"  {engine['name']}  ({version})")
        for st in engine["settings"]:
            unit = f" [{st['unit']}]" if st["unit"] else ""
            choices = f" one of {', '.join(map(str, st['choices']))};" if st["choices"] else ""
            out.append(
                f"      {st['name']} = {_number(st['default'])}{unit} ({st['kind']}){choices} "
                f"{st['help']}"
            )
    # a plug-in named like a built-in (the built-in keeps the name), or two of one name
    out += [f"  not used: {line}" for line in data["not_used"]]
    out.append("")
    out.append("METRICS")
    for name, (unit, text) in metrics.METRICS.items():
        out.append(f"  {name} [{unit or '-'}]: {text}")
    out.append("")
    out.append(
        "STABILITY RULE: exploded = blew up (non-finite state or engine failure signal), or "
        f"energy rose by > {metrics.EXPLODED_ENERGY_GAIN:g} of the range E(0) - V_min, or a "
        f"link reached {metrics.EXPLODED_STRAIN + 1:g}x its rest length; "
        f"stretched = max_strain > {metrics.STRETCHED_STRAIN:.0%}; else stable."
    )
    out.append(
        "ENERGY RANGE: V_min = potential of every free particle as far along its constant "
        "force as the links allow from the nearest pin (exact for a chain on one pin: the "
        "straight-down rest state; a lower bound otherwise); no pin: V_min = V(0)."
    )
    return out


def catalog() -> dict[str, Any]:
    """What `verlet-bench list --json` prints besides the header: ``scenarios`` (name,
    description, default dt [s] and duration [s], truth, chaotic, params with kind, default,
    unit, bounds, help), ``engines`` (name, version or the reason it is unavailable,
    settings with kind, default, unit, choices, bounds, help), each with ``plugin`` (the
    distribution a plug-in comes from, null for a built-in), ``not_used`` (plug-ins whose
    name a built-in or another plug-in holds, one line each), ``metrics`` (name, unit,
    description) and the stability and energy-range rules' thresholds."""
    from experiments import metrics
    from experiments import scenarios as catalogue
    from reference import EngineError, get_engine, registry

    scenarios = []
    for name in catalogue.scenario_names():
        origin = catalogue.CATALOG.origin(name) or None
        try:
            kind = catalogue.scenario_type(name)
            scen = catalogue.make_scenario(name)
        except catalogue.ScenarioError as exc:
            scenarios.append({"name": name, "available": False, "error": str(exc)})
            continue
        scenarios.append(
            {
                "name": name,
                "available": True,
                "plugin": origin,
                "description": kind.description,
                "dt": scen.dt,
                "duration": scen.duration,
                "truth": scen.truth,
                "chaotic": scen.chaotic,
                "params": [dataclasses.asdict(p) for p in kind.params],
            }
        )
    engines = []
    for name in registry.engine_names():
        origin = registry.CATALOG.origin(name) or None
        try:
            engine = get_engine(name)
        except EngineError as exc:
            engines.append({"name": name, "available": False, "plugin": origin, "error": str(exc)})
            continue
        settings = [dataclasses.asdict(s) for s in engine.settings_spec.values()]
        engines.append(
            {
                "name": name,
                "available": True,
                "plugin": origin,
                "version": engine.version,
                "settings": settings,
            }
        )
    return {
        "scenarios": scenarios,
        "engines": engines,
        "not_used": list(registry.CATALOG.problems().values()),
        "metrics": [
            {"name": name, "unit": unit, "description": text}
            for name, (unit, text) in metrics.METRICS.items()
        ],
        "stability_rule": {
            "stretched_strain": metrics.STRETCHED_STRAIN,
            "exploded_energy_gain": metrics.EXPLODED_ENERGY_GAIN,
            "exploded_length_factor": metrics.EXPLODED_STRAIN + 1,
        },
    }


def run(args: argparse.Namespace) -> int:
    from verlet_bench.json_output import document, emit, wants_json

    if wants_json(args):
        emit(document(NAME, 0, **catalog()))
    else:
        print("\n".join(lines()))
    return 0
