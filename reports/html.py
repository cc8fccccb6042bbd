"""index.html: one self-contained page (CSS, JS and player data inlined; the figures are
PNG files next to it, each linked to its SVG / PDF when those were written). No network
access is needed to view it."""

from __future__ import annotations

import html
import json
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from experiments.bench_text import Table as BenchTable
from reports.claims import Claim
from reports.figures import coincide_line, colour, extra_formats
from reports.load import Results
from reports.naming import fmt_dt, release_name, slug
from reports.speed import COSTS, SCALING, Speed
from reports.tables import Row, Table, failure_lines
from reports.views import View, axis_name

KIND_WORDS = {"holds": "holds", "partly": "holds only when", "fails": "does not hold"}


def e(text: object) -> str:
    return html.escape(str(text), quote=True)


def asset(name: str) -> str:
    return resources.files("reports").joinpath("assets", name).read_text()


def _status_class(row: Row) -> str:
    if row.status.startswith("n/a"):
        return "status na"
    if row.status.startswith("exploded"):
        return "status exploded"
    if row.status.startswith("failed"):
        return "status failed"
    return "status"


def headline_table(table: Table) -> str:
    """The HTML <table> of one headline scenario (best value of each column highlighted)."""
    head = "".join(f"<th>{e(c.label)}<br><small>[{e(c.unit)}]</small></th>" for c in table.columns)
    body = []
    for row in table.rows:
        tds = "".join(
            f'<td class="num{" best" if best else (" na" if v == "n/a" else "")}">{e(v)}</td>'
            for v, best in zip(row.values, row.best, strict=True)
        )
        # the engine's colour in the scenario figure below the table (rows that vary a
        # setting or dt share it): a row's own label has no line of its own there
        key = row.cell.label if row.cell is not None else row.label
        sw = f'<span class="swatch" style="background:{colour(key)}"></span>'
        body.append(
            f'<tr><td class="label">{sw}{e(row.label)}</td>'
            f'<td class="{_status_class(row)}">{e(row.status)}</td>{tds}</tr>'
        )
    return (
        f'<table class="headline" data-scenario="{e(table.slug)}">'
        f'<thead><tr><th class="label">engine</th><th class="label">status</th>{head}</tr></thead>'
        f"<tbody>{''.join(body)}</tbody></table>"
    )


def other_formats(path: Path) -> list[Path]:
    """The SVG / PDF files written beside the PNG ``path`` (`reports.figures.save_png`)."""
    return [p for f in extra_formats() if (p := path.with_suffix(f".{f}")).exists()]


def figure(path: Path | None, out_dir: Path, caption: str) -> str:
    """A figure's PNG with its caption, and links to its SVG / PDF files when written."""
    if path is None:
        return ""
    rel = path.relative_to(out_dir).as_posix()
    links = "".join(
        f' <a class="format" href="{e(p.relative_to(out_dir).as_posix())}">{e(p.suffix[1:])}</a>'
        for p in other_formats(path)
    )
    return (
        f'<figure><a href="{e(rel)}"><img src="{e(rel)}" alt="{e(caption)}" loading="eager">'
        f"</a><figcaption>{e(caption)}{links}</figcaption></figure>"
    )


def bench_table(table: BenchTable) -> str:
    """One table of the bench (`experiments.bench_text.Table`) as HTML: its title, its
    notes above, figures right-aligned, its ``after`` lines below."""
    last = len(table.header) - 1 if table.last_is_note else 0

    def cls(c: int) -> str:
        return "label" if c in (0, last) else "num"

    head = "".join(f'<th class="{cls(c)}">{e(h)}</th>' for c, h in enumerate(table.header))
    body = "".join(
        "<tr>" + "".join(f'<td class="{cls(c)}">{e(v)}</td>' for c, v in enumerate(r)) + "</tr>"
        for r in table.rows
    )
    notes = "".join(f'<p class="meta">{e(n)}</p>' for n in table.notes)
    after = "".join(f'<p class="meta">{e(a)}</p>' for a in table.after)
    return (
        f"<h3>{e(table.title)}</h3>{notes}"
        f'<table class="bench"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>{after}'
    )


def speed_section(speed: Speed, figures: Mapping[str, Path], out_dir: Path) -> str:
    """The speed section's body: where it comes from, the machine, the figures, the
    bench's tables and its goals."""
    parts = [f"<p>{e(speed.note)}</p>"]
    if speed.machine:
        parts.append(f'<p class="meta">{"<br>".join(e(m) for m in speed.machine)}</p>')
    parts.append(
        figure(
            figures.get(COSTS),
            out_dir,
            "Stepping wall time per simulated second against the rope's links, log-log, one "
            "line per engine of table 2 (coloured kernels dashed); the dotted grey line is "
            "verlet's floor kernel at the same iterations and dt.",
        )
    )
    parts.append(
        figure(
            figures.get(SCALING),
            out_dir,
            "Cost at equal accuracy against the rope's links, log-log: each engine's cheapest "
            "qualifying configuration at each size, with the fitted exponent (n^k).",
        )
    )
    parts += [bench_table(t) for t in speed.tables]
    if speed.goals:
        goals = "".join(f"<li>{e(g)}</li>" for g in speed.goals)
        parts.append(f'<h3>Goals</h3><p class="meta">{e(speed.goal_rule)}</p><ul>{goals}</ul>')
    return "".join(parts)


def claims_table(claims: Sequence[Claim], figures: Mapping[str, Path], out: Path) -> str:
    rows = []
    for c in claims:
        fig = figures.get(c.figure) if c.figure else None
        link = (
            f'<a href="{e(fig.relative_to(out).as_posix())}">{e(c.figure)}</a>'
            if fig is not None
            else "-"  # a claim links only to a figure that was drawn
        )
        rows.append(
            f"<tr><td>{e(c.claim)}</td><td>{e(c.evidence)}</td>"
            f'<td class="{e(c.kind)}"><b>{e(c.verdict)}</b></td><td>{link}</td></tr>'
        )
    return (
        '<table class="claims"><thead><tr><th>the claim</th><th>measured</th>'
        f"<th>verdict</th><th>figure</th></tr></thead><tbody>{''.join(rows)}</tbody></table>"
    )


def failures_table(results: Results) -> str:
    lines = failure_lines(results)
    unreadable = unreadable_cells(results)
    if not lines:
        if unreadable:
            return f"<p>{e(unreadable)}</p>"
        return "<p>Every cell produced a trajectory.</p>"
    rows = "".join(
        f'<tr><td class="label">{e(f.scenario)}</td><td class="label">{e(f.label)}</td>'
        f'<td class="label">{e(f.kind)}</td><td class="status">{e(f.reason)}</td>'
        f"<td>{f.count}</td><td>{e(', '.join(fmt_dt(d) for d in f.dts))}</td>"
        f'<td class="label">{e(", ".join(f.groups) or "-")}</td></tr>'
        for f in lines
    )
    return (
        '<table class="failures"><thead><tr><th class="label">scenario</th>'
        '<th class="label">engine</th><th class="label">kind</th><th class="label">reason</th>'
        '<th>cells</th><th>dt [s]</th><th class="label">groups</th></tr></thead>'
        f"<tbody>{rows}</tbody></table>"
    )


def unreadable_cells(results: Results) -> str:
    """One line on the cell files that could not be read (listed at the top), or ''."""
    bad = [p for p in results.all_problems if p.startswith("cells/")]
    if not bad:
        return ""
    return (
        f"{len(bad)} cell file(s) could not be read (listed at the top) and are missing from "
        "the tables; rerun the spec to compute them again."
    )


def unmeasured_line(any_claim: bool, unmeasured: Sequence[str]) -> str:
    """What the page says of the tutorial's claims the results do not measure: each one
    where some claim is measured; one line where none is (a user's own spec)."""
    if any_claim:
        return "Claims these results do not measure: " + "; ".join(unmeasured) + "."
    return (
        "The Verlet tutorial's and the field's claims are measured by the standard suite's "
        "groups (experiments/specs/standard.toml); these results have none of them."
    )


DASH_MEANS = (
    "the reversal error needs a run that can be stepped back exactly, the verlet solver's "
    "with its Verlet integrator and no substeps: no other engine reverses its state; the "
    "period error is a single pendulum's"
)


def footer(results: Results, command: str) -> str:
    import datetime

    from reports.provenance import provenance

    m = results.manifest
    written = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    versions = m.get("versions", {}) or {}
    vtext = ", ".join(f"{k} {v}" for k, v in versions.items()) or "not recorded"
    spec_text = m.get("spec_text") or ""
    spec = (
        f"<details><summary>spec {e(m.get('spec_name', '?'))}</summary>"
        f"<pre>{e(spec_text)}</pre></details>"
        if spec_text
        else f"<p>spec: {e(m.get('spec_name', 'not recorded'))}</p>"
    )
    return (
        "<footer>"
        f"<p><b>versions:</b> {e(vtext)}</p>"
        f"<p><b>CPU:</b> {e(m.get('cpu', 'not recorded'))} &middot; "
        f"<b>results created:</b> {e(m.get('created', 'not recorded'))} &middot; "
        f"<b>report written:</b> {e(written)}</p>"
        + "".join(f'<p class="provenance"><b>{e(k)}:</b> {e(v)}</p>' for k, v in provenance(m))
        + ""
        f"<p><b>results made by:</b> <code>{e(m.get('command', 'not recorded'))}</code><br>"
        f"<b>this report:</b> <code>{e(command)}</code></p>{spec}</footer>"
    )


VIEW_CAPTIONS = {
    "order": "Observed order: max position error vs dt; the legend gives each line's order "
    "as stored in metrics.csv (2 = second order).",
    "work": "Work-precision: max position error vs wall time per simulated second, one "
    "point per dt (down-left is better).",
    "ladder": "Strain and error against the solver's work per step (× = exploded).",
    "map": "Stability map: each cell's colour is its stability verdict (stable / stretched: "
    "max strain above 1 % / exploded); the number in it is the run's max strain "
    "|l − l₀| / l₀ (dimensionless: 1e-02 = 1 %).",
    "param": "The metrics against a scenario parameter.",
}
CLAIM_CAPTIONS = {
    "integrators": "Verlet vs explicit and symplectic Euler across time steps.",
    "energy": "Energy error vs time without damping.",
    "damping": "Energy left after 1 s for each damping factor at each frame rate. A factor f "
    "per step is a decay rate −ln(f)/dt: the same f damps 4x harder at 240 Hz than at 60 Hz.",
    "small-steps": "Max position error and max strain against wall time per simulated "
    "second: n substeps × 1 iteration (solid) against 1 step × n iterations (dotted), each "
    "point marked with its n.",
    "pendulum-challenge": "Position error against the exact truth and energy error vs time "
    "for every run of the challenge (× marks a run that blew up).",
    "release": "How the disturbance travels from the released pin: when each particle first "
    "moved 1 mm off the path the same run takes without the release, against its distance "
    "along the rope, beside a transverse wave's arrival from the static tension and the "
    "theory of rigid links: a rigid rope's tension changes everywhere at once when a pin lets "
    "go, every acceleration jumps by Δa, and the gap grows as |Δa| t² / 2.",
}


def view_caption(view: View) -> str:
    axes = " × ".join(axis_name(a) for a in view.axes)
    return f"{view.group}, {axes}: {VIEW_CAPTIONS[view.kind]}"


PLAYBACK_SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0)  # simulated seconds per wall second


def speed_options() -> str:
    """The player's speed choices, 1x (real time) selected."""
    return "".join(
        f'<option value="{v:g}"{" selected" if v == 1.0 else ""}>{v:g}x</option>'
        for v in PLAYBACK_SPEEDS
    )


def page(
    results: Results,
    tables: Sequence[Table],
    views: Sequence[View],
    claims: Sequence[Claim],
    unmeasured: Sequence[str],
    figures: Mapping[str, Path],
    animations: Mapping[str, Path | None],
    player: Mapping[str, Any],
    out_dir: Path,
    command: str,
    speed: Speed,
) -> str:
    """The whole index.html as text."""
    m = results.manifest
    name = m.get("spec_name") or results.root.name
    failed = [c for c in results.cells if c.failure is not None]
    exploded = [c for c in results.cells if c.status == "exploded" and not c.is_truth]
    stopped = [c for c in results.cells if c.is_truth and c.blew_up_at is not None]
    summary = (
        f"{len(results.cells)} cells, {len(failed)} without a trajectory "
        f"({sum(c.status == 'unsupported' for c in failed)} n/a), {len(exploded)} exploded"
        + (f", {len(stopped)} truth{'s' * (len(stopped) > 1)} stopped early" if stopped else "")
        + "."
    )
    problems = results.all_problems
    probs = (
        '<div class="problems"><p><b>Could not read:</b></p><ul>'
        + "".join(f"<li>{e(p)}</li>" for p in problems)
        + "</ul></div>"
        if problems
        else ""
    )
    groups = []
    nav = []
    for group in results.group_names:
        mine = [t for t in tables if t.group == group]
        gid = f"group-{e(slug(group))}"
        nav.append(f'<li><a href="#{gid}">{e(group)}</a></li>')
        parts = [f'<section id="{gid}"><h2>{e(group)}</h2>']
        for t in mine:
            meta = " · ".join(t.meta(note_missing_truth=True))
            parts.append(
                f'<section id="scenario-{e(t.slug)}"><h3>{e(t.title)}</h3>'
                f'<p class="meta">{e(meta)}</p>{headline_table(t)}'
                + "".join(f'<p class="meta">{e(n)}</p>' for n in t.constraint_notes)
                + (
                    f'<p class="meta coincide" data-scenario="{e(t.slug)}">{e(line)}</p>'
                    if (line := coincide_line(t))
                    else ""
                )
                + (
                    f'<p class="meta not-run" data-scenario="{e(t.slug)}">{e(t.not_run_line)}</p>'
                    if t.not_run
                    else ""
                )
                + figure(
                    figures.get(f"scenario_{t.slug}"),
                    out_dir,
                    f"{t.title}: tip path, distance from the truth"
                    + (", energy error" if t.has_column("energy_error_max") else "")
                    + " and strain vs time, one run per engine (the finest of the group's "
                    "settings; × marks a run that blew up)",
                )
                + "</section>"
            )
        for v in views:
            if v.group == group:
                parts.append(figure(figures.get(v.name), out_dir, view_caption(v)))
        for claim_fig, caption in CLAIM_CAPTIONS.items():
            if claim_fig == group:
                parts.append(figure(figures.get(claim_fig), out_dir, caption))
        if group != "release":  # a released pin in another group (naming.release_name)
            released = release_name(group)
            parts.append(figure(figures.get(released), out_dir, CLAIM_CAPTIONS["release"]))
        parts.append("</section>")
        groups.append("".join(parts))
    anims = [
        f'<li><a href="{e(p.relative_to(out_dir).as_posix())}">{e(k)} (GIF)</a></li>'
        for k, p in animations.items()
        if p is not None
    ]
    anim_html = (
        f"<p>Animations of the engines side by side:</p><ul>{''.join(anims)}</ul>" if anims else ""
    )
    data = json.dumps(player, separators=(",", ":")).replace("</", "<\\/")
    spec = m.get("spec")
    description = spec.get("description", "") if isinstance(spec, dict) else ""
    claims_html = ""
    if claims:
        claims_html = (
            '<h2 id="claims">Claims of the Verlet tutorial and the field, tested</h2>'
            + claims_table(claims, figures, out_dir)
        )
    if unmeasured:
        claims_html += f'<p class="meta">{e(unmeasured_line(bool(claims), unmeasured))}</p>'
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<link rel="icon" href="data:,">
<title>verlet-bench report: {e(name)}</title>
<style>{asset("report.css")}</style></head><body>
<h1>verlet-bench report: {e(name)}</h1>
<p class="meta">{e(description)}</p>
<p>{e(summary)} Best value of each column in <span style="background:#d8f5d0">green</span>;
an engine that cannot express a scenario is named under its table ("n/a here"), with why;
values below 1e-12 are round-off and tie; "-" is a metric the run does not have
({e(DASH_MEANS)}).</p>{probs}
{claims_html}
<h2 id="groups">Groups</h2><ul>{"".join(nav)}</ul>
{"".join(groups) or "<p>No cells in these results.</p>"}
<h2 id="player">Trajectory player</h2>
<div class="controls"><select id="player-scene" aria-label="scenario"></select>
<button id="player-play" type="button">play</button>
<label>speed <select id="player-speed" aria-label="playback speed">
{speed_options()}</select></label>
<input id="player-slider" type="range" min="0" max="0" value="0" step="1" aria-label="time">
<span id="player-time"></span></div>
<p class="meta" id="player-note"></p>
<canvas id="player-canvas" width="920" height="260"></canvas>
{anim_html}
<h2 id="speed">Speed on this machine</h2>
{speed_section(speed, figures, out_dir)}
<h2 id="failures">Cells without a trajectory</h2>
{failures_table(results)}
{footer(results, command)}
<script id="player-data" type="application/json">{data}</script>
<script>{asset("player.js")}</script>
</body></html>
"""
