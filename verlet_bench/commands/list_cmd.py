"""`verlet-bench list`: scenarios, engines and metrics, with parameters, settings and units."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

NAME = "list"
HELP = "List the scenarios (parameters, defaults), engines (settings) and metrics (units)."
EXAMPLE = "verlet-bench list"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from verlet_bench.json_output import add_json_flag

    add_json_flag(parser)


def _number(value: object) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def lines() -> list[str]:
    """The text of `verlet-bench list`, one string per line."""
    from experiments import metrics
    from experiments.scenarios import SCENARIOS, make_scenario
    from reference import EngineError, engine_names, get_engine

    out = ["SCENARIOS  (set parameters with: verlet-bench run SCENARIO --set KEY=VALUE)"]
    for kind in SCENARIOS.values():
        scen = make_scenario(kind.name)
        flags = ", chaotic" if scen.chaotic else ""
        out.append(
            f"  {kind.name}: {kind.description}; default dt {scen.dt:.6g} s, "
            f"duration {scen.duration:g} s, truth {scen.truth}{flags}"
        )
        for p in kind.params:
            unit = f" [{p.unit}]" if p.unit else ""
            bounds = f" ({_number(p.low)} .. {_number(p.high)})"
            out.append(f"      {p.name} = {_number(p.default)}{unit}  {p.help}{bounds}")
    out.append("")
    out.append("ENGINES  (settings apply only to the engines that have them)")
    for name in engine_names():
        try:
            engine = get_engine(name)
        except EngineError as exc:
            out.append(f"  {name}: unavailable ({exc})")
            continue
        out.append(f"  {name}  (version {engine.version})")
        for s in engine.settings_spec.values():
            unit = f" [{s.unit}]" if s.unit else ""
            choices = f" one of {', '.join(map(str, s.choices))};" if s.choices else ""
            out.append(f"      {s.name} = {_number(s.default)}{unit} ({s.kind}){choices} {s.help}")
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
    settings with kind, default, unit, choices, bounds, help), ``metrics`` (name, unit,
    description) and the stability and energy-range rules' thresholds."""
    from experiments import metrics
    from experiments.scenarios import SCENARIOS, make_scenario
    from reference import EngineError, engine_names, get_engine

    scenarios = []
    for kind in SCENARIOS.values():
        scen = make_scenario(kind.name)
        scenarios.append(
            {
                "name": kind.name,
                "description": kind.description,
                "dt": scen.dt,
                "duration": scen.duration,
                "truth": scen.truth,
                "chaotic": scen.chaotic,
                "params": [dataclasses.asdict(p) for p in kind.params],
            }
        )
    engines = []
    for name in engine_names():
        try:
            engine = get_engine(name)
        except EngineError as exc:
            engines.append({"name": name, "available": False, "error": str(exc)})
            continue
        settings = [dataclasses.asdict(s) for s in engine.settings_spec.values()]
        engines.append(
            {"name": name, "available": True, "version": engine.version, "settings": settings}
        )
    return {
        "scenarios": scenarios,
        "engines": engines,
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
    from verlet_bench.commands.run_cmd import load_engines
    from verlet_bench.json_output import document, emit, wants_json

    load_engines()
    if wants_json(args):
        emit(document(NAME, 0, **catalog()))
    else:
        print("\n".join(lines()))
    return 0
