"""The report: reads a results folder, writes index.html, report.md and figures/.

    from reports import write_report
    write_report("results/standard")          # -> results/standard/index.html

Modules: `load` (the results folder as tidy records, each cell file read once), `tables`
(a table per scenario instance of every group), `naming` (formats, slugs, titles),
`views` (which figures a group gets, from what varies in it), `series` (the stored time
series), `figures` and `sweep_figures`, `claims` (the tutorial's claims, for the standard
groups), `player` and `animation` (motion), `render` (figures drawn on every core),
`speed` (a bench.json's tables), `html`, `markdown`. The report only reads and draws what
the runs stored. `compare_sections` and `compare_pages`: the pages of `verlet-bench compare`
(two folders side by side, `experiments.comparison`).
"""

from __future__ import annotations

import functools
import json
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from experiments.store import atomic_write

ANIMATED = ("chain", "cloth")  # scenarios that get a GIF (their first scene)
# drawn for the standard groups of the name, by the sweep_figures function of the name
CLAIM_FIGURES = ("integrators", "energy", "damping", "small-steps", "pendulum-challenge", "release")


def write_report(
    results_dir: str | Path,
    out_dir: str | Path | None = None,
    warn: Callable[[str], None] | None = None,
    formats: Sequence[str] | None = ("png",),
) -> Path:
    """Write index.html, report.md and figures/*.png (+ GIFs) for ``results_dir`` into
    ``out_dir`` (default: the results folder itself). Returns the index.html path.
    ``formats``: of `reports.naming.FORMATS`; each figure is also written as SVG / PDF
    when asked (the PNG always: the page shows it and links the others); None: the
    formats the folder's previous report wrote (`formats_of` its files), so a re-report or a
    resumed run keeps the SVG / PDF files a user asked for once.

    Raises reports.load.ResultsError when ``results_dir`` is not a results folder (a
    FormatError, its subclass, when it has another format; a ReportError when ``out_dir``
    holds files the report did not write). ``warn`` receives one line per thing the folder
    lacks or that could not be read (both pages list them too).
    """
    from reports import animation, figures, html, markdown, player, sweep_figures
    from reports.claims import tutorial_claims
    from reports.load import load_results
    from reports.naming import release_name
    from reports.render import Job, render
    from reports.speed import COSTS, SCALING, costs_figure, load_speed, scaling_figure
    from reports.tables import headline_tables
    from reports.views import all_views

    bad = [f for f in formats or () if f not in figures.FORMATS]
    if bad:
        raise ValueError(f"formats: {bad[0]!r} is not one of {', '.join(figures.FORMATS)}")
    results = load_results(results_dir)
    for problem in results.all_problems if warn is not None else ():
        warn(problem)
    out = Path(results_dir if out_dir is None else out_dir)
    figs_dir = out / "figures"
    before = owned_files(out)
    formats = formats_of(before) if formats is None else formats
    figures.use_style(formats)
    figs_dir.mkdir(parents=True, exist_ok=True)
    tables = headline_tables(results)
    views = all_views(results)
    claims, unmeasured = tutorial_claims(results)
    motion = player.player_data(tables)
    jobs: list[Job] = []  # the longest first: GIFs, then scenario figures, then views
    animated: list[dict] = []
    for scene in motion["scenes"]:
        if scene["scenario"] in ANIMATED and all(
            s["scenario"] != scene["scenario"] for s in animated
        ):
            animated.append(scene)
    for scene in animated:
        gif = figs_dir / f"{scene['slug']}.gif"
        jobs.append((f"gif {scene['slug']}", animation.write_gif, (scene, gif)))
    for t in tables:
        png = figs_dir / f"scenario_{t.slug}.png"
        jobs.append((f"scenario_{t.slug}", figures.scenario_figure, (t, png)))
    for v in views:
        png = figs_dir / f"{v.name}.png"
        jobs.append((v.name, sweep_figures.view_figure, (results, v, png)))
    for name in CLAIM_FIGURES:
        if results.group(name):
            png = figs_dir / f"{name}.png"
            jobs.append((name, getattr(sweep_figures, name.replace("-", "_")), (results, png)))
    for group in results.group_names:  # a released pin in any other group: its own figure
        if group != "release" and sweep_figures.release_cells(results, group):
            name = release_name(group)
            png = figs_dir / f"{name}.png"
            draw = functools.partial(sweep_figures.release, group=group)
            jobs.append((name, draw, (results, png)))  # the path last: a job's file
    speed = load_speed(results.root)
    if speed.costs:
        jobs.append((COSTS, costs_figure, (speed, figs_dir / f"{COSTS}.png")))
    if speed.scaling:
        jobs.append((SCALING, scaling_figure, (speed, figs_dir / f"{SCALING}.png")))
    planned = {"index.html", "report.md"} | {
        p.relative_to(out).as_posix()
        for _, _, args in jobs  # each job's file and its other formats
        for p in siblings(args[-1])
    }
    intent = json.dumps(sorted(before | planned), indent=0).encode()  # a kill mid-report
    atomic_write(out / OWNED_LIST, lambda fh: fh.write(intent), ".json")  # leaves only these
    drawn = render(jobs)
    gifs = {scene["title"]: drawn.pop(f"gif {scene['slug']}") for scene in animated}
    made = {k: v for k, v in drawn.items() if v is not None}
    command = f"verlet-bench report {results_dir}" + (f" --out {out_dir}" if out_dir else "")
    command += f" --format {','.join(formats)}" if tuple(formats) != ("png",) else ""
    index = out / "index.html"
    page = html.page(
        results, tables, views, claims, unmeasured, made, gifs, motion, out, command, speed
    )
    md = markdown.report(results, tables, views, claims, unmeasured, made, out, command, speed)
    atomic_write(index, lambda fh: fh.write(page.encode()), ".html")
    atomic_write(out / "report.md", lambda fh: fh.write(md.encode()), ".md")
    written = {"index.html", "report.md"} | {
        s.relative_to(out).as_posix()
        for p in [*made.values(), *gifs.values()]
        if p is not None
        for s in siblings(p)
        if s.exists()
    }
    for name in before - written:  # last report's figures that this one did not draw
        (out / name).unlink(missing_ok=True)
    listing = json.dumps(sorted(written), indent=0).encode()
    atomic_write(out / OWNED_LIST, lambda fh: fh.write(listing), ".json")
    return index


def siblings(path: Path) -> list[Path]:
    """A figure's file and, for a PNG, the files of the other formats asked for."""
    from reports.figures import extra_formats

    if path.suffix != ".png":
        return [path]
    return [path, *(path.with_suffix(f".{f}") for f in extra_formats())]


OWNED_LIST = ".report-files.json"  # what the last report wrote (it removes only those)


def formats_of(files: Iterable[str]) -> tuple[str, ...]:
    """The figure formats among a report's files (`owned_files`), png first: what the
    previous report wrote, so a re-report keeps them."""
    from reports.naming import FORMATS

    suffixes = {Path(name).suffix.lstrip(".") for name in files}
    return tuple(f for f in FORMATS if f == "png" or f in suffixes)


def owned_files(out: Path) -> set[str]:
    """The files a previous report wrote into ``out`` (its list); raises ReportError when
    a place the report writes (index.html, report.md, figures/) holds a file it did not
    write, so a user's file is never overwritten or deleted."""
    from reports.load import ReportError

    try:
        listed = set(json.loads((out / OWNED_LIST).read_text()))
    except FileNotFoundError:
        listed = set()
    except (OSError, ValueError, TypeError) as exc:
        raise ReportError(f"{out / OWNED_LIST}: cannot be read ({exc})") from None
    present = {n for n in ("index.html", "report.md") if (out / n).exists()}
    figs = out / "figures"
    if figs.is_dir():
        present |= {p.relative_to(out).as_posix() for p in figs.iterdir()}
    foreign = sorted(present - listed)
    if foreign:
        shown = ", ".join(foreign[:3]) + (" ..." if len(foreign) > 3 else "")
        raise ReportError(
            f"report into {str(out)!r}: it holds files the report did not write ({shown}); "
            "move them or choose another --out"
        )
    return listed
