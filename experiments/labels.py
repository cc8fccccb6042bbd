"""How a run is named in tables and figures: the engine and the variant that changes its
numerics. Computed when the cell runs and stored with it, so the report shows the names the
runs were given."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def variant_of(engine: str, settings: Mapping[str, Any]) -> str:
    """The engine's variant that changes its numerics: verlet's method (and a non-Verlet
    integrator, and the direct solve), MuJoCo's integrator; empty for engines with a single
    scheme."""
    if engine == "verlet":
        method = str(settings.get("method", "shake"))
        if settings.get("solver", "gauss-seidel") == "direct":
            method += "-direct"
        integrator = str(settings.get("integrator", "verlet"))
        return method if integrator == "verlet" else f"{integrator}+{method}"
    if engine == "mujoco" and "integrator" in settings:
        return str(settings["integrator"]).lower()
    return ""


def label_of(engine: str, settings: Mapping[str, Any]) -> str:
    """Engine + variant, e.g. ``verlet shake``, ``verlet yoshida4+shake``, ``mujoco rk4``,
    ``pymunk``: the key of the report's colour palette and of the rows of every table."""
    variant = variant_of(engine, settings)
    return f"{engine} {variant}" if variant else engine


def iterations_of(engine: str, settings: Mapping[str, Any]) -> int:
    """The solver iterations a run used: its ``iterations`` setting, verlet's 0 read as the
    method's default (verlet.DEFAULT_ITERATIONS); 0 when the engine has no such setting."""
    it = int(settings.get("iterations", 0) or 0)
    if engine == "verlet" and it == 0:
        from verlet import DEFAULT_ITERATIONS

        return int(DEFAULT_ITERATIONS.get(str(settings.get("method", "shake")), 0))
    return it
