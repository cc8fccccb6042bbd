"""Run one cell in this process and write it to the results folder: the work a local
worker process and a Dask task share (`execute`).

The cell's model comes from the scenario catalogue, its engine from the registry; the
trajectory is scored (`experiments.scoring`) against its truth, read from the folder, and
stored with everything the report draws.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from experiments import metrics as mt
from experiments.cells import Cell
from experiments.scenarios import Scenario, make_scenario
from experiments.store import ResultsStore
from experiments.truth import (
    CLOSED_FORM,
    RIGID_LINK,
    closed_form_positions,
    final_shape,
    true_period,
)


def one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _truth_arrays(
    cell: Cell, scen: Scenario, traj: Any, store: ResultsStore
) -> tuple[np.ndarray, np.ndarray] | str:
    """(times, positions) of the cell's truth, or the reason there is none."""
    if cell.truth is None:
        return "no truth"
    if cell.truth == CLOSED_FORM:
        return traj.times, closed_form_positions(scen, traj.times)
    if cell.truth == RIGID_LINK:
        inertia = traj.settings.get("inertia")
        if not isinstance(inertia, (int, float)):
            return f"exact-rigid-link: needs one link inertia, the run used {inertia!r}"
        from reference import get_engine

        every = int(dict(cell.settings).get("record_every", 1))
        truth = get_engine("exact").simulate(
            scen.model, cell.dt, cell.steps, link_inertia=float(inertia), record_every=every
        )
        return truth.times, truth.positions
    if not store.cell_path(cell.truth).exists():
        return f"truth cell {cell.truth} has no trajectory (it failed)"
    data = store.read_cell(cell.truth)
    return data["times"], data["positions"]


def _reversal(cell: Cell, scen: Scenario, positions: np.ndarray) -> float | None:
    """reversal_error of a verlet run (state swap), or None where it does not apply."""
    s = dict(cell.settings)
    if s.get("substeps") != 1 or s.get("record_every") != 1 or s.get("integrator") != "verlet":
        return None
    if len(positions) < 3:
        return None
    import verlet

    back = dataclasses.replace(scen.model, positions=positions[-2], velocities=None)
    iterations = s["iterations"] or verlet.DEFAULT_ITERATIONS[s["method"]]
    run = verlet.simulate(
        back,
        cell.dt,
        len(positions) - 2,
        method=s["method"],
        iterations=iterations,
        tolerance=s["tolerance"],
        damping=s["damping"],
        previous_positions=positions[-1],
    )
    if run.blew_up_at is not None:
        return float("inf")
    return mt.reversal_error(positions[0], run.positions[-1])


def _self_convergence(cell: Cell, scen: Scenario, traj: Any) -> float:
    """4/3 max |x(h) - x(h/2)| [m] of a converged reference (its error, second order)."""
    from reference import get_engine

    s = dict(cell.settings)
    s["record_every"] = 2 * s["record_every"]
    fine = get_engine(cell.engine).simulate(scen.model, cell.dt / 2, 2 * cell.steps, **s)
    k = min(len(fine.times), len(traj.times))
    return 4 / 3 * mt.max_position_error(traj.positions[:k], fine.positions[:k])


def score(
    cell: Cell, scen: Scenario, traj: Any, walls: list[float], store: ResultsStore
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The cell's metrics and notes, computed from its trajectory and its truth."""
    model = scen.model
    times, pos = traj.times, traj.positions
    vel = mt.velocities_or_differences(times, pos, traj.velocities)
    simulated = traj.blew_up_at if traj.blew_up_at is not None else cell.steps * cell.dt
    out: dict[str, Any] = {
        "wall_per_sim_second": mt.wall_per_sim_second(walls, simulated),
        "realtime_factor": mt.realtime_factor(walls, simulated),
        "blew_up_at": float("nan") if traj.blew_up_at is None else float(traj.blew_up_at),
        "max_strain": mt.max_strain(model, pos),
    }
    notes: dict[str, Any] = {
        "velocities": "recorded"
        if traj.velocities is not None
        else "central differences of positions"
    }
    v_min, scale = mt.energy_range(model)
    e = mt.energy(model, pos, vel)
    gain = float("nan")
    if scale > 0 and len(times):
        out["energy_error_max"] = mt.energy_error_max(e, scale)
        out["energy_drift"] = mt.energy_drift(times, e, scale)
        gain = float(np.max(e - e[0]) / scale)
        if cell.duration >= 1.0:
            out["energy_left_1s"] = mt.energy_left(times, e, v_min, scale)
    elif len(times):
        gain = 0.0
        notes["energy"] = "energy range E(0) - V_min is not positive: no energy metrics"
    blown = traj.blew_up_at is not None or not bool(np.all(np.isfinite(pos)))
    out["stability"] = mt.stability(blown, gain, out["max_strain"])
    if cell.role == "reference":
        out["reference_error_estimate"] = _self_convergence(cell, scen, traj)
    if cell.engine == "pybullet-p2p":
        notes["energy"] = "point-mass energy: the spheres' spin energy is not included"
    if cell.role != "run":
        return out, notes
    truth = _truth_arrays(cell, scen, traj, store)
    if isinstance(truth, str):
        notes["truth"] = truth
    else:
        t_times, t_pos = truth
        keep = times <= t_times[-1] + 1e-9
        ref = mt.sample_at(t_times, t_pos, times[keep])
        err = mt.distances(pos[keep], ref).max(axis=1)
        if err.size:
            out["max_position_error"] = float(np.max(err))
            out["rms_position_error"] = mt.rms_position_error(pos[keep], ref)
            out["final_position_error"] = mt.final_position_error(pos[keep][-1], ref[-1])
            out["predictability_horizon"] = mt.predictability_horizon(times[keep], err, scen.size)
    shape = final_shape(scen)
    if shape is not None and len(pos):
        out["final_position_error"] = mt.final_position_error(pos[-1], shape)
        notes["final_position_error"] = "vs reference.closed_forms.hanging_shape"
    period = true_period(scen)
    if period is not None:
        out["period_error"] = mt.period_error(times, pos[:, -1, 0] - model.positions[0, 0], period)
    if cell.engine == "verlet":
        rev = _reversal(cell, scen, pos)
        if rev is not None:
            out["reversal_error"] = rev
    return out, notes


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
        defaults = {k: s.default for k, s in engine.settings_spec.items()}
        given = {k: v for k, v in cell.settings if k not in defaults or v != defaults[k]}
        walls = []
        for _ in range(cell.repeats):
            traj = engine.simulate(scen.model, cell.dt, cell.steps, **given)
            walls.append(traj.wall_seconds)
        out, notes = score(cell, scen, traj, walls, store)
        info = {k: v for k, v in traj.info.items() if not isinstance(v, np.ndarray)}
        store.write_cell(
            cell,
            group,
            traj.times,
            traj.positions,
            traj.velocities,
            wall_seconds=float(np.median(walls)),
            blew_up_at=traj.blew_up_at,
            settings_used=traj.settings,
            info={**info, "scoring": notes, "walls": walls},
            metrics=out,
        )
        return "done", ""
    except UnsupportedModel as exc:
        return "unsupported", str(exc)
    except Exception as exc:
        return "error", one_line(exc)
