"""Position-based dynamics (Mueller et al. 2007) for the bench: each substep of h = dt /
substeps moves every free particle by symplectic Euler, v += h (a - drag v), p = x + h v
(a = gravity + wind / m), projects the predicted positions p onto the distance constraints
by ``iterations`` Gauss-Seidel sweeps (each correction along the current bond, split by
inverse mass), then takes the velocity the projection implies, v += (p_projected - p) / h,
and x = p_projected. First order in h; rigid constraints only.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from reference.engine import RECORD_EVERY, SUBSTEPS, EngineBase, Setting, compliance_reason
from reference.stepping import step_loop, trajectory
from verlet import Model, Trajectory
from verlet_bench_example import __version__


@njit(cache=True)
def pbd_step(x, v, w, accel, drag, i, j, rest, h, substeps, iterations, p, pred):
    """One step of ``substeps`` substeps of h [s], in place on x, v (n, d) [m, m/s].

    w (n,) [1/kg] inverse masses (0: pinned); accel (n, d) [m/s^2] each free particle's
    constant acceleration; drag [1/s]; i, j, rest (m,) the constraints [m]; p, pred (n, d)
    scratch arrays.
    """
    n, d = x.shape
    for _ in range(substeps):
        for k in range(n):
            for c in range(d):
                if w[k] > 0.0:
                    v[k, c] += h * (accel[k, c] - drag * v[k, c])
                pred[k, c] = x[k, c] + h * v[k, c]
                p[k, c] = pred[k, c]
        for _ in range(iterations):
            for c in range(i.shape[0]):
                a, b = i[c], j[c]
                wsum = w[a] + w[b]
                if wsum == 0.0:
                    continue
                length = 0.0
                for e in range(d):
                    length += (p[b, e] - p[a, e]) ** 2
                length = np.sqrt(length)
                if length == 0.0:
                    continue
                scale = (length - rest[c]) / (length * wsum)
                for e in range(d):
                    step = scale * (p[b, e] - p[a, e])
                    p[a, e] += w[a] * step
                    p[b, e] -= w[b] * step
        for k in range(n):
            for c in range(d):
                v[k, c] += (p[k, c] - pred[k, c]) / h  # exactly v for an untouched particle
                x[k, c] = p[k, c]


class PbdEngine(EngineBase):
    """Position-based dynamics of point masses and rigid distance constraints, 2-D or 3-D."""

    name = "pbd"
    version = __version__
    settings_spec = {
        "iterations": Setting(
            "iterations", "int", 10, "Gauss-Seidel sweeps over the constraints per substep", low=1
        ),
        "substeps": SUBSTEPS,
        "record_every": RECORD_EVERY,
    }

    def _unsupported_reason(self, model: Model) -> str | None:
        return compliance_reason(model, "pbd distance constraints")

    def _simulate(
        self, model: Model, dt: float, steps: int, settings: dict[str, Any]
    ) -> Trajectory:
        substeps, iterations = settings["substeps"], settings["iterations"]
        x, v = model.positions.copy(), model.velocities.copy()
        w = model.inverse_masses
        free = (w > 0)[:, None]
        accel = np.where(free, model.gravity + model.wind * w[:, None], 0.0)
        v[~free[:, 0]] = 0.0
        p, pred = np.empty_like(x), np.empty_like(x)
        h, drag, i, j, rest = dt / substeps, model.drag, model.i, model.j, model.rest

        # compile (or load) the kernel before the clock starts: 0 substeps change nothing
        pbd_step(x, v, w, accel, drag, i, j, rest, h, 0, iterations, p, pred)

        def advance(step: int) -> None:
            pbd_step(x, v, w, accel, drag, i, j, rest, h, substeps, iterations, p, pred)

        def read() -> np.ndarray:
            return np.stack([x, v])

        run = step_loop(advance, read, dt, steps, settings["record_every"])
        how = {"integrator": "symplectic Euler + Gauss-Seidel projection (PBD)"}
        how["wind_mapping"] = "exact: a = gravity + wind / m on every free particle"
        how["drag_mapping"] = "explicit: v += h (a - drag v) before the projection"
        record = self.record(dt, steps, settings, **how)
        return trajectory(model, run, run.states[:, 0], run.states[:, 1], record, {})
