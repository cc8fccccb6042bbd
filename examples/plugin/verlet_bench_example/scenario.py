"""The dumbbell: two point masses on a rigid rod, thrown spinning under gravity. Its centre
of mass flies the parabola of the throw and the rod turns at its initial rate for ever
(no torque about the centre of mass), which makes it a clean check of how a solver keeps
a rotation; the bench scores it against its DAE truth (``truth = "dae"``).
"""

from __future__ import annotations

import numpy as np

from experiments.scenarios import Param, Scenario, ScenarioType
from verlet import Model


def dumbbell_state(
    length: float, mass1: float, mass2: float, speed: float, angle: float, spin: float
) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities (2, 2) [m, m/s] at t = 0: the rod along +x with its centre
    of mass at the origin, thrown at ``speed`` [m/s] and ``angle`` [deg] above the
    horizontal, turning at ``spin`` [rad/s] (counter-clockwise) about its centre of mass."""
    total = mass1 + mass2
    offsets = np.array([[-mass2 / total * length, 0.0], [mass1 / total * length, 0.0]])
    a = np.radians(angle)
    throw = speed * np.array([np.cos(a), np.sin(a)])
    turning = spin * np.stack([-offsets[:, 1], offsets[:, 0]], axis=1)  # spin z x r
    return offsets, throw + turning


def dumbbell(
    length: float = 0.5,
    mass1: float = 1.0,
    mass2: float = 0.5,
    speed: float = 4.0,
    angle: float = 60.0,
    spin: float = 6.0,
) -> Scenario:
    """The dumbbell scenario built from its parameters (see `DUMBBELL`)."""
    positions, velocities = dumbbell_state(length, mass1, mass2, speed, angle, spin)
    model = Model(
        positions=positions,
        velocities=velocities,
        masses=[mass1, mass2],
        i=[0],
        j=[1],
        rest=[length],
        name="dumbbell",
    )
    return Scenario(
        name="dumbbell",
        params={
            "length": length,
            "mass1": mass1,
            "mass2": mass2,
            "speed": speed,
            "angle": angle,
            "spin": spin,
        },
        model=model,
        duration=2.0,
        truth="dae",
        size=length,
        description=f"dumbbell thrown at {speed:g} m/s spinning at {spin:g} rad/s",
    )


# The catalogue entry the entry point names, declared as the built-in scenarios are.
DUMBBELL = ScenarioType(
    "dumbbell",
    dumbbell,
    (
        Param("length", "float", 0.5, "m", "rod length", 1e-3, 1e3),
        Param("mass1", "float", 1.0, "kg", "mass at the rod's -x end", 1e-6, 1e6),
        Param("mass2", "float", 0.5, "kg", "mass at the rod's +x end", 1e-6, 1e6),
        Param("speed", "float", 4.0, "m/s", "throw speed of the centre of mass", 0, 1e3),
        Param("angle", "float", 60.0, "deg", "throw angle above horizontal", -90, 90),
        Param("spin", "float", 6.0, "rad/s", "turn rate about the centre of mass", -1e3, 1e3),
    ),
    "two point masses on a rigid rod, thrown spinning (an example plug-in)",
    "dae",
)
