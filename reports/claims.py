"""The Verlet tutorial's claims (verlet-tutorial.txt), each checked against the results.

Each check reads one spec group and returns a `Claim`: the tutorial's words, the measured
evidence, a verdict (``holds`` / ``holds only when ...`` / ``does not hold``, or ``not
measured`` when the group is missing) and the figure that shows it. The thresholds are
module constants, quoted in the evidence so a reader can disagree with them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from experiments.metrics import STRETCHED_STRAIN
from reports.load import CellRecord, Results
from reports.naming import fmt, fmt_dt, label_key, scenario_title

ORDER_FIGURE = "dt-ladder-order-dt"  # reports.views.View.name of the dt-ladder's order view
ITERATIONS_FIGURE = "iterations-ladder-iterations"

SECOND_ORDER = 1.8  # an observed order >= 2 - 10 % counts as second order
REVERSIBLE = 1e-6  # reversal error below 1e-6 x system size: round-off, not truncation
# Round-off in the two-step recurrence grows ~ n^2 eps |x|: ~1e-8 relative after 2400 steps
# of a 400 m fall; 1e-6 leaves margin and stays 50x below shake's O(dt^2) error at 1/240.
ROUND_OFF = 1e-6
BOUNDED = 0.01  # relative energy error within 1 % over the run: bounded, no real loss
GENTLE = 0.5  # "gentle" damping leaves at least half the energy range after 1 s
HEAVY = 0.1  # "heavy" damping leaves at most a tenth of it
STIFF_ITERATIONS = 10  # the tutorial's "10+ iterations"


@dataclass(frozen=True)
class Claim:
    """One claim. kind: ``holds``, ``partly`` (holds only when ...), ``fails``, ``missing``."""

    claim: str
    evidence: str
    verdict: str
    kind: str
    figure: str | None


def _verlet(cells: Sequence[CellRecord]) -> list[CellRecord]:
    return [c for c in cells if c.engine == "verlet" and not c.is_truth]


def _missing(claim: str, group: str, figure: str | None) -> Claim:
    return Claim(
        claim,
        f"not measured: a group named '{group}' (experiments/specs/standard.toml) measures it",
        "not measured",
        "missing",
        figure,
    )


def _judged(
    claim: str,
    evidence: str,
    figure: str | None,
    holds: bool,
    partly: str | None = None,
    fails: str = "does not hold",
) -> Claim:
    """The claim's verdict: ``holds`` if it holds, else ``partly`` (the words saying when it
    holds) if given, else ``fails`` (the words)."""
    if holds:
        return Claim(claim, evidence, "holds", "holds", figure)
    if partly:
        return Claim(claim, evidence, partly, "partly", figure)
    return Claim(claim, evidence, fails, "fails", figure)


def order_fits(results: Results, group: str) -> dict[str, tuple[float, list[float]]]:
    """label -> (observed order as metrics.csv stores it, the ladder's dts [s]) for the
    verlet runs of ``group``."""
    fits: dict[str, tuple[float, list[float]]] = {}
    for row in results.orders(group):
        members = [results.cell(k) for k in row.get("truth_cell", "").split(";")]
        cells = [c for c in members if c is not None]
        if not cells or cells[0].engine != "verlet":
            continue
        try:
            fits[cells[0].label] = (float(row["value"]), sorted(c.dt for c in cells))
        except (KeyError, ValueError):
            continue
    return dict(sorted(fits.items(), key=lambda kv: label_key(kv[0])))


def second_order(results: Results) -> Claim:
    text = '"Verlet ... is second-order accurate"'
    fits = order_fits(results, "dt-ladder")
    if not fits:
        return _missing(text, "dt-ladder", ORDER_FIGURE)
    cells = _verlet(results.group("dt-ladder"))
    dts = sorted({d for _, ds in fits.values() for d in ds})
    parts = [f"{lab}: {slope:.2f}" for lab, (slope, _) in fits.items()]
    good = [lab for lab, (slope, _) in fits.items() if slope >= SECOND_ORDER]
    bad = [lab for lab in fits if lab not in good]
    evidence = (
        f"observed order (slope of log max error vs log dt, dt = {fmt_dt(dts[0])} to "
        f"{fmt_dt(dts[-1])} s, {scenario_title(cells[0], [])}): {'; '.join(parts)}; "
        f"second order means >= {SECOND_ORDER}"
    )
    partly = f"holds only with {', '.join(good)} ({', '.join(bad)}: first order)"
    return _judged(text, evidence, ORDER_FIGURE, not bad, partly if good else None)


def reversible(results: Results) -> Claim:
    text = '"Verlet ... is time-reversible"'
    worst: dict[str, float] = {}
    used: set[str] = set()
    for c in _verlet(results.group("headline")):
        if float(c.settings.get("damping", 1.0)) != 1.0:
            continue  # damping is irreversible by design
        v = c.value("reversal_error")
        scene = c.scene
        if v is None or not scene or c.status != "ok" or scene.get("chaotic", True):
            continue  # chaos amplifies round-off exponentially: no method reverses it
        if float(scene.get("drag", 0.0)) > 0:
            continue  # drag dissipates: the equations themselves are not reversible
        used.add(scenario_title(c, results.group("headline")))
        rel = v / max(float(scene.get("size", 1.0)), 1e-12)
        worst[c.label] = max(worst.get(c.label, 0.0), rel)
    if not worst:
        return _missing(text, "headline", None)
    order = sorted(worst, key=label_key)
    evidence = (
        f"conservative non-chaotic scenarios ({', '.join(sorted(used))}): largest reversal error "
        "(run T forward, reverse, run T back) / system size: "
        + "; ".join(f"{lab}: {fmt(worst[lab])}" for lab in order)
        + f"; reversible means < {REVERSIBLE:g}"
    )
    good = [lab for lab in order if worst[lab] < REVERSIBLE]
    rest = ", ".join(lab for lab in order if lab not in good)
    partly = f"holds only with {', '.join(good)} (not {rest})" if good else None
    return _judged(text, evidence, None, len(good) == len(order), partly)


def _survives(c: CellRecord) -> bool:
    return c.status == "ok" and c.metrics.get("stability") in ("stable", "stretched")


def stable_vs_euler(results: Results) -> Claim:
    text = '"Euler ... can become unstable with large timesteps"; Verlet is "more stable"'
    cells = _verlet(results.group("integrators"))
    if not cells:
        return _missing(text, "integrators", "integrators")
    by_int: dict[str, list[CellRecord]] = {}
    for c in cells:
        by_int.setdefault(str(c.settings.get("integrator", "verlet")), []).append(c)
    largest = {k: max((c.dt for c in v if _survives(c)), default=0.0) for k, v in by_int.items()}
    top = max(c.dt for c in cells)

    def at_top(k: str) -> str:
        c = next((c for c in by_int[k] if c.dt == top), None)
        if c is None:
            return "not run"
        e = c.value("energy_error_max")
        word = c.status if c.status != "ok" else str(c.metrics.get("stability", "ok"))
        return f"{word}, energy error {fmt(e)}" if e is not None else word

    low = min(c.dt for c in cells)

    def reach(k: str) -> str:
        if largest[k]:
            return f"survives up to dt = {fmt_dt(largest[k])} s"
        return f"explodes at every dt down to {fmt_dt(low)} s"

    evidence = "; ".join(f"{k}: {reach(k)} (at {fmt_dt(top)} s: {at_top(k)})" for k in by_int)
    v, e, se = largest.get("verlet", 0.0), largest.get("euler"), largest.get("symplectic-euler")
    if e is None:
        return Claim(
            text, evidence, "not measured (no explicit Euler cells)", "missing", "integrators"
        )
    partly = "holds only against explicit Euler: symplectic Euler is as stable"
    holds = v > e and (se is None or v > se)
    return _judged(text, evidence, "integrators", holds, partly if v > e else None)


def conserves_energy(results: Results) -> Claim:
    text = '"Without damping, a Verlet system conserves energy perfectly"'
    cells = [c for c in _verlet(results.group("energy")) if c.value("energy_error_max") is not None]
    if not cells:
        return _missing(text, "energy", "energy")

    def describe(c: CellRecord) -> tuple[str, str]:
        err = c.value("energy_error_max") or 0.0
        if err <= ROUND_OFF:
            cls = "round-off"
        elif err <= BOUNDED:
            cls = "bounded"
        else:
            cls = "lost"
        span = f" over {c.duration:g} s" if c.duration else ""
        return cls, f"{c.scenario} {c.label}: max energy error {fmt(err)}{span}"

    rows = [describe(c) for c in cells]
    evidence = "; ".join(r[1] for r in rows) + (
        f" (relative to E(0) - V_min; round-off <= {ROUND_OFF:g}, bounded <= {BOUNDED:g})"
    )
    kinds = {r[0] for r in rows}
    pairs = list(zip(cells, rows, strict=True))
    exact = sorted({c.scenario for c, r in pairs if r[0] == "round-off"})
    near = sorted({c.label for c, r in pairs if r[0] == "bounded"})
    lost = sorted({f"{c.label} ({c.scenario})" for c, r in pairs if r[0] == "lost"})
    when = []
    if exact:
        when.append(f"to round-off for {', '.join(exact)} (no constraints)")
    if near:
        when.append(f"to O(dt²) without drift with {', '.join(near)}")
    tail = f"; {', '.join(lost)} lose energy" if lost else ""
    partly = f"holds only {' and '.join(when)}{tail}" if when else None
    return _judged(text, evidence, "energy", kinds == {"round-off"}, partly)


def damping_words(results: Results) -> Claim:
    text = '"0.99 gives gentle air resistance; 0.95 gives heavy damping"'
    cells = [c for c in _verlet(results.group("damping")) if c.value("energy_left_1s") is not None]
    if not cells:
        return _missing(text, "damping", "damping")
    dts = sorted({c.dt for c in cells}, reverse=True)

    def left(f: float, dt: float) -> float | None:
        v = [
            c.value("energy_left_1s")
            for c in cells
            if c.dt == dt and float(c.settings.get("damping", 1.0)) == f
        ]
        return v[0] if v else None

    holds_at = []
    parts = []
    measured = [dt for dt in dts if left(0.99, dt) is not None and left(0.95, dt) is not None]
    if not measured:
        return _missing(text, "damping (factors 0.99 and 0.95)", "damping")
    for dt in measured:
        a, b = left(0.99, dt), left(0.95, dt)
        parts.append(
            f"dt {fmt_dt(dt)} s: 0.99 leaves {fmt(a) if a is not None else '-'}, "
            f"0.95 leaves {fmt(b) if b is not None else '-'}"
        )
        if a is not None and b is not None and a >= GENTLE and b <= HEAVY:
            holds_at.append(dt)
    evidence = (
        "energy range left after 1 s: "
        + "; ".join(parts)
        + f" (gentle: >= {GENTLE:g} left, heavy: <= {HEAVY:g}; the factor acts per step)"
    )
    at = ", ".join(fmt_dt(d) for d in holds_at)
    partly = (
        f"holds only at dt = {at} s: a per-step factor, so its effect depends on the frame rate"
        if holds_at
        else None
    )
    holds = len(holds_at) == len(measured)
    return _judged(text, evidence, "damping", holds, partly, "does not hold at any dt measured")


def iterations_words(results: Results) -> Claim:
    text = '"1 iteration (very stretchy) and 10+ iterations (stiff fabric)"'
    cells = [c for c in results.group("iterations") if c.value("max_strain") is not None]
    if not cells:
        return _missing(text, "iterations", ITERATIONS_FIGURE)
    per: dict[tuple[str, str], dict[int, float]] = {}
    for c in cells:
        it = c.iterations
        per.setdefault((c.label, c.scenario), {})[it] = c.value("max_strain") or 0.0
    parts, holds, fails = [], [], []
    for (label, scen), strains in sorted(per.items(), key=lambda kv: label_key(kv[0][0])):
        if 1 not in strains or not any(k >= STIFF_ITERATIONS for k in strains):
            continue
        ten = min(k for k in strains if k >= STIFF_ITERATIONS)
        s1, s10 = strains[1], strains[ten]
        parts.append(f"{scen} {label}: {fmt(s1)} at 1, {fmt(s10)} at {ten}")
        ok = s1 > STRETCHED_STRAIN and s10 <= STRETCHED_STRAIN
        (holds if ok else fails).append(f"{scen} {label}")
    if not parts:
        return _missing(text, "iterations", ITERATIONS_FIGURE)
    evidence = (
        "max strain: "
        + "; ".join(parts)
        + (f" (stretchy: > {STRETCHED_STRAIN:.0%}, stiff: <= {STRETCHED_STRAIN:.0%})")
    )
    partly = f"holds only for {', '.join(holds)}" if holds else None
    return _judged(text, evidence, ITERATIONS_FIGURE, not fails, partly)


CHECKS: tuple[Callable[[Results], Claim], ...] = (
    second_order,
    reversible,
    stable_vs_euler,
    conserves_energy,
    damping_words,
    iterations_words,
)


def tutorial_claims(results: Results) -> tuple[list[Claim], list[str]]:
    """The tutorial's claims the results measure (see the module docstring), and one line
    for each claim they do not: which group would measure it."""
    claims, missing = [], []
    for check in CHECKS:
        claim = check(results)
        if claim.kind == "missing":
            missing.append(f"{claim.claim}: {claim.evidence}")
        else:
            claims.append(claim)
    return claims, missing
