"""How the MuJoCo adapter holds a model's pins: the engine setting ``pins``.

- ``world``: a pinned particle is the world: the links span the model from the pins
  (`reference.topology.forest_of`), and every rigid constraint the trees leave out (a
  second pin's links, the links where two pins' trees meet) is a tendon equality. A pin the
  timeline releases is a bob held by a connect equality (`reference.mujoco_events`).
- ``connect``: every pin that a constraint ties to a moving particle is a bob, held at its
  point by a connect equality (the loops' solref and solimp), as a released pin is; its
  mass is the mean of its moving neighbours' (a release's default, so a run whose pin is
  released is, to the bit, the plain run until the event: tested). A part that no world pin
  is left to hold hangs from a free root on slide joints (its lowest-indexed particle, a
  held pin). A pin that the timeline releases is switched off at its event either way.
- ``auto`` (the default): ``connect`` where the model has two or more such pins, the
  integrator is RK4 and the equalities' time constant is at least one timestep; ``world``
  otherwise (or where ``connect`` cannot be built). The run's settings record which build
  was used (``pins``) and why (``pins_mapping``).

Why ``auto``: measured against the DAE or exact truth, max position error over the run
(dt 1/240 s, no substeps; ``tests/reference/test_mujoco_pins.py`` asserts the rows of the
rope and the cloth with margins):

| model (duration) | RK4 world | RK4 connect | Euler world | Euler connect |
|---|---|---|---|---|
| hanging rope (2 s) | 3.7e-3 | 1.4e-5 | 2.4e-3 | 4.7e-3 |
| cloth 6x6 (2 s) | 1.0e-2 | 1.4e-5 | 7.2e-3 | 1.3e-2 |
| cloth-3d 6x6 (1 s) | 3.8e-2 | 3.4e-2 | 0.11 | 0.16 |
| pendulum 60 degrees (2 s, one pin) | 8.5e-10 | 2.5e-7 | 6.5e-3 | 6.5e-3 |
| ragdoll (2 s, one pin) | 4.5e-5 | 8.7e-5 | 0.15 | 0.15 |

With RK4 and two pins, the held build is 250 to 750 times closer to the truth (cloth-3d,
chaotic beyond 1 s, 1.1 times); with Euler it is twice as far; on a single-pin tree the
world build has no equality at all and the connect only adds a soft one. The held build
stays accurate over MuJoCo's softness range: at eq_impedance 0.9999 and eq_timeconst
1/240, 1/120, 0.01, 0.02 s (RK4, 2 s) the held cloth is 5.1e-5, 1.4e-5, 3.4e-5, 1.4e-4 m
off, the world one 2.7e-3, 1.0e-2, 1.2e-2, 1.5e-2 m; the rope 4.7e-5 .. 1.0e-5 m against
1.3e-3 .. 1.3e-2 m. Below one timestep it fails: at eq_timeconst 0.48 timesteps (0.002 s
at 1/240 s) the held rope blows up at 0.13 s (and the cloth at 0.30 s with d = 0.9), where
the world build runs (6.0e-3 m); at 0.6 timesteps the held build is still the closer
(rope 5.2e-4 against 6.7e-4 m, cloth 1.0e-4 against 4.8e-4 m). At d = 0.9 the give of the
soft equalities dominates both builds (cloth 1.2e-2 against 1.1e-2 m at 2 timesteps, rope
2.4e-3 against 5.2e-3 m).

Why it is more accurate (probes over `experiments.scenarios`, RK4 unless said; the
velocity product Jdot qdot of each equality row by central differences of MuJoCo's
efc_pos along qvel, every 10th step of 2 s):
- MuJoCo's reference acceleration aref of a connect equality carries the velocity product:
  aref - (-b v - k r) = -Jdot qdot (share 1.000, median over the rows where |Jdot qdot| > 1
  m/s^2); a tendon equality's carries none of it (share 0.000). A tendon's constraint
  acceleration J qacc is held at -b v - k r while its length also changes by Jdot qdot, so
  its violation settles where the reference spring (k = 1 / tc^2) balances that: about
  tc^2 |Jdot qdot|.
- The world build's tendons are the pins' second links (to a world site) and the links
  where the two pins' trees meet, whose ends swing in different trees: max tc^2 |Jdot
  qdot| 2.8e-3 m (rope), 3.1e-4 m (cloth), their max violation 2.75e-3 and 2.2e-4 m; that
  stretch is the error. In the held build a pin's links are hinges of the one tree, its
  hold a connect (violation 1.1e-5 m rope, 7.2e-7 m cloth, against tc^2 |Jdot qdot|
  9.8e-3 and 3.2e-4 m it compensates), and the cloth's remaining tendons join particles
  of one tree: tc^2 |Jdot qdot| at most 3.3e-10 m, violation 4.4e-8 m.
- Not the trees' shape or depth: the world build grown from the left pin alone (one tree,
  as the held build's, the right pin's links tendons to its world site) is as far off as
  the usual two trees (rope 2.4e-3 m, cloth 1.0e-2 m), and the held tree is twice as deep
  as either world tree. Not the held bob's mass: ten times the neighbours' mean (the right
  pin held) moves the error from 1.37e-5 to 1.33e-5 m (rope), 9.1e-6 to 1.2e-5 m (cloth).
- Why Euler loses with it: its step moves q along a straight line, off the connect's
  curved constraint by h^2 |Jdot qdot| / 2 a step, which the reference spring holds at
  the same order (measured violation 5.1e-4 m on the held rope at 0.5 s, against 1.2e-6
  m with RK4, whose step follows the curve to O(h^5)).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from verlet import Model, timeline

PINS = ("auto", "world", "connect")
# the integrator under which `auto` holds the pins by connect equalities (measured above)
CONNECT_INTEGRATOR = "rk4"


def holdable(model: Model) -> np.ndarray:
    """The pins of ``model`` (shape (p,), ascending) that a constraint ties to a moving
    particle: the ones a connect build holds by an equality (a pin among pins only is left
    as the world: it holds nothing that moves)."""
    moving = ~model.pinned
    touched = np.zeros(model.particle_count, bool)
    touched[model.i[moving[model.j]]] = True
    touched[model.j[moving[model.i]]] = True
    return np.flatnonzero(model.pinned & touched)


def auto_reason(model: Model, integrator: str, timeconst: float, timestep: float) -> str | None:
    """Why ``auto`` builds ``model`` (as its releases leave it) with the pins as the world,
    or None when it holds them by connect equalities: integrator (MuJoCo's name),
    timeconst [s] of the equalities' solref, timestep [s] of one mj_step."""
    if integrator != CONNECT_INTEGRATOR:
        return f"integrator {integrator}: with Euler (and implicitfast) the held nets are worse"
    if timeconst < timestep:
        return (
            f"eq_timeconst {timeconst:g} s is below one timestep ({timestep:g} s): the held "
            "build blows up at 0.48 timesteps"
        )
    count = holdable(model).size  # a pin the timeline releases counts: it is held until then
    if count < 2:
        return (
            f"{count} pin{'s' * (count != 1)} holding moving particles (a connect would "
            "only add a soft constraint)"
        )
    return None


def built_model(model: Model, pins: str) -> Model:
    """``model`` as MuJoCo builds it, with no timeline: as its releases leave it at t = 0
    (`verlet.timeline.released_model`), and with ``pins`` = ``connect`` every pin of
    `holdable` a moving particle of the mean mass of its moving neighbours."""
    built = timeline.released_model(model)
    if pins != "connect":
        return built
    masses = np.array(built.masses)
    for p in holdable(built).tolist():
        near = np.concatenate([built.j[built.i == p], built.i[built.j == p]])
        masses[p] = float(np.mean(built.masses[near][np.isfinite(built.masses[near])]))
    return dataclasses.replace(built, masses=masses)


def held(model: Model, pins: str) -> list[int]:
    """The particles a connect equality holds at their pins: the ones ``model``'s timeline
    releases (timeline order); with ``pins`` = ``connect`` those and every other pin of
    `holdable`, ascending (the plain model's order: its equalities, and so the solver's
    rows, are then the same whether a pin is released or not)."""
    out = [e.index for e in model.events if e.kind == "release"]
    if pins == "connect":
        out = sorted({*out, *holdable(timeline.released_model(model)).tolist()})
    return out
