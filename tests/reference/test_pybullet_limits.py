"""pybullet multibody's inequality constraints: a min / max distance across one revolute
joint as that joint's angle range (`reference.pybullet_engine.joint_limits`), against the
converged verlet reference (the project's truth for limits: an engaging limit is an
impact, no smooth DAE), and the limits it refuses with their reason."""

from __future__ import annotations

import numpy as np
import pytest

import verlet
from experiments.truth import REFERENCE_TOLERANCE
from reference.pybullet_engine import PybulletEngine

ENGINE_TYPE = PybulletEngine
DT = 1 / 240
STEPS = 120  # 0.5 s
REFINE = 16  # the verlet reference's dt / 16 (experiments.truth)


def folding_pendulum(kind: str, bound: float, mirror: bool = False, dim: int = 2) -> verlet.Model:
    """A two-link pendulum (0.5 m links, 1 kg bobs) from a pin at the origin, its upper
    link horizontal and its lower one upright (90 degrees at the joint, the ends 0.707 m
    apart), with a ``kind`` bound [m] between the pin and the far bob: released, the
    lower link folds onto the upper one (unlimited the ends close to 0.50 m) and then
    opens (to beyond 0.82 m within 0.5 s). mirror: x -> -x (the joint bends the other
    way, q < 0). dim: 2, or 3 (the same in the x-z plane, gravity along -z)."""
    sign = -1.0 if mirror else 1.0
    pos = np.array([[0.0, 0.0], [0.5 * sign, 0.0], [0.5 * sign, 0.5]])
    if dim == 3:
        pos = np.c_[pos[:, 0], np.zeros(3), pos[:, 1]]
    return verlet.Model(
        positions=pos,
        masses=np.array([np.inf, 1.0, 1.0]),
        i=np.array([0, 1, 0]),
        j=np.array([1, 2, 2]),
        rest=np.array([0.5, 0.5, bound]),
        kinds=["equal", "equal", kind],
        gravity=(0.0, -9.81) if dim == 2 else (0.0, 0.0, -9.81),
    )


def reference(model: verlet.Model) -> verlet.Trajectory:
    """The converged verlet run (Gauss-Seidel SHAKE to REFERENCE_TOLERANCE at DT / 16)."""
    return verlet.simulate(
        model,
        DT / REFINE,
        STEPS * REFINE,
        record_every=REFINE,
        tolerance=REFERENCE_TOLERANCE,
        iterations=20_000,
    )


def ends_apart(positions: np.ndarray) -> np.ndarray:
    """shape (samples,) [m]: the pin-to-far-bob distance of `folding_pendulum`."""
    return np.linalg.norm(positions[:, 2] - positions[:, 0], axis=-1)


@pytest.mark.parametrize(
    "kind, bound, mirror",
    [("min", 0.6, False), ("min", 0.6, True), ("max", 0.75, False), ("max", 0.75, True)],
    ids=["min", "min-mirrored", "max", "max-mirrored"],
)
def test_a_folding_pendulum_holds_its_limit_to_one_steps_travel(engine, kind, bound, mirror):
    model = folding_pendulum(kind, bound, mirror)
    run = engine.simulate(model, DT, STEPS)
    truth = ends_apart(reference(model).positions)
    side = 1.0 if kind == "max" else -1.0
    beyond = float(np.max(side * (ends_apart(run.positions) - bound)))  # [m] past the bound
    # Bullet's joint limit (btMultiBodyJointLimitConstraint) is a row made once the joint
    # is found past its bound, a velocity-level stop: it pierces by up to the travel of
    # the step it is found in. The bound: the truth's largest travel in one step of DT
    # (1.05e-2 m min, 1.31e-2 m max), twice. Measured at 1/240 s: min pierced by 4.1e-3
    # m (6.9e-3 of its bound, 0.39 travels), max by 1.33e-2 m (1.8e-2, 1.01 travels:
    # it engages at its fastest), mirrored the same to 1e-15
    travel = float(np.abs(np.diff(truth)).max())
    assert beyond < 2 * travel
    # the limit acts: the run reaches its bound (the truth sits on it), which the
    # unlimited pendulum passes by more than 0.05 m (measured: to 0.498 m, 0.10 past the
    # min, and to 0.820 m, 0.07 past the max)
    assert beyond > -1e-3 and np.max(side * (truth - bound)) > -1e-9
    unlimited = folding_pendulum(kind, 1e-3 if kind == "min" else 2.0, mirror)
    free = ends_apart(engine.simulate(unlimited, DT, STEPS).positions)
    assert np.max(side * (free - bound)) > 0.05
    # the links stay rigid joints (reduced coordinates: rounding only)
    assert model.strain(run.positions)[:, :2].max() < 1e-12
    assert run.settings["joint_limits"] == "1 revolute ranges (changeDynamics)"


@pytest.mark.parametrize("erp, bound", [(0.0, 0.05), (0.8, 0.4)], ids=["erp-0", "erp-0.8"])
def test_the_global_erp_pushes_a_pierced_limit_back_out_as_a_rebound(engine, erp, bound):
    # the limit's row adds erp * pierce / dt of velocity (Bullet's positional error term,
    # left in the velocity), so at erp 0.8 the pendulum springs off its stop, where the
    # truth's inelastic stop holds it: its error over 0.5 s against the truth. Measured
    # 2.3e-2 m at erp 0 (the step of each impact), 1.9e-1 m at 0.8 (the rebound); the
    # bounds 0.05 and 0.4 a margin of 2 each, and the rebound is at least 4x the stop
    model = folding_pendulum("min", 0.6)
    truth = reference(model).positions
    error = {}
    for e in (0.0, erp):
        run = engine.simulate(model, DT, STEPS, erp=e)
        error[e] = float(np.linalg.norm(run.positions - truth, axis=-1).max())
    assert error[erp] < bound
    assert erp == 0.0 or error[erp] > 4 * error[0.0]


def _chain4_min(a: int, c: int) -> verlet.Model:
    """A pinned chain 0-1-2-3 (0.3 m links) with a min of 0.2 m between ``a`` and ``c``."""
    base = verlet.chain([0.3, 0.5, -0.2], 0.3, 0.1)
    return _with_min(base, a, c, 0.2)


def _with_min(base: verlet.Model, a: int, c: int, rest: float) -> verlet.Model:
    return verlet.Model(
        positions=base.positions,
        masses=base.masses,
        i=np.r_[base.i, a],
        j=np.r_[base.j, c],
        rest=np.r_[base.rest, rest],
        kinds=[*base.kinds, "min"],
        gravity=base.gravity,
    )


def _y_tree(pin_joint: bool) -> verlet.Model:
    """Two bobs 2 and 3 hanging from bob 1 under the pin 0 (pin_joint False), or two bobs
    1 and 2 hanging from the pin 0 (True), with a min between the two siblings."""
    if pin_joint:
        pos = np.array([[0.0, 0.0], [-0.2, -0.3], [0.2, -0.3]])
        i, j = np.array([0, 0]), np.array([1, 2])
    else:
        pos = np.array([[0.0, 0.0], [0.0, -0.3], [-0.2, -0.6], [0.2, -0.6]])
        i, j = np.array([0, 1, 1]), np.array([1, 2, 3])
    masses = np.r_[np.inf, np.ones(len(pos) - 1)]
    base = verlet.Model(
        positions=pos,
        masses=masses,
        i=i,
        j=j,
        rest=np.linalg.norm(pos[j] - pos[i], axis=1),
        gravity=(0.0, -9.81),
    )
    return _with_min(base, len(pos) - 2, len(pos) - 1, 0.1)


@pytest.mark.parametrize(
    "model, named",
    [
        (_chain4_min(0, 3), "not across one joint"),
        (_y_tree(pin_joint=False), "not across one joint"),
        (_y_tree(pin_joint=True), "not across one joint"),
        (folding_pendulum("min", 0.6, dim=3), "cone of a ball joint"),
        (folding_pendulum("min", 1.2), "beyond what links of 0.5 m and 0.5 m"),
        (folding_pendulum("min", 0.8), "the start pose breaks it"),
    ],
    ids=[
        "two-joints-apart",
        "siblings",
        "siblings-on-the-pin",
        "3d-ball-joint",
        "min-beyond-reach",
        "start-breaks-it",
    ],
)
def test_a_limit_that_is_not_one_revolute_joints_range_is_refused(engine, model, named):
    reason = engine.unsupported_reason(model)
    assert reason is not None and named in reason
    assert f"constraint {model.constraint_count - 1} (kind 'min'" in reason
    with pytest.raises(ValueError, match=named):
        engine.simulate(model, DT, 1)


def test_a_limit_across_one_joint_of_a_chain_maps():
    # the same chain with the min across the joint at bob 2 (its neighbours 1 and 3)
    assert PybulletEngine().unsupported_reason(_chain4_min(1, 3)) is None


def test_a_bound_the_links_always_keep_is_left_out(engine):
    # a max of 2 m between the ends of two 0.5 m links (beyond l1 + l2 = 1 m) holds in
    # every pose: no joint range, the run the unlimited one to the last bit
    run = engine.simulate(folding_pendulum("max", 2.0), DT, 10)
    assert run.settings["joint_limits"] == "0 revolute ranges (changeDynamics)"
    free = engine.simulate(verlet.chain([np.pi / 2, np.pi], 0.5, 1.0), DT, 10)
    np.testing.assert_array_equal(run.positions, free.positions)
