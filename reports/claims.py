"""The Verlet tutorial's claims (verlet-tutorial.txt) and two of the field's (Macklin et
al.'s small steps, Muller's pendulum challenge), each checked against the results.

Each check reads one spec group and returns a `Claim`: the tutorial's words, the measured
evidence, a verdict (``holds`` / ``holds only when ...`` / ``does not hold``, or ``not
measured`` when the group is missing, or lacks runs the verdict needs: then the evidence
names them, engine, settings and scenario) and the figure that shows it. The thresholds are
module constants, quoted in the evidence so a reader can disagree with them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from experiments.metrics import STRETCHED_STRAIN
from reports.load import CellRecord, Results, distinct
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
SMALL_STEPS = "small-steps"  # the group (and its figure) of Macklin et al.'s claim
CHALLENGE = "pendulum-challenge"  # the group (and its figure) of Muller's challenge
POSITION_BASED = ("jakobsen", "xpbd")  # verlet's position-based methods: the challengers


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


def _incomplete(claim: str, group: str, needs: Sequence[str], figure: str | None) -> Claim:
    """A claim whose group ran but lacks runs its verdict needs: not measured, with the
    runs named (engine, settings, scenario) so that a spec can add them; a row of the
    claims table (kind ``incomplete``), as the user's spec meant to measure it."""
    return Claim(
        claim,
        f"not measured: the '{group}' group lacks the runs the verdict needs: " + "; ".join(needs),
        "not measured",
        "incomplete",
        figure,
    )


def _value_text(value: object) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return ", ".join(_value_text(v) for v in value)
    return str(value)


def run_words(engine: str, **settings: object) -> str:
    """``verlet, method = jakobsen, iterations = 1, substeps = 2, 10``: a run as a spec
    would name it (a list: one run per value; a setting given as None is left out)."""
    given = [f"{k} = {_value_text(v)}" for k, v in settings.items() if v is not None]
    return ", ".join([engine, *given])


def instance_words(cell: CellRecord) -> str:
    """``chain (angle 90, links 5, ...)``: the scenario and every parameter the cell ran."""
    params = ", ".join(f"{k} {_value_text(v)}" for k, v in sorted(cell.params.items()))
    return f"{cell.scenario} ({params})" if params else cell.scenario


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
        ran = _verlet(results.group("dt-ladder"))
        if not ran:
            return _missing(text, "dt-ladder", ORDER_FIGURE)
        needs = [
            f"{instance_words(c)}: {run_words('verlet', method=c.settings.get('method'))} at "
            f"3 or more dt (it ran at {', '.join(fmt_dt(d) for d in dts)} s)"
            for c, dts in _ladders(ran).items()
        ]
        return _incomplete(text, "dt-ladder", needs, ORDER_FIGURE)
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


def _ladders(cells: Sequence[CellRecord]) -> dict[CellRecord, list[float]]:
    """The first cell of each scenario instance and label among ``cells`` -> the dts [s]
    its runs that survived have (a ladder for an order fit needs three)."""
    first: dict[tuple[str, str, str], CellRecord] = {}
    dts: dict[tuple[str, str, str], set[float]] = {}
    for c in cells:
        key = (c.scenario, c.params_key, c.label)
        first.setdefault(key, c)
        dts.setdefault(key, set())
        if _survives(c):
            dts[key].add(c.dt)
    return {first[k]: sorted(v, reverse=True) for k, v in dts.items()}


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
        c = cells[0]
        dts = ", ".join(fmt_dt(d) for d in sorted({c.dt for c in cells}, reverse=True))
        run = run_words("verlet", method=c.settings.get("method"), integrator="euler")
        return _incomplete(
            text, "integrators", [f"{instance_words(c)}: {run}, at dt = {dts} s"], "integrators"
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
        c = cells[0]
        at = ", ".join(fmt_dt(d) for d in dts)
        run = run_words("verlet", method=c.settings.get("method"), damping=[0.99, 0.95])
        return _incomplete(
            text, "damping", [f"{instance_words(c)}: {run}, at dt = {at} s"], "damping"
        )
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
        needs = []
        for (label, scen), strains in per.items():
            c = next(c for c in cells if (c.label, c.scenario) == (label, scen))
            if c.is_truth:
                continue
            want = [1] if 1 not in strains else []
            want += [] if any(k >= STIFF_ITERATIONS for k in strains) else [STIFF_ITERATIONS]
            run = run_words(c.engine, method=c.settings.get("method"), iterations=want)
            needs.append(f"{instance_words(c)}: {run}")
        return _incomplete(text, "iterations", needs, ITERATIONS_FIGURE)
    evidence = (
        "max strain: "
        + "; ".join(parts)
        + (f" (stretchy: > {STRETCHED_STRAIN:.0%}, stiff: <= {STRETCHED_STRAIN:.0%})")
    )
    partly = f"holds only for {', '.join(holds)}" if holds else None
    return _judged(text, evidence, ITERATIONS_FIGURE, not fails, partly)


@dataclass(frozen=True)
class Arms:
    """One scenario instance and label of the small-steps group: ``substeps`` maps n to the
    cell of n substeps x 1 iteration, ``iterations`` n to the cell of 1 step x n iterations
    (n = 1 is the same configuration, one cell, in both)."""

    scenario: str
    label: str
    substeps: dict[int, CellRecord]
    iterations: dict[int, CellRecord]


def _scored(c: CellRecord) -> bool:
    return c.status == "ok" and all(
        c.value(m) is not None for m in ("max_position_error", "max_strain", "wall_per_sim_second")
    )


def small_step_arms(results: Results) -> list[Arms]:
    """The two arms of every scenario instance and verlet label of the small-steps group,
    from the cells' settings (substeps) and effective iterations; cells that failed,
    exploded or lack a metric are left out."""
    cells = _verlet(results.group(SMALL_STEPS))
    arms: dict[tuple[str, str, str], Arms] = {}
    for c in sorted(cells, key=lambda c: label_key(c.label)):
        if not _scored(c):
            continue
        sub = int(c.settings.get("substeps", 1) or 1)
        it = c.iterations
        arm = arms.setdefault(
            (c.scenario, c.params_key, c.label),
            Arms(scenario_title(c, cells), c.label, {}, {}),
        )
        if it == 1:
            arm.substeps[sub] = c
        if sub == 1:
            arm.iterations[it] = c
    return [a for a in arms.values() if len(a.substeps) > 1 and len(a.iterations) > 1]


def _substeps(c: CellRecord) -> int:
    return int(c.settings.get("substeps", 1) or 1)


def small_step_gaps(results: Results) -> list[str]:
    """For each scenario instance and verlet label of the small-steps group whose two arms
    are not both there (`small_step_arms` needs each with a run beyond n = 1), the runs
    that are missing: engine, settings and scenario, the n of the arm that ran (a failed
    or unscored run counts as missing)."""
    cells = _verlet(results.group(SMALL_STEPS))
    by: dict[tuple[str, str, str], list[CellRecord]] = {}
    for c in sorted(cells, key=lambda c: label_key(c.label)):
        by.setdefault((c.scenario, c.params_key, c.label), []).append(c)
    gaps = []
    for runs in by.values():
        ok = [c for c in runs if _scored(c)]
        sub = {_substeps(c) for c in ok if c.iterations == 1} - {1}
        its = {c.iterations for c in ok if _substeps(c) == 1} - {1}
        where, method = instance_words(runs[0]), runs[0].settings.get("method")
        for arm, other, words, setting in (
            (sub, its, "n substeps x 1 iteration", "substeps"),
            (its, sub, "1 step x n iterations", "iterations"),
        ):
            if arm:
                continue
            ns: object = sorted(other) if other else "n > 1"
            fixed = {"iterations": 1} if setting == "substeps" else {"substeps": 1}
            run = run_words("verlet", method=method, **fixed, **{setting: ns})
            gaps.append(f"{where} {runs[0].label}: {words} ({run})")
    return gaps


def step_costs(arms: Arms) -> tuple[float, float, float]:
    """(c, s, i) [s per simulated second]: the least-squares fit of both arms' measured wall
    times per simulated second, c + s (n - 1) for n substeps x 1 iteration and c + i (n - 1)
    for 1 step x n iterations, through the run they share at n = 1: c that run's cost, s a
    substep's and i a sweep's. A comparison reads the fit, not one run's time, so the timing
    noise of a single run on a shared machine does not decide it."""
    rows, walls = [], []
    for n, c in arms.substeps.items():
        rows.append([1.0, n - 1.0, 0.0])
        walls.append(c.value("wall_per_sim_second") or 0.0)
    for n, c in arms.iterations.items():
        if n > 1:  # n = 1 is the substeps' run
            rows.append([1.0, 0.0, n - 1.0])
            walls.append(c.value("wall_per_sim_second") or 0.0)
    fit = np.linalg.lstsq(np.array(rows), np.array(walls), rcond=None)[0]
    return float(fit[0]), float(fit[1]), float(fit[2])


def budget_rival(arms: Arms, n: int, metric: str) -> CellRecord:
    """The 1 x m run with the least ``metric`` among those that cost no more than n x 1 by
    the fit (`step_costs`: i (m - 1) <= s (n - 1)): what one step of m iterations reaches
    for the same money."""
    _, per_substep, per_sweep = step_costs(arms)
    affordable = [
        c for m, c in arms.iterations.items() if per_sweep * (m - 1) <= per_substep * (n - 1)
    ]
    return min(affordable or [arms.iterations[1]], key=lambda c: c.value(metric) or 0.0)


def _ns(ns: Sequence[int]) -> str:
    return ", ".join(str(n) for n in ns)


def small_steps(results: Results) -> Claim:
    text = (
        '"n substeps x 1 iteration beat 1 step x n iterations at equal cost" '
        '(Macklin et al., "Small Steps in Physics Simulation", SCA 2019)'
    )
    arms = small_step_arms(results)
    gaps = small_step_gaps(results)
    if not arms:
        if gaps:
            return _incomplete(text, SMALL_STEPS, gaps, SMALL_STEPS)
        return _missing(text, SMALL_STEPS, SMALL_STEPS)
    parts: list[str] = []
    lost: dict[str, list[str]] = {}
    for a in arms:
        _, per_substep, per_sweep = step_costs(a)
        top = max(a.substeps)
        beaten: dict[str, list[int]] = {"error": [], "strain": []}
        for n, c in sorted(a.substeps.items()):
            if n == 1:
                continue
            for word, metric in (("error", "max_position_error"), ("strain", "max_strain")):
                rival = budget_rival(a, n, metric)
                if (c.value(metric) or 0.0) >= (rival.value(metric) or 0.0):
                    beaten[word].append(n)
        c = a.substeps[top]
        e_r = budget_rival(a, top, "max_position_error")
        s_r = budget_rival(a, top, "max_strain")
        ratio = f"{per_substep / per_sweep:.2g}" if per_sweep > 0 else "?"
        parts.append(
            f"{a.scenario} {a.label}: a substep costs {ratio} sweeps; {top} x 1 error "
            f"{fmt(c.value('max_position_error') or 0.0)} against "
            f"{fmt(e_r.value('max_position_error') or 0.0)} (1 x {e_r.iterations}), strain "
            f"{fmt(c.value('max_strain') or 0.0)} against {fmt(s_r.value('max_strain') or 0.0)} "
            f"(1 x {s_r.iterations})"
        )
        for word, ns in beaten.items():
            if ns:
                lost.setdefault(a.scenario, []).append(f"{a.label} not on {word} at n = {_ns(ns)}")
    scenarios = distinct(a.scenario for a in arms)
    good = [s for s in scenarios if s not in lost]
    ladder = sorted({n for a in arms for n in a.substeps})
    evidence = (
        f"n = {_ns(ladder)}; each n x 1 run against the best 1 x m run that costs no more, "
        "by max position error and max strain; costs from a least-squares fit of both arms' "
        "wall times per simulated second, linear in n - 1 from the run they share at n = 1; "
        "at the largest n: " + "; ".join(parts)
    )
    if gaps:  # the verdict stands on the complete pairs of arms; the others are named
        evidence += "; not measured, for want of runs: " + "; ".join(gaps)
    why = "; ".join(f"{s}: {', '.join(v)}" for s, v in lost.items())
    partly = f"holds only for {', '.join(good)} ({why})" if good else None
    return _judged(text, evidence, SMALL_STEPS, not lost, partly, f"does not hold ({why})")


def challenge_name(c: CellRecord) -> str:
    sub = int(c.settings.get("substeps", 1) or 1)
    return f"{c.label} x {sub} substeps" if sub > 1 else c.label


CHALLENGE_METRICS = (  # (metric, words, True when larger is better)
    ("predictability_horizon", "horizon", True),
    ("max_position_error", "max error", False),
    ("energy_error_max", "energy error", False),
)


def _better(a: CellRecord, b: CellRecord) -> list[str]:
    """The CHALLENGE_METRICS in which run ``a`` is ahead of run ``b`` (every one when ``b``
    did not survive the run and ``a`` did)."""
    if b.status != "ok":
        return [w for _, w, _ in CHALLENGE_METRICS] if a.status == "ok" else []
    out = []
    for metric, words, larger in CHALLENGE_METRICS:
        x, y = a.value(metric), b.value(metric)
        if x is not None and y is not None and (x > y if larger else x < y):
            out.append(words)
    return out


def pendulum_challenge(results: Results) -> Claim:
    text = '"Muller\'s challenge: 50 XPBD substeps at 1/60 s surpass classical methods"'
    cells = [c for c in results.group(CHALLENGE) if not c.is_truth and c.failure is None]
    pbd = [
        c
        for c in cells
        if (c.engine == "verlet" and c.settings.get("method") in POSITION_BASED)
        or c.engine == "newton-xpbd"
    ]
    classical = [c for c in cells if c not in pbd]
    if not pbd or not classical:
        ran = results.group(CHALLENGE)
        if not ran:
            return _missing(text, CHALLENGE, CHALLENGE)
        where = f"{instance_words(ran[0])}, dt = {fmt_dt(ran[0].dt)} s"
        needs = []
        if not pbd:
            xpbd = run_words("verlet", method="xpbd", iterations=1, substeps=50)
            needs.append(f"{where}: a position-based run ({xpbd}; or newton-xpbd)")
        if not classical:
            shake = run_words("verlet", method="shake", solver="direct")
            rk4 = run_words("mujoco", integrator="rk4")
            needs.append(f"{where}: a classical run ({shake}; or {rk4})")
        return _incomplete(text, CHALLENGE, needs, CHALLENGE)

    def said(c: CellRecord) -> str:
        if c.status != "ok":
            at = c.blew_up_at
            return f"{challenge_name(c)}: {c.status}" + (f" at {fmt(at)} s" if at else "")
        vals = [
            f"{words} {fmt(v)}{' s' if larger else ''}"
            for metric, words, larger in CHALLENGE_METRICS
            if (v := c.value(metric)) is not None
        ]
        return f"{challenge_name(c)}: {', '.join(vals)}"

    dts = sorted({c.dt for c in cells})
    evidence = (
        f"{scenario_title(cells[0], [])}, dt = {', '.join(fmt_dt(d) for d in dts)} s, "
        f"{fmt(max(c.duration or 0.0 for c in cells))} s against the exact truth: "
        + "; ".join(said(c) for c in pbd + classical)
        + " (horizon: first time the error passes 1 % of the system size; surpassing a "
        "method means a longer horizon, a smaller max error and a smaller energy error)"
    )
    words = [w for _, w, _ in CHALLENGE_METRICS]
    behind: dict[str, list[str]] = {}  # classical run -> where a challenger is not ahead
    for k in classical:
        for p in pbd:
            ahead = _better(p, k)
            behind.setdefault(challenge_name(k), [])
            behind[challenge_name(k)] += [w for w in words if w not in ahead]
    beaten = [k for k, v in behind.items() if not v]
    why = "; ".join(f"behind {k} on {', '.join(distinct(v))}" for k, v in behind.items() if v)
    partly = f"holds only against {', '.join(beaten)} ({why})" if beaten else None
    return _judged(text, evidence, CHALLENGE, not why, partly, f"does not hold ({why})")


CHECKS: tuple[Callable[[Results], Claim], ...] = (
    second_order,
    reversible,
    stable_vs_euler,
    conserves_energy,
    damping_words,
    iterations_words,
    small_steps,
    pendulum_challenge,
)


def tutorial_claims(results: Results) -> tuple[list[Claim], list[str]]:
    """The tutorial's and the field's claims the results measure, or whose group ran
    without the runs a verdict needs (a row naming them; see the module docstring), and
    one line for each claim whose group is not there: which group would measure it."""
    claims, missing = [], []
    for check in CHECKS:
        claim = check(results)
        if claim.kind == "missing":
            missing.append(f"{claim.claim}: {claim.evidence}")
        else:
            claims.append(claim)
    return claims, missing
