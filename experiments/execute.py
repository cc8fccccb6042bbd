"""Run one cell in this process and write it to the results folder: the work a local
worker process and a Dask task share (`execute`).

The cell's model comes from the scenario catalogue, its engine from the registry; the
trajectory is scored (`experiments.scoring`) against its truth, read from the folder, and
stored with everything the report draws.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from experiments import front
from experiments import metrics as mt
from experiments.cells import Cell
from experiments.labels import iterations_of, label_of, variant_of
from experiments.scenarios import Scenario, make_scenario, scenario_type
from experiments.scoring import Truth, score, tip_index
from experiments.store import ResultsStore
from experiments.truth import (
    CLOSED_FORM,
    RIGID_LINK,
    closed_form_positions,
    final_shape,
    true_period,
)
from reference.plugins import one_line

TruthData = tuple[np.ndarray, np.ndarray]  # a truth cell's times (k,) [s], positions (k, n, d) [m]


def _truth(cell: Cell, scen: Scenario, traj: Any, data: TruthData | None) -> tuple[Truth, str]:
    """What the run is scored against, and a note when it has no trajectory to compare.
    data: the truth cell's (times, positions), read once by `_truth_cell_data`."""
    shape = final_shape(scen)
    period = true_period(scen)
    note = ""
    times = positions = None
    if cell.truth == CLOSED_FORM:
        times, positions = traj.times, closed_form_positions(scen, traj.times)
    elif cell.truth == RIGID_LINK:
        inertia = traj.settings.get("inertia")
        if isinstance(inertia, (int, float)):
            from reference import get_engine

            every = int(dict(cell.settings).get("record_every", 1))
            exact = get_engine("exact").simulate(
                scen.model, cell.dt, cell.steps, link_inertia=float(inertia), record_every=every
            )
            times, positions = exact.times, exact.positions
        else:
            note = f"exact-rigid-link: needs one link inertia, the run used {inertia!r}"
    elif cell.truth is not None:
        if data is None:
            note = f"truth cell {cell.truth} has no trajectory (it failed)"
        else:
            times, positions = data
    return Truth(times, positions, shape, period), note


def _truth_cell_data(cell: Cell, store: ResultsStore) -> tuple[TruthData | None, str]:
    """The trajectory (times, positions) of ``cell``'s truth cell (a run's, or a
    reference's), read once; and why ``cell`` cannot be scored yet when there is none
    because that cell failed (error, crash, timeout) or has not run. No wait when the truth
    is not a cell, or cannot run this model at all (``unsupported``: the run is then scored
    without it, and says so)."""
    key = cell.truth
    if cell.role == "truth" or key in (None, CLOSED_FORM, RIGID_LINK):
        return None, ""
    data = store.read_trajectory(key)
    if data is not None:
        return data, ""
    failure = store.read_failure(key)
    if failure is not None and failure.get("kind") == "unsupported":
        return None, ""
    kind = failure.get("kind", "failed") if failure else "not run"
    return None, f"its truth cell {key} has no trajectory ({kind}): rerun to run both"


def _extra(
    cell: Cell, scen: Scenario, engine: Any, traj: Any, data: TruthData | None
) -> dict[str, float]:
    """The metrics that need more runs of the engine: a float32 engine's rounding floor
    (`float32_floor`, its rounding twin's), the reversal error of an engine that can run
    backwards (`reverse`), a converged reference's own error estimate; and a
    reference's distance to the truth cell it is checked against (`truth_distance`)."""
    out: dict[str, float] = {}
    settings = dict(cell.settings)
    floor = (
        traj.settings.get("float32_floor") if traj.settings.get("precision") == "float32" else None
    )
    if isinstance(floor, (int, float)) and np.isfinite(floor):  # machine-readable too
        out["float32_floor"] = float(floor)
    reverse = getattr(engine, "reverse", None)
    if cell.role == "run" and reverse is not None and traj.blew_up_at is None:
        back = reverse(scen.model, cell.dt, traj.positions, settings)
        if back is not None:
            out["reversal_error"] = (
                float("inf")
                if not np.all(np.isfinite(back))
                else mt.reversal_error(traj.positions[0], back)
            )
    if cell.role == "reference":
        settings["record_every"] = 2 * settings["record_every"]
        fine = engine.simulate(scen.model, cell.dt / 2, 2 * cell.steps, **settings)
        k = min(len(fine.times), len(traj.times))
        # 2^p / (2^p - 1) max |x(h) - x(h/2)| [m]: the error of a method of order p at h;
        # p = 2 (also for Yoshida's composition: its measured orders here are 3.7 on the
        # cloth but 1.9 on the hanging rope, experiments.truth), except with limits
        # (impacts make it first order: against the DAE truth, error ratios 1.6 to 2.0 on
        # halving dt / 8 of the ragdoll, test_dae_limits)
        p = 1 if scen.model.has_limits else 2
        factor = 2**p / (2**p - 1)
        out["reference_error_estimate"] = factor * mt.max_position_error(
            traj.positions[:k], fine.positions[:k]
        )
        if data is not None and len(traj.times):
            times, positions = data
            keep = traj.times <= times[-1] + 1e-9
            truth = mt.sample_at(times, positions, traj.times[keep])
            out["truth_distance"] = mt.max_position_error(traj.positions[keep], truth)
    return out


def scenario_meta(scen: Scenario) -> dict[str, Any]:
    """What the report needs to know of the scenario, as the run saw it."""
    kind = scenario_type(scen.name)
    return {
        "description": scen.description,
        "truth": scen.truth,
        "chaotic": bool(scen.chaotic),
        "periodic": bool(scen.periodic),
        "size": float(scen.size),
        "drag": float(scen.model.drag),
        "dimension": int(scen.model.dim),
        "units": {p.name: p.unit for p in kind.params},
    }


def execute(cell: Cell, group: str, root: str | Path) -> tuple[str, str]:
    """Run ``cell`` in this process and write it to ``root``; ("done", "") or (kind, reason)."""
    from reference import UnsupportedModel, get_engine

    store = ResultsStore(root)
    try:
        scen = make_scenario(cell.scenario, dict(cell.params))
        engine = get_engine(cell.engine)
        reason = engine.unsupported_reason(scen.model)
        if reason is not None:
            return "unsupported", f"{cell.engine}: {reason}"
        data, waiting = _truth_cell_data(cell, store)
        if waiting:  # not scored without it: a resumed run retries both, truth first
            return "error", waiting
        defaults = {k: s.default for k, s in engine.settings_spec.items()}
        given = {k: v for k, v in cell.settings if k not in defaults or v != defaults[k]}
        walls = []
        for _ in range(cell.repeats):
            traj = engine.simulate(scen.model, cell.dt, cell.steps, **given)
            walls.append(traj.wall_seconds)
        truth, note = _truth(cell, scen, traj, data) if cell.role == "run" else (None, "")
        scored = score(
            scen.model,
            traj.times,
            traj.positions,
            traj.velocities,
            walls=walls,
            blew_up_at=traj.blew_up_at,
            duration=cell.duration,
            size=scen.size,
            truth=truth,
            extra=_extra(cell, scen, engine, traj, data),
        )
        if front.released_pin(scen.model) is not None and len(traj.times):
            # the release figure's data: the same engine, settings and build with the
            # timeline never happening (untimed), the undisturbed motion the front is
            # measured against
            plain = front.undisturbed(scen.model, cell.steps * cell.dt)
            calm = engine.simulate(plain, cell.dt, cell.steps, **given)
            scored.series.update(
                front.series(
                    scen.model, traj.times, traj.positions, calm.positions, calm.velocities
                )
            )
        notes = dict(scored.notes)
        if note:
            notes["truth"] = note
        notes.update(traj.info.get("scoring_notes", {}) or {})
        info = {k: v for k, v in traj.info.items() if not isinstance(v, np.ndarray)}
        settings = dict(cell.settings)
        meta = {
            "label": label_of(cell.engine, settings),
            "variant": variant_of(cell.engine, settings),
            "iterations": iterations_of(cell.engine, settings),
            "scenario": scenario_meta(scen),
            "tip": tip_index(scen.model),
        }
        used = traj.info.get("iterations_used")
        if traj.info.get("converged") is False and isinstance(used, np.ndarray) and used.size:
            cap = int(settings.get("iterations") or used.max() - 1)
            meta["unconverged"] = (  # Gauss-Seidel SHAKE at its sweep cap: said on the page
                f"shake stopped at its sweep cap ({cap}) in {int(np.sum(used > cap))} of "
                f"{used.size} steps, short of its tolerance {settings.get('tolerance', 1e-10):g} "
                "there"
            )
        if cell.role == "truth" and scen.model.has_limits and "limit_events" in traj.info:
            meta["limit_events"] = int(traj.info["limit_events"])  # the caption says them
        if cell.role == "truth" and traj.blew_up_at is not None and traj.info.get("message"):
            meta["stopped"] = str(traj.info["message"])  # why a truth ends early: the page says
        store.write_cell(
            cell,
            group,
            traj,
            scored,
            model=scen.model,
            wall_seconds=float(np.median(walls)),
            info={**info, "scoring": notes, "walls": walls},
            meta=meta,
        )
        return "done", ""
    except UnsupportedModel as exc:
        return "unsupported", str(exc)
    except Exception as exc:
        return "error", one_line(exc)
