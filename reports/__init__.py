"""The report: reads a results folder, writes index.html, report.md and figures/.

    from reports import write_report
    write_report("results/standard")          # -> results/standard/index.html

Modules: `load` (the results folder as tidy records), `tables` (headline tables),
`series` (derived time series), `figures` and `sweep_figures`, `claims` (the tutorial's
claims, tested), `player` and `animation` (motion), `render` (figures drawn on every
core), `speed` (a bench.json's tables), `html`, `markdown`.
"""

from __future__ import annotations

from pathlib import Path

ANIMATED = ("chain", "cloth")  # headline scenarios that get a GIF
SWEEP_FIGURES = (
    "work_precision",
    "observed_order",
    "iterations_stretch",
    "stability_map",
    "integrators",
    "energy",
    "damping",
)


def write_report(results_dir: str | Path, out_dir: str | Path | None = None) -> Path:
    """Write index.html, report.md and figures/*.png (+ GIFs) for ``results_dir`` into
    ``out_dir`` (default: the results folder itself). Returns the index.html path.

    Raises reports.load.ResultsError when ``results_dir`` is not a results folder.
    """
    from reports import animation, figures, html, markdown, player, sweep_figures
    from reports.claims import tutorial_claims
    from reports.load import load_results
    from reports.render import Job, render
    from reports.speed import load_speed
    from reports.tables import headline_tables

    results = load_results(results_dir)
    out = Path(results_dir if out_dir is None else out_dir)
    figs_dir = out / "figures"
    figs_dir.mkdir(parents=True, exist_ok=True)
    for old in [*figs_dir.glob("*.png"), *figs_dir.glob("*.gif")]:
        old.unlink()
    tables = headline_tables(results)
    claims = tutorial_claims(results)
    motion = player.player_data(results, tables)
    jobs: list[Job] = []  # the longest first: GIFs, then scenario figures, then sweeps
    animated = [scene for scene in motion["scenes"] if scene["scenario"] in ANIMATED]
    for scene in animated:
        jobs.append(
            (
                f"gif {scene['slug']}",
                animation.write_gif,
                (scene, figs_dir / f"{scene['slug']}.gif"),
            )
        )
    for t in tables:
        png = figs_dir / f"scenario_{t.slug}.png"
        jobs.append((f"scenario_{t.slug}", figures.scenario_figure, (results, t, png)))
    for name in SWEEP_FIGURES:
        jobs.append((name, getattr(sweep_figures, name), (results, figs_dir / f"{name}.png")))
    drawn = render(jobs)
    gifs = {scene["title"]: drawn.pop(f"gif {scene['slug']}") for scene in animated}
    made = drawn
    command = f"verlet-bench report {results_dir}" + (f" --out {out_dir}" if out_dir else "")
    index = out / "index.html"
    speed = load_speed(results.root)
    index.write_text(html.page(results, tables, claims, made, gifs, motion, out, command, speed))
    (out / "report.md").write_text(
        markdown.report(results, tables, claims, made, out, command, speed)
    )
    return index
