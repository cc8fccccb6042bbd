"""Which models are trees hanging from one pinned particle, and their link order; any
model read as a spanning tree from one pin plus closing rods.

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


def _neighbours(model: Model) -> list[list[tuple[int, int]]]:
    """For each particle, its (neighbour, constraint index) pairs."""
    adj: list[list[tuple[int, int]]] = [[] for _ in range(model.particle_count)]
    for c, (a, b) in enumerate(zip(model.i, model.j, strict=True)):
        adj[a].append((int(b), c))
        adj[b].append((int(a), c))
    return adj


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
    tree, link_of = _spanning_tree(model, int(pinned[0]))
    if np.count_nonzero(link_of >= 0) != n - 1:
        return "needs a connected tree, some particles are not reachable from the root"
    return tree


def _spanning_tree(model: Model, root: int) -> tuple[Tree, np.ndarray]:
    """The breadth-first tree from ``root`` through the moving particles, and each
    particle's link index in it, shape (n,) (-1: not in the tree, or pinned)."""
    adj = _neighbours(model)
    pinned = model.pinned
    link_of = np.full(model.particle_count, -1)
    order, parent, parent_link, constraint = [], [], [], []
    queue = deque([root])
    while queue:
        p = queue.popleft()
        for q, c in adj[p]:
            if pinned[q] or link_of[q] >= 0:
                continue
            link_of[q] = len(order)
            order.append(q)
            parent.append(p)
            parent_link.append(int(link_of[p]))
            constraint.append(c)
            queue.append(q)
    con = np.array(constraint, dtype=np.int64)
    tree = Tree(
        root=root,
        order=np.array(order, dtype=np.int64),
        parent=np.array(parent, dtype=np.int64),
        parent_link=np.array(parent_link, dtype=np.int64),
        lengths=model.rest[con].copy(),
        constraint=con,
    )
    return tree, link_of


@dataclass(frozen=True)
class Skeleton:
    """A model read as a tree of links from one pin plus closing rods.

    tree: the links of a breadth-first spanning tree from the first pinned particle
    through the moving particles only (`Tree`; its ``order`` holds every moving
    particle once). The constraints the tree leaves out close loops or end on another
    pin; each is a rod carried by a moving particle: closing (c,) the constraint
    indices, carrier (c,) the moving particle the rod hangs from, tip (c,) the
    particle at its far end (moving, or pinned), lengths (c,) [m] their rest lengths.
    Constraints between two pinned particles join nothing that moves and are left out.
    """

    tree: Tree
    closing: np.ndarray
    carrier: np.ndarray
    tip: np.ndarray
    lengths: np.ndarray


def skeleton_of(model: Model) -> Skeleton | str:
    """The model's spanning tree from its first pin plus closing rods, or a one-line
    reason why it has none (no pin, compliant constraints, or a moving particle not
    reachable from the first pin through moving particles)."""
    pinned = model.pinned
    pins = np.flatnonzero(pinned)
    if pins.size == 0:
        return "needs a pinned particle as the root, the model has none"
    if np.any(model.compliance > 0):
        return "needs rigid links, the model has compliant constraints"
    root = int(pins[0])
    tree, link_of = _spanning_tree(model, root)
    unreached = np.flatnonzero(~pinned & (link_of < 0))
    if unreached.size:
        return (
            f"needs every moving particle reachable from the first pin {root} through moving "
            f"particles, particle {int(unreached[0])} is not"
        )
    in_tree = np.zeros(model.constraint_count, bool)
    in_tree[tree.constraint] = True
    rest = np.flatnonzero(~in_tree & ~(pinned[model.i] & pinned[model.j]))
    i, j = model.i[rest], model.j[rest]
    carrier = np.where(pinned[i], j, i)  # a moving end carries the rod
    tip = np.where(pinned[i], i, j)
    return Skeleton(
        tree=tree,
        closing=rest.astype(np.int64),
        carrier=carrier.astype(np.int64),
        tip=tip.astype(np.int64),
        lengths=model.rest[rest].copy(),
    )
