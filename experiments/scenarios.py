"""The scenario catalog: each scenario is a `verlet.Model` plus how to run and score it.

A scenario function takes keyword parameters (declared as `Param`s, so `--set` values and
spec files are validated before anything runs) and returns a frozen `Scenario`.
`make_scenario(name, params)` is the validating entry point; `SCENARIOS` lists the built-in
ones. A user's own scenarios are `ScenarioType`s, declared as the built-in ones are, named by
an entry point of the group `SCENARIO_GROUP` or by ``module:Name`` (`reference.plugins`;
docs/ENGINES.md); `scenario_names` lists the built-ins and the installed plug-ins.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np

import verlet
from experiments.ragdoll import ragdoll_model
from reference.plugins import Catalog, PluginError, one_line
from verlet import Model

TRUTHS = ("exact", "dae", "hanging-shape", "closed-form")


class ScenarioError(ValueError):
    """An unknown scenario or a bad parameter; the message names it."""


@dataclass(frozen=True)
class Param:
    """One scenario parameter: kind ``float`` or ``int``, default, unit, inclusive bounds.

    A default of None marks an optional parameter: left out of the parameters (and so of
    every cell key) unless it is given.
    """

    name: str
    kind: str
    default: float | int | None
    unit: str
    help: str
    low: float | None = None
    high: float | None = None

    def coerce(self, scenario: str, value: Any) -> float | int:
        """``value`` (a number, or text such as ``"60"``) as this kind; ScenarioError if bad."""
        where = f"{scenario} parameter {self.name}"
        try:
            if isinstance(value, bool):
                raise TypeError
            number = float(value)
            if self.kind == "int":
                if number != int(number):
                    raise ValueError
                number = int(number)
        except (TypeError, ValueError, OverflowError):
            kind = "an integer" if self.kind == "int" else "a number"
            raise ScenarioError(f"{where}: {value!r} is not {kind}") from None
        if not np.isfinite(number):
            raise ScenarioError(f"{where}: {value!r} is not finite")
        if self.low is not None and number < self.low:
            raise ScenarioError(f"{where}: {value!r} is below the minimum {self.low:g}")
        if self.high is not None and number > self.high:
            raise ScenarioError(f"{where}: {value!r} is above the maximum {self.high:g}")
        return number


@dataclass(frozen=True, eq=False)
class Scenario:
    """A model with its run defaults and its scoring rules.

    name: catalog name. params: the parameter values used (defaults filled).
    model: the system at t = 0. dt [s], duration [s]: defaults of a run.
    truth: what it is scored against, one of TRUTHS (``exact``: the exact engine;
        ``dae``: the DAE engine, cross-checked by verlet shake at a much smaller dt;
        ``hanging-shape``: the static hanging shape for the settled state plus the DAE
        truth for the motion;
        ``closed-form``: the ballistic parabola).
    chaotic: True when nearby trajectories diverge (score by predictability_horizon).
    periodic: True for a single pendulum (period_error applies).
    size [m]: the system's size (total chain length from the pin to the farthest
        particle), the scale of predictability_horizon.
    description: one line.
    """

    name: str
    params: Mapping[str, float | int]
    model: Model
    duration: float
    truth: str
    size: float
    description: str
    dt: float = 1 / 240
    chaotic: bool = False
    periodic: bool = False


@dataclass(frozen=True)
class ScenarioType:
    """A catalog entry: the builder, its parameters, and a one-line description."""

    name: str
    build: Callable[..., Scenario]
    params: tuple[Param, ...]
    description: str
    truth: str
    chaotic: bool = False

    def param(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        valid = ", ".join(p.name for p in self.params) or "none"
        raise ScenarioError(f"{self.name}: unknown parameter {name!r}; valid parameters: {valid}")


def chain_length(model: Model) -> float:
    """Largest distance along the constraints from a pinned particle [m] (0 if unpinned)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    pins = np.flatnonzero(model.pinned)
    if pins.size == 0 or model.constraint_count == 0:
        return 0.0
    n = model.particle_count
    graph = coo_matrix((model.rest, (model.i, model.j)), shape=(n, n))
    dist = dijkstra(graph, directed=False, indices=pins, min_only=True)
    return float(np.max(dist[np.isfinite(dist)]))


def pendulum(amplitude: float = 60.0, length: float = 1.0, mass: float = 1.0) -> Scenario:
    model = verlet.chain([np.radians(amplitude)], length, mass, name="pendulum")
    return Scenario(
        model=model,
        name="pendulum",
        params={"amplitude": amplitude, "length": length, "mass": mass},
        duration=10.0,
        truth="exact",
        periodic=True,
        size=length,
        description=f"point-mass pendulum released from rest at {amplitude:g} deg",
    )


def double_pendulum(
    angle1: float = 120.0,
    angle2: float = 150.0,
    mass1: float = 1.0,
    mass2: float = 1.0,
    length1: float = 1.0,
    length2: float = 1.0,
) -> Scenario:
    model = verlet.chain(
        np.radians([angle1, angle2]), [length1, length2], [mass1, mass2], name="double-pendulum"
    )
    return Scenario(
        model=model,
        name="double-pendulum",
        params={
            "angle1": angle1,
            "angle2": angle2,
            "mass1": mass1,
            "mass2": mass2,
            "length1": length1,
            "length2": length2,
        },
        duration=10.0,
        truth="exact",
        chaotic=True,
        size=length1 + length2,
        description="double pendulum released from rest (chaotic)",
    )


def chain(
    links: int = 10, angle: float = 90.0, link_length: float = 0.1, mass: float = 0.1
) -> Scenario:
    model = verlet.chain(np.full(links, np.radians(angle)), link_length, mass, name="chain")
    return Scenario(
        model=model,
        name="chain",
        params={"links": links, "angle": angle, "link_length": link_length, "mass": mass},
        duration=2.0,
        truth="exact",
        chaotic=True,
        size=links * link_length,
        description=f"{links}-link rigid chain released straight at {angle:g} deg from down",
    )


def rope(
    particles: int = 50, length: float = 1.0, mass: float = 1.0, angle: float = 45.0
) -> Scenario:
    links = particles - 1
    model = verlet.chain(
        np.full(links, np.radians(angle)), length / links, mass / links, name="rope"
    )
    return Scenario(
        model=model,
        name="rope",
        params={"particles": particles, "length": length, "mass": mass, "angle": angle},
        duration=2.0,
        truth="exact",
        chaotic=True,
        size=length,
        description=f"{particles}-particle rope released straight at {angle:g} deg from down",
    )


def hanging_rope_positions(particles: int, span: float, length: float) -> np.ndarray:
    """A V (flat-bottomed when the link count is odd) from (0, 0) to (span, 0), shape (n, 2)."""
    links = particles - 1
    seg = length / links
    flat = links % 2
    cos_phi = (span - flat * seg) / (length - flat * seg)
    phi = np.arccos(cos_phi)
    half = links // 2
    angles = np.concatenate([np.full(half, -phi), np.zeros(flat), np.full(half, phi)])
    steps = seg * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    pos = np.vstack([np.zeros((1, 2)), np.cumsum(steps, axis=0)])
    pos[-1] = (span, 0.0)  # exact by construction up to round-off; pin it exactly
    return pos


def release_right(release_at: float | None, pin: int) -> tuple[verlet.Event, ...]:
    """The timeline of ``release_at`` [s]: the right-hand pin ``pin`` released at that time
    (at rest, with its neighbours' mass), or none when None."""
    return () if release_at is None else (verlet.Event(float(release_at), "release", pin),)


def hanging_rope(
    particles: int = 21,
    span: float = 0.8,
    slack: float = 0.2,
    mass: float = 1.0,
    drag: float = 2.0,
    release_at: float | None = None,
) -> Scenario:
    """The rope between two pins; ``release_at`` [s]: its right-hand pin is let go then
    (scored against the DAE truth: the hanging shape no longer applies)."""
    length = span + slack
    links = particles - 1
    pos = hanging_rope_positions(particles, span, length)
    masses = np.full(particles, mass / (particles - 2))
    masses[[0, -1]] = np.inf
    model = Model(
        positions=pos,
        masses=masses,
        i=np.arange(links),
        j=np.arange(1, particles),
        rest=np.full(links, length / links),
        drag=drag,
        name="hanging-rope",
        events=release_right(release_at, particles - 1),
    )
    params = {"particles": particles, "span": span, "slack": slack, "mass": mass, "drag": drag}
    what = "rope pinned at both ends, released from a V, damped until it hangs still"
    if release_at is not None:
        params["release_at"] = release_at
        what = f"rope released from a V between two pins, the right one let go at {release_at:g} s"
    return Scenario(
        model=model,
        name="hanging-rope",
        params=params,
        duration=10.0,
        truth="hanging-shape" if release_at is None else "dae",
        size=length / 2 if release_at is None else length,
        description=what,
    )


def cloth_positions(width: int, height: int, spacing: float, sag: float) -> np.ndarray:
    """A net whose top row hangs as a V between its two corners (span (1 - sag) times
    its length) with every column straight below its top particle: every link is
    ``spacing`` long and no row is taut between the pins. Shape (height * width, 2)."""
    top = hanging_rope_positions(width, (1 - sag) * (width - 1) * spacing, (width - 1) * spacing)
    rows = np.arange(height, dtype=float)[:, None] * spacing
    return np.stack(
        [np.broadcast_to(top[:, 0], (height, width)), top[None, :, 1] - rows], axis=-1
    ).reshape(-1, 2)


def _net(
    dim: int,
    width: int = 6,
    height: int = 6,
    spacing: float = 0.1,
    mass: float = 0.36,
    wind: float = 0.02,
    sag: float = 0.05,
    release_at: float | None = None,
) -> Scenario:
    """The cloth: planar (dim 2, hanging in the gravity plane) or 3-D (dim 3, a sheet held
    horizontal by two corners that falls and swings about them); ``release_at`` [s]: the
    right-hand corner (particle width - 1) is let go then."""
    net = verlet.grid(width, height, spacing, mass / (width * height - 2), pinned=(0, width - 1))
    flat = cloth_positions(width, height, spacing, sag)
    if dim == 2:
        positions, gravity, name = flat, (0.0, -9.81), "cloth"
        duration, what = 2.0, f"planar {width}x{height} net hanging from its top corners"
    else:  # top row's V in z, rows along y: every link is still `spacing` long
        rows = np.repeat(np.arange(height, dtype=float) * spacing, width)
        positions = np.stack([flat[:, 0], rows, np.tile(flat[:width, 1], height)], axis=1)
        gravity, name = (0.0, 0.0, -9.81), "cloth-3d"
        # chaotic: converged references at dt/4 and dt/8 part by 1e-2 m after 1.5 s
        duration, what = 1.0, f"3-D {width}x{height} sheet falling from two corners"
    model = Model(
        positions=positions,
        masses=net.masses,
        i=net.i,
        j=net.j,
        rest=np.full(net.constraint_count, spacing),
        gravity=gravity,
        wind=(wind, *([0.0] * (dim - 1))),
        name=name,
        events=release_right(release_at, width - 1),
    )
    params = {"width": width, "height": height, "spacing": spacing, "mass": mass}
    params.update(wind=wind, sag=sag)
    if release_at is not None:
        params["release_at"] = release_at
        what = f"{what}, the right-hand corner let go at {release_at:g} s"
    return Scenario(
        model=model,
        name=name,
        params=params,
        duration=duration,
        truth="dae",
        chaotic=True,
        size=chain_length(model),
        description=f"{what}, in a side wind",
    )


# the two cloths take the same parameters (width, height, spacing, mass, wind, sag)
cloth: Callable[..., Scenario] = partial(_net, 2)
cloth_3d: Callable[..., Scenario] = partial(_net, 3)


def _chain_3d_model(directions: np.ndarray, length: float, masses: np.ndarray, name: str) -> Model:
    """A 3-D serial chain from a pin at the origin: link k along ``directions[k]`` (unit
    vectors, shape (links, 3)), each ``length`` [m] long; gravity along -z."""
    links = directions.shape[0]
    pos = np.vstack([np.zeros((1, 3)), np.cumsum(directions * length, axis=0)])
    return Model(
        positions=pos,
        masses=np.concatenate([[np.inf], masses]),
        i=np.arange(links),
        j=np.arange(1, links + 1),
        rest=np.full(links, length),
        gravity=(0.0, 0.0, -9.81),
        name=name,
    )


def spherical_pendulum(
    polar: float = 60.0, spin: float = 2.0, length: float = 1.0, mass: float = 1.0
) -> Scenario:
    """A point mass on a rod from a pin, released at ``polar`` from straight down with
    the azimuthal angular speed ``spin``: the bob's velocity is spin times its distance
    from the vertical axis, horizontal and perpendicular to the rod's plane. At
    spin = sqrt(g / (L cos polar)) it is a conical pendulum (polar stays constant)."""
    a = np.radians(polar)
    model = _chain_3d_model(
        np.array([[np.sin(a), 0.0, -np.cos(a)]]), length, np.array([mass]), "spherical-pendulum"
    )
    velocities = np.zeros((2, 3))
    velocities[1, 1] = spin * length * np.sin(a)
    model = dataclasses.replace(model, velocities=velocities)
    return Scenario(
        model=model,
        name="spherical-pendulum",
        params={"polar": polar, "spin": spin, "length": length, "mass": mass},
        duration=10.0,
        truth="dae",
        size=length,
        description=f"3-D pendulum released at {polar:g} deg from down spinning at {spin:g} rad/s",
    )


def chain_3d(
    links: int = 10,
    angle: float = 60.0,
    twist: float = 20.0,
    link_length: float = 0.1,
    mass: float = 0.1,
) -> Scenario:
    """A 3-D chain released from rest as a helix: every link tilted ``angle`` from
    straight down, each turned ``twist`` about the vertical from the one above it."""
    a = np.radians(angle)
    phi = np.radians(twist) * np.arange(links)
    directions = np.stack(
        [np.sin(a) * np.cos(phi), np.sin(a) * np.sin(phi), np.full(links, -np.cos(a))], axis=1
    )
    model = _chain_3d_model(directions, link_length, np.full(links, mass), "chain-3d")
    return Scenario(
        model=model,
        name="chain-3d",
        params={
            "links": links,
            "angle": angle,
            "twist": twist,
            "link_length": link_length,
            "mass": mass,
        },
        duration=2.0,
        truth="dae",
        chaotic=True,
        size=links * link_length,
        description=f"3-D {links}-link chain released as a helix (tilt {angle:g} deg, "
        f"twist {twist:g} deg per link)",
    )


def soft_body(
    particles: int = 16,
    radius: float = 0.2,
    aspect: float = 0.75,
    mass: float = 0.15,
    edge_compliance: float = 1e-3,
    area_compliance: float = 0.0,
) -> Scenario:
    """A closed ring of ``particles`` on an ellipse (horizontal semi-axis ``radius``,
    vertical ``aspect`` times it), hanging at rest from its top particle (pinned), its
    edges compliant and its area held (rigid, or compliant: a pressure soft body).

    An ellipse, not a circle: with rigid edges (``edge_compliance`` 0) a regular polygon
    already has the largest area its edges allow, so an area constraint at it would
    depend on the edges (a singular projection); a ring of rigid edges still meets such
    a shape (any polygon on a circle) as it moves, so run it with compliant edges: xpbd
    takes them in its projection, jakobsen and shake as spring forces (verlet.springs;
    2 substeps of 1/240 s for their stability limit at the default compliance)."""
    k = np.arange(particles)
    theta = np.pi / 2 + 2 * np.pi * k / particles
    pos = np.stack([radius * np.cos(theta), aspect * radius * np.sin(theta)], axis=1)
    masses = np.full(particles, mass / (particles - 1))
    masses[0] = np.inf
    model = Model(
        positions=pos,
        masses=masses,
        i=k,
        j=np.roll(k, -1),
        compliance=np.full(particles, edge_compliance),
        areas=(verlet.AreaConstraint(k, compliance=area_compliance),),
        name="soft-body",
    )
    kind = "rigid" if area_compliance == 0 else f"compliance {area_compliance:g} m^4/J"
    return Scenario(
        model=model,
        name="soft-body",
        params={
            "particles": particles,
            "radius": radius,
            "aspect": aspect,
            "mass": mass,
            "edge_compliance": edge_compliance,
            "area_compliance": area_compliance,
        },
        duration=1.0,
        truth="dae",
        size=chain_length(model),
        description=f"a ring of {particles} particles hanging from its top one, edges of "
        f"compliance {edge_compliance:g} m/N, its area {kind}",
    )


def icosahedron(radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The 12 vertices (12, 3) [m] of an icosahedron of circumradius ``radius``, a vertex
    on top (+z), and its 20 faces (20, 3), turning counter-clockwise seen from outside."""
    from scipy.spatial import ConvexHull

    phi = (1 + np.sqrt(5)) / 2
    base = np.array(
        [(0, a, b * phi) for a in (-1, 1) for b in (-1, 1)]
        + [(a, b * phi, 0) for a in (-1, 1) for b in (-1, 1)]
        + [(a * phi, 0, b) for a in (-1, 1) for b in (-1, 1)],
        float,
    )
    top = base[np.argmax(base[:, 2] + 1e-3 * base[:, 0])]
    axis = np.cross(top, [0.0, 0.0, 1.0])
    angle = np.arccos(top[2] / np.linalg.norm(top))
    axis /= np.linalg.norm(axis)
    rot = _rotation(axis, angle)
    pts = base @ rot.T
    pts *= radius / np.linalg.norm(pts[0])
    order = np.argsort(-pts[:, 2], kind="stable")
    pts = pts[order]
    faces = ConvexHull(pts).simplices
    normal = np.cross(pts[faces[:, 1]] - pts[faces[:, 0]], pts[faces[:, 2]] - pts[faces[:, 0]])
    inward = np.einsum("td,td->t", normal, pts[faces[:, 0]]) < 0
    faces[inward] = faces[inward][:, ::-1]
    return pts, faces.astype(np.int64)


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """The rotation matrix (3, 3) of ``angle`` [rad] about the unit ``axis`` (Rodrigues)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(axis * angle).as_matrix()


def soft_body_3d(
    radius: float = 0.15,
    mass: float = 0.11,
    edge_compliance: float = 1e-3,
    volume_compliance: float = 0.0,
) -> Scenario:
    """An icosahedron (12 particles, its 30 edges compliant) hanging at rest from its top
    vertex (pinned), its enclosed volume held (rigid or compliant). Its edges alone hold
    it rigid when they are rigid (Cauchy: a closed convex triangulated polyhedron is
    rigid), so only compliant edges leave the volume something to do: run it with xpbd."""
    pos, faces = icosahedron(radius)
    edges = np.unique(
        np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1),
        axis=0,
    )
    masses = np.full(12, mass / 11)
    masses[0] = np.inf
    model = Model(
        positions=pos,
        masses=masses,
        i=edges[:, 0],
        j=edges[:, 1],
        compliance=np.full(edges.shape[0], edge_compliance),
        areas=(verlet.AreaConstraint(faces, compliance=volume_compliance),),
        name="soft-body-3d",
    )
    kind = "rigid" if volume_compliance == 0 else f"compliance {volume_compliance:g} m^6/J"
    return Scenario(
        model=model,
        name="soft-body-3d",
        params={
            "radius": radius,
            "mass": mass,
            "edge_compliance": edge_compliance,
            "volume_compliance": volume_compliance,
        },
        duration=1.0,
        truth="dae",
        size=2 * radius,
        description=f"an icosahedron hanging from a vertex, 30 edges of compliance "
        f"{edge_compliance:g} m/N, its volume {kind}",
    )


def ragdoll(
    dim: int = 2, mass: float = 14.0, limits: float = 0.0, release_at: float | None = None
) -> Scenario:
    """The stick figure of `experiments.ragdoll` hanging from its head, released from rest;
    ``limits`` > 0: joint limits (minimum distances) at elbows, knees, shoulders and hips
    (the DAE truth holds them as an active set with inelastic impacts,
    `reference.dae_limits`); ``release_at`` [s]: the head's pin is let go then."""
    model, size = ragdoll_model(dim, mass, limits, release_at)
    params: dict[str, float | int] = {"dim": dim, "mass": mass, "limits": limits}
    what = f"{'planar' if dim == 2 else '3-D'} 15-particle ragdoll hanging from its head"
    if limits > 0:
        what += f", joint limits at {limits:g} of each joint's reach"
    if release_at is not None:
        params["release_at"] = release_at
        what += f", the head let go at {release_at:g} s"
    return Scenario(
        model=model,
        name="ragdoll",
        params=params,
        duration=2.0,
        truth="dae",
        chaotic=True,
        size=size,
        description=what,
    )


def projectile(speed: float = 5.0, angle: float = 60.0, mass: float = 1.0) -> Scenario:
    a = np.radians(angle)
    model = Model(
        positions=np.zeros((1, 2)),
        velocities=[[speed * np.cos(a), speed * np.sin(a)]],
        masses=[mass],
        name="projectile",
    )
    return Scenario(
        model=model,
        name="projectile",
        params={"speed": speed, "angle": angle, "mass": mass},
        duration=10.0,
        truth="closed-form",
        size=max(speed, 1e-3) ** 2 / 9.81,
        description="a free particle thrown upward (no constraints: a parabola)",
    )


def _p(name: str, kind: str, default: float | None, unit: str, help: str, low: float, high: float):
    return Param(name, kind, default, unit, help, low, high)


_RELEASE = _p(
    "release_at", "float", None, "s", "release the right-hand pin then (default: never)", 0, 1e6
)


_ANGLE = "deg from straight down"
_CLOTH = (
    _p("width", "int", 6, "", "particles per row", 3, 100),
    _p("height", "int", 6, "", "rows", 2, 100),
    _p("spacing", "float", 0.1, "m", "rest length of each link", 1e-3, 1e3),
    _p("mass", "float", 0.36, "kg", "total mass of the free particles", 1e-6, 1e6),
    _p("wind", "float", 0.02, "N", "side force on each particle, +x", -1e3, 1e3),
    _p("sag", "float", 0.05, "", "1 - pin distance / top row length", 1e-3, 0.9),
    _RELEASE,
)
SCENARIOS: dict[str, ScenarioType] = {
    t.name: t
    for t in (
        ScenarioType(
            "pendulum",
            pendulum,
            (
                _p("amplitude", "float", 60.0, "deg", "release angle from straight down", 0, 179),
                _p("length", "float", 1.0, "m", "rod length", 1e-3, 1e3),
                _p("mass", "float", 1.0, "kg", "bob mass", 1e-6, 1e6),
            ),
            "point-mass pendulum released from rest",
            "exact",
        ),
        ScenarioType(
            "double-pendulum",
            double_pendulum,
            (
                _p("angle1", "float", 120.0, "deg", f"upper link, {_ANGLE}", -180, 180),
                _p("angle2", "float", 150.0, "deg", f"lower link, {_ANGLE}", -180, 180),
                _p("mass1", "float", 1.0, "kg", "upper bob", 1e-6, 1e6),
                _p("mass2", "float", 1.0, "kg", "lower bob", 1e-6, 1e6),
                _p("length1", "float", 1.0, "m", "upper link", 1e-3, 1e3),
                _p("length2", "float", 1.0, "m", "lower link", 1e-3, 1e3),
            ),
            "double pendulum released from rest",
            "exact",
            chaotic=True,
        ),
        ScenarioType(
            "chain",
            chain,
            (
                _p("links", "int", 10, "", "number of rigid links", 1, 200),
                _p("angle", "float", 90.0, "deg", f"release angle, {_ANGLE}", -180, 180),
                _p("link_length", "float", 0.1, "m", "length of each link", 1e-3, 1e3),
                _p("mass", "float", 0.1, "kg", "mass of each bob", 1e-6, 1e6),
            ),
            "rigid-link chain released straight (the tutorial's chain)",
            "exact",
            chaotic=True,
        ),
        ScenarioType(
            "rope",
            rope,
            (
                _p("particles", "int", 50, "", "particles, the pinned one included", 2, 500),
                _p("length", "float", 1.0, "m", "total length", 1e-3, 1e3),
                _p("mass", "float", 1.0, "kg", "total mass of the free particles", 1e-6, 1e6),
                _p("angle", "float", 45.0, "deg", f"release tilt, {_ANGLE}", -180, 180),
            ),
            "many-particle rope released straight at a tilt",
            "exact",
            chaotic=True,
        ),
        ScenarioType(
            "hanging-rope",
            hanging_rope,
            (
                _p("particles", "int", 21, "", "particles, both pins included", 3, 500),
                _p("span", "float", 0.8, "m", "horizontal distance between the pins", 1e-3, 1e3),
                _p("slack", "float", 0.2, "m", "rope length minus span", 1e-6, 1e3),
                _p("mass", "float", 1.0, "kg", "total mass of the free particles", 1e-6, 1e6),
                _p("drag", "float", 2.0, "1/s", "linear drag rate", 0, 1e3),
                _RELEASE,
            ),
            "rope pinned at both ends, damped, settles to the hanging shape",
            "hanging-shape",
        ),
        ScenarioType(
            "cloth",
            cloth,
            _CLOTH,
            "planar net pinned at its top corners in a side wind (the tutorial's demo)",
            "dae",
            chaotic=True,
        ),
        ScenarioType(
            "cloth-3d",
            cloth_3d,
            _CLOTH,
            "3-D sheet pinned at two corners, falling from horizontal (for 3-D engines)",
            "dae",
            chaotic=True,
        ),
        ScenarioType(
            "spherical-pendulum",
            spherical_pendulum,
            (
                _p("polar", "float", 60.0, "deg", "release angle from straight down", 0, 179),
                _p("spin", "float", 2.0, "rad/s", "azimuthal angular speed at release", -1e3, 1e3),
                _p("length", "float", 1.0, "m", "rod length", 1e-3, 1e3),
                _p("mass", "float", 1.0, "kg", "bob mass", 1e-6, 1e6),
            ),
            "3-D point-mass pendulum released with a spin (for 3-D engines)",
            "dae",
        ),
        ScenarioType(
            "chain-3d",
            chain_3d,
            (
                _p("links", "int", 10, "", "number of rigid links", 1, 200),
                _p("angle", "float", 60.0, "deg", f"tilt of every link, {_ANGLE}", 0, 179),
                _p("twist", "float", 20.0, "deg", "turn about the vertical per link", -180, 180),
                _p("link_length", "float", 0.1, "m", "length of each link", 1e-3, 1e3),
                _p("mass", "float", 0.1, "kg", "mass of each bob", 1e-6, 1e6),
            ),
            "3-D rigid-link chain released from rest as a helix (for 3-D engines)",
            "dae",
            chaotic=True,
        ),
        ScenarioType(
            "soft-body",
            soft_body,
            (
                _p("particles", "int", 16, "", "particles of the ring", 4, 200),
                _p("radius", "float", 0.2, "m", "horizontal semi-axis of the ring", 1e-3, 1e3),
                _p("aspect", "float", 0.75, "", "vertical semi-axis / horizontal", 0.1, 0.99),
                _p("mass", "float", 0.15, "kg", "total mass of the free particles", 1e-6, 1e6),
                _p("edge_compliance", "float", 1e-3, "m/N", "of each edge (0 rigid)", 0, 1e3),
                _p("area_compliance", "float", 0.0, "m^4/J", "of the area (0 rigid)", 0, 1e3),
            ),
            "closed ring with compliant edges and an area constraint, hanging from one pin",
            "dae",
        ),
        ScenarioType(
            "soft-body-3d",
            soft_body_3d,
            (
                _p("radius", "float", 0.15, "m", "circumradius of the icosahedron", 1e-3, 1e3),
                _p("mass", "float", 0.11, "kg", "total mass of the free particles", 1e-6, 1e6),
                _p("edge_compliance", "float", 1e-3, "m/N", "of each edge (> 0)", 1e-12, 1e3),
                _p("volume_compliance", "float", 0.0, "m^6/J", "of the volume (0 rigid)", 0, 1e3),
            ),
            "icosahedron with compliant edges and a volume constraint, hanging from a vertex",
            "dae",
        ),
        ScenarioType(
            "ragdoll",
            ragdoll,
            (
                _p("dim", "int", 2, "", "dimension: 2 (planar) or 3", 2, 3),
                _p("mass", "float", 14.0, "kg", "total mass of the 14 free particles", 1e-6, 1e6),
                _p("limits", "float", 0.0, "", "joint limits, fraction of reach (0: off)", 0, 0.99),
                _p(
                    "release_at",
                    "float",
                    None,
                    "s",
                    "release the head's pin then (default: never)",
                    0,
                    1e6,
                ),
            ),
            "15-particle stick figure (a branched tree) hanging from its head, optional limits",
            "dae",
            chaotic=True,
        ),
        ScenarioType(
            "projectile",
            projectile,
            (
                _p("speed", "float", 5.0, "m/s", "launch speed", 0, 1e3),
                _p("angle", "float", 60.0, "deg", "launch angle above horizontal", -90, 90),
                _p("mass", "float", 1.0, "kg", "particle mass", 1e-6, 1e6),
            ),
            "free particle, no constraints (a parabola)",
            "closed-form",
        ),
    )
}


SCENARIO_GROUP = "verlet_bench.scenarios"  # entry points: name = "module:ENTRY" (a ScenarioType)
CATALOG = Catalog("scenario", SCENARIO_GROUP, lambda: SCENARIOS)
_plugins: dict[str, ScenarioType] = {}  # the plug-ins loaded, by the name asked for


def scenario_names() -> list[str]:
    """The built-in scenarios, then the installed plug-ins (not the ``module:Name`` ones)."""
    return CATALOG.names()


def _type_reason(obj: Any) -> str | None:
    """Why a plug-in's object is no usable catalog entry, or None."""
    if not isinstance(obj, ScenarioType):
        return "not an experiments.scenarios.ScenarioType"
    if obj.truth not in TRUTHS:
        return f"whose truth {obj.truth!r} is not one of {', '.join(TRUTHS)}"
    if not all(isinstance(p, Param) for p in obj.params) or not callable(obj.build):
        return "whose params are not all experiments.scenarios.Param or whose build is no function"
    return None


def scenario_type(name: str) -> ScenarioType:
    """The catalog entry ``name`` (a plug-in's under the name asked for); ScenarioError
    listing the valid names if unknown, or naming the plug-in and its entry point."""
    try:
        entry = CATALOG.find(name)
        if entry is None:
            return SCENARIOS[name]
        if name not in _plugins:
            _plugins[name] = dataclasses.replace(CATALOG.load(entry, _type_reason), name=name)
    except PluginError as exc:
        raise ScenarioError(f"scenario: {exc}") from None
    return _plugins[name]


def check_params(name: str, params: Mapping[str, Any]) -> dict[str, float | int]:
    """All parameters of scenario ``name``: defaults updated by ``params``, each coerced."""
    kind = scenario_type(name)
    out = {p.name: p.default for p in kind.params if p.default is not None}
    for key, value in params.items():
        out[key] = kind.param(str(key)).coerce(name, value)
    if name == "hanging-rope" and out["particles"] < 3:
        raise ScenarioError("hanging-rope parameter particles: needs at least 3")
    return out


def make_scenario(name: str, params: Mapping[str, Any] | None = None) -> Scenario:
    """The scenario ``name`` built with ``params`` (validated, defaults filled). A plug-in's
    scenario carries the name it was asked for, so its cells are keyed by that name."""
    full = check_params(name, params or {})
    kind = scenario_type(name)
    try:
        scen = kind.build(**full)
    except verlet.ModelError as exc:
        raise ScenarioError(f"{name}: {exc}") from None
    except Exception as exc:
        if kind is SCENARIOS.get(name):
            raise
        raise ScenarioError(f"scenario {name}: its build failed ({one_line(exc)})") from None
    if kind is SCENARIOS.get(name):
        return scen
    if not isinstance(scen, Scenario):
        what = type(scen).__name__
        raise ScenarioError(f"scenario {name}: its build returned {what}, not a Scenario")
    return dataclasses.replace(scen, name=name)
