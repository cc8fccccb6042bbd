"""The DAE truth with area / volume constraints, the compliant chain at rest, and the
engines that have no such constraint refusing them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import verlet
from experiments.scenarios import make_scenario
from reference import dae_system
from reference.dae_engine import DaeEngine
from reference.registry import get_engine
from tests.reference.helpers import G
from verlet.area import measure

ENGINE_TYPE = DaeEngine


def run(engine: DaeEngine, model: verlet.Model, dt: float, steps: int, **settings):
    """The DAE without the disk cache (every test solves afresh)."""
    return engine.simulate(model, dt, steps, cache=False, **settings)


def ring(n: int, edge_compliance: float, area_compliance: float) -> verlet.Model:
    """A ring of n particles of 0.01 kg on an ellipse (0.2 m by 0.15 m), its top one
    pinned, edges compliant, area rigid (0) or compliant, released at rest."""
    scen = make_scenario(
        "soft-body",
        {
            "particles": n,
            "mass": 0.01 * (n - 1),
            "edge_compliance": edge_compliance,
            "area_compliance": area_compliance,
        },
    )
    return scen.model


def test_a_compliant_hanging_chain_at_rest_stretches_each_link_by_its_load(engine):
    # closed form: link k carries the weight m g (n - k) of the particles below it and
    # stretches by c m g (n - k); started there at rest the DAE stays (every force
    # balances), to its tolerances: rtol = atol = 1e-12, measured 7e-16 m, bound 1e-10 m
    n, c, m = 5, 2e-3, 0.05
    stretch = c * m * G * (n - np.arange(n))
    y = -np.concatenate([[0.0], np.cumsum(0.1 + stretch)])
    model = verlet.Model(
        positions=np.stack([np.zeros(n + 1), y], axis=1),
        masses=np.r_[np.inf, np.full(n, m)],
        i=np.arange(n),
        j=np.arange(1, n + 1),
        rest=np.full(n, 0.1),
        compliance=np.full(n, c),
    )
    tr = run(engine, model, 1 / 240, 120)
    assert np.max(np.abs(tr.positions - model.positions)) < 1e-10


@pytest.mark.parametrize("area_compliance", [0.0, 0.05], ids=["rigid-area", "compliant-area"])
def test_a_ring_keeps_its_area_and_energy(engine, area_compliance):
    # no drag: energy (kinetic, gravity, edges, area) is conserved, to the integration's
    # rtol 1e-12 over 0.25 s (measured 1.6e-13 of m g times the height, bound 1e-10); a
    # rigid area is held at every sample by the projection (measured 1e-15, bound 1e-12)
    # and before it by the acceleration-level row (drift measured 1.5e-15, bound 1e-12;
    # with the quadratic term v^T H v left out it is 2.6e-4)
    model = ring(8, 1e-3, area_compliance)
    tr = run(engine, model, 1 / 240, 60)
    system = dae_system.build(model)
    energy = dae_system.energy(system, tr.positions, tr.velocities)
    scale = float(np.sum(model.masses[1:]) * G * 0.3)  # m g times the ring's height
    assert np.max(np.abs(energy - energy[0])) < 1e-10 * scale
    area = measure(tr.positions, model.areas[0].indices)
    if area_compliance == 0.0:
        assert np.max(np.abs(area / model.areas[0].target - 1)) < 1e-12
        assert tr.info["drift"] < 1e-12
    else:
        assert np.min(area) < model.areas[0].target  # it swings: the area gives


def test_an_icosahedron_keeps_its_volume_and_energy(engine):
    # the 3-D row (quadratic term of the trilinear volume), as the ring's, over 0.1 s:
    # measured energy 2.8e-13, volume 9e-16, drift 1.6e-15 (1.2e-6 without the term)
    scen = make_scenario("soft-body-3d", {})
    model = scen.model
    tr = run(engine, model, 1 / 240, 24)
    system = dae_system.build(model)
    energy = dae_system.energy(system, tr.positions, tr.velocities)
    scale = float(np.sum(model.masses[1:]) * G * 0.3)
    assert np.max(np.abs(energy - energy[0])) < 1e-10 * scale
    volume = measure(tr.positions, model.areas[0].indices)
    assert np.max(np.abs(volume / model.areas[0].target - 1)) < 1e-12
    assert tr.info["drift"] < 1e-12
    assert np.max(np.abs(tr.positions[-1] - model.positions)) > 1e-3  # it moved (2.6 mm)


def test_xpbd_converges_to_the_dae_with_substeps(engine):
    # XPBD with compliance is first order in h: 4x the substeps cut the error about 4x
    # (measured 3.8x on this ring at 0.25 s: 1.35e-2 m to 3.6e-3 m); 2x is the bar
    model = ring(8, 1e-3, 0.0)
    truth = run(engine, model, 1 / 240, 60)
    errors = []
    for substeps in (4, 16):
        tr = verlet.simulate(model, 1 / 240, 60, method="xpbd", substeps=substeps)
        errors.append(float(np.max(np.linalg.norm(tr.positions - truth.positions, axis=-1))))
    assert errors[1] < errors[0] / 2


@pytest.mark.parametrize("name", ["pymunk", "pybullet", "mujoco", "exact"])
def test_engines_without_area_constraints_refuse_them_in_one_line(name):
    reason = get_engine(name).unsupported_reason(ring(8, 1e-3, 0.0))
    assert reason is not None and "\n" not in reason
    if name in ("pymunk", "pybullet", "mujoco"):  # planar engines: the area is the reason
        assert "area constraint" in reason


@pytest.mark.parametrize(
    "event",
    [verlet.Event(0.1, "pin", 4), verlet.Event(0.1, "remove", 2)],
    ids=["pin", "remove-edge"],
)
def test_the_area_survives_an_event_in_the_truth_and_the_solver(engine, event):
    # the DAE rebuilds the model at the event (verlet.timeline.model_after): its area
    # constraint must come with it; xpbd converges to it at first order as before the
    # event (measured 0.028 m at 1 substep, 0.0025 at 16 for the pin; 11x, bar 4x)
    model = dataclasses.replace(ring(8, 1e-3, 0.0), events=(event,))
    truth = run(engine, model, 1 / 240, 60)
    area = measure(truth.positions, model.areas[0].indices)
    assert np.max(np.abs(area / model.areas[0].target - 1)) < 1e-12
    errors = []
    for substeps in (1, 16):
        tr = verlet.simulate(model, 1 / 240, 60, method="xpbd", substeps=substeps)
        errors.append(float(np.max(np.linalg.norm(tr.positions - truth.positions, axis=-1))))
    assert errors[1] < errors[0] / 4


@pytest.mark.parametrize(("method", "order"), [("shake", 2), ("jakobsen", 1)])
def test_the_soft_body_converges_to_the_dae_truth_with_spring_forces(engine, method, order):
    # scenario soft-body: compliant edges, a rigid area. jakobsen and shake make the
    # edges the DAE's own springs (verlet.springs) and project the area; SHAKE's step is
    # second order (max position error over 0.5 s: measured ratios 4.12 and 3.99 per
    # halving of dt from 1/480 s), Jakobsen's relaxation first (1.96, 1.98): the ratio of
    # each halving must be within 2^order x (1 +- 0.15)
    model = make_scenario("soft-body", {}).model
    errors = []
    for dt in (1 / 480, 1 / 960, 1 / 1920):
        steps = round(0.5 / dt)
        truth = run(engine, model, dt, steps)
        iterations = 5000 if method == "shake" else 50
        tr = verlet.simulate(model, dt, steps, method=method, iterations=iterations)
        assert tr.blew_up_at is None and tr.settings["compliance_mapping"] == "spring forces"
        errors.append(float(np.max(np.linalg.norm(tr.positions - truth.positions, axis=-1))))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all(np.abs(ratios / 2**order - 1) < 0.15), ratios
