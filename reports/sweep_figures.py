"""The figures of a group's views (`reports.views`: observed order, work-precision,
iteration and substep ladders, stability maps, metrics against a scenario parameter) and
the figures of the standard groups' claims (integrators, energy, damping) and the release
group's front (how the disturbance travels from the released pin). Each function
writes a PNG and returns its path, or None when there is nothing to draw. Colours and
dashes: `reports.figures`. Every value drawn is one the worker stored."""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.lines import Line2D

from experiments.metrics import STRETCHED_STRAIN
from reports.figures import (
    FLOOR,
    STABILITY_COLOURS,
    STRAIN_CAP,
    colour,
    dash,
    draw_line,
    dt_axis,
    layout,
    legend_below,
    marked_coincidences,
    positive,
    save_png,
)
from reports.load import CellRecord, Results, distinct
from reports.naming import fmt_dt, label_key, scenario_title
from reports.series import series_of
from reports.views import View, axis_label, axis_value, line_name


def _lines(cells: Sequence[CellRecord], rest: Sequence[str]) -> dict[str, list[CellRecord]]:
    """Runs by line (label + the values of ``rest``), lines in the palette's order."""
    out: dict[str, list[CellRecord]] = {}
    for c in sorted(cells, key=lambda c: (label_key(c.label), c.dt)):
        if not c.is_truth:
            out.setdefault(line_name(c, rest), []).append(c)
    return out


def _key(name: str, cells: list[CellRecord]) -> str:
    """The palette key of a line: its label, or the line itself when it has extra axes."""
    return cells[0].label if name == cells[0].label else name


def order_of(results: Results, view: View, runs: Sequence[CellRecord]) -> float | None:
    """The observed order metrics.csv stores for this ladder of runs, or None."""
    keys = {c.key for c in runs}
    for row in results.orders(view.group):
        if set(row.get("truth_cell", "").split(";")) == keys:
            try:
                return float(row["value"])
            except (KeyError, ValueError):
                return None
    return None


def _firsts(view: View) -> list[CellRecord]:
    """The first cell of every panel: a panel's title names the parameters that tell its
    scenario instance from the other panels' (the ragdoll's dim and limits)."""
    return [panel[0] for panel in view.panels if panel]


def _panels_figure(view: View, width: float, height: float) -> tuple[plt.Figure, np.ndarray]:
    n = len(view.panels)
    cols = min(3, n)
    rows = -(-n // cols)
    return plt.subplots(rows, cols, figsize=(width * cols, height * rows + 0.6), squeeze=False)


def _finish(fig: plt.Figure, axes: np.ndarray, used: int, keys: Sequence[str], path: Path) -> Path:
    for ax in list(axes.flat)[used:]:
        ax.remove()
    layout(fig, legend_below(fig, list(keys)))
    return save_png(fig, path)


def order_figure(results: Results, view: View, path: Path) -> Path | None:
    """Max position error vs dt (log-log), each line's observed order (as stored) in
    the legend, with slope-1 and slope-2 guides."""
    fig, axes = _panels_figure(view, 6.6, 4.4)
    drawn = False
    for ax, panel in zip(axes.flat, view.panels, strict=False):
        dts_all: list[float] = []
        errs_all: list[float] = []
        lines: dict[str, tuple[tuple[float, ...], tuple[float, ...], list[CellRecord]]] = {}
        for name, runs in _lines(panel, view.rest).items():
            pts = sorted(
                (c.dt, e)
                for c in runs
                if c.status == "ok" and (e := c.value("max_position_error")) is not None and e > 0
            )
            if len(pts) >= 2:
                d, e = zip(*pts, strict=True)
                lines[name] = (d, e, runs)
        covered = marked_coincidences({n: (d, e) for n, (d, e, _) in lines.items()})
        for rank, (name, (d, e, runs)) in enumerate(lines.items()):
            slope = order_of(results, view, [c for c in runs if c.status == "ok"])
            text = f"{name} (order {slope:.2f})" if slope is not None else name
            if name in covered:  # said in the legend: the figure shows both
                text += f"; coincides with {covered[name]}"
            draw_line(ax, d, e, _key(name, runs), rank, covers=name in covered, label=text)
            dts_all += d
            errs_all += e
            drawn = True
        if dts_all:
            anchor = min(errs_all) / 4
            lo, hi = min(dts_all), max(dts_all)
            x = np.array([lo, hi])
            for order, style in ((1, ":"), (2, "--")):
                ax.plot(
                    x,
                    anchor * (x / lo) ** order,
                    color="0.5",
                    ls=style,
                    lw=1,
                    label=f"slope {order} (guide)",
                )
            dt_axis(ax, dts_all)
            # right of the panel, never over the lines (tight_layout makes room)
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0)
        ax.set_yscale("log")
        ax.set_ylabel("max position error [m]")
        ax.set_title(f"observed order: {scenario_title(panel[0], _firsts(view))}")
    if not drawn:
        plt.close(fig)
        return None
    for ax in list(axes.flat)[len(view.panels) :]:
        ax.remove()
    fig.tight_layout()
    return save_png(fig, path)


def work_figure(results: Results, view: View, path: Path) -> Path | None:
    """Max position error vs wall time per simulated second across the dt values."""
    fig, axes = _panels_figure(view, 6.0, 4.4)
    keys: dict[str, None] = {}
    for ax, panel in zip(axes.flat, view.panels, strict=False):
        for rank, (name, runs) in enumerate(_lines(panel, view.rest).items()):
            pts = [
                (w, e)
                for c in sorted(runs, key=lambda c: c.dt)
                if c.status == "ok"
                and (w := c.value("wall_per_sim_second"))
                and (e := c.value("max_position_error"))
            ]
            if not pts:
                continue
            x, y = zip(*pts, strict=True)
            draw_line(ax, x, y, _key(name, runs), rank)
            keys[_key(name, runs)] = None
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time per simulated second [s/s]")
        ax.set_ylabel("max position error [m]")
        dts = sorted({c.dt for c in panel}, reverse=True)
        ax.set_title(
            f"work-precision: {scenario_title(panel[0], _firsts(view))}\none point per dt: "
            + ", ".join(fmt_dt(d) for d in dts)
            + " s"
        )
    if not keys:
        plt.close(fig)
        return None
    return _finish(fig, axes, len(view.panels), list(keys), path)


def ladder_figure(results: Results, view: View, path: Path) -> Path | None:
    """Max strain and max position error against iterations or substeps per step."""
    axis = view.axes[0]
    metrics = [
        m
        for m in ("max_strain", "max_position_error")
        if any(c.value(m) is not None for p in view.panels for c in p)
    ]
    if not metrics:
        return None
    n = len(view.panels)
    fig, axes = plt.subplots(
        len(metrics), n, figsize=(5.2 * n, 3.8 * len(metrics) + 0.6), squeeze=False
    )
    keys: dict[str, None] = {}
    for col, panel in enumerate(view.panels):
        for row, metric in enumerate(metrics):
            ax = axes[row, col]
            ticks: set[int] = set()
            for rank, (name, runs) in enumerate(_lines(panel, view.rest).items()):
                pts = sorted(
                    (axis_value(axis, c), v, c.status)
                    for c in runs
                    if (v := c.value(metric)) is not None
                )
                if not pts:
                    continue
                x, v, status = zip(*pts, strict=True)
                y = np.clip(np.array(v, float), FLOOR, STRAIN_CAP)
                draw_line(ax, x, y, _key(name, runs), rank)
                bad = [k for k, s in enumerate(status) if s == "exploded"]
                if bad:
                    ax.plot(
                        np.array(x)[bad], y[bad], "x", color=colour(_key(name, runs)), ms=8, mew=2
                    )
                ticks.update(x)
                keys[_key(name, runs)] = None
            if metric == "max_strain":
                ax.axhline(STRETCHED_STRAIN, color="0.3", ls="--", lw=1)
                ax.text(
                    0.01,
                    STRETCHED_STRAIN,
                    "stretched above 1 %",
                    va="bottom",
                    ha="left",
                    fontsize=7,
                    color="0.3",
                    transform=ax.get_yaxis_transform(),
                )
            ax.set_xscale("log")
            ax.set_yscale("log")
            if ticks:
                ax.set_xticks(sorted(ticks), [str(t) for t in sorted(ticks)])
                ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
            ax.set_xlabel(axis_label(axis, panel))
            ax.set_ylabel(
                "max strain |l − l₀| / l₀" if metric == "max_strain" else "max position error [m]"
            )
            blown = any(c.status == "exploded" for c in panel)
            title = scenario_title(panel[0], _firsts(view))
            ax.set_title(title + (" (× exploded)" if blown else ""))
    if not keys:
        plt.close(fig)
        return None
    layout(fig, legend_below(fig, list(keys)))
    return save_png(fig, path)


# what a stability map's cells show, under it (stability: experiments.metrics)
MAP_KEY = (
    "colour: stability verdict (stretched: max strain above 1\u00a0%); number: max strain "
    "|l − l₀| / l₀ over the run (dimensionless, 1e-02 = 1\u00a0%)"
)


def map_figure(results: Results, view: View, path: Path) -> Path | None:
    """A grid of two axes per line, each cell coloured stable / stretched / exploded and
    labelled with its max strain; a pair of values no run had (the small-steps arms: n x 1
    and 1 x n, never n x m) is left blank."""
    a, b = view.axes
    panels = []
    for panel in view.panels:
        for name, runs in _lines(panel, view.rest).items():
            if (
                len({axis_value(a, c) for c in runs}) > 1
                or len({axis_value(b, c) for c in runs}) > 1
            ):
                panels.append((scenario_title(panel[0], _firsts(view)), name, runs))
    if not panels:
        return None
    kinds = list(STABILITY_COLOURS)
    cmap = ListedColormap([STABILITY_COLOURS[k] for k in kinds])
    ncol = min(3, len(panels))
    nrow = -(-len(panels) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.4 * ncol, 3.6 * nrow + 0.6), squeeze=False)
    for ax, (title, name, runs) in zip(axes.flat, panels, strict=False):
        xs = sorted({axis_value(b, c) for c in runs}, key=_sortable)
        ys = sorted({axis_value(a, c) for c in runs}, key=_sortable, reverse=True)
        grid = np.ma.masked_all((len(ys), len(xs)), int)  # a pair never run stays blank
        for c in runs:
            r, k = ys.index(axis_value(a, c)), xs.index(axis_value(b, c))
            verdict = c.metrics.get("stability")
            kind = verdict if verdict in STABILITY_COLOURS else "failed"
            if c.status == "exploded":
                kind = "exploded"
            grid[r, k] = kinds.index(kind)
            strain = c.value("max_strain")
            text = kind if strain is None or kind == "exploded" else f"{kind}\nstrain {strain:.1e}"
            ax.text(k, r, text, ha="center", va="center", fontsize=6.5)
        ax.imshow(grid, cmap=cmap, vmin=-0.5, vmax=len(kinds) - 0.5, aspect="auto")
        ax.set_xticks(range(len(xs)), [_tick(b, v) for v in xs])
        ax.set_yticks(range(len(ys)), [_tick(a, v) for v in ys])
        ax.set_xlabel(axis_label(b, runs))
        ax.set_ylabel(axis_label(a, runs))
        ax.set_title(f"{name}: {title}", color=colour(runs[0].label), fontsize=9)
        ax.grid(False)
    for ax in list(axes.flat)[len(panels) :]:
        ax.remove()
    handles = [
        Line2D([], [], marker="s", ls="", ms=10, color=STABILITY_COLOURS[k], label=k) for k in kinds
    ]
    # the key as wide as the figure (8 pt text: about 0.075 in a character)
    key = textwrap.fill(MAP_KEY, width=int(fig.get_size_inches()[0] / 0.075))
    layout(fig, 1 + key.count("\n") + 1)
    fig.legend(
        handles=handles,
        loc="lower center",
        ncol=len(kinds),
        frameon=False,
        title=key,
        title_fontsize=8,
    )
    return save_png(fig, path)


def _sortable(v: object) -> tuple[int, float, str]:
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return (0, float(v), "")
    return (1, 0.0, str(v))


def _tick(axis: str, v: object) -> str:
    if axis == "dt" and isinstance(v, float):
        return fmt_dt(v)
    return f"{v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v)


def param_figure(results: Results, view: View, path: Path) -> Path | None:
    """Max position error, max strain and max energy error against a scenario parameter,
    one line per run configuration."""
    axis = view.axes[0]
    metrics = [
        m
        for m in ("max_position_error", "max_strain", "energy_error_max")
        if any(c.value(m) is not None for p in view.panels for c in p)
    ]
    if not metrics:
        return None
    n = len(view.panels)
    fig, axes = plt.subplots(
        n, len(metrics), figsize=(4.6 * len(metrics), 3.6 * n + 0.6), squeeze=False
    )
    keys: dict[str, None] = {}
    ylabels = {
        "max_position_error": "max position error [m]",
        "max_strain": "max strain |l − l₀| / l₀",
        "energy_error_max": "max |E − E₀| / (E₀ − V_min)",
    }
    for row, panel in enumerate(view.panels):
        for col, metric in enumerate(metrics):
            ax = axes[row, col]
            for rank, (name, runs) in enumerate(_lines(panel, view.rest).items()):
                pts = sorted(
                    (float(axis_value(axis, c)), v)
                    for c in runs
                    if (v := c.value(metric)) is not None
                    and isinstance(axis_value(axis, c), (int, float))
                )
                if not pts:
                    continue
                x, y = zip(*pts, strict=True)
                draw_line(ax, x, np.maximum(np.array(y, float), FLOOR), _key(name, runs), rank)
                keys[_key(name, runs)] = None
            ax.set_yscale("log")
            ax.set_xlabel(axis_label(axis, panel))
            ax.set_ylabel(ylabels[metric])
            ax.set_title(f"{panel[0].scenario}: {ylabels[metric].split(' [')[0]}")
    if not keys:
        plt.close(fig)
        return None
    layout(fig, legend_below(fig, list(keys)))
    return save_png(fig, path)


DRAW = {
    "order": order_figure,
    "work": work_figure,
    "ladder": ladder_figure,
    "map": map_figure,
    "param": param_figure,
}


def view_figure(results: Results, view: View, path: Path) -> Path | None:
    """The figure of one view."""
    return DRAW[view.kind](results, view, path)


def _by_label(cells: Sequence[CellRecord]) -> dict[str, list[CellRecord]]:
    return _lines(cells, ())


def integrators(results: Results, path: Path) -> Path | None:
    """Energy error and position error vs dt for Verlet, explicit and symplectic Euler."""
    cells = results.group("integrators")
    lines = _by_label(cells)
    if not lines:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(10.4, 4.4))
    for ax, metric, ylabel in (
        (axes[0], "energy_error_max", "max |E − E₀| / (E₀ − V_min)"),
        (axes[1], "max_position_error", "max position error [m]"),
    ):
        for rank, (label, runs) in enumerate(lines.items()):
            pts = [(c.dt, c.value(metric), c.status) for c in runs if c.value(metric) is not None]
            if not pts:
                continue
            d, v, st = zip(*pts, strict=True)
            y = np.clip(np.array(v, float), FLOOR, 1e3)
            draw_line(ax, d, y, label, rank)
            bad = [k for k, s in enumerate(st) if s == "exploded"]
            if bad:
                ax.plot(np.array(d)[bad], y[bad], "x", color=colour(label), ms=9, mew=2)
        ax.set_yscale("log")
        dt_axis(ax, [c.dt for c in cells])
        ax.set_ylabel(ylabel)
    axes[0].set_title("energy error (× = exploded)")
    axes[1].set_title("accuracy")
    fig.suptitle(f"integrators: {scenario_title(cells[0], [])}")
    layout(fig, legend_below(fig, list(lines)), title=True)
    return save_png(fig, path)


def energy(results: Results, path: Path) -> Path | None:
    """Energy error vs time without damping: constrained pendulum vs a free particle."""
    cells = [c for c in results.group("energy") if c.has_trajectory and not c.is_truth]
    series = [(c, s) for c in cells if (s := series_of(c)) is not None]
    series = [(c, s) for c, s in series if s.energy is not None]
    if not series:
        return None
    fig, ax = plt.subplots(figsize=(9.6, 4.4))
    styles = ["-", "--", "-.", ":"]
    scen = distinct(c.scenario for c, _ in series)
    for c, s in series:
        ls = styles[scen.index(c.scenario) % len(styles)]
        ax.plot(
            s.times,
            positive(s.energy),
            color=colour(s.label),
            ls=ls,
            lw=1.1,
            label=f"{c.scenario}: {s.label}",
        )
    ax.set_yscale("log")
    labels = ("time [s]", "|E − E₀| / (E₀ − V_min)")
    return _labelled(fig, ax, labels, "energy without damping", path)


def _labelled(
    fig: plt.Figure, ax: plt.Axes, labels: tuple[str, str], title: str, path: Path
) -> Path:
    """Axis labels (x, y), the title and the legend right of the axes; saved to ``path``."""
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_title(title)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0)
    fig.tight_layout()
    return save_png(fig, path)


def damping(results: Results, path: Path) -> Path | None:
    """Energy left after 1 s for each damping factor, at each time step."""
    cells = [c for c in results.group("damping") if c.value("energy_left_1s") is not None]
    if not cells:
        return None
    factors = sorted({float(c.settings.get("damping", 1.0)) for c in cells}, reverse=True)
    dts = sorted({c.dt for c in cells}, reverse=True)
    fig, ax = plt.subplots(figsize=(7.2, 4.4))
    width = 0.8 / len(dts)
    shades = plt.get_cmap("Blues")(np.linspace(0.45, 0.9, len(dts)))
    for k, dt in enumerate(dts):
        vals = []
        for f in factors:
            v = [
                c.value("energy_left_1s")
                for c in cells
                if c.dt == dt and float(c.settings.get("damping", 1.0)) == f
            ]
            vals.append(v[0] if v else np.nan)
        x = np.arange(len(factors)) + (k - (len(dts) - 1) / 2) * width
        bars = ax.bar(x, vals, width, color=shades[k], label=f"dt = {fmt_dt(dt)} s")
        rates = [-np.log(f) / dt for f in factors]  # the per-step factor as a decay rate
        texts = [
            "" if np.isnan(v) else f"{v:.2f}" + (f"\n{r:.2g}/s" if r > 0 else "")
            for v, r in zip(vals, rates, strict=True)
        ]
        ax.bar_label(bars, labels=texts, fontsize=7, padding=2)
    ax.set_xticks(range(len(factors)), [f"{f:g}" for f in factors])
    ax.set_xlabel("damping factor per step")
    ax.set_ylabel("energy range left after 1 s")
    ax.set_ylim(0, 1.2)
    ax.set_title(
        f"damping: {scenario_title(cells[0], [])}\nunder each value the decay rate "
        "−ln(f)/dt the factor f means at that dt"
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0)
    fig.tight_layout()
    return save_png(fig, path)


ARMS = (  # the small-steps figure's two arms: (Arms attribute, legend words, line, marker)
    ("substeps", "n substeps × 1 iteration", "-", "o"),
    ("iterations", "1 step × n iterations", ":", "s"),
)


def small_steps(results: Results, path: Path) -> Path | None:
    """Max position error and max strain against wall time per simulated second, one
    column per scenario: n substeps x 1 iteration and 1 step x n iterations as two lines
    per label, each point marked with its n (`reports.claims.small_step_arms`)."""
    from reports.claims import small_step_arms

    arms = small_step_arms(results)
    if not arms:
        return None
    scenarios = distinct(a.scenario for a in arms)
    fig, axes = plt.subplots(2, len(scenarios), figsize=(4.6 * len(scenarios), 7.6), squeeze=False)
    labels = distinct(a.label for a in arms)
    for a in arms:
        col = scenarios.index(a.scenario)
        rank = labels.index(a.label)
        for row, (metric, ylabel) in enumerate(
            (("max_position_error", "max position error [m]"), ("max_strain", "max strain"))
        ):
            ax = axes[row, col]
            for attr, _, ls, marker in ARMS:
                runs = sorted(getattr(a, attr).items())
                x = [c.value("wall_per_sim_second") or 0.0 for _, c in runs]
                y = np.clip([c.value(metric) or 0.0 for _, c in runs], FLOOR, None)
                ax.plot(
                    x,
                    y,
                    ls=ls,
                    marker=marker,
                    color=colour(a.label),
                    lw=max(0.9, 2.2 - 0.8 * rank),
                    ms=6 - 2 * min(rank, 1),
                    mfc="white" if rank else colour(a.label),
                )
                if rank == 0:  # n beside each point once (the labels coincide on rigid links)
                    for (n, _), xi, yi in zip(runs, x, y, strict=True):
                        ax.annotate(
                            str(n), (xi, yi), xytext=(3, 3), textcoords="offset points", fontsize=7
                        )
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_ylabel(ylabel)
            ax.set_xlabel("wall time per simulated second [s]")
            if row == 0:
                ax.set_title(a.scenario)
    handles = [
        Line2D([], [], color="0.3", ls=ls, marker=marker, label=words)
        for _, words, ls, marker in ARMS
    ]
    styles = {lab: "-" for lab in labels}
    # short: one column of panels (a single scenario) is narrower than the whole sentence,
    # which the legend's two arms give
    fig.suptitle("small steps: n × 1 against 1 × n")
    layout(fig, legend_below(fig, labels, styles=styles, handles=handles), title=True)
    return save_png(fig, path)


def pendulum_challenge(results: Results, path: Path) -> Path | None:
    """Position error and energy error against time for every run of the challenge group
    (`reports.claims.pendulum_challenge`); x marks a run's blow-up."""
    from reports.claims import CHALLENGE, challenge_name

    cells = [c for c in results.group(CHALLENGE) if c.has_trajectory and not c.is_truth]
    series = [(challenge_name(c), s) for c in cells if (s := series_of(c)) is not None]
    if not series:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(10.4, 4.4))
    names = [n for n, _ in series]
    lows: dict[int, list[float]] = {0: [], 1: []}
    for rank, (name, s) in enumerate(series):
        for k, (ax, values) in enumerate(((axes[0], s.error), (axes[1], s.energy))):
            if values is None:
                continue
            y = positive(np.asarray(values, float))
            lows[k] += [float(y[s.times > 0].min())] if np.any(s.times > 0) else []
            ax.plot(s.times, y, color=colour(name), ls=dash(name), lw=max(0.9, 1.8 - 0.3 * rank))
            if s.blew_up_at is not None and len(s.times):
                ax.plot(s.times[-1], y[-1], "x", color=colour(name), ms=9, mew=2)
    for ax, ylabel, title in (
        (axes[0], "position error [m]", "error against the exact truth"),
        (axes[1], "|E − E₀| / (E₀ − V_min)", "energy error"),
    ):
        ax.set_yscale("log")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
    for k, ax in enumerate(axes):  # t = 0 is exact for every run: start above it
        if lows[k]:
            ax.set_ylim(bottom=min(lows[k]) / 3)
    fig.suptitle(
        f"pendulum challenge: {scenario_title(cells[0], [])}, dt = {fmt_dt(cells[0].dt)} s"
    )
    layout(fig, legend_below(fig, names), title=True)
    return save_png(fig, path)


def release_cells(results: Results, group: str) -> list:
    """The cells of ``group`` whose model releases a pin (they store the ``front_*``
    series the release figure draws)."""
    return [c for c in results.group(group) if "front_arrival" in c.series]


def release(results: Results, path: Path, group: str = "release") -> Path | None:
    """Distance along the constraints from the released pin against the time after the release
    at which each particle first moved 1 mm off its undisturbed path, per run of ``group``
    (the truth included), beside a transverse wave's arrival from the static tension (the
    cells' ``front_*`` series)."""
    cells = release_cells(results, group)
    if not cells:
        return None
    fig, ax = plt.subplots(figsize=(8.4, 4.6))
    theory = rigid = None
    for c in sorted(cells, key=lambda c: (not c.is_truth, label_key(c.label))):
        dist, when = c.series["front_distance"], c.series["front_arrival"]
        order = np.argsort(dist)
        label = f"{c.scenario}: {c.label}" + (" (cross-check)" if c.role == "reference" else "")
        # a net or a tree has particles at equal distances: points, not a zig-zag line
        ties = np.unique(np.round(dist, 9)).size < dist.size
        ax.plot(
            dist[order], when[order], marker="o", ms=3, lw=0 if ties else 1.1,
            color=colour(c.label), label=label,
        )  # fmt: skip
        if theory is None and np.any(np.isfinite(c.series["front_theory"])):
            theory = (dist[order], c.series["front_theory"][order])
        if rigid is None and np.any(np.isfinite(c.series.get("front_rigid", [np.nan]))):
            rigid = (dist[order], c.series["front_rigid"][order])  # the truth's state first
    if theory is not None:
        ax.plot(*theory, color="black", ls="--", lw=1.2, label="transverse wave: ∫ ds / √(T/μ)")
    if rigid is not None:  # inf (the other pin: no jump) leaves a gap
        ax.plot(
            *rigid,
            color="black",
            ls=":",
            lw=1.6,
            label="rigid links: √(2 · 1 mm / |Δa|) at release",
        )
    labels = (
        "distance along the constraints from the released pin [m]",
        "first moved 1 mm off its undisturbed path [s after release]",
    )
    return _labelled(fig, ax, labels, "how the disturbance travels from the released pin", path)
