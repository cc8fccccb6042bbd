"""compare.md and compare.html: two results folders side by side (`verlet-bench compare A B
--out DIR`). The HTML page is self-contained (its CSS inlined, no script, no figure); both
are written atomically, and a compare.md or compare.html that compare did not write (it has
no SIGNATURE) is never overwritten."""

from __future__ import annotations

import datetime
from pathlib import Path

from experiments.comparison import Result
from experiments.store import atomic_write
from reports.compare_sections import FAILS, INFO, Section, all_sections, unchanged_line
from reports.html import asset, e
from reports.load import ReportError
from reports.markdown import cell_text

PAGES = ("compare.md", "compare.html")
SIGNATURE = "verlet-bench compare"  # in the first line of each page it writes
MD_HEAD = f"<!-- written by {SIGNATURE} -->"
HTML_HEAD = f'<!DOCTYPE html>\n<html lang="en"><head><meta name="generator" content="{SIGNATURE}">'


def check_out(out: Path) -> None:
    """ReportError (one line) when ``out`` is not a folder, or holds a compare.md or
    compare.html this command did not write."""
    if out.exists() and not out.is_dir():
        raise ReportError(f"--out {str(out)!r} is not a folder")
    for name in PAGES:
        path = out / name
        if not path.exists():
            continue
        try:
            with path.open(encoding="utf-8", errors="replace") as fh:
                first = fh.readline() + fh.readline()
        except OSError as exc:
            raise ReportError(f"--out: {path} cannot be read ({exc.strerror})") from None
        if SIGNATURE not in first:
            raise ReportError(
                f"--out: {path} exists and was not written by {SIGNATURE}; move it or choose "
                "another --out"
            )


def _title(result: Result) -> str:
    return f"verlet-bench compare: {result.a.root} (A) vs {result.b.root} (B)"


def _written() -> str:
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


# --- Markdown -------------------------------------------------------------------------------
def _md_table(section: Section) -> list[str]:
    if not section.rows:
        return [section.empty]
    lines = ["| " + " | ".join(section.columns) + " |", "|" + "---|" * len(section.columns)]
    for row, mark in zip(section.rows, section.marks, strict=True):
        cells = [cell_text(c) for c in row]
        if mark == FAILS:
            cells[0] = f"**{cells[0]}**"
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def markdown(result: Result, command: str) -> str:
    """The whole compare.md: summary, warnings, the sections (failing rows in **bold**)."""
    out = [MD_HEAD, f"# {_title(result)}", "", result.summary(), ""]
    out += [f"- warning: {w}" for w in result.warnings] + ([""] if result.warnings else [])
    for section in all_sections(result):
        out += [f"## {section.title}", "", *_md_table(section), ""]
        if section.key == "improvements":
            out += ["## Unchanged", "", unchanged_line(result), ""]
    out += ["---", f"this page: `{command}` · written {_written()}", ""]
    return "\n".join(out)


# --- HTML -------------------------------------------------------------------------------------
def _html_table(section: Section) -> str:
    if not section.rows:
        return f'<p class="empty" data-section="{e(section.key)}">{e(section.empty)}</p>'
    kinds = ["num" if k in section.numeric else "label" for k in range(len(section.columns))]
    columns = zip(kinds, section.columns, strict=True)
    head = "".join(f'<th class="{k}">{e(c)}</th>' for k, c in columns)
    body = []
    for row, mark in zip(section.rows, section.marks, strict=True):
        cls = f' class="{mark}"' if mark in (FAILS, INFO) else ""
        tds = "".join(f'<td class="{k}">{e(c)}</td>' for k, c in zip(kinds, row, strict=True))
        body.append(f"<tr{cls}>{tds}</tr>")
    return (
        f'<table id="table-{e(section.key)}"><thead><tr>{head}</tr></thead>'
        f"<tbody>{''.join(body)}</tbody></table>"
    )


def html(result: Result, command: str) -> str:
    """The whole compare.html as text: one page, its CSS inlined."""
    warnings = "".join(f'<p class="warning">warning: {e(w)}</p>' for w in result.warnings)
    parts = []
    for section in all_sections(result):
        parts.append(
            f'<section id="{e(section.key)}"><h2>{e(section.title)}</h2>'
            f"{_html_table(section)}</section>"
        )
        if section.key == "improvements":
            parts.append(
                f'<section id="unchanged"><h2>Unchanged</h2><p>{e(unchanged_line(result))}</p>'
                "</section>"
            )
    status = "regressed" if result.status else "passed"
    return f"""{HTML_HEAD}
<meta charset="utf-8"><meta name="viewport" content="width=device-width, initial-scale=1">
<link rel="icon" href="data:,">
<title>{e(_title(result))}</title>
<style>{asset("compare.css")}</style></head><body>
<h1>{e(_title(result))}</h1>
<p id="summary" class="{status}">{e(result.summary())}</p>{warnings}
<p class="meta">Rows that fail the exit status are <span class="fails">red</span>; other
engines' cells are informational (<span class="info">grey</span>): they never fail. B/A is
the ratio of B's value to A's.</p>
{"".join(parts)}
<footer><p>this page: <code>{e(command)}</code> &middot; written {e(_written())}</p></footer>
</body></html>
"""


def write_pages(result: Result, out: Path, command: str) -> tuple[Path, Path]:
    """Write compare.md and compare.html into ``out`` (made if needed), each atomically;
    ReportError when `check_out` refuses ``out``. Returns their paths."""
    check_out(out)
    out.mkdir(parents=True, exist_ok=True)
    md, page = out / PAGES[0], out / PAGES[1]
    md_text, html_text = markdown(result, command).encode(), html(result, command).encode()
    atomic_write(md, lambda fh: fh.write(md_text), ".md")
    atomic_write(page, lambda fh: fh.write(html_text), ".html")
    return md, page
