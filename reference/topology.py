"""Which models are trees hanging from one pinned particle, and their link order.

Reduced-coordinate engines (pybullet multibody, MuJoCo, exact) need a tree of rigid
links rooted at a single pinned particle; `tree_of` finds it or says why not.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from verlet import Model


@dataclass(frozen=True)
class Tree:
    """A model read as a tree of links.

    root: the pinned particle. order: shape (links,), the non-root particles in
    breadth-first order (a parent always comes before its children). parent: shape
    (links,), the particle each of ``order`` hangs from. parent_link: shape (links,),
    index into ``order`` of the parent's link, -1 for links on the root. lengths:
    shape (links,) [m], rest length of each link. constraint: shape (links,), the
    model constraint each link stands for.
    """

    root: int
    order: np.ndarray
    parent: np.ndarray
    parent_link: np.ndarray
    lengths: np.ndarray
    constraint: np.ndarray

    @property
    def is_serial(self) -> bool:
        """True for a single chain: link k hangs from link k - 1."""
        return bool(np.all(self.parent_link == np.arange(-1, len(self.order) - 1)))


def tree_of(model: Model) -> Tree | str:
    """The model's tree, or a one-line reason why it is not a rigid tree of links."""
    n, m = model.particle_count, model.constraint_count
    pinned = np.flatnonzero(model.pinned)
    if pinned.size != 1:
        return f"needs exactly one pinned particle as the root, the model has {pinned.size}"
    if m != n - 1:
        return f"needs a tree ({n - 1} constraints for {n} particles), the model has {m}"
    if np.any(model.compliance > 0):
        return "needs rigid links, the model has compliant constraints"
    root = int(pinned[0])
    adj: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for c, (a, b) in enumerate(zip(model.i, model.j, strict=True)):
        adj[a].append((int(b), c))
        adj[b].append((int(a), c))
    seen = np.zeros(n, bool)
    seen[root] = True
    link_of = np.full(n, -1)
    order, parent, parent_link, constraint = [], [], [], []
    queue = deque([root])
    while queue:
        p = queue.popleft()
        for q, c in adj[p]:
            if seen[q]:
                continue
            seen[q] = True
            link_of[q] = len(order)
            order.append(q)
            parent.append(p)
            parent_link.append(int(link_of[p]))
            constraint.append(c)
            queue.append(q)
    if not seen.all():
        return "needs a connected tree, some particles are not reachable from the root"
    con = np.array(constraint, dtype=np.int64)
    return Tree(
        root=root,
        order=np.array(order, dtype=np.int64),
        parent=np.array(parent, dtype=np.int64),
        parent_link=np.array(parent_link, dtype=np.int64),
        lengths=model.rest[con].copy(),
        constraint=con,
    )
