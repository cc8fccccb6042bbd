"""This machine's floor for a constraint projection, measured by the bench in the same run
as the kernels it judges.

PERF_ANCHORS' "physical limit": a projection down a chain is bound by the latency of its
dependent chain, not by arithmetic or memory. Constraint k writes particle k + 1, which
constraint k + 1 reads next: load, sub, mul, add, sqrt, div, mul, store, and the next
constraint's load waits for that store. The floor kernel is that chain and nothing else:
one planar distance projection per link of a chain in index order (particle k to k + 1),
no index arrays, no branches, no convergence test. Its arithmetic is
`verlet.projections.project_jakobsen`'s, operation for operation, so on a chain the two
give the same positions bit for bit; a distance projection cannot beat it per constraint
and sweep without breaking the dependency (colouring). SHAKE's sweep can: its correction
runs along the previous step's bond, so its chain has a divide and no square root.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from verlet.copies import copy_rows


@njit(cache=True, error_model="numpy")
def floor_sweeps(x, w, rest, sweeps):
    """``sweeps`` Gauss-Seidel sweeps of distance projections down a planar chain, in place.

    x: shape (n, 2) [m], particle k + 1 joined to particle k by link k of length rest[k]
    (shape (n - 1,) [m]); w: shape (n,) inverse masses [1/kg], at least one of each
    link's two nonzero (the bench's rope). Returns the sweeps done.
    """
    m = rest.shape[0]
    for _ in range(sweeps):
        for k in range(m):
            wa = w[k]
            wb = w[k + 1]
            dx = x[k + 1, 0] - x[k, 0]
            dy = x[k + 1, 1] - x[k, 1]
            dist = np.sqrt(dx * dx + dy * dy)
            diff = (dist - rest[k]) / (dist * (wa + wb))
            cx = (x[k + 1, 0] - x[k, 0]) * diff
            cy = (x[k + 1, 1] - x[k, 1]) * diff
            x[k, 0] += cx * wa
            x[k, 1] += cy * wa
            x[k + 1, 0] -= cx * wb
            x[k + 1, 1] -= cy * wb
    return sweeps


@njit(cache=True, error_model="numpy")
def floor_repeatedly(x_pred, w, rest, sweeps, calls, x):
    """Project the prediction ``x_pred`` (n, 2) [m] ``calls`` times with `floor_sweeps`
    (``x`` reset to it each time, the way the bench's kernels are timed); returns the
    sweeps done in all."""
    total = 0
    for _ in range(calls):
        copy_rows(x, x_pred)
        total += floor_sweeps(x, w, rest, sweeps)
    return total
