"""The exact truth: a planar pendulum chain integrated in generalized coordinates.

The model's serial chain hanging from one pinned particle is rewritten in the absolute
link angles (``reference.npendulum``) and integrated with scipy's DOP853 at tight
tolerances; gravity, wind and drag enter exactly. With ``link_inertia`` > 0 every bob
is a rigid body of that inertia about its centre carried by its link: the system a
maximal-coordinate rope of sphere bobs (pybullet-p2p) actually simulates.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import scipy

from reference import npendulum, truth_cache
from reference.engine import Setting, TreeEngine
from reference.kinematics import link_angles, rigid_reason
from reference.topology import Tree
from verlet import Model, Trajectory


class ExactEngine(TreeEngine):
    """Exact truth of a planar serial chain hanging from one pinned particle.

    Settings: rtol, atol (DOP853), link_inertia [kg m^2], cache, record_every. The
    Trajectory's settings add ``truth`` (``dop853-point-mass`` or ``dop853-rigid-link``)
    and ``cached``; on a cache hit ``wall_seconds`` is that of the original solve.
    info: ``energy`` shape (k,) [J] (kinetic + potential of gravity and wind),
    ``energy_range`` E(0) - V_min [J] (V_min: every link along its load, i.e. straight
    down without wind), ``energy_drift`` max |E - E(0)| / energy_range, ``theta`` and
    ``omega`` shape (k, links) [rad, rad/s] (absolute link angles from straight down),
    ``nfev``, ``message`` (the solver's), ``cache_key``.
    """

    name = "exact"
    events_why = (
        "one chain in generalized coordinates from its one pin: after a release or a removed "
        "link it is another system"
    )
    limits_why = (
        "generalized coordinates: a min / max distance across a joint is a joint-angle "
        "range there; that mapping is not written"
    )
    version = scipy.__version__
    settings_spec = truth_cache.truth_settings(
        link_inertia=Setting(
            "link_inertia",
            "float",
            0.0,
            "inertia of each bob about its centre, carried by its link (0 = point masses)",
            low=0.0,
            unit="kg m^2",
        )
    )

    def _unsupported_reason(self, model: Model) -> str | None:
        if model.gravity[0] != 0.0:
            return (
                f"needs gravity along -y (gravity[0] == 0), the model has {model.gravity.tolist()}"
            )
        return super()._unsupported_reason(model)

    def _tree_reason(self, model: Model, tree: Tree) -> str | None:
        if not tree.is_serial:
            return "needs a serial chain, the model's links branch"
        return rigid_reason(model, tree.parent, tree.order, tree.lengths)

    def _simulate(
        self, model: Model, dt: float, steps: int, settings: dict[str, Any]
    ) -> Trajectory:
        tree = self.tree(model)
        inertia = settings["link_inertia"]
        system = npendulum.chain_system(model, tree, inertia)
        params = {
            **truth_cache.run_params(dt, steps, settings),
            "link_inertia": inertia,
            "equations": npendulum.EQUATIONS_VERSION,
        }
        key = truth_cache.truth_key(model, params)
        data, cached = truth_cache.solved(
            key,
            settings["cache"],
            lambda: self._solve(model, tree, system, dt, steps, settings),
            self._family(model, params, dt, steps, settings["record_every"]),
        )
        energy = data["energy"]
        e_range = float(energy[0] - data["energy_min"]) if energy.size else 0.0
        drift = float(np.max(np.abs(energy - energy[0]))) if energy.size else 0.0
        used = self.record(
            dt,
            steps,
            settings,
            truth="dop853-rigid-link" if inertia > 0 else "dop853-point-mass",
            integrator="scipy.integrate.solve_ivp DOP853",
            cached=cached,
            gravity_mapping="exact: generalized force of m g on every bob",
            wind_mapping="exact: constant force on every bob",
            drag_mapping="exact: generalized force -drag * M(theta) @ omega (translation)",
            damping_mapping="none: the exact chain has no numerical damping",
        )
        info = {
            "energy": energy,
            "energy_range": e_range,
            "energy_drift": drift / e_range if e_range > 0 else float("nan"),
            "theta": data["theta"],
            "omega": data["omega"],
            "nfev": int(data["nfev"]),
            "message": str(data["message"]),
            "cache_key": key,
        }
        return truth_cache.trajectory_of(data, used, info)

    @staticmethod
    def _family(
        model: Model, params: dict[str, Any], dt: float, steps: int, every: int
    ) -> truth_cache.Family:
        """This truth's `truth_cache.Family`: the same chain and tolerances to the same end
        time [s]. DOP853's steps do not depend on ``t_eval`` (its dense output samples
        them), so a finer member's samples at these times are this truth's, up to the
        last bit of the sample times; its failure time is the first of these samples it
        did not reach."""
        samples = steps // every + 1
        own = {k: v for k, v in params.items() if k not in ("dt", "steps", "record_every")}
        end = round((samples - 1) * every * dt, 9)
        times = np.arange(samples) * dt * every  # as _solve samples

        def subsample(data: Any, stride: int) -> dict[str, np.ndarray]:
            out = dict(data)
            for name in ("positions", "velocities", "theta", "omega", "energy"):
                out[name] = data[name][::stride]
            reached = out["positions"].shape[0]
            out["times"] = times[:reached]
            out["failed_at"] = np.float64(np.nan if reached == samples else times[reached])
            return out

        key = truth_cache.truth_key(model, {**own, "end": end})
        return truth_cache.Family(key, dt * every, samples, subsample)

    @staticmethod
    def _solve(
        model: Model,
        tree: Tree,
        system: npendulum.ChainSystem,
        dt: float,
        steps: int,
        settings: dict[str, Any],
    ) -> dict[str, np.ndarray]:
        every = settings["record_every"]
        times = np.arange(steps // every + 1) * dt * every  # as verlet.simulate samples
        theta0, omega0 = link_angles(model, tree.parent, tree.order)
        npendulum.warm_up()
        t0 = time.perf_counter()
        sol = npendulum.integrate(system, theta0, omega0, times, settings["rtol"], settings["atol"])
        pos, vel = npendulum.cartesian(system, sol.theta, sol.omega, model.particle_count)
        wall = time.perf_counter() - t0
        return {
            "times": times[: sol.theta.shape[0]],
            "positions": pos,
            "velocities": vel,
            "theta": sol.theta,
            "omega": sol.omega,
            "energy": npendulum.energy(system, sol.theta, sol.omega),
            "energy_min": np.float64(npendulum.potential_minimum(system)),
            "wall_seconds": np.float64(wall),
            "failed_at": np.float64(np.nan if sol.failed_at is None else sol.failed_at),
            "nfev": np.int64(sol.nfev),
            "message": np.array(sol.message),
        }
