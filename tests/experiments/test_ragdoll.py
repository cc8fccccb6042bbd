"""The ragdoll: its figure, its truth, how well the solver follows it, and its limits."""

from __future__ import annotations

import numpy as np
import pytest

import verlet
from experiments.ragdoll import BONES, JOINTS
from experiments.scenarios import make_scenario
from experiments.truth import REFINE, run_cell
from reference import get_engine
from reference.topology import tree_of

DT = 1 / 240


def _limited(model: verlet.Model) -> np.ndarray:
    return model.kinds == "min"


@pytest.mark.parametrize("dim", [2, 3], ids=["planar", "3d"])
def test_the_figure_is_a_tree_of_15_particles_hanging_from_its_head(dim):
    scen = make_scenario("ragdoll", {"dim": dim})
    model = scen.model
    assert model.particle_count == 15 and model.dim == dim
    assert list(np.flatnonzero(model.pinned)) == [0]  # the head
    assert model.constraint_count == len(BONES) == 14  # a tree: n - 1 links
    assert not isinstance(tree_of(model), str)  # one tree from one pin
    assert scen.truth == "dae" and not model.has_limits
    if dim == 3:  # the limbs turned out of the x-z plane: the motion is 3-D
        assert np.ptp(model.positions[:, 1]) > 0.1


def test_limits_are_min_distances_the_start_pose_holds_and_change_the_truth():
    scen = make_scenario("ragdoll", {"limits": 0.9})
    model = scen.model
    lim = _limited(model)
    assert lim.sum() == len(JOINTS) and scen.truth == "dae"
    assert model.strain(model.positions).max() < 1e-12  # every bound holds at the start
    # the elbows' and knees' minimum: 0.9 of the reach of their two bones (the limbs start
    # straight, so the start distance is that reach)
    for c, (root, joint, end) in zip(np.flatnonzero(lim)[:4], JOINTS[:4], strict=True):
        bones = [np.linalg.norm(model.positions[b] - model.positions[a]) for a, b in
                 ((root, joint), (joint, end))]  # fmt: skip
        assert model.rest[c] == pytest.approx(0.9 * sum(bones), rel=1e-12)
    truth, check, run = run_cell(scen, "pymunk", {}, DT, 1.0)
    assert (truth.engine, truth.role, run.truth) == ("dae", "truth", truth.key)
    # the cross-check sweeps: the direct solve would hold the limits as equalities
    settings = dict(check.settings)
    assert settings["solver"] == "gauss-seidel" and settings["method"] == "shake"
    assert check.role == "reference" and check.dt == pytest.approx(DT / REFINE.get("ragdoll", 16))


def test_release_at_lets_the_head_go():
    model = make_scenario("ragdoll", {"release_at": 0.5}).model
    (event,) = model.events
    assert (event.kind, event.index, event.time) == ("release", 0, 0.5)
    assert event.mass == pytest.approx(1.0)  # its neighbour's (14 kg over 14 particles)


def _error_to_dae(scen_name: str, params: dict, dt: float, steps: int, h: int = 1) -> float:
    scen = make_scenario(scen_name, params)
    truth = get_engine("dae").simulate(scen.model, DT, steps)
    run = verlet.simulate(scen.model, dt / h, steps * h, record_every=h)
    return float(np.linalg.norm(run.positions - truth.positions, axis=-1).max())


@pytest.mark.parametrize("dim", [2, 3], ids=["planar", "3d"])
def test_a_ragdoll_without_limits_follows_its_truth_as_well_as_a_chain_does(dim):
    # the same particle count (15) and size (1.68 m), dt = 1/240 s, 1 s, shake, against
    # the DAE truth (DOP853, rtol 1e-12). Measured: ragdoll 5.7e-4 m (3-D 6.0e-4), the
    # 14-link chain 1.57e-3 m: ratio 0.36 (0.39); the bound "as well as" (ratio <= 1)
    # leaves a margin of 2.6x.
    steps = 240
    chain = _error_to_dae("chain", {"links": 14, "link_length": 0.12}, DT, steps)
    ragdoll = _error_to_dae("ragdoll", {"dim": dim}, DT, steps)
    assert ragdoll <= chain
    # and the error is the method's: halving dt quarters it (second order; measured 4.00
    # and 4.04), so no modelling slip hides behind the comparison
    finer = _error_to_dae("ragdoll", {"dim": dim}, DT, steps, h=2)
    assert 3.5 < ragdoll / finer < 4.5


def _closest(model: verlet.Model, positions: np.ndarray) -> np.ndarray:
    """shape (limits,): the smallest distance / minimum of each limited pair over a run."""
    lim = _limited(model)
    d = np.linalg.norm(positions[:, model.j[lim]] - positions[:, model.i[lim]], axis=-1)
    return (d / model.rest[lim]).min(axis=0)


@pytest.mark.parametrize(
    "engine, settings, dim",
    [
        ("verlet", {"method": "jakobsen"}, 2),
        ("verlet", {"method": "shake"}, 2),
        ("verlet", {"method": "xpbd"}, 2),
        ("verlet", {"method": "shake"}, 3),
        ("verlet", {"method": "xpbd"}, 3),
        ("pymunk", {}, 2),
        ("mujoco", {"integrator": "rk4"}, 2),
        ("pybullet", {}, 2),
    ],
    ids=["jakobsen", "shake", "xpbd", "shake-3d", "xpbd-3d", "pymunk", "mujoco", "pybullet"],
)
def test_limits_hold_in_every_engine_that_maps_them(engine, settings, dim):
    scen = make_scenario("ragdoll", {"dim": dim, "limits": 0.9})
    model = scen.model
    run = get_engine(engine).simulate(model, DT, 480, **settings)
    lim = _limited(model)
    closest = _closest(model, run.positions)
    # no pair closer than its minimum beyond the solver's own tolerance: shake's on r^2
    # (1e-10 relative); a sweep solver's (jakobsen, xpbd, pymunk) is the error it leaves
    # on the bones, its equalities: a one-sided constraint is held no worse than those
    # (measured: limits 0 (verlet sweeps), 1.1e-2 (pymunk) against bones 2.2e-3, 4.8e-2)
    # MuJoCo's links are joints (rigid to 1e-15) and its limits soft like its equalities
    # (solref 2 timesteps): measured 1.1e-2 under a minimum, the bound 3e-2 a margin of 3.
    # pybullet's links are joints too, its limits joint ranges stopped once pierced (up
    # to a step's travel): measured 1.13e-2 under a minimum, the bound 3e-2 a margin of 2.6
    bones = model.strain(run.positions)[:, ~lim].max()
    slack = {"shake": 1e-10, "mujoco": 3e-2, "pybullet": 3e-2}.get(
        settings.get("method", engine), bones
    )
    assert closest.min() >= 1 - slack
    # the limits act: some pair reaches its minimum (measured: 3 or 4 of the 8), which
    # without limits it passes (measured down to 0.28 of it, shake; jakobsen 0.93)
    assert np.sum(closest < 1 + max(slack, 1e-3)) >= 2
    free = make_scenario("ragdoll", {"dim": dim}).model
    loose = get_engine(engine).simulate(free, DT, 480, **settings)
    assert _closest(model, loose.positions).min() < 0.95


def test_pybullet_with_limits_follows_the_truth():
    # the planar ragdoll with limits 0.9 over 0.5 s at 1/240 s, pybullet's joint ranges
    # against the DAE truth with its impacts. Measured: 1.9e-2 m (the impacts, each
    # stopped at the step that finds it: first order), against 5.3e-2 m for the same run
    # without limits (both measured against verlet shake at dt / 16, which is 7e-4 m from
    # the DAE); the bounds: 4e-2 m (a margin of 2) and half the unlimited run's distance
    # (the limits are mapped, not ignored: 0.36 of it)
    steps = 120
    model = make_scenario("ragdoll", {"limits": 0.9}).model
    truth = get_engine("dae").simulate(model, DT, steps).positions
    pybullet = get_engine("pybullet")
    run = pybullet.simulate(model, DT, steps)
    free = pybullet.simulate(make_scenario("ragdoll", {}).model, DT, steps)
    error = float(np.linalg.norm(run.positions - truth, axis=-1).max())
    unlimited = float(np.linalg.norm(free.positions - truth, axis=-1).max())
    assert error < 4e-2
    assert error < 0.5 * unlimited
    assert run.settings["joint_limits"] == "8 revolute ranges (changeDynamics)"


@pytest.mark.parametrize("engine", ["exact", "pybullet-p2p", "mujoco-flex", "newton-xpbd"])
def test_engines_that_map_no_limits_refuse_them_with_a_reason(engine):
    model = make_scenario("ragdoll", {"limits": 0.9}).model
    reason = get_engine(engine).unsupported_reason(model)
    assert reason is not None and "inequality" in reason and "kind 'min'" in reason


def test_pybullet_refuses_limits_on_ball_joints_with_the_reason():
    model = make_scenario("ragdoll", {"dim": 3, "limits": 0.9}).model
    reason = get_engine("pybullet").unsupported_reason(model)
    assert reason is not None and "cone of a ball joint" in reason


def test_mujoco_refuses_limits_on_ball_joints_with_the_measured_reason():
    model = make_scenario("ragdoll", {"dim": 3, "limits": 0.9}).model
    reason = get_engine("mujoco").unsupported_reason(model)
    assert reason is not None and "ball joints" in reason and "non-finite" in reason
