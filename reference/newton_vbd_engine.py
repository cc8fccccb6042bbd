"""Newton's vertex block descent (``newton.solvers.SolverVBD``) on the model's particles
and springs.

VBD (Chen, Li, Macklin and Yuksel 2024) takes a backward-Euler step: it minimises the
incremental potential (inertia + h^2 x the springs' and gravity's energy) by sweeping the
particles colour by colour (`ModelBuilder.color`), each a 3x3 Newton step on its own
position, ``iterations`` sweeps per substep. Every model maps, with springs of ke =
1 / compliance; VBD has no hard constraint, so a rigid constraint is a spring of
``rigid_compliance`` (default 1e-4 m/N, ke = 1e4 N/m, the top of the range of Newton's
own cloth examples: a bob of 1 kg hangs 9.8e-4 m low). Measured with this adapter over
1 s at 1/240 s and 10 sweeps (the cloth's pair and the sag are tests in
tests/reference/test_newton.py):
- stiffer is not better: the block descent's 3x3 steps overshoot where a spring is stiff
  against the particle's inertia (ke h^2 / m >> 1): the rope stays together at 1e-4 m/N
  (strain 19 %) and explodes at 1e-8; the 6x6 cloth holds at 1e-4 (2 %) and explodes at
  1e-6 (10 sweeps) and 1e-8 (50);
- the sag of a hanging bob is the spring's, m g compliance (at rest, converged);
- float32 throughout (the floor each run measures, `reference.newton_common`).
Newton's own default is 10 iterations, this adapter's too.
"""

from __future__ import annotations

from reference.newton_common import NewtonBase, newton_settings


class NewtonVbdEngine(NewtonBase):
    """Newton's SolverVBD: particles, springs of the model's compliance, pins of mass 0."""

    name = "newton-vbd"
    solver_name = "SolverVBD"
    passes = "colour-by-colour vertex block descent"
    rigid = False
    color = True
    settings_spec = newton_settings(
        "VBD sweeps per substep (Newton's default: 10)",
        1e-4,
        1e-12,
        "spring compliance of the model's rigid constraints (VBD has no hard ones)",
    )
