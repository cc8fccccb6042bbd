"""Read a written report back: the images and headline tables of index.html, the pipe
tables of report.md."""

from __future__ import annotations

from dataclasses import dataclass, field
from html.parser import HTMLParser
from pathlib import Path

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@dataclass
class PageTable:
    scenario: str
    header: list[str] = field(default_factory=list)
    rows: list[list[str]] = field(default_factory=list)
    best: list[list[bool]] = field(default_factory=list)


class ReportParser(HTMLParser):
    """Collects <img src>, the headline tables (cell texts + which cells are best)."""

    def __init__(self) -> None:
        super().__init__()
        self.images: list[str] = []
        self.tables: list[PageTable] = []
        self.not_run: dict[str, str] = {}  # table slug -> its "n/a here: ..." line
        self._not_run: str | None = None
        self._table: PageTable | None = None
        self._row: list[str] | None = None
        self._best: list[bool] | None = None
        self._cell: list[str] | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag == "img":
            self.images.append(a.get("src") or "")
        elif tag == "p" and "not-run" in (a.get("class") or ""):
            self._not_run = a.get("data-scenario") or ""
            self.not_run[self._not_run] = ""
        elif tag == "table" and "headline" in (a.get("class") or ""):
            self._table = PageTable(a.get("data-scenario") or "")
        elif self._table is not None and tag == "tr":
            self._row, self._best = [], []
        elif self._table is not None and tag in ("td", "th") and self._row is not None:
            self._cell = []
            self._best.append("best" in (a.get("class") or ""))  # type: ignore[union-attr]

    def handle_endtag(self, tag: str) -> None:
        if tag == "p":
            self._not_run = None
        if self._table is None:
            return
        if tag in ("td", "th") and self._cell is not None and self._row is not None:
            self._row.append(" ".join("".join(self._cell).split()))
            self._cell = None
        elif tag == "tr" and self._row is not None:
            if not self._table.header:
                self._table.header = self._row
            else:
                self._table.rows.append(self._row)
                self._table.best.append(self._best or [])
            self._row = None
        elif tag == "table":
            self.tables.append(self._table)
            self._table = None

    def handle_data(self, data: str) -> None:
        if self._cell is not None:
            self._cell.append(data)
        if self._not_run is not None:
            self.not_run[self._not_run] += data


def parse_page(index: Path) -> ReportParser:
    parser = ReportParser()
    parser.feed(index.read_text())
    return parser


def markdown_tables(text: str) -> list[list[list[str]]]:
    """Every pipe table of a Markdown text: rows of cell texts (separator rows dropped)."""
    tables: list[list[list[str]]] = []
    current: list[list[str]] = []
    for line in [*text.splitlines(), ""]:
        if line.startswith("|") and set(line) <= set("|-: "):
            continue  # the header separator
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
            current.append([c.replace("\\|", "|") for c in cells])
        elif current:
            tables.append(current)
            current = []
    return tables
