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
- ``auto`` (the default): ``connect`` where the model has two or more such pins and the
  integrator is RK4, ``world`` otherwise (or where ``connect`` cannot be built); the run's
  settings record which build was used (``pins``) and why (``pins_mapping``).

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
1/240 .. 0.02 s the cloth with its right pin held stays within 5.4e-5 m, the world one
2.7e-3 .. 1.5e-2 m (an earlier session's measurement).

Why it is more accurate (the commands: ``python`` probes over `experiments.scenarios`, RK4):
- Not the trees' shape or depth: the world build grown from the left pin alone (one tree,
  as the held build's, the right pin's links tendons to a world site) is as far off as the
  usual two trees (rope 2.4e-3 m, cloth 1.0e-2 m); the held build's one tree is twice as
  deep as either of the world build's.
- Not the held bob's mass: ten times the neighbours' mean (the right pin held) moves the
  error from 1.37e-5 to 1.33e-5 m (rope) and from 9.1e-6 to 1.2e-5 m (cloth).
- The tendon equalities that close a loop through the world (a tendon to a pin's site, or
  between trees of two world pins) drift by tc^2 |Jdot qdot|: MuJoCo's constraint
  acceleration is J qacc, without the velocity product Jdot qdot (a rotating rod's
  centripetal term, v^2 / L along it), so the reference spring (stiffness 1 / tc^2) holds
  the violation where it balances that term. Measured on the world rope: max violation
  2.6e-3 m against tc^2 |Jdot qdot| = 2.5e-3 m (finite differences of the residuals along
  qdot), cloth 2.1e-4 against 3.0e-4; that stretch is the error. In the held build the
  same prediction is 7.6e-3 m (rope) and 3.2e-4 m (cloth), but the violations stay at
  7.6e-6 and 5.9e-7 m with RK4 (and reach 1.2e-3 and 2.1e-4 m with Euler, as the
  prediction says). Why RK4's stages keep a connect-held net on its constraints where they
  do not keep a tendon to the world is not established here.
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


def auto_reason(model: Model, integrator: str) -> str | None:
    """Why ``auto`` builds ``model`` (as its releases leave it) with the pins as the world,
    or None when it holds them by connect equalities."""
    if integrator != CONNECT_INTEGRATOR:
        return f"integrator {integrator}: with Euler (and implicitfast) the held nets are worse"
    count = holdable(timeline.released_model(model)).size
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
