"""The figures over spec groups (dt ladder, integrators, energy, damping, iterations,
stability map): one function per figure, each writes a PNG and returns its path, or None
when the results hold no cell of its group. Colours and dashes: `reports.figures`."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.lines import Line2D

from experiments import metrics as em
from reports.figures import (
    FLOOR,
    MIN_LADDER,
    STABILITY_COLOURS,
    STRAIN_CAP,
    colour,
    draw_line,
    dt_axis,
    legend_below,
    positive,
    save_png,
)
from reports.load import CellRecord, Results, distinct
from reports.series import series_of
from reports.tables import fmt_dt, label_key, scenario_title


def _by_label(cells: Sequence[CellRecord]) -> dict[str, list[CellRecord]]:
    out: dict[str, list[CellRecord]] = {}
    for c in sorted(cells, key=lambda c: (label_key(c.label), c.dt)):
        if not c.is_truth:
            out.setdefault(c.label, []).append(c)
    return out


def _instances(cells: Sequence[CellRecord]) -> list[list[CellRecord]]:
    keys = distinct((c.scenario, c.params_key) for c in cells)
    return [[c for c in cells if (c.scenario, c.params_key) == k] for k in keys]


def order_fits(cells: Sequence[CellRecord]) -> dict[str, tuple[float, list[float], list[float]]]:
    """label -> (observed order, dts [s], max position errors [m]) over a dt ladder."""
    fits = {}
    for label, runs in _by_label(cells).items():
        pts = [(c.dt, c.value("max_position_error")) for c in runs if c.status == "ok"]
        pts = [(d, e) for d, e in pts if e is not None and e > 0]
        if len(pts) >= MIN_LADDER:
            dts, errs = map(list, zip(*pts, strict=True))
            fits[label] = (em.observed_order(dts, errs), dts, errs)
    return fits


def work_precision(results: Results, path: Path) -> Path | None:
    """Max position error vs wall time per simulated second over the dt ladder."""
    groups = _instances(results.group("dt-ladder"))
    if not groups:
        return None
    fig, axes = plt.subplots(1, len(groups), figsize=(6.4 * len(groups), 4.6), squeeze=False)
    drawn = set()
    for ax, cells in zip(axes.flat, groups, strict=True):
        ladder: set[float] = set()
        for rank, (label, runs) in enumerate(_by_label(cells).items()):
            pts = [
                (c.value("wall_per_sim_second"), c.value("max_position_error"), c.dt)
                for c in runs
                if c.status == "ok"
            ]
            pts = [p for p in pts if p[0] and p[1]]
            if not pts:
                continue
            x, y, dts = zip(*pts, strict=True)
            draw_line(ax, x, y, label, rank)
            drawn.add(label)
            ladder.update(dts)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time per simulated second [s/s]")
        ax.set_ylabel("max position error [m]")
        steps = sorted(ladder, reverse=True)
        ax.set_title(
            f"work-precision: {scenario_title(cells[0], [])}\none point per dt: "
            + ", ".join(fmt_dt(d) for d in steps)
            + " s (smaller dt: more wall time)"
        )
    if not drawn:
        plt.close(fig)
        return None
    labels = sorted(drawn, key=label_key)
    fig.tight_layout(rect=(0, 0.08 * -(-len(labels) // 4), 1, 1))
    legend_below(fig, labels)
    return save_png(fig, path)


def observed_order(results: Results, path: Path) -> Path | None:
    """Max position error vs dt (log-log), the fitted slope of each line in the legend."""
    groups = _instances(results.group("dt-ladder"))
    fits_all = [order_fits(cells) for cells in groups]
    if not any(fits_all):
        return None
    fig, axes = plt.subplots(1, len(groups), figsize=(8.8 * len(groups), 4.6), squeeze=False)
    for ax, cells, fits in zip(axes.flat, groups, fits_all, strict=True):
        dmin, dmax = np.inf, 0.0
        for rank, (label, (slope, dts, errs)) in enumerate(fits.items()):
            draw_line(ax, dts, errs, label, rank, label=f"{label} (slope {slope:.2f})")
            dmin, dmax = min(dmin, min(dts)), max(dmax, max(dts))
        if fits:
            anchor = min(min(e) for _, _, e in fits.values()) / 4
            d = np.array([dmin, dmax])
            for order, style in ((1, ":"), (2, "--")):
                ax.plot(
                    d,
                    anchor * (d / dmin) ** order,
                    color="0.5",
                    ls=style,
                    lw=1,
                    label=f"slope {order} (reference)",
                )
        ax.set_yscale("log")
        dt_axis(ax, [d for _, dts, _ in fits.values() for d in dts])
        ax.set_ylabel("max position error [m]")
        ax.set_title(f"observed order: {scenario_title(cells[0], [])}")
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0)
    fig.tight_layout()
    return save_png(fig, path)


def iterations_stretch(results: Results, path: Path) -> Path | None:
    """Max strain vs solver iterations (rope and cloth): "1 stretchy, 10+ stiff"."""
    groups = _instances(results.group("iterations"))
    if not groups:
        return None
    fig, axes = plt.subplots(1, len(groups), figsize=(5.2 * len(groups), 4.4), squeeze=False)
    labels: set[str] = set()
    for ax, cells in zip(axes.flat, groups, strict=True):
        ticks: set[int] = set()
        for rank, (label, runs) in enumerate(_by_label(cells).items()):
            pts = sorted(
                (c.iterations, c.value("max_strain"), c.status)
                for c in runs
                if c.value("max_strain") is not None
            )
            if not pts:
                continue
            it, strain, status = zip(*pts, strict=True)
            y = np.clip(np.array(strain, float), FLOOR, STRAIN_CAP)
            draw_line(ax, it, y, label, rank)
            ticks.update(it)
            bad = [k for k, s in enumerate(status) if s == "exploded"]
            if bad:
                ax.plot(np.array(it)[bad], y[bad], "x", color=colour(label), ms=8, mew=2)
            labels.add(label)
        ax.axhline(em.STRETCHED_STRAIN, color="0.3", ls="--", lw=1)
        ax.text(
            0.01,
            em.STRETCHED_STRAIN,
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
        ax.set_xlabel("iterations per step")
        ax.set_ylabel("max strain |l − l₀| / l₀")
        ax.set_title(f"{scenario_title(cells[0], [])} (× exploded, drawn at most {STRAIN_CAP:g})")
    if not labels:
        plt.close(fig)
        return None
    ordered = sorted(labels, key=label_key)
    fig.tight_layout(rect=(0, 0.08 * -(-len(ordered) // 4), 1, 1))
    legend_below(fig, ordered)
    return save_png(fig, path)


def stability_map(results: Results, path: Path) -> Path | None:
    """dt x iterations grid per engine, coloured stable / stretched / exploded."""
    panels = []
    for cells in _instances(results.group("stability-map")):
        for label, runs in _by_label(cells).items():
            panels.append((scenario_title(cells[0], []), label, runs))
    if not panels:
        return None
    kinds = list(STABILITY_COLOURS)
    cmap = ListedColormap([STABILITY_COLOURS[k] for k in kinds])
    ncol = min(3, len(panels))
    nrow = -(-len(panels) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.4 * nrow + 0.5), squeeze=False)
    for ax, (title, label, runs) in zip(axes.flat, panels, strict=False):
        its = sorted({c.iterations for c in runs})
        dts = sorted({c.dt for c in runs}, reverse=True)
        grid = np.full((len(dts), len(its)), kinds.index("failed"))
        for c in runs:
            r, k = dts.index(c.dt), its.index(c.iterations)
            verdict = c.metrics.get("stability")
            kind = verdict if verdict in STABILITY_COLOURS else "failed"
            if c.status == "exploded":
                kind = "exploded"
            grid[r, k] = kinds.index(kind)
            strain = c.value("max_strain")
            text = kind if strain is None or kind == "exploded" else f"{kind}\n{strain:.1e}"
            ax.text(k, r, text, ha="center", va="center", fontsize=6.5)
        ax.imshow(grid, cmap=cmap, vmin=-0.5, vmax=len(kinds) - 0.5, aspect="auto")
        ax.set_xticks(range(len(its)), [str(i) for i in its])
        ax.set_yticks(range(len(dts)), [fmt_dt(d) for d in dts])
        ax.set_xlabel("iterations per step")
        ax.set_ylabel("time step dt [s]")
        ax.set_title(f"{label}: {title}", color=colour(label))
        ax.grid(False)
    for ax in list(axes.flat)[len(panels) :]:
        ax.remove()
    handles = [
        Line2D([], [], marker="s", ls="", ms=10, color=STABILITY_COLOURS[k], label=k) for k in kinds
    ]
    fig.tight_layout(rect=(0, 0.07 / nrow, 1, 1))
    fig.legend(handles=handles, loc="lower center", ncol=len(kinds), frameon=False)
    return save_png(fig, path)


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
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    legend_below(fig, list(lines))
    return save_png(fig, path)


def energy(results: Results, path: Path) -> Path | None:
    """Energy error vs time without damping: constrained pendulum vs a free particle."""
    cells = [c for c in results.group("energy") if c.path is not None]
    series = [(c, s) for c in cells if (s := series_of(results, c)) is not None]
    series = [(c, s) for c, s in series if s.energy is not None]
    if not series:
        return None
    fig, ax = plt.subplots(figsize=(7.2, 4.4))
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
    ax.set_xlabel("time [s]")
    ax.set_ylabel("|E − E₀| / (E₀ − V_min)")
    ax.set_title("energy without damping")
    ax.legend(loc="best")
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
        f"damping: {scenario_title(cells[0], [])}; under each value the decay rate "
        "−ln(f)/dt the factor f means at that dt"
    )
    ax.legend(loc="upper right")
    fig.tight_layout()
    return save_png(fig, path)
