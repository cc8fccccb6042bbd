"""MuJoCo's mapping of a model's timeline (`verlet.timeline`): equalities switched off.

A pin that the timeline releases is built as a body from the start: the model is built
as the releases leave it (`verlet.timeline.released_model`: each released particle has
its release mass, so the spanning trees reach it as a bob, or, when no pin is left in its
part, as the free root on slide joints), and a ``connect`` equality holds that bob at its pin
(`add_holds`, the loops' solref and solimp) until the event switches it off. With the
setting ``pins`` = ``connect`` every other pin is such a held bob too, never switched off
(`reference.mujoco_pins`); the loops are then those of that build (``built``). A removed
constraint that is a loop (a rigid constraint off the spanning trees) is its tendon
equality, switched off the same way. An equality is switched off between two `mj_step`s:
``data.eq_active`` (MuJoCo's run-time switch) and ``model.eq_active0`` both, because
`mujoco.rollout` sets ``eq_active`` to ``eq_active0`` at its start unless it is one of its
controls (a trap like its zeroed ``xfrc_applied``; tested). The solver's warmstart
(``qacc_warmstart``) is carried across the switch, as a plain mj_step loop carries it.

What does not map, refused per model with the reason: pinning a particle where it is (a
pin is the world or an equality to a world point fixed at compile time) and removing a
constraint that is a link of the trees (a hinge or ball joint, which no switch takes out),
a compliant one (a tendon spring) or an inequality (a limited tendon).
"""

from __future__ import annotations

import mujoco
import numpy as np

from reference.mujoco_build import Layout
from reference.topology import equalities, forest_of
from verlet import Model, timeline

HOLD = "hold"  # the name prefix of a released pin's connect equality


def events_reason(model: Model, built: Model | None = None) -> str | None:
    """Why MuJoCo cannot apply ``model``'s timeline (its first event that does not map),
    or None; ``built``: the model as MuJoCo builds it (`reference.mujoco_pins.built_model`;
    None: as the releases leave it)."""
    loops = _loop_equality(model, built)
    for k, e in enumerate(model.events):
        where = f"event {k} ({e.kind} at t = {e.time:g} s)"
        if e.kind == "pin":
            return (
                f"{where}: pinning particle {e.index} where it is does not map (a pin is the "
                "world, or an equality to a world point fixed when the model is compiled)"
            )
        if e.kind == "remove" and e.index not in loops:
            kind = str(model.kinds[e.index])
            what = (
                "an inequality (a limited tendon)"
                if kind != "equal"
                else "compliant (a tendon spring)"
                if model.compliance[e.index] > 0
                else "a link of the spanning trees (a joint, which no switch takes out)"
            )
            return (
                f"{where}: constraint {e.index} is {what}; only a loop's tendon equality "
                "can be switched off"
            )
    return None


def _loop_equality(model: Model, built: Model | None = None) -> dict[int, int]:
    """{model constraint: its tendon equality's index} for the loops of ``built``, the
    model as MuJoCo builds it (None: `verlet.timeline.released_model`), its equalities
    only; the loops' equalities come first."""
    if built is None:
        built = timeline.released_model(model)
    number = np.flatnonzero(built.kinds == "equal")  # equalities(built)'s constraints
    loops = forest_of(equalities(built)).loops
    return {int(number[c]): e for e, c in enumerate(loops.tolist())}


def add_holds(
    spec: mujoco.MjSpec,
    held: list[int],
    layout: Layout,
    solref: tuple[float, float],
    solimp: tuple[float, ...],
) -> int:
    """A connect equality ``hold{p}`` for every particle p of ``held`` (the released pins,
    `reference.mujoco_pins.held`), holding its bob (body ``link{k}`` of ``layout``, the
    point (0, 0, -L) in its frame) where the body is in the built pose: its pin. Added
    after every other equality (the loops'); returns how many."""
    body_of = {int(p): k for k, p in enumerate(layout.particles)}
    for p in held:
        k = body_of[p]
        spec.add_equality(
            name=f"{HOLD}{p}",
            type=mujoco.mjtEq.mjEQ_CONNECT,
            objtype=mujoco.mjtObj.mjOBJ_BODY,
            name1=f"link{k}",
            name2="world",
            data=[0.0, 0.0, -float(layout.lengths[k])] + [0.0] * 9,
            solref=list(solref),
            solimp=list(solimp),
        )
    return len(held)


def switches(
    model: Model, built: Model, m: mujoco.MjModel, dt: float, steps: int
) -> list[tuple[int, list[int]]]:
    """The equalities of the compiled ``m`` (built from ``built``) each event step of
    ``model`` switches off: (step k, equality ids), k increasing and < steps
    (`verlet.timeline.schedule`)."""
    loops = _loop_equality(model, built)
    out = []
    for k, group in timeline.schedule(model, dt, steps):
        # a hold by its particle, a loop's tendon equality (`build_spec` names it loop{e});
        # events_reason refused the rest
        names = [
            f"{HOLD}{e.index}" if e.kind == "release" else f"loop{loops[e.index]}" for e in group
        ]
        out.append((k, [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, n) for n in names]))
    return out


def switch_off(m: mujoco.MjModel, d: mujoco.MjData, ids: list[int]) -> None:
    """Equalities ``ids`` stop acting from the next mj_step on (and in every later rollout:
    `mujoco.rollout` restarts ``eq_active`` from ``eq_active0``)."""
    for e in ids:
        d.eq_active[e] = 0
        m.eq_active0[e] = 0
