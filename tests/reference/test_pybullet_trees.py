"""What the planar-tree pybullet adapters (multibody and p2p rope) share through
`PlanarTreeBase`: the wind, a constant force at each bob applied every substep."""

from __future__ import annotations

import numpy as np
import pytest

import verlet
from reference.pybullet_engine import PybulletEngine
from reference.pybullet_p2p_engine import PybulletP2PEngine
from tests.reference.helpers import G, with_forces


@pytest.mark.parametrize(
    "engine_type", [PybulletEngine, PybulletP2PEngine], ids=["multibody", "p2p"]
)
def test_wind_is_a_constant_force_at_each_bob(engine_type):
    engine = engine_type()
    base = verlet.chain([0.3, 0.5, -0.2], 0.1, 0.1)
    windy, tilted = with_forces(base, wind=(0.2, 0.0)), with_forces(base, gravity=(2.0, -G))
    a = engine.simulate(windy, 1 / 240, 500)
    b = engine.simulate(tilted, 1 / 240, 500)
    # equal masses: wind / m adds to gravity; the force acts at the bob's centre of mass
    # (the multibody's link CoM, the sphere's centre), so it adds no torque
    np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-12)
    assert np.abs(a.positions[-1] - engine.simulate(base, 1 / 240, 500).positions[-1]).max() > 0.01
    assert "applyExternalForce" in a.settings["wind"]
