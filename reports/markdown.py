"""report.md: the headline tables, the claims and the figure list as plain text."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from experiments.bench_doc import md_table
from reports.claims import Claim
from reports.figures import coincide_line
from reports.html import DASH_MEANS, other_formats, unmeasured_line, unreadable_cells
from reports.load import Results
from reports.naming import fmt_dt, release_name
from reports.speed import COSTS, SCALING, Speed
from reports.tables import Table, failure_lines
from reports.views import View


def cell_text(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def headline_table(table: Table) -> str:
    """A pipe table: engine, status, one column per metric; the best value in **bold**."""
    head = ["engine", "status", *(f"{c.label} [{c.unit}]" for c in table.columns)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in table.rows:
        vals = [f"**{v}**" if best else v for v, best in zip(row.values, row.best, strict=True)]
        lines.append("| " + " | ".join(cell_text(x) for x in [row.label, row.status, *vals]) + " |")
    return "\n".join(lines)


def image(path: Path | None, alt: str, out_dir: Path) -> list[str]:
    """A figure's PNG as a Markdown image, with links to its SVG / PDF files; [] for None."""
    if path is None:
        return []
    links = "".join(
        f" [{p.suffix[1:]}]({p.relative_to(out_dir).as_posix()})" for p in other_formats(path)
    )
    return [f"![{alt}]({path.relative_to(out_dir).as_posix()}){links}", ""]


def report(
    results: Results,
    tables: Sequence[Table],
    views: Sequence[View],
    claims: Sequence[Claim],
    unmeasured: Sequence[str],
    figures: Mapping[str, Path],
    out_dir: Path,
    command: str,
    speed: Speed,
) -> str:
    """The whole report.md as text."""
    m = results.manifest
    out = [f"# verlet-bench report: {m.get('spec_name') or results.root.name}", ""]
    out += [
        "Best value of each column in **bold** (below 1e-12: round-off, a tie); "
        "an engine that cannot express a scenario is named under its table (n/a here), "
        f'with why; "-" is a metric the run does not have ({DASH_MEANS}).',
        "",
    ]
    out += [f"- could not read: {p}" for p in results.all_problems]
    if claims:
        out += ["## Claims of the Verlet tutorial and the field, tested", ""]
        out += ["| the claim | measured | verdict | figure |", "|---|---|---|---|"]
        for c in claims:
            fig = figures.get(c.figure) if c.figure else None
            link = f"[{c.figure}]({fig.relative_to(out_dir).as_posix()})" if fig else "-"
            out.append(
                f"| {cell_text(c.claim)} | {cell_text(c.evidence)} | **{c.verdict}** | {link} |"
            )
        out.append("")
    if unmeasured:
        out += [unmeasured_line(bool(claims), unmeasured), ""]
    for group in results.group_names:
        out += [f"## {group}", ""]
        for t in (t for t in tables if t.group == group):
            out += [f"### {t.title}", "", " · ".join(t.meta()), "", headline_table(t), ""]
            notes = [*t.constraint_notes, *([t.not_run_line] if t.not_run else [])]
            notes += [line] if (line := coincide_line(t)) else []
            out += [*(f"- {n}" for n in notes), *([""] if notes else [])]
            out += image(figures.get(f"scenario_{t.slug}"), t.title, out_dir)
        names = [v.name for v in views if v.group == group] + [group, release_name(group)]
        for name in dict.fromkeys(names):  # the release group's claim figure is its release one
            out += image(figures.get(name), name, out_dir)
    out += ["", "## Speed on this machine", "", speed.note, ""]
    out += [f"{m}  " for m in speed.machine] + ([""] if speed.machine else [])
    out += image(figures.get(COSTS), "cost per simulated second against links", out_dir)
    out += image(figures.get(SCALING), "cost at equal accuracy against links", out_dir)
    for table in speed.tables:
        out += md_table(table)
    if speed.goals:
        out += ["### Goals", "", speed.goal_rule + ".", "", *(f"- {g}" for g in speed.goals)]
    lines = failure_lines(results)
    out += ["", "## Cells without a trajectory", ""]
    if lines:
        out += ["| scenario | engine | kind | reason | cells | dt [s] |", "|---" * 6 + "|"]
        for f in lines:
            dts = ", ".join(fmt_dt(d) for d in f.dts)
            out.append(
                f"| {f.scenario} | {f.label} | {f.kind} | {cell_text(f.reason)} | {f.count} | "
                f"{dts} |"
            )
    else:
        out.append(unreadable_cells(results) or "Every cell produced a trajectory.")
    import datetime

    from reports.provenance import provenance

    written = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    versions = ", ".join(f"{k} {v}" for k, v in (m.get("versions") or {}).items())
    out += [
        "",
        "---",
        f"versions: {versions or 'not recorded'}  ",
        f"CPU: {m.get('cpu', 'not recorded')} · results created: "
        f"{m.get('created', 'not recorded')} · report written: {written}  ",
        *(f"{k}: {v}  " for k, v in provenance(m)),
        f"spec: {m.get('spec_name', 'not recorded')} · results made by: "
        f"`{m.get('command', 'not recorded')}` · this report: `{command}`",
        "",
    ]
    return "\n".join(out)
