"""Constraint orderings: along chains (for the direct solve) and by colour (for
Gauss-Seidel without a sequential dependency). Setup-time only, never per step."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _greedy_colors(ci, cj, n):
    m = ci.shape[0]
    colors = np.empty(m, np.int64)
    # used[p, k] is True when particle p already has a constraint of colour k
    max_colors = 64
    used = np.zeros((n, max_colors), np.bool_)
    for c in range(m):
        k = 0
        while used[ci[c], k] or used[cj[c], k]:
            k += 1
        colors[c] = k
        used[ci[c], k] = True
        used[cj[c], k] = True
    return colors


def color_order(ci: np.ndarray, cj: np.ndarray, n: int) -> tuple[np.ndarray, int]:
    """A permutation of the constraints grouping them by colour, no two constraints of a
    colour sharing a particle (greedy edge colouring; 2 colours for a chain, 4 for a
    grid). Consecutive constraints within a colour are independent, so the CPU can
    overlap them. Returns (permutation shape (m,), number of colours)."""
    if ci.size == 0:
        return np.zeros(0, np.int64), 0
    colors = _greedy_colors(ci.astype(np.int64), cj.astype(np.int64), int(n))
    return np.argsort(colors, kind="stable"), int(colors.max()) + 1


def chain_order(ci: np.ndarray, cj: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Order and orient the constraints along chains: returns (new i, new j), shape (m,)
    each, such that consecutive constraints sharing a particle satisfy j[c] == i[c + 1];
    None when the constraint graph is not a union of simple paths (a particle with more
    than two constraints, or a loop)."""
    m = ci.size
    degree = np.bincount(np.concatenate([ci, cj]), minlength=n)
    if m and degree.max() > 2:
        return None
    adj: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for c in range(m):
        adj[int(ci[c])].append((int(cj[c]), c))
        adj[int(cj[c])].append((int(ci[c]), c))
    seen = np.zeros(m, bool)
    new_i, new_j = [], []
    starts = [p for p in range(n) if degree[p] == 1]
    for start in starts:
        p = start
        while True:
            nxt = [(q, c) for q, c in adj[p] if not seen[c]]
            if not nxt:
                break
            q, c = nxt[0]
            seen[c] = True
            new_i.append(p)
            new_j.append(q)
            p = q
    if not seen.all():  # what is left lies on loops
        return None
    return np.array(new_i, np.int64), np.array(new_j, np.int64)
