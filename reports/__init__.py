"""The report: reads a results folder, writes index.html, report.md and figures/.

    from reports import write_report
    write_report("results/standard")          # -> results/standard/index.html

Modules: `load` (the results folder as tidy records, each cell file read once), `tables`
(a table per scenario instance of every group), `views` (which figures a group gets, from
what varies in it), `series` (the stored time series), `figures` and `sweep_figures`,
`claims` (the tutorial's claims, for the standard groups), `player` and `animation`
(motion), `render` (figures drawn on every core), `speed` (a bench.json's tables), `html`,
`markdown`. The report only reads and draws what the runs stored.
"""

from __future__ import annotations

from pathlib import Path

ANIMATED = ("chain", "cloth")  # scenarios that get a GIF (their first scene)
CLAIM_FIGURES = ("integrators", "energy", "damping")  # drawn for the standard groups of the name


def write_report(results_dir: str | Path, out_dir: str | Path | None = None) -> Path:
    """Write index.html, report.md and figures/*.png (+ GIFs) for ``results_dir`` into
    ``out_dir`` (default: the results folder itself). Returns the index.html path.

    Raises reports.load.ResultsError when ``results_dir`` is not a results folder (a
    FormatError, its subclass, when it has another format).
    """
    from reports import animation, figures, html, markdown, player, sweep_figures
    from reports.claims import tutorial_claims
    from reports.load import load_results
    from reports.render import Job, render
    from reports.speed import load_speed
    from reports.tables import headline_tables
    from reports.views import all_views

    figures.use_style()
    results = load_results(results_dir)
    out = Path(results_dir if out_dir is None else out_dir)
    figs_dir = out / "figures"
    figs_dir.mkdir(parents=True, exist_ok=True)
    for old in [*figs_dir.glob("*.png"), *figs_dir.glob("*.gif")]:
        old.unlink()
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
            jobs.append((name, getattr(sweep_figures, name), (results, png)))
    drawn = render(jobs)
    gifs = {scene["title"]: drawn.pop(f"gif {scene['slug']}") for scene in animated}
    made = {k: v for k, v in drawn.items() if v is not None}
    command = f"verlet-bench report {results_dir}" + (f" --out {out_dir}" if out_dir else "")
    index = out / "index.html"
    speed = load_speed(results.root)
    page = html.page(
        results, tables, views, claims, unmeasured, made, gifs, motion, out, command, speed
    )
    index.write_text(page)
    (out / "report.md").write_text(
        markdown.report(results, tables, views, claims, unmeasured, made, out, command, speed)
    )
    return index
