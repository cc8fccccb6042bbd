"""The bench's result (the dict `verlet-bench bench` writes as JSON) as plain-text tables:
the projection kernels, wall time per simulated second, cost at equal accuracy and the
goals. Printed by the command and shown by the report when a results folder holds a
``bench.json``."""

from __future__ import annotations

from typing import Any


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    """Plain-text columns: numbers right-aligned, the first and last columns (names and
    notes) left-aligned."""
    widths = [max(len(r[c]) for r in [header, *rows]) for c in range(len(header))]
    last = len(header) - 1

    def line(r: list[str]) -> str:
        cells = [
            v.ljust(w) if c in (0, last) else v.rjust(w)
            for c, (v, w) in enumerate(zip(r, widths, strict=True))
        ]
        return "  ".join(cells).rstrip()

    return [line(header), "  ".join("-" * w for w in widths)] + [line(r) for r in rows]


def _g(value: Any, fmt: str = ".3g") -> str:
    return "-" if value is None else format(value, fmt)


def kernel_table(result: dict[str, Any]) -> list[str]:
    rows = [
        [
            k["label"],
            f"{k['ns_per_constraint_iteration']:.1f}",
            f"{k['ratio_to_floor']:.2f}",
            f"{k['ratio_to_sequential']:.2f}",
            f"{k['iterations_per_projection']:.2f}",
            f"{k['ns_per_constraint_projection']:.0f}",
            f"{k['projection_ratio_to_jakobsen']:.2f}",
        ]
        for k in result["kernels"]
    ]
    n = result["kernels"][0]["constraints"]
    sweeps = result["config"]["kernel_sweeps"]
    head = [
        f"1. PROJECTION KERNELS at {n} constraints (median of {result['config']['repeats']})",
        "   ns/c-it: ns per constraint-iteration; x floor: / the latency floor 23.5 ns",
        "   (PERF_ANCHORS); x seq: / this run's jakobsen sequential (same repeats);",
        "   it/proj: sweeps (newton iterations) per projection; ns/c-proj: per constraint and",
        f"   projection; x jak{sweeps}: one projection / {sweeps} sequential jakobsen sweeps",
    ]
    cols = ["projection", "ns/c-it", "x floor", "x seq", "it/proj", "ns/c-proj", f"x jak{sweeps}"]
    return head + _table(cols, rows)


def speed_table(result: dict[str, Any]) -> list[str]:
    cfg = result["config"]
    rows = []
    for r in result["speed"]:
        if "unsupported" in r:
            rows.append([r["label"], str(r["links"]), "n/a", "n/a", "-", "unsupported"])
            continue
        rows.append(
            [
                r["label"],
                str(r["links"]),
                f"{r['wall_per_sim_second']:.4g}",
                f"{r['ratio_to_verlet']:.2f}",
                f"{r['max_strain']:.2g}",
                r["state"],
            ]
        )
    head = [
        f"2. WALL SECONDS PER SIMULATED SECOND, rope tilted {cfg['tilt']:g} deg, "
        f"dt = 1/{round(1 / cfg['dt'])}, no substeps,",
        "   10 iterations (shake gauss-seidel: to 1e-10, cap 100; direct: cap 50);",
        "   x verlet: same-repeat ratio to verlet jakobsen; strain: max over 1 s",
    ]
    cols = ["engine", "links", "s/sim-s", "x verlet", "strain", "state"]
    return head + _table(cols, rows)


def accuracy_table(result: dict[str, Any]) -> list[str]:
    cfg = result["config"]
    out = [
        f"3. COST AT EQUAL ACCURACY: cheapest configuration with max strain < "
        f"{cfg['strain_limit']:.0%}",
        f"   and max position error over {cfg['duration']:g} s < {cfg['error_limit'] * 100:g} cm;"
        f" grid: substeps {list(cfg['substeps_grid'])} of dt = 1/{round(1 / cfg['dt'])},",
        f"   iterations {list(cfg['iterations_grid'])}, cheapest first by substeps x "
        "(iterations + 10),",
        f"   {cfg['search_budget']:g} s search budget per engine;",
        "   s/sim-s: median of the qualifying configurations timed together; none found: strain",
        "   and error of the nearest miss",
    ]
    for acc in result["accuracy"]:
        out.append("")
        for kind, t in acc["truths"].items():
            line = f"   {acc['links']} links, truth ({kind}): {t['source']}"
            if "self_convergence" in t:
                ok = "ok" if t["self_convergence_ok"] else "NOT 10x below the limit"
                line += f", self-convergence (vs half dt) {t['self_convergence']:.2g} m ({ok})"
            if t.get("link_inertia"):
                line += f", link inertia {t['link_inertia']:.3g} kg m^2"
            out.append(line)
        rows = []
        for r in acc["engines"]:
            if "unsupported" in r:
                rows.append([r["name"], "n/a", "-", "-", "-", "-", "unsupported"])
            elif "found" in r:
                f = r["found"]
                cfg_text = f["label"][len(r["name"]) + 1 :]
                rows.append(
                    [
                        r["name"],
                        cfg_text,
                        f"{f['max_strain']:.2g}",
                        f"{f['max_error']:.2g}",
                        f"{r['wall_per_sim_second']:.4g}",
                        _g(r.get("ratio_to_best_verlet"), ".3g"),
                        f"{len(r['tried'])} tried",
                    ]
                )
            else:
                note = r["stopped"]
                if r.get("closest"):
                    c = r["closest"]
                    note += f"; nearest {c['label'][len(r['name']) + 1 :]}"
                rows.append(
                    [
                        r["name"],
                        "none found",
                        _g(r.get("closest", {}).get("max_strain"), ".2g"),
                        _g(r.get("closest", {}).get("max_error"), ".2g"),
                        "-",
                        "-",
                        note,
                    ]
                )
        cols = [
            "engine",
            "cheapest qualifying",
            "strain",
            "error m",
            "s/sim-s",
            "x best verlet",
            "search",
        ]
        out += _table(cols, rows)
        out.append(
            f"   best verlet: {acc['best_verlet']}; cheapest peer / best verlet: "
            f"{_g(acc['cheapest_peer_ratio'], '.3g')}"
        )
    return out


def goals(result: dict[str, Any]) -> dict[str, Any]:
    """The issue's two speed goals, computed from this run's own ratios."""
    direct = next(k for k in result["kernels"] if k["kernel"] == "shake-direct")
    out: dict[str, Any] = {
        "direct_within_2x_of_floor": {
            "ratio": direct["ratio_to_floor"],
            "met": direct["ratio_to_floor"] <= 2.0,
        },
        # the floor as measured in this run: the sequential jakobsen sweep
        "direct_within_2x_of_sequential_sweep": {
            "ratio": direct["ratio_to_sequential"],
            "met": direct["ratio_to_sequential"] <= 2.0,
        },
    }
    for acc in result["accuracy"]:
        ratio = acc["cheapest_peer_ratio"]
        goal: dict[str, Any] = {"ratio": ratio, "met": None if ratio is None else ratio >= 10.0}
        best = next((e for e in acc["engines"] if e["name"] == acc["best_verlet"]), None)
        if ratio is None and best is not None:
            # no peer qualified: what the dearest failed peer configuration cost (one run)
            # against the best verlet, a floor under a qualifying configuration's price
            fails = [t for e in acc["engines"] if e["engine"] != "verlet" for t in e["tried"]]
            if fails:
                dearest = max(fails, key=lambda t: t["wall_once"])
                goal["dearest_failed_peer"] = dearest["label"]
                goal["dearest_failed_ratio"] = dearest["wall_once"] / best["wall_per_sim_second"]
        out[f"verlet_10x_cheaper_at_{acc['links']}_links"] = goal
    return out


def goal_lines(result: dict[str, Any]) -> list[str]:
    out = ["GOALS (ratios from this run)"]
    for name, g in result["goals"].items():
        met = {
            True: "met",
            False: "NOT met",
            None: "not measurable (no peer configuration qualified)",
        }[g["met"]]
        out.append(f"   {name.replace('_', ' ')}: {_g(g['ratio'], '.3g')} -> {met}")
        if "dearest_failed_peer" in g:
            out.append(
                f"      (the dearest peer configuration tried, {g['dearest_failed_peer']}, "
                f"failed at {g['dearest_failed_ratio']:.3g}x the best verlet's cost)"
            )
    return out


def report(result: dict[str, Any]) -> str:
    """The printed tables of a bench result."""
    m = result["machine"]
    load, end = (", ".join(f"{x:.2f}" for x in m[k]) for k in ("load_average", "load_average_end"))
    head = [
        f"verlet-bench bench on {m['cpu']}"
        + (f" at {m['cpu_mhz']:.0f} MHz" if m.get("cpu_mhz") else "")
        + f", {result['wall_seconds']:.0f} s in all;",
        f"load average {load} at the start, {end} at the end",
        "",
    ]
    body = [*kernel_table(result), "", *speed_table(result), "", *accuracy_table(result), ""]
    return "\n".join(head + body + goal_lines(result))
