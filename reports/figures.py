"""The report's figures (matplotlib, Agg): one function per figure, each writes a PNG and
returns its path, or None when the results hold nothing to draw (no empty panels).

Every figure colours an engine + variant label the same way (`colour`), labels its axes
with units, and uses log scales where the values span decades.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from experiments import metrics as em
from reports.load import CellRecord, Results, distinct
from reports.series import FLOOR, Series, series_of
from reports.tables import Table, fmt_dt, label_key, scenario_of, scenario_title

# One palette for every figure, the player and the GIFs: engine + variant -> colour.
PALETTE: dict[str, str] = {
    "truth": "#000000",
    "exact": "#000000",
    "verlet shake": "#1f77b4",
    "verlet jakobsen": "#ff7f0e",
    "verlet xpbd": "#2ca02c",
    "verlet euler+shake": "#d62728",
    "verlet symplectic-euler+shake": "#9467bd",
    "pymunk": "#8c564b",
    "pybullet": "#e377c2",
    "pybullet-p2p": "#7f7f7f",
    "mujoco euler": "#bcbd22",
    "mujoco rk4": "#17becf",
    "mujoco implicit": "#aec7e8",
    "mujoco implicitfast": "#98df8a",
}
_EXTRA = ("#393b79", "#637939", "#8c6d31", "#843c39", "#7b4173", "#3182bd", "#e6550d")
STABILITY_COLOURS = {
    "stable": "#4daf4a",
    "stretched": "#ff9f1c",
    "exploded": "#d7263d",
    "failed": "#bdbdbd",
}
DPI = 110
STRAIN_CAP = 10.0  # strains of exploded runs (up to 1e150) are drawn at this value
MIN_LADDER = 3  # dt values an order fit needs (as experiments.store's observed_order rows)
plt.rcParams.update(
    {
        "font.size": 9,
        "axes.titlesize": 10,
        "legend.fontsize": 8,
        "axes.grid": True,
        "grid.alpha": 0.3,
        "savefig.dpi": DPI,
    }
)


# Dashed where a variant often coincides with another (rigid XPBD is Jakobsen exactly).
DASHED = {"verlet xpbd": (0, (5, 3)), "mujoco rk4": (0, (5, 3))}


def dash(label: str) -> object:
    return DASHED.get(label, "-")


def colour(label: str) -> str:
    """The colour of an engine + variant label (fixed for known ones, stable otherwise)."""
    if label in PALETTE:
        return PALETTE[label]
    return _EXTRA[zlib.crc32(label.encode()) % len(_EXTRA)]


def _save(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png")
    plt.close(fig)
    return path


def _legend_below(fig: Figure, labels: Sequence[str], truth: bool = False) -> None:
    handles = [Line2D([], [], color=colour(lab), ls=dash(lab), lw=2, label=lab) for lab in labels]
    if truth:
        handles.insert(0, Line2D([], [], color="k", lw=1.5, ls="--", label="truth"))
    fig.legend(handles=handles, loc="lower center", ncol=min(4, len(handles)), frameon=False)


def _positive(values: np.ndarray) -> np.ndarray:
    v = np.asarray(values, float).copy()
    v[~np.isfinite(v)] = np.nan
    return np.maximum(v, FLOOR)


def _until(s: Series, t_end: float | None) -> np.ndarray:
    """The tip samples up to t_end [s] (all when None), finite ones only."""
    keep = np.all(np.isfinite(s.tip), axis=1)
    if t_end is not None:
        keep &= s.times <= t_end + 1e-9
    return s.tip[keep]


def _panel_tip(
    ax: Axes, series: list[Series], truth: Series | None, t_end: float | None = None
) -> None:
    """Tip paths (up to t_end [s] for chaotic scenarios, where later paths diverge)."""
    for rank, s in enumerate(series):
        tip = _until(s, t_end)
        ax.plot(tip[:, 0], tip[:, 1], color=colour(s.label), lw=_width(rank), ls=dash(s.label))
        if s.blew_up_at is not None and len(tip) and (t_end is None or s.blew_up_at <= t_end):
            ax.plot(*tip[-1], marker="x", color=colour(s.label), ms=7, mew=2)
    ref = [truth] if truth is not None else [s for s in series if s.blew_up_at is None]
    pts = np.concatenate([_until(r, t_end) for r in ref]) if ref else np.zeros((0, 2))
    if truth is not None:
        tip = _until(truth, t_end)
        ax.plot(tip[:, 0], tip[:, 1], "k--", lw=1.2)
    if len(pts):  # a square window around the reference path: equal scales, no sliver
        lo, hi = pts.min(0), pts.max(0)
        half = 0.54 * max(float(np.max(hi - lo)), 1e-3)
        mid = (lo + hi) / 2
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("height [m]")
    ax.set_title("tip path" if t_end is None else f"tip path, first {t_end:.2g} s (chaotic)")


def _width(rank: int) -> float:
    """Line widths that shrink with the draw order, so identical runs stay visible."""
    return max(0.9, 3.0 - 0.6 * rank)


def _line(
    ax: Axes, x: Sequence[float], y: Sequence[float], key: str, rank: int, **kw: object
) -> None:
    """A marked line in the colour and dash of label ``key``, thinner the later it is drawn."""
    lw = max(0.9, 2.6 - 0.4 * rank)
    ax.plot(x, y, marker="o", ms=4, color=colour(key), ls=dash(key), lw=lw, **kw)


def _dt_axis(ax: Axes, dts: Sequence[float]) -> None:
    """A log dt axis ticked at the time steps used, labelled 1/60, 1/240, ..."""
    ladder = sorted(set(dts))
    ax.set_xscale("log")
    ax.set_xticks(ladder, [fmt_dt(d) for d in ladder])
    ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    ax.set_xlabel("time step dt [s]")


def _limits(series: list[Series], attr: str) -> tuple[float, float] | None:
    """Log-axis limits from the runs that did not blow up (all runs if every one did)."""
    calm = [s for s in series if s.blew_up_at is None and getattr(s, attr) is not None]
    pool = calm or [s for s in series if getattr(s, attr) is not None]
    vals = np.concatenate([np.asarray(getattr(s, attr)[1:], float) for s in pool] or [[]])
    vals = vals[np.isfinite(vals) & (vals > 0)]
    if not vals.size:
        return None
    hi = float(vals.max()) * 3.0 if calm else min(float(vals.max()) * 3.0, 1e3)
    lo = max(float(vals.min()) / 3.0, FLOOR, hi * 1e-16)
    return lo, hi


def _panel_time(ax: Axes, series: list[Series], attr: str, ylabel: str, title: str) -> None:
    """attr vs time on a log axis; the t = 0 sample (zero by construction) is left out and
    a run that blew up is clipped at the top of the axis and marked x where it ends."""
    lim = _limits(series, attr)
    for rank, s in enumerate(series):
        y = getattr(s, attr)
        if y is None or lim is None or len(y) < 2:
            continue
        y = np.asarray(y[1:], float)
        t = s.times[1:]
        y = np.where(np.isfinite(y), y, lim[1])
        ax.plot(
            t, np.clip(y, lim[0], lim[1]), color=colour(s.label), lw=_width(rank), ls=dash(s.label)
        )
        if s.blew_up_at is not None:
            ax.plot(t[-1], min(y[-1], lim[1]), "x", color=colour(s.label), ms=8, mew=2)
    if lim is not None:
        ax.set_ylim(*lim)
    ax.set_yscale("log")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)


def _chaotic_window(cells: Sequence[CellRecord]) -> float | None:
    """For a chaotic scenario, the time [s] up to which tip paths are worth comparing:
    the median predictability horizon of the runs (at least 1 s); None otherwise."""
    scen = scenario_of(cells[0]) if cells else None
    if scen is None or not scen.chaotic:
        return None
    horizons = [h for c in cells if (h := c.value("predictability_horizon")) is not None]
    t = max(1.0, float(np.median(horizons))) if horizons else 1.0
    end = max((c.duration or 0.0) for c in cells)
    return None if end and t >= end else t


def scenario_figure(results: Results, table: Table, path: Path) -> Path | None:
    """Tip path, position error, energy error and strain vs time for one headline scenario
    (panels without data are left out)."""
    cells = [r.cell for r in table.rows if r.cell is not None and r.cell.path is not None]
    truth_cell = table.truth_cell
    truth_data = results.data(truth_cell) if truth_cell is not None else None
    truth = series_of(results, truth_cell) if truth_cell is not None else None
    series = [s for c in cells if (s := series_of(results, c, truth_data)) is not None]
    if not series:
        return None
    panels = ["tip"]
    if any(s.error is not None for s in series):
        panels.append("error")
    if any(s.energy is not None for s in series):
        panels.append("energy")
    if any(s.strain is not None for s in series):
        panels.append("strain")
    cols = 2 if len(panels) == 4 else len(panels)
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.5 * rows + 0.6), squeeze=False)
    for ax, name in zip(axes.flat, panels, strict=False):
        if name == "tip":
            _panel_tip(ax, series, truth, _chaotic_window(cells))
        elif name == "error":
            _panel_time(ax, series, "error", "position error [m]", "distance from the truth")
        elif name == "energy":
            damped = any(
                getattr(scenario_of(c), "model", None) is not None and scenario_of(c).model.drag > 0
                for c in cells[:1]
            )
            title = "energy change (drag removes energy)" if damped else "energy error"
            _panel_time(ax, series, "energy", "|E − E₀| / (E₀ − V_min)", title)
        else:
            _panel_time(ax, series, "strain", "max |l − l₀| / l₀", "constraint strain")
    for ax in list(axes.flat)[len(panels) :]:
        ax.remove()
    fig.suptitle(table.title)
    labels = [s.label for s in series]
    legend_rows = -(-(len(labels) + (truth is not None)) // 4)
    fig.tight_layout(rect=(0, 0.06 * legend_rows / rows, 1, 1))
    _legend_below(fig, labels, truth is not None)
    return _save(fig, path)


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
            _line(ax, x, y, label, rank)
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
    _legend_below(fig, labels)
    return _save(fig, path)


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
            _line(ax, dts, errs, label, rank, label=f"{label} (slope {slope:.2f})")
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
        _dt_axis(ax, [d for _, dts, _ in fits.values() for d in dts])
        ax.set_ylabel("max position error [m]")
        ax.set_title(f"observed order: {scenario_title(cells[0], [])}")
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0)
    fig.tight_layout()
    return _save(fig, path)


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
            _line(ax, it, y, label, rank)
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
    _legend_below(fig, ordered)
    return _save(fig, path)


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
    return _save(fig, path)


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
            _line(ax, d, y, label, rank)
            bad = [k for k, s in enumerate(st) if s == "exploded"]
            if bad:
                ax.plot(np.array(d)[bad], y[bad], "x", color=colour(label), ms=9, mew=2)
        ax.set_yscale("log")
        _dt_axis(ax, [c.dt for c in cells])
        ax.set_ylabel(ylabel)
    axes[0].set_title("energy error (× = exploded)")
    axes[1].set_title("accuracy")
    fig.suptitle(f"integrators: {scenario_title(cells[0], [])}")
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    _legend_below(fig, list(lines))
    return _save(fig, path)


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
            _positive(s.energy),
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
    return _save(fig, path)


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
    return _save(fig, path)
