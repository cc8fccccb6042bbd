"""The one neutral description of a particle system that every engine builds from.

A `Model` is immutable: its arrays are read-only copies made at construction.
Units are SI throughout: metres, kilograms, seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from verlet.area import AreaConstraint, check_areas
from verlet.limits import KindError, read_kinds, violation
from verlet.limits import sides as kind_sides


class ModelError(ValueError):
    """A model field has a bad value. The message names the field and the value."""


def _as_array(name: str, value: object, ndim: int, dtype: type = np.float64) -> np.ndarray:
    try:
        arr = np.array(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise ModelError(f"{name}: cannot be read as an array of {dtype.__name__}: {exc}") from None
    if arr.dtype.kind == "f" and np.asarray(value).dtype.kind in "bUSO":
        raise ModelError(f"{name}: {value!r} is not an array of numbers")
    if arr.ndim != ndim:
        raise ModelError(f"{name}: expected {ndim} dimension(s), got shape {arr.shape}")
    arr.setflags(write=False)
    return arr


def _as_indices(name: str, value: object) -> np.ndarray:
    """Particle indices, shape (m,) int64: integers, or floats of integral value."""
    try:
        raw = np.array(value)
    except (TypeError, ValueError) as exc:
        raise ModelError(f"{name}: cannot be read as an array of indices: {exc}") from None
    if raw.size == 0 and raw.ndim == 1:
        raw = raw.astype(np.int64)  # [] reads as float64
    if raw.dtype.kind == "f":
        bad = np.flatnonzero(~np.isfinite(raw) | (raw != np.round(raw))) if raw.ndim == 1 else []
        if len(bad):
            k = int(bad[0])
            raise ModelError(f"{name}: constraint {k} has index {float(raw[k])}, not an integer")
    elif raw.dtype.kind not in "iu":
        raise ModelError(f"{name}: {value!r} is not an array of integer indices")
    return _as_array(name, raw, 1, np.int64)


EVENT_KINDS = ("release", "pin", "remove")


@dataclass(frozen=True)
class Event:
    """One change of a model during a run, at ``time`` [s].

    kind: ``release`` (particle ``index``, pinned until then, gets the finite mass
    ``mass`` [kg] and starts at rest where it was pinned; ``mass`` None: the mean mass of
    the free particles joined to it by a constraint at that time), ``pin`` (particle
    ``index`` is pinned where it is and stops: its velocity, and the velocity along every
    constraint to it, is lost), ``remove`` (constraint ``index`` stops acting).
    It applies before the first step whose start time is at or after ``time``:
    step k = `event_step` (time, dt), at the time k dt (see verlet.timeline).
    """

    time: float
    kind: str
    index: int
    mass: float | None = None


def _check_event(k: int, event: object) -> Event:
    """``event`` k of a timeline with its fields checked one by one (not the model's rules)."""
    where = f"events: event {k}"
    if not isinstance(event, Event):
        raise ModelError(f"{where} is {event!r}, not a verlet.Event")
    t = event.time
    if isinstance(t, (bool, np.bool_)) or not isinstance(t, (int, float, np.integer, np.floating)):
        raise ModelError(f"{where} has time {t!r}; must be a number of seconds >= 0")
    if not (math.isfinite(t) and t >= 0):
        raise ModelError(f"{where} has time {t}; must be a finite time >= 0 [s]")
    if event.kind not in EVENT_KINDS:
        raise ModelError(f"{where} has kind {event.kind!r}; one of {', '.join(EVENT_KINDS)}")
    idx = event.index
    if isinstance(idx, (bool, np.bool_)) or not isinstance(idx, (int, np.integer)):
        raise ModelError(f"{where} has index {idx!r}, not an integer")
    mass = event.mass
    if mass is not None:
        if event.kind != "release":
            raise ModelError(f"{where} ({event.kind}) has mass {mass!r}; only a release takes one")
        numeric = isinstance(mass, (int, float, np.integer, np.floating))
        if isinstance(mass, (bool, np.bool_)) or not numeric or not (0 < mass < math.inf):
            raise ModelError(f"{where} has mass {mass!r}; must be a finite mass > 0 [kg]")
        mass = float(mass)
    return Event(float(t), event.kind, int(idx), mass)


def _timeline(
    value: object, masses: np.ndarray, ci: np.ndarray, cj: np.ndarray
) -> tuple[Event, ...]:
    """The events of ``value`` (a sequence of `Event`), sorted by time (stable), each
    checked against the model as the events before it left it; releases get their mass."""
    if isinstance(value, Event) or not isinstance(value, (list, tuple)):
        raise ModelError(f"events: {value!r} is not a list of verlet.Event")
    events = sorted((_check_event(k, e) for k, e in enumerate(value)), key=lambda e: e.time)
    mass = np.array(masses, np.float64)
    present = np.ones(ci.shape[0], bool)
    n, m = mass.shape[0], ci.shape[0]
    out = []
    for k, e in enumerate(events):
        where = f"events: event {k} ({e.kind} at t = {e.time:g} s)"
        count, what = (m, "constraint") if e.kind == "remove" else (n, "particle")
        if not 0 <= e.index < count:
            raise ModelError(f"{where} refers to {what} {e.index}, out of range 0..{count - 1}")
        p = e.index
        if e.kind == "remove":
            if not present[p]:
                raise ModelError(f"{where}: constraint {p} was removed already")
            present[p] = False
        elif e.kind == "pin":
            if np.isinf(mass[p]):
                raise ModelError(f"{where}: particle {p} is pinned already")
            mass[p] = np.inf
        else:
            if not np.isinf(mass[p]):
                raise ModelError(f"{where}: particle {p} is not pinned")
            if e.mass is None:
                near = np.concatenate([cj[present & (ci == p)], ci[present & (cj == p)]])
                near = near[np.isfinite(mass[near])]
                if near.size == 0:
                    raise ModelError(
                        f"{where}: particle {p} has no free neighbour to take the mass of; "
                        "give the event a mass"
                    )
                e = Event(e.time, e.kind, p, float(np.mean(mass[near])))
            mass[p] = e.mass
        out.append(e)
    return tuple(out)


@dataclass(frozen=True, eq=False)
class Model:
    """A system of point masses joined by distance constraints.

    Attributes:
        positions: shape (n, d) [m], d = 2 (planar, gravity along -y) or 3, at t = 0.
        velocities: shape (n, d) [m/s] at t = 0; zeros when omitted.
        masses: shape (n,) [kg]; ``inf`` marks a pinned particle (inverse mass 0).
        i, j: shape (m,) int64, the particles each distance constraint joins.
        rest: shape (m,) [m], rest lengths; the initial distances when omitted.
        compliance: shape (m,) [m/N], inverse stiffness; 0 is rigid (the default).
        gravity: shape (d,) [m/s^2]; (0, -9.81) or (0, 0, -9.81) when omitted.
        wind: shape (d,) [N], a constant force on every free particle; zeros when omitted.
        drag: linear drag rate [1/s]: the acceleration -drag * v acts on every free particle.
        name: a label for reports.
        events: the timeline, a tuple of `Event` sorted by time (stable); a release's
            mass is filled in. Empty (the default): nothing changes during a run.
        areas: area (2-D) or volume (3-D) constraints, a tuple of `AreaConstraint`, each
            target filled in (verlet.area). Empty (the default): none.
        kinds: shape (m,) str, each constraint's kind (`verlet.limits.KINDS`): ``equal``
            (|x_j - x_i| = rest, the default), ``max`` (<= rest: a slack link that only
            pulls) or ``min`` (>= rest: a limit that only pushes).
    """

    positions: np.ndarray
    masses: np.ndarray
    i: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    j: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    rest: np.ndarray | None = None
    compliance: np.ndarray | None = None
    velocities: np.ndarray | None = None
    gravity: np.ndarray | None = None
    wind: np.ndarray | None = None
    drag: float = 0.0
    name: str = "model"
    events: tuple[Event, ...] = ()
    areas: tuple[AreaConstraint, ...] = ()
    kinds: np.ndarray | None = None

    def __post_init__(self) -> None:
        s = object.__setattr__
        pos = _as_array("positions", self.positions, 2)
        n, d = pos.shape
        if d not in (2, 3):
            raise ModelError(f"positions: dimension d must be 2 or 3, got {d}")
        if n == 0:
            raise ModelError("positions: a model needs at least one particle, got 0")
        if not np.all(np.isfinite(pos)):
            bad = int(np.argwhere(~np.isfinite(pos))[0][0])
            raise ModelError(f"positions: particle {bad} is not finite: {pos[bad].tolist()}")
        s(self, "positions", pos)

        vel = np.zeros((n, d)) if self.velocities is None else self.velocities
        vel = _as_array("velocities", vel, 2)
        if vel.shape != (n, d):
            raise ModelError(f"velocities: shape {vel.shape} disagrees with positions {(n, d)}")
        if not np.all(np.isfinite(vel)):
            bad = int(np.argwhere(~np.isfinite(vel))[0][0])
            raise ModelError(f"velocities: particle {bad} is not finite: {vel[bad].tolist()}")
        s(self, "velocities", vel)

        mass = _as_array("masses", self.masses, 1)
        if mass.shape != (n,):
            raise ModelError(f"masses: shape {mass.shape} disagrees with {n} particles")
        for k, m in enumerate(mass):
            if np.isnan(m) or m <= 0:
                raise ModelError(f"masses: particle {k} has mass {m}; must be > 0 (inf = pinned)")
        s(self, "masses", mass)
        inv = np.where(np.isinf(mass), 0.0, 1.0 / mass)
        inv.setflags(write=False)
        s(self, "inverse_masses", inv)

        ci = _as_indices("i", self.i)
        cj = _as_indices("j", self.j)
        if ci.shape != cj.shape:
            raise ModelError(f"j: shape {cj.shape} disagrees with i {ci.shape}")
        m_count = ci.shape[0]
        for name, idx in (("i", ci), ("j", cj)):
            out = np.flatnonzero((idx < 0) | (idx >= n))
            if out.size:
                k = int(out[0])
                raise ModelError(
                    f"{name}: constraint {k} refers to particle {int(idx[k])}, "
                    f"out of range 0..{n - 1}"
                )
        same = np.flatnonzero(ci == cj)
        if same.size:
            k = int(same[0])
            raise ModelError(f"i, j: constraint {k} joins particle {int(ci[k])} to itself")
        s(self, "i", ci)
        s(self, "j", cj)

        if self.rest is None:
            rest = np.linalg.norm(pos[cj] - pos[ci], axis=1) if m_count else np.zeros(0)
        else:
            rest = self.rest
        rest = _as_array("rest", rest, 1)
        if rest.shape != (m_count,):
            raise ModelError(f"rest: shape {rest.shape} disagrees with {m_count} constraints")
        bad = np.flatnonzero(~(rest > 0) | ~np.isfinite(rest))
        if bad.size:
            k = int(bad[0])
            raise ModelError(f"rest: constraint {k} has rest length {rest[k]}; must be > 0")
        s(self, "rest", rest)

        comp = np.zeros(m_count) if self.compliance is None else self.compliance
        comp = _as_array("compliance", comp, 1)
        if comp.shape != (m_count,):
            raise ModelError(f"compliance: shape {comp.shape} disagrees with {m_count} constraints")
        bad = np.flatnonzero(~(comp >= 0) | ~np.isfinite(comp))
        if bad.size:
            k = int(bad[0])
            raise ModelError(f"compliance: constraint {k} has compliance {comp[k]}; must be >= 0")
        s(self, "compliance", comp)

        default_g = np.zeros(d)
        default_g[1 if d == 2 else 2] = -9.81
        for name, value, default in (
            ("gravity", self.gravity, default_g),
            ("wind", self.wind, np.zeros(d)),
        ):
            arr = _as_array(name, default if value is None else value, 1)
            if arr.shape != (d,):
                raise ModelError(f"{name}: shape {arr.shape} disagrees with dimension {d}")
            if not np.all(np.isfinite(arr)):
                raise ModelError(f"{name}: not finite: {arr.tolist()}")
            s(self, name, arr)

        numeric = isinstance(self.drag, (int, float, np.integer, np.floating))
        if isinstance(self.drag, (bool, np.bool_)) or not numeric:
            raise ModelError(f"drag: {self.drag!r} is not a number; must be a rate >= 0 [1/s]")
        drag = float(self.drag)
        if not np.isfinite(drag) or drag < 0:
            raise ModelError(f"drag: {self.drag}; must be a finite rate >= 0 [1/s]")
        s(self, "drag", drag)
        s(self, "events", _timeline(self.events, mass, ci, cj))
        s(self, "areas", check_areas(self.areas, pos, ModelError))
        try:
            s(self, "kinds", read_kinds(self.kinds, m_count))
        except KindError as exc:
            raise ModelError(str(exc)) from None

    inverse_masses: np.ndarray = field(init=False, repr=False)

    @property
    def particle_count(self) -> int:
        return int(self.positions.shape[0])

    @property
    def constraint_count(self) -> int:
        return int(self.i.shape[0])

    @property
    def dim(self) -> int:
        return int(self.positions.shape[1])

    @property
    def sides(self) -> np.ndarray:
        """shape (m,) int64: 0 (equal), +1 (max) or -1 (min) per constraint."""
        return kind_sides(self.kinds)

    @property
    def has_limits(self) -> bool:
        """True when some constraint is an inequality (kind ``max`` or ``min``)."""
        return bool(np.any(self.kinds != "equal"))

    @property
    def pinned(self) -> np.ndarray:
        """shape (n,) bool: particles with inverse mass 0."""
        return self.inverse_masses == 0.0

    @property
    def up_axis(self) -> int:
        """Index of the vertical axis: 1 (y) for planar models, 2 (z) in 3-D."""
        return 1 if self.dim == 2 else 2

    def strain(self, positions: np.ndarray) -> np.ndarray:
        """Relative constraint error |length - rest| / rest; for an inequality only the
        part beyond its bound (0 while it holds).

        positions: shape (..., n, d) [m]. Returns shape (..., m), dimensionless.
        """
        seg = positions[..., self.j, :] - positions[..., self.i, :]
        length = np.linalg.norm(seg, axis=-1)
        if not self.has_limits:
            return np.abs(length - self.rest) / self.rest
        return violation(length, self.rest, self.sides)

    def energy(self, positions: np.ndarray, velocities: np.ndarray) -> np.ndarray:
        """Kinetic plus gravitational potential energy of the free particles [J].

        positions, velocities: shape (..., n, d). Returns shape (...). Wind, drag and
        the elastic energy of compliant constraints are not included.
        """
        free = ~self.pinned
        m = np.where(free, self.masses, 0.0)
        kin = 0.5 * np.einsum("n,...nd,...nd->...", m, velocities, velocities)
        pot = -np.einsum("n,...nd,d->...", m, positions, self.gravity)
        return kin + pot


def with_constraints(model: Model, keep: np.ndarray) -> Model:
    """``model`` with only its distance constraints where ``keep`` (shape (m,) bool),
    in their order, and no timeline (its constraint indices are the old ones)."""
    return replace(
        model,
        i=model.i[keep],
        j=model.j[keep],
        rest=model.rest[keep],
        compliance=model.compliance[keep],
        kinds=model.kinds[keep],
        events=(),
    )
