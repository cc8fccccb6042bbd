"""Newton's XPBD (``newton.solvers.SolverXPBD``) on the model's particles and springs.

Every model maps: particles and pins (`reference.newton_common`), each constraint a spring
whose XPBD compliance is 1 / ke: the model's compliance, and for a rigid constraint
``rigid_compliance`` (default 0: ke infinite, alpha = 0, a hard constraint). The algorithm
is the verlet solver's ``xpbd`` (Macklin, Muller and Chentanez 2016): predict with the
velocity, then ``iterations`` passes of each constraint's multiplier update, the velocity
(x - x_old) / h. Its details differ, each measured in tests/reference/test_newton.py:
- a pass is Jacobi, not Gauss-Seidel: every spring's correction is computed from the same
  positions and the sum of them applied at once (no averaging, no relaxation for springs;
  ``soft_body_relaxation`` acts on tetrahedra only). On a chain a pass moves the error less
  than a sweep does (the rope at 1/240 s, 1 s: 0.082 m from the verlet solver's xpbd at
  10 iterations, 0.0056 m at 100); on a net of rigid springs the sum overshoots: the 6x6
  cloth at 1/240 s explodes at 2 iterations (tested); without its side wind it is still
  35-45 % stretched at 10 and 50, with it it explodes at 10 (at 0.33 s), where
  Gauss-Seidel holds it within 1 %;
- converged, the two still differ where the compliance is large: XPBD's positions are the
  sum of corrections along the gradients of the moment they were made, so the order of
  the passes moves the fixed point (rope, compliance 1e-3 m/N, 100 and 1000 iterations:
  3.1e-3 m apart, 40x the float32 floor; at 1e-4 m/N they agree to the floor);
- the first step is x1 = x0 + h (v0 + h g) (semi-implicit Euler), the verlet solver's
  ``tutorial`` start for a model released at rest;
- float32 throughout (the floor each run measures, `reference.newton_common`);
- the multipliers restart from 0 every substep, as in the verlet solver.
Newton's own default is 2 iterations; this adapter's is 10, the verlet solver's.
"""

from __future__ import annotations

from reference.newton_common import NewtonBase, newton_settings


class NewtonXpbdEngine(NewtonBase):
    """Newton's SolverXPBD: particles, springs of the model's compliance, pins of mass 0."""

    name = "newton-xpbd"
    solver_name = "SolverXPBD"
    passes = "Jacobi (the springs' corrections summed)"
    settings_spec = newton_settings(
        "XPBD passes per substep (Newton's default: 2)",
        0.0,
        0.0,
        "XPBD compliance of the model's rigid constraints (0: hard)",
    )
