"""The headline tables as aligned plain text, for a terminal (`verlet-bench run`)."""

from __future__ import annotations

from collections.abc import Sequence

from reports.tables import Table

STATUS_WIDTH = 28  # a longer status (an n/a reason) is cut here and given below the table


def table_text(table: Table) -> str:
    """One table: a title line, a header of metric names and units, one row per run
    configuration, the best value of each column marked ``*``; the n/a and failure
    reasons that do not fit the status column, the constraint and precision notes, follow
    as lines of their own."""
    head = ["engine", "status", *(c.label for c in table.columns)]
    units = ["", "", *(f"[{c.unit}]" for c in table.columns)]
    rows, notes = [], []
    for row in table.rows:
        status = row.status
        if len(status) > STATUS_WIDTH:
            notes.append(f"  {row.label}: {status}")
            status = status.split(":", 1)[0] if ":" in status else status[:STATUS_WIDTH]
        values = [f"{v}*" if best else v for v, best in zip(row.values, row.best, strict=True)]
        rows.append([row.label, status, *values])
    widths = [max(len(r[k]) for r in [head, units, *rows]) for k in range(len(head))]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True)).rstrip()

    title = f"{table.title}: {' · '.join(table.meta())}"
    notes.extend(f"  {n}" for n in table.constraint_notes)
    if table.not_run:
        notes.append(f"  {table.not_run_line}")
    return "\n".join([title, line(head), line(units), *map(line, rows), *notes])


def tables_text(tables: Sequence[Table]) -> str:
    """Every table, a blank line apart, and what ``*`` means."""
    if not tables:
        return ""
    body = "\n\n".join(table_text(t) for t in tables)
    if not any(any(row.best) for t in tables for row in t.rows):
        return body
    return f"{body}\n(* best of its column; below 1e-12: round-off, a tie)"
