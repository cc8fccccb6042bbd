"""Which models are trees hanging from one pinned particle, and their link order.

Reduced-coordinate engines (pybullet multibody, MuJoCo, exact) need a tree of rigid
links rooted at a single pinned particle; `tree_of` finds it or says why not. Engines with
loop constraints (MuJoCo's equalities) take any pinned model: `forest_of` spans it with
trees hanging from every pin and lists the constraints left over (loops, second pins).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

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


def _breadth_first(
    model: Model, roots: np.ndarray, usable: np.ndarray | None = None
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Links breadth-first from all ``roots`` (particle indices) at once, over the
    constraints marked ``usable`` (m,) bool (default all): which particles were reached,
    shape (n,) bool (the roots included), and the links' (order, parent, parent_link,
    constraint) arrays (links,) as `Tree` and `Forest` hold them."""
    n = model.particle_count
    adj: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for c, (a, b) in enumerate(zip(model.i, model.j, strict=True)):
        if usable is not None and not usable[c]:
            continue
        adj[a].append((int(b), c))
        adj[b].append((int(a), c))
    seen = np.zeros(n, bool)
    seen[roots] = True
    link_of = np.full(n, -1)
    order, parent, parent_link, constraint = [], [], [], []
    queue = deque(int(r) for r in roots)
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
    links = [np.array(x, dtype=np.int64) for x in (order, parent, parent_link, constraint)]
    return seen, links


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
    seen, (order, parent, parent_link, con) = _breadth_first(model, pinned)
    if not seen.all():
        return "needs a connected tree, some particles are not reachable from the root"
    return Tree(
        root=int(pinned[0]),
        order=order,
        parent=parent,
        parent_link=parent_link,
        lengths=model.rest[con].copy(),
        constraint=con,
    )


@dataclass(frozen=True)
class Forest:
    """A model read as trees of links hanging from its pinned particles (and trees whose
    root is a free particle, for parts that no link ties to a pin), plus the constraints
    the trees leave out.

    order: shape (links,), every particle that moves: first the free roots (one per part
    without a pin, its lowest-indexed particle), then the others breadth-first from all the
    pins and free roots at once (a parent always comes before its children). parent: shape
    (links,), the particle each of ``order`` hangs from (a pin or an earlier particle of
    ``order``), -1 for a free root. parent_link: shape (links,), index into ``order`` of the
    parent's link, -1 for links on a pin and for free roots. lengths: shape (links,) [m], 0
    for a free root. constraint: shape (links,), the model constraint each link stands for,
    -1 for a free root. loops: shape (k,), the other rigid constraints that touch a moving
    particle (each closes a loop or ties a tree to a second pin). springs: shape (s,), the
    compliant constraints that touch a moving particle (never links). Constraints between
    two pins are in none of them.
    """

    order: np.ndarray
    parent: np.ndarray
    parent_link: np.ndarray
    lengths: np.ndarray
    constraint: np.ndarray
    loops: np.ndarray
    springs: np.ndarray

    @property
    def free_root(self) -> np.ndarray:
        """shape (links,) bool: the entries that are free roots, not links."""
        return self.parent < 0


def forest_of(model: Model) -> Forest:
    """The model's spanning forest of rigid links from its pins, and from one free root in
    each part no pin holds through rigid links (breadth-first from all roots at once, so
    no tree is deeper than it must be)."""
    n = model.particle_count
    rigid = model.compliance == 0
    graph = coo_matrix((np.ones(rigid.sum()), (model.i[rigid], model.j[rigid])), shape=(n, n))
    _, part = connected_components(graph, directed=False)
    held = np.zeros(part.max() + 1, bool)
    held[part[model.pinned]] = True
    first = np.full(part.max() + 1, n)
    np.minimum.at(first, part, np.arange(n))
    free = np.sort(first[~held])
    roots = np.sort(np.concatenate([np.flatnonzero(model.pinned), free]))
    _, (order, parent, parent_link, con) = _breadth_first(model, roots, rigid)
    slot = {int(r): k for k, r in enumerate(free)}
    shift = free.size
    up = np.array([slot.get(int(p), -1) for p in parent], dtype=np.int64)
    used = np.zeros(model.constraint_count, bool)
    used[con] = True
    touches = ~(model.pinned[model.i] & model.pinned[model.j])
    none = np.full(shift, -1, np.int64)
    return Forest(
        order=np.concatenate([free, order]).astype(np.int64),
        parent=np.concatenate([none, parent]).astype(np.int64),
        parent_link=np.concatenate([none, np.where(parent_link >= 0, parent_link + shift, up)]),
        lengths=np.concatenate([np.zeros(shift), model.rest[con]]),
        constraint=np.concatenate([none, con]).astype(np.int64),
        loops=np.flatnonzero(rigid & ~used & touches),
        springs=np.flatnonzero(~rigid & touches),
    )
