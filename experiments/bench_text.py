"""The bench's result (the dict `verlet-bench bench` writes as JSON) as tables: the floor and
the projection kernels, wall time per simulated second, cost at equal accuracy (the rope,
then the cloth) and the goals. Each table is built once (`tables`) and drawn as plain text
(`report`: printed by the command, shown by the report when a results folder holds a
``bench.json``) or as Markdown (`experiments.bench_doc`, docs/BENCH.md)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from experiments.bench_stats import SPREAD_PERCENTILES, exponent


@dataclass(frozen=True)
class Table:
    """One table: ``title`` and ``notes`` (statements above it, one a line), ``header`` and
    ``rows`` (cells as text: the first column names, the others figures, the last one notes
    where ``last_is_note``), ``after`` (lines below it)."""

    title: str
    notes: tuple[str, ...]
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    after: tuple[str, ...] = ()
    last_is_note: bool = True


def plain(table: Table) -> list[str]:
    """Plain-text columns: figures right-aligned, names (and notes) left-aligned."""
    header, rows = list(table.header), [list(r) for r in table.rows]
    widths = [max(len(r[c]) for r in [header, *rows]) for c in range(len(header))]
    last = len(header) - 1 if table.last_is_note else 0

    def line(r: list[str]) -> str:
        cells = [
            v.ljust(w) if c in (0, last) else v.rjust(w)
            for c, (v, w) in enumerate(zip(r, widths, strict=True))
        ]
        return "  ".join(cells).rstrip()

    notes = [f"   {n}" for n in table.notes]
    body = [line(header), "  ".join("-" * w for w in widths)] + [line(r) for r in rows]
    return [table.title, *notes, *body, *(f"   {a}" for a in table.after)]


def _g(value: Any, fmt: str = ".3g") -> str:
    return "-" if value is None else format(value, fmt)


def ratio_text(ratio: dict[str, Any] | None, fmt: str = ".3g") -> str:
    """A `bench_stats.spread` as ``median (low-high)``, ``-`` for None."""
    if ratio is None:
        return "-"
    return f"{ratio['median']:{fmt}} ({ratio['low']:{fmt}}-{ratio['high']:{fmt}})"


def spread_words() -> str:
    low, high = SPREAD_PERCENTILES
    return f"median (p{low:g}-p{high:g}) of the per-repeat ratios"


def floor_line(result: dict[str, Any]) -> str:
    f = result["kernels"]["floor"]
    ns = f["ns_per_constraint_iteration"]
    return (
        f"floor (this machine, this run): {ratio_text(ns, '.1f')} ns per constraint-iteration, "
        f"{f['kernel']}"
    )


def kernel_table(result: dict[str, Any]) -> Table:
    cfg = result["config"]
    rows = tuple(
        (
            k["label"],
            f"{k['ns_per_constraint_iteration']:.1f}",
            ratio_text(k["ratio_to_floor"], ".2f"),
            ratio_text(k["ratio_to_sequential"], ".2f"),
            f"{k['iterations_per_projection']:.2f}",
            f"{k['ns_per_constraint_projection']:.0f}",
            ratio_text(k["projection_ratio_to_jakobsen"], ".2f"),
        )
        for k in result["kernels"]["rows"]
    )
    n = result["kernels"]["floor"]["constraints"]
    sweeps = cfg["kernel_sweeps"]
    notes = (
        floor_line(result),
        f"each kernel sample follows a floor sample, {cfg['kernel_repeats']} repeats; ratios: "
        + spread_words(),
        "ns/c-it: ns per constraint-iteration (median); x floor: / the floor sample before it; "
        "x seq: / this run's jakobsen sequential; it/proj: sweeps (newton iterations) per "
        f"projection; ns/c-proj: per constraint and projection; x jak{sweeps}: one projection / "
        f"{sweeps} sequential jakobsen sweeps",
    )
    header = ("projection", "ns/c-it", "x floor", "x seq", "it/proj", "ns/c-proj", f"x jak{sweeps}")
    title = f"1. PROJECTION KERNELS at {n} constraints"
    return Table(title, notes, header, rows, last_is_note=False)


def speed_table(result: dict[str, Any]) -> Table:
    cfg = result["config"]
    rows = []
    for r in result["speed"]:
        if "unsupported" in r:
            rows.append((r["label"], str(r["links"]), "n/a", "-", "-", "-", "-", "unsupported"))
            continue
        rows.append(
            (
                r["label"],
                str(r["links"]),
                f"{r['wall_per_sim_second']:.4g}",
                f"{r['readout_per_sim_second']:.2g}",
                f"{r['setup_seconds']:.2g}",
                ratio_text(r["ratio_to_verlet"]),
                f"{r['max_strain']:.2g}",
                r["state"],
            )
        )
    notes = (
        f"rope tilted {cfg['tilt']:g} deg, dt = 1/{round(1 / cfg['dt'])}, no substeps, 10 "
        "iterations (shake gauss-seidel: to 1e-10, cap 100; direct: cap 50); "
        f"{cfg['repeats']} repeats, interleaved" + _repeats_at(cfg, "speed_sizes"),
        "step: the stepping alone, s per simulated second; readout: reading the positions, s "
        "per simulated second; setup: the rest of the call, s per run",
        f"x verlet: step / verlet jakobsen's step, {spread_words()}; strain: max over the run",
    )
    header = ("engine", "links", "step", "readout", "setup", "x verlet", "strain", "state")
    return Table("2. WALL SECONDS PER SIMULATED SECOND", notes, header, tuple(rows))


def per_size(cfg: dict[str, Any], key: str, *sizes: str) -> list[tuple[int, Any]]:
    """The (links, value) pairs of ``cfg[key]`` (`link_budgets`, `link_repeats`) whose
    size the run has, in ``cfg[s]`` for s in ``sizes``: a quick run names no 1000 links."""
    run = {n for s in sizes for n in cfg[s]}
    return [(n, v) for n, v in cfg.get(key, []) if n in run]


def _repeats_at(cfg: dict[str, Any], sizes: str) -> str:
    """The sizes of ``cfg[sizes]`` timed over other repeats, in words (empty when none)."""
    return "".join(f" ({r} at {n} links)" for n, r in per_size(cfg, "link_repeats", sizes))


def _truth_line(size: str, kind: str, t: dict[str, Any]) -> str:
    line = f"{size}, truth ({kind}): {t['source']}"
    if "self_convergence" in t:
        ok = "ok" if t["self_convergence_ok"] else "NOT 10x below the limit"
        against = t.get("self_check", "vs half dt")
        line += f", self-convergence ({against}) {t['self_convergence']:.2g} m ({ok})"
    if t.get("link_inertia"):
        line += f", link inertia {t['link_inertia']:.3g} kg m^2"
    if "interpolation_check" in t:
        ok = "ok" if t["interpolation_ok"] else "NOT 10x below the limit"
        line += f", interpolation check {t['interpolation_check']:.2g} m ({ok})"
    return line


def _accuracy_row(r: dict[str, Any]) -> tuple[str, ...]:
    if "unsupported" in r:
        return (r["name"], "n/a", "-", "-", "-", "-", "-", "-", "unsupported")
    if "found" in r:
        f = r["found"]
        return (
            r["name"],
            f["label"][len(r["name"]) + 1 :],
            f"{f['max_strain']:.2g}",
            f"{f['max_error']:.2g}",
            f"{r['wall_per_sim_second']:.4g}",
            f"{r['readout_per_sim_second']:.2g}",
            f"{r['setup_seconds']:.2g}",
            ratio_text(r.get("ratio_to_best_verlet")),
            f"{len(r['tried'])} tried" + ("; budget spent" if "stopped" in r else ""),
        )
    note = r["stopped"]
    closest = r.get("closest") or {}
    if closest:
        note += f"; nearest {closest['label'][len(r['name']) + 1 :]}"
        if closest.get("blew_up_at") is not None:
            note += f" (blew up at {closest['blew_up_at']:.3g} s)"
    tried = r.get("tried") or []
    if "budget" in note and tried:  # why no more was tried: what its runs cost
        dear = max(tried, key=lambda t: t["wall_once"])
        note += (
            f"; {len(tried)} runs tried, the dearest {dear['label'][len(r['name']) + 1 :]} "
            f"at {dear['wall_once']:.3g} s a simulated second"
        )
    return (
        r["name"],
        "none found",
        _g(closest.get("max_strain"), ".2g"),
        _g(closest.get("max_error"), ".2g"),
        "-",
        "-",
        "-",
        "-",
        note,
    )


def search_words(cfg: dict[str, Any]) -> str:
    """The search of `experiments.bench_search` in one sentence, from a result's config."""
    pins = f" x pins {', '.join(cfg['pins'])} on two pins" if cfg.get("pins") else ""
    return (
        f"each setting variant (iterations {list(cfg['iterations_grid'])}, SHAKE tolerances "
        f"{list(cfg['tolerances'])}, p2p erp {list(cfg['erps'])}, MuJoCo "
        f"{', '.join(cfg['integrators'])}{pins}) has its step bisected on the qualification "
        f"boundary from 1/{round(1 / cfg['dt'])} s"
        + (
            " at the smallest size and, at each larger one, from its boundary at the size "
            "before times the ratio of the sizes (a start, not a bound)"
            if cfg.get("seeded", False)  # runs before the seeds started every size at 1/dt
            else ""
        )
        + f", coarser and finer (1/{cfg['min_hz']} to "
        f"1/{cfg['max_hz']} s), to a factor {cfg['resolution']:g}; "
        f"{cfg['search_budget']:g} s budget per engine"
        + "".join(
            f" ({budget:g} s at {links} links)"
            for links, budget in per_size(cfg, "link_budgets", "accuracy_sizes")
        )
    )


def accuracy_tables(result: dict[str, Any]) -> list[Table]:
    cfg = result["config"]
    notes = (
        f"cheapest measured configuration with max strain < {cfg['strain_limit']:.0%} and max "
        f"position error over {cfg['duration']:g} s < {cfg['error_limit'] * 100:g} cm",
        search_words(cfg),
        (
            f"each engine's qualifying runs within {cfg['near']:g}x of its cheapest in the "
            "search timed together, the least median kept"
            if "near" in cfg
            else "the qualifying configurations timed together"
        )
        + f", {cfg['repeats']} repeats"
        + _repeats_at(cfg, "accuracy_sizes")
        + "; step, readout, setup as in table 2",
        f"x best verlet: {spread_words()}; none found: strain and error of the nearest miss "
        "(of the runs that went the whole way, if any did)",
    )
    return [
        size_table(
            f"3. COST AT EQUAL ACCURACY, {acc['links']} links",
            notes if k == 0 else (),
            f"{acc['links']} links",
            acc,
        )
        for k, acc in enumerate(result["accuracy"])
    ]


def size_table(title: str, notes: tuple[str, ...], size: str, acc: dict[str, Any]) -> Table:
    """One size's cost table (rope or cloth): ``notes``, then the truths' lines, the engines'
    rows and the cheapest peer's ratio below."""
    truths = tuple(_truth_line(size, kind, t) for kind, t in acc["truths"].items())
    after = (
        f"best verlet: {acc['best_verlet'] or 'none qualified'}; cheapest peer / best verlet, "
        "repeat by repeat: "
        f"{ratio_text(acc['cheapest_peer_ratio'])}",
    )
    rows = tuple(_accuracy_row(r) for r in acc["engines"])
    return Table(title, notes + truths, ACCURACY_HEADER, rows, after)


ACCURACY_HEADER = (
    "engine",
    "cheapest qualifying",
    "strain",
    "error m",
    "step",
    "readout",
    "setup",
    "x best verlet",
    "search",
)


def cloth_words(cfg: dict[str, Any]) -> str:
    """Which truth judged each cloth size and how, from a result's config."""
    exact = cfg["cloth_exact_max_side"]
    s = cfg["cloth_reference_substeps"]
    return (
        f"truth: the DAE engine up to {exact}x{exact} particles; beyond, the sparse "
        f"Stormer-SHAKE reference (experiments/bench_reference.py: verlet's direct SHAKE "
        f"with a sparse solve) at dt/{s}, its self-convergence against dt/{max(1, s // 2)} "
        "shown, which must lie 10x below the error limit (the DAE costs 334 s per 0.1 "
        "simulated s at 30x30, measured)"
    )


def cloth_tables(result: dict[str, Any]) -> list[Table]:
    """The cloth's cost at equal accuracy, one table per size (none in a result from
    before the cloth was benched)."""
    if not result.get("cloth"):
        return []
    cfg = result["config"]
    notes = (
        "the planar net: side x side particles, 1 m square, 1 kg in all, the two top corners "
        f"pinned, wind {cfg['cloth_wind']:g} m/s^2 along x; {cfg['cloth_duration']:g} s per "
        f"run; the same search as table 3, {cfg['cloth_budget']:g} s budget per engine and "
        "size, a one-step probe first, in a child stopped at the budget (an engine whose one "
        "run would cost more is reported with its measured time); found configurations timed "
        "together, "
        f"{cfg['cloth_repeats']} repeats",
        "same accuracy target as the rope: max strain < "
        f"{cfg['strain_limit']:.0%}, largest particle distance from the truth < "
        f"{cfg['error_limit'] * 100:g} cm; " + cloth_words(cfg),
    )
    return [
        size_table(
            f"4. CLOTH AT EQUAL ACCURACY, {acc['side']}x{acc['side']} particles "
            f"({acc['constraints']} constraints)",
            notes if k == 0 else (),
            f"{acc['side']}x{acc['side']}",
            acc,
        )
        for k, acc in enumerate(result["cloth"])
    ]


def goal_lines(result: dict[str, Any]) -> list[str]:
    """One line per goal: its ratio with spread and its verdict (`bench.goals`)."""
    out = []
    for g in result["goals"]:
        sense = ">=" if g["at_least"] else "<="
        text = f"{g['name']} (ratio {sense} {g['goal']:g}): {ratio_text(g['ratio'])} -> "
        out.append(text + g["verdict"])
        if "dearest_failed_peer" in g:
            out.append(
                f"   (no peer qualified; the dearest peer run that went the whole way, "
                f"{g['dearest_failed_peer']}, failed at {g['dearest_failed_ratio']:.3g}x the "
                "best verlet's cost)"
            )
    return out


def goal_rule() -> str:
    low, high = SPREAD_PERCENTILES
    return (
        f"goal met: the whole spread (p{low:g}-p{high:g}) on the goal's side; not met: wholly "
        "on the other side; inside the noise: the goal inside the spread"
    )


def tables(result: dict[str, Any]) -> list[Table]:
    """Every table of a bench result, in order."""
    return [
        kernel_table(result),
        speed_table(result),
        *accuracy_tables(result),
        *cloth_tables(result),
    ]


def machine_lines(result: dict[str, Any]) -> list[str]:
    m = result["machine"]
    load, end = (", ".join(f"{x:.2f}" for x in m[k]) for k in ("load_average", "load_average_end"))
    return [
        f"verlet-bench bench on {m['cpu']}"
        + (f" at {m['cpu_mhz']:.0f} MHz" if m.get("cpu_mhz") else "")
        + f", {result['wall_seconds']:.0f} s in all"
        + (f" (the cloth {result['cloth_seconds']:.0f} s)" if "cloth_seconds" in result else "")
        + ";",
        f"load average {load} at the start, {end} at the end; verlet's first call in the "
        f"process (numba compile or cache load): {result['verlet_first_call_seconds']:.2g} s",
        newton_device_line(m.get("newton_device")),
        provenance_line(m),
    ]


def provenance_line(m: dict[str, Any]) -> str:
    """When and at which commit the bench ran (a bench result from before they were
    recorded says so)."""
    if "created" not in m:
        return "run at: not recorded (a bench result from before its date and commit were kept)"
    commit = m.get("git_commit") or "no git checkout"
    dirty = " with uncommitted changes" if m.get("git_dirty") else ""
    return f"run at {m['created']}, commit {commit}{dirty}"


def newton_device_line(device: str | None) -> str:
    """Where the Newton rows ran, said beside every figure of theirs: on a GPU they are not
    comparable with the CPU engines' rows."""
    if device is None:
        return "Newton engines: no device recorded (a bench result from before Newton)"
    if device == "cpu":
        return "Newton engines (Warp) ran on the CPU, like every other engine here"
    return (
        f"Newton engines (Warp) ran on {device}: their rows are GPU figures, every other "
        "engine's is a CPU figure; their ratios compare two devices"
    )


def deeper_lines(result: dict[str, Any], factor: int = 10) -> list[str]:
    """Why the rope stops where it does, from the run's own figures: per engine with a
    qualifying configuration at the two largest sizes, the slope k of its cost per
    simulated second between them (cost ~ n^k) and the one run it predicts at ``factor``
    times the largest size [s], against the search budget there (estimates, not
    measurements); empty below two sizes."""
    sizes = result.get("accuracy", [])
    if len(sizes) < 2:
        return []
    (a, b), cfg = sizes[-2:], result["config"]
    budget = dict(cfg.get("link_budgets", [])).get(b["links"], cfg["search_budget"])
    cost = {
        (s["links"], e["name"]): e["wall_per_sim_second"]
        for s in (a, b)
        for e in s["engines"]
        if e.get("found") and e.get("wall_per_sim_second")
    }
    n = b["links"] * factor
    out = [
        f"the rope stops at {b['links']} links: each engine's cost per simulated second at "
        f"equal accuracy from {a['links']} to {b['links']} links as n^k, and one "
        f"{cfg['duration']:g} s run at {n} links by that slope (an estimate, not measured) "
        f"against the {budget:g} s a search has at {b['links']}:"
    ]
    for e in b["engines"]:
        lo, hi = cost.get((a["links"], e["name"])), cost.get((b["links"], e["name"]))
        k = exponent([(a["links"], lo), (b["links"], hi)]) if lo and hi else None
        if k is None:
            continue
        run = hi * factor**k * cfg["duration"]
        out.append(f"{e['name']}: k = {k:.2f}, one run at {n} links about {run:.3g} s")
    return out if len(out) > 1 else []


def report(result: dict[str, Any]) -> str:
    """The printed tables of a bench result."""
    body: list[str] = [*machine_lines(result), ""]
    for table in tables(result):
        body += [*plain(table), ""]
    deeper = deeper_lines(result)
    if deeper:
        body += ["DEEPER CHAINS", *(f"   {d}" for d in deeper), ""]
    goals = ["GOALS (ratios from this run; " + goal_rule() + ")"]
    return "\n".join(body + goals + [f"   {g}" for g in goal_lines(result)])
