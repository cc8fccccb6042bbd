"""Which models are trees hanging from one pinned particle, and their link order; any
model read as a spanning forest from its pins plus closing rods (`skeleton_of`), or from
its pins and free roots with its springs apart (`forest_of`).

Reduced-coordinate engines (pybullet multibody, MuJoCo, exact) need a tree of rigid
links rooted at a single pinned particle; `tree_of` finds it or says why not.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from verlet import Model
from verlet.model import with_constraints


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
    (tree,), member = _spanning_forest(model, [int(pinned[0])])
    if np.count_nonzero(member >= 0) != n - 1:
        return "needs a connected tree, some particles are not reachable from the root"
    return tree


def _spanning_forest(model: Model, roots: list[int]) -> tuple[list[Tree], np.ndarray]:
    """Breadth-first trees grown together from the pinned ``roots`` through the moving
    particles (each particle joins the tree that reaches it first), and each particle's
    tree index, shape (n,) (-1: in no tree, or pinned)."""
    adj = _neighbours(model)
    pinned = model.pinned
    member = np.full(model.particle_count, -1)
    link_of = np.full(model.particle_count, -1)
    parts: list[tuple[list[int], list[int], list[int], list[int]]] = [
        ([], [], [], []) for _ in roots
    ]
    queue = deque((r, t) for t, r in enumerate(roots))
    while queue:
        p, t = queue.popleft()
        order, parent, parent_link, constraint = parts[t]
        for q, c in adj[p]:
            if pinned[q] or member[q] >= 0:
                continue
            member[q] = t
            link_of[q] = len(order)
            order.append(q)
            parent.append(p)
            parent_link.append(-1 if pinned[p] else int(link_of[p]))
            constraint.append(c)
            queue.append((q, t))
    trees = []
    for root, (order, parent, parent_link, constraint) in zip(roots, parts, strict=True):
        con = np.array(constraint, dtype=np.int64)
        trees.append(
            Tree(
                root=root,
                order=np.array(order, dtype=np.int64),
                parent=np.array(parent, dtype=np.int64),
                parent_link=np.array(parent_link, dtype=np.int64),
                lengths=model.rest[con].copy(),
                constraint=con,
            )
        )
    return trees, member


def _cut(tree: Tree, max_links: int) -> list[Tree]:
    """``tree`` cut into pieces of at most ``max_links`` links where it can be: the
    piece at its root first, then one per cut link, whose particle is the piece's root
    (a moving one; the cut link's constraint is left to close the seam). A link keeps
    its place unless its subtree, counting one link for each seam below, would make its
    piece too big; then its largest subtrees are cut off first."""
    n = len(tree.order)
    children: list[list[int]] = [[] for _ in range(n + 1)]
    for k, p in enumerate(tree.parent_link.tolist()):
        children[p + 1].append(k)
    size = np.ones(n, dtype=np.int64)
    cut = np.zeros(n, bool)
    for k in [*range(n - 1, -1, -1), n]:  # links from the leaves up (BFS reversed), root last
        kids = children[k + 1] if k < n else children[0]
        own = 1 if k < n else 0
        total = own + sum(int(size[c]) if not cut[c] else 1 for c in kids)
        while total > max_links:
            big = [c for c in kids if not cut[c] and size[c] > 1]
            if not big:
                break
            c = max(big, key=lambda c: size[c])
            cut[c] = True
            total -= int(size[c]) - 1
        if k < n:
            size[k] = total
    if not cut.any():
        return [tree]
    piece = np.zeros(n, dtype=np.int64)  # 0: the root's piece
    roots = [tree.root]
    for k in range(n):  # BFS order: a parent's piece is known before its children's
        if cut[k]:
            piece[k] = len(roots)
            roots.append(int(tree.order[k]))
        else:
            up = tree.parent_link[k]
            piece[k] = 0 if up < 0 else piece[up]
    pieces = []
    for t, root in enumerate(roots):
        links = np.flatnonzero((piece == t) & ~cut)
        where = np.full(n, -1)
        where[links] = np.arange(len(links))
        up = tree.parent_link[links]
        parent_link = np.where((up >= 0) & ~cut[np.maximum(up, 0)], where[np.maximum(up, 0)], -1)
        pieces.append(
            Tree(
                root=root,
                order=tree.order[links],
                parent=tree.parent[links],
                parent_link=parent_link.astype(np.int64),
                lengths=tree.lengths[links],
                constraint=tree.constraint[links],
            )
        )
    return pieces


@dataclass(frozen=True)
class Skeleton:
    """A model read as a forest of link trees, one from each pin, plus closing rods.

    trees: breadth-first trees grown together from every pin through the moving
    particles (`Tree`s; each moving particle is in exactly one, the first to reach it;
    a pin without moving neighbours has an empty tree); with a link cap, trees cut into
    pieces whose roots are moving particles. member: shape (n,) the tree index of each
    particle (-1: pinned). floating: per tree, True when its root is a moving particle.
    The constraints the trees leave out close loops, join two trees or end on a pin;
    each is a rod carried by a moving particle: closing (c,) the constraint indices,
    carrier (c,) the moving particle the rod hangs from (of two moving ends, the one
    whose tree has fewer links so far), tip (c,) the particle at its far end (moving, or
    pinned), lengths (c,) [m] their rest lengths. Constraints between two pinned
    particles join nothing that moves and are left out.
    """

    trees: tuple[Tree, ...]
    member: np.ndarray
    floating: tuple[bool, ...]
    closing: np.ndarray
    carrier: np.ndarray
    tip: np.ndarray
    lengths: np.ndarray

    @property
    def moving(self) -> np.ndarray:
        """Shape (moving,) every tree's moving particles, tree after tree (a floating
        tree's root first)."""
        return np.concatenate(
            [
                np.r_[[t.root] if f else [], t.order]
                for t, f in zip(self.trees, self.floating, strict=True)
            ]
        ).astype(np.int64)


def skeleton_of(model: Model, max_links: int | None = None) -> Skeleton | str:
    """The model's spanning forest from its pins plus closing rods, or a one-line reason
    why it has none (no pin, compliant constraints, or a moving particle not connected
    to any pin). max_links: cut trees deeper than that into pieces of at most that many
    links (tree links, plus one for each seam below) whose roots are moving particles
    (floating), joined by closing rods where they were cut."""
    pinned = model.pinned
    pins = np.flatnonzero(pinned)
    if pins.size == 0:
        return "needs a pinned particle as the root, the model has none"
    if np.any(model.compliance > 0):
        return "needs rigid links, the model has compliant constraints"
    trees, member = _spanning_forest(model, pins.tolist())
    unreached = np.flatnonzero(~pinned & (member < 0))
    if unreached.size:
        return (
            f"needs every moving particle connected to a pin, particle {int(unreached[0])} is not"
        )
    if max_links is not None:
        trees = [piece for tree in trees for piece in _cut(tree, max_links)]
        for t, tree in enumerate(trees):
            member[tree.order] = t
            if not pinned[tree.root]:
                member[tree.root] = t
    in_tree = np.zeros(model.constraint_count, bool)
    for tree in trees:
        in_tree[tree.constraint] = True
    rest = np.flatnonzero(~in_tree & ~(pinned[model.i] & pinned[model.j]))
    links = [len(t.order) for t in trees]
    carrier, tip = [], []
    for a, b in zip(model.i[rest].tolist(), model.j[rest].tolist(), strict=True):
        if pinned[a] or (not pinned[b] and links[member[b]] < links[member[a]]):
            a, b = b, a  # a moving end carries the rod; of two, the smaller tree's
        links[member[a]] += 1
        carrier.append(a)
        tip.append(b)
    return Skeleton(
        trees=tuple(trees),
        member=member,
        floating=tuple(not bool(pinned[t.root]) for t in trees),
        closing=rest.astype(np.int64),
        carrier=np.array(carrier, dtype=np.int64),
        tip=np.array(tip, dtype=np.int64),
        lengths=model.rest[rest].copy(),
    )


@dataclass(frozen=True)
class Forest:
    """A model read as trees of links hanging from its pinned particles (and trees whose
    root is a free particle, for parts that no link ties to a pin), plus the constraints
    the trees leave out.

    order: shape (links,), every particle that moves, tree after tree (the trees grown
    together from all the pins and free roots; a free root, one per part without a pin, its
    lowest-indexed particle, first in its own tree), a parent always before its children.
    parent: shape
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
    each part no pin holds through rigid links (`_spanning_forest`: trees grown together
    from all roots, so no tree is deeper than it must be)."""
    n = model.particle_count
    rigid = model.compliance == 0
    graph = coo_matrix((np.ones(rigid.sum()), (model.i[rigid], model.j[rigid])), shape=(n, n))
    _, part = connected_components(graph, directed=False)
    held = np.zeros(part.max() + 1, bool)
    held[part[model.pinned]] = True
    first = np.full(part.max() + 1, n)
    np.minimum.at(first, part, np.arange(n))
    anchored = model.pinned.copy()
    anchored[first[~held]] = True  # each free root held still while the trees grow
    frame = Model(
        positions=model.positions,
        masses=np.where(anchored, np.inf, model.masses),
        i=model.i[rigid],
        j=model.j[rigid],
        rest=model.rest[rigid],
    )
    trees, _ = _spanning_forest(frame, np.flatnonzero(anchored).tolist())
    number = np.flatnonzero(rigid)  # the rigid constraints' indices in the model
    parts: list[list[np.ndarray]] = [[], [], [], [], []]  # order, parent, up, con, lengths
    size = 0
    for tree in trees:
        top = -1
        if not model.pinned[tree.root]:  # a free root: an entry of its own, first
            for column, value in zip(parts, (tree.root, -1, -1, -1, 0.0), strict=True):
                column.append(np.array([value]))
            top, size = size, size + 1
        up = np.where(tree.parent_link >= 0, tree.parent_link + size, top)
        columns = (tree.order, tree.parent, up, number[tree.constraint], tree.lengths)
        for column, value in zip(parts, columns, strict=True):
            column.append(value)
        size += len(tree.order)
    order, parent, parent_link, con, lengths = (
        np.concatenate(c) if c else np.zeros(0) for c in parts
    )
    con = con.astype(np.int64)
    used = np.zeros(model.constraint_count, bool)
    used[con[con >= 0]] = True
    touches = ~(model.pinned[model.i] & model.pinned[model.j])
    return Forest(
        order=order.astype(np.int64),
        parent=parent.astype(np.int64),
        parent_link=parent_link.astype(np.int64),
        lengths=lengths.astype(np.float64),
        constraint=con,
        loops=np.flatnonzero(rigid & ~used & touches),
        springs=np.flatnonzero(~rigid & touches),
    )


def equalities(model: Model, held: np.ndarray | None = None) -> Model:
    """``model`` without its inequality constraints (the others keep their order), but
    those ``held`` (bool, shape (m,)), kept as equalities; no timeline."""
    if not model.has_limits:
        return model
    keep = model.kinds == "equal"
    if held is not None:
        keep = keep | held
    return dataclasses.replace(with_constraints(model, keep), kinds=None)
