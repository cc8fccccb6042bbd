"""MuJoCo's mapping of inequality distance constraints (`verlet.limits`): tendon limits.

A constraint of kind ``min`` (at least rest) or ``max`` (at most rest) is a spatial
tendon between its two bobs (or a bob and a world site at a pin), ``limited`` with the
range [rest, UNBOUNDED] or [0, rest]: MuJoCo's limit is one-sided (its force only pushes
the length back into the range), soft as its equalities are, with the same solref and
solimp. The links, loops and springs are built from the model's equalities alone
(`reference.topology.equalities`), so a limit is never a link of the spanning trees nor
a loop's equality.
"""

from __future__ import annotations

import mujoco
import numpy as np

from reference.mujoco_build import Layout, two_site_tendon
from reference.mujoco_state import to_mujoco
from verlet import Model

UNBOUNDED = 1e10  # [m]: the open end of a min limit's range (MuJoCo needs two numbers)


def add_limits(
    spec: mujoco.MjSpec,
    model: Model,
    layout: Layout,
    solref: tuple[float, float],
    solimp: tuple[float, ...],
) -> int:
    """Add a limited spatial tendon for every inequality constraint of ``model`` to
    ``spec`` (built by `build_spec` from ``layout``, bodies named ``link{k}``), after
    every other tendon. Returns how many."""
    body_of = {int(p): k for k, p in enumerate(layout.particles)}
    limited = np.flatnonzero(model.kinds != "equal")
    for e, c in enumerate(limited):
        ends = []
        for particle in (int(model.i[c]), int(model.j[c])):
            if particle in body_of:
                k = body_of[particle]
                ends.append((spec.body(f"link{k}"), [0.0, 0.0, -layout.lengths[k]]))
            else:  # a pin
                ends.append((spec.worldbody, to_mujoco(model, model.positions[particle])))
        tendon = two_site_tendon(spec, f"limit{e}", ends)
        rest = float(model.rest[c])
        tendon.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        tendon.range = [rest, UNBOUNDED] if model.kinds[c] == "min" else [0.0, rest]
        tendon.solref_limit = list(solref)
        tendon.solimp_limit = list(solimp)
    return int(limited.size)
