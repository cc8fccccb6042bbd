"""The report's palette, plotting helpers and per-scenario figures (matplotlib, Agg): a
figure function writes a PNG (and the SVG / PDF `use_style` asked for) and returns its
path, or None when the results hold nothing to draw (no empty panels). The figures over
spec groups are in `reports.sweep_figures`.

Every figure colours an engine + variant label the same way (`colour`), labels its axes
with units, uses log scales where the values span decades and keeps its legend off the
data (under the panels, or beside the axes). In the scenario figure a run whose curves
stay within the line width of an earlier run's is drawn dashed over it (`coincidences`),
and where the tip barely moves the tip path gives way to the final shape (`tip_is_still`).
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from reports.load import CellRecord
from reports.naming import FORMATS, fmt_dt
from reports.series import FLOOR, Series, series_of
from reports.tables import ROUND_OFF, Table

# One palette for every figure, the player and the GIFs: engine + variant -> colour.
PALETTE: dict[str, str] = {
    "truth": "#000000",
    "exact": "#000000",
    "dae": "#555555",
    "verlet shake": "#1f77b4",
    "verlet shake-direct": "#08306b",
    "verlet jakobsen": "#ff7f0e",
    "verlet xpbd": "#2ca02c",
    "verlet euler+shake": "#d62728",
    "verlet symplectic-euler+shake": "#9467bd",
    "verlet yoshida4+shake": "#e7298a",
    "pymunk": "#8c564b",
    "pybullet": "#e377c2",
    "pybullet-p2p": "#7f7f7f",
    "pybullet-cloth": "#c49c94",
    "mujoco euler": "#bcbd22",
    "mujoco rk4": "#17becf",
    "mujoco implicit": "#aec7e8",
    "mujoco implicitfast": "#98df8a",
    "mujoco-flex": "#6b6ecf",
    "newton-xpbd": "#00a087",
    "newton-vbd": "#b8860b",
}
_EXTRA = ("#393b79", "#637939", "#8c6d31", "#843c39", "#7b4173", "#3182bd", "#e6550d")
STABILITY_COLOURS = {
    "stable": "#4daf4a",
    "stretched": "#ff9f1c",
    "exploded": "#d7263d",
    "failed": "#bdbdbd",
}
DPI = 110
MIN_PANEL = 1.6  # [in] the least height of a row of panels, whatever the legend below takes
STRAIN_CAP = 10.0  # strains of exploded runs (up to 1e150) are drawn at this value
MIN_LADDER = 3  # dt values an order fit needs (as experiments.store's observed_order rows)
STYLE = {
    "font.size": 9,
    "axes.titlesize": 10,
    "legend.fontsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "savefig.dpi": DPI,
    "axes.titley": 1.0,  # a fixed title place: matplotlib's automatic one measures every tick
}


# file metadata left out of SVG and PDF files, so the same figure gives the same bytes
_METADATA = {"svg": {"Date": None}, "pdf": {"CreationDate": None, "ModDate": None}}
_extra_formats: tuple[str, ...] = ()  # set by use_style, read by save_png (forked workers too)


def use_style(formats: Sequence[str] = ("png",)) -> None:
    """The report's matplotlib settings: the Agg backend and STYLE, and the file formats
    every figure is written in (``formats``, of FORMATS; the PNG always, the page shows
    it). Called where a report is drawn (`reports.write_report`), never at import."""
    global _extra_formats
    matplotlib.use("Agg")
    plt.rcParams.update(STYLE)
    plt.rcParams["svg.hashsalt"] = "verlet-bench"  # fixed SVG ids: deterministic files
    _extra_formats = tuple(f for f in FORMATS if f in formats and f != "png")


def extra_formats() -> tuple[str, ...]:
    """The formats besides PNG that `save_png` writes (`use_style`), e.g. ("svg", "pdf")."""
    return _extra_formats


# The sweep figures' dashes (marked lines); the scenario figure's come from its data.
DASHED = {"verlet xpbd": (0, (5, 3)), "mujoco rk4": (0, (5, 3))}
OVER = (0, (4, 3))  # a line drawn over one it coincides with: dashed, the other shows between


def dash(label: str) -> object:
    return DASHED.get(label, "-")


def colour(label: str) -> str:
    """The colour of an engine + variant label (fixed for known ones, stable otherwise)."""
    if label in PALETTE:
        return PALETTE[label]
    return _EXTRA[zlib.crc32(label.encode()) % len(_EXTRA)]


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def power_label(value: float, _position: object = None) -> str:
    """A log axis's label of a power of ten as plain text, 10⁻³ ("" between powers):
    matplotlib's own goes through its TeX parser, a twentieth of a figure's drawing."""
    exponent = np.log10(value) if value > 0 and np.isfinite(value) else np.nan
    if not np.isfinite(exponent) or abs(exponent - round(exponent)) > 1e-9:
        return ""
    return "10" + str(round(exponent)).translate(_SUPERSCRIPT)


def save_png(fig: Figure, path: Path) -> Path:
    """Write ``fig`` to ``path`` and close it. Log axes get minor ticks at 2 and 5 of each
    decade when they span three decades at most, none when they span more (matplotlib's
    eight a decade were a sixth of a figure's drawing time), and plain-text labels.
    Compression level 3 of 9: a twentieth of the drawing time, files a tenth larger.
    The formats of `extra_formats` are written beside it (``path`` with their suffix)."""
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if axis.get_scale() != "log" or not isinstance(
                axis.get_minor_locator(), matplotlib.ticker.LogLocator
            ):
                continue
            lo, hi = sorted(axis.get_view_interval())
            wide = lo > 0 and hi / lo > 1e3
            axis.set_minor_locator(
                matplotlib.ticker.NullLocator()
                if wide
                else matplotlib.ticker.LogLocator(subs=(2.0, 5.0))
            )
            if isinstance(axis.get_major_formatter(), matplotlib.ticker.LogFormatterSciNotation):
                axis.set_major_formatter(matplotlib.ticker.FuncFormatter(power_label))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png", pil_kwargs={"compress_level": 3})
    for fmt in _extra_formats:
        fig.savefig(path.with_suffix(f".{fmt}"), format=fmt, metadata=_METADATA[fmt])
    plt.close(fig)
    return path


def legend_below(
    fig: Figure,
    labels: Sequence[str],
    truth: bool = False,
    styles: Mapping[str, object] | None = None,
    handles: Sequence[Line2D] = (),
) -> int:
    """A legend under the panels (never over the data), as many columns as the figure's
    width holds; returns its number of rows (for `layout`). ``styles``: label -> line
    style (default `dash`); ``handles``: ready-made entries after the labels'."""
    handles = [
        Line2D([], [], color=colour(lab), ls=(styles or {}).get(lab, dash(lab)), lw=2, label=lab)
        for lab in labels
    ] + list(handles)
    if truth:
        handles.insert(0, Line2D([], [], color="k", lw=1.5, ls="--", label="truth"))
    if not handles:
        return 0
    longest = max(len(h.get_label()) for h in handles)
    fits = int(fig.get_size_inches()[0] / (0.075 * longest + 0.7))  # 8 pt text, a swatch
    ncol = max(1, min(4, len(handles), fits))
    fig.legend(handles=handles, loc="lower center", ncol=ncol, frameon=False)
    return -(-len(handles) // ncol)


def layout(fig: Figure, legend_rows: int = 0, title: bool = False) -> None:
    """Fixed margins in inches (axis labels, the title, the legend rows below), instead of
    matplotlib's tight_layout, which measures every text twice and was half of a figure's
    drawing time."""
    width, height = fig.get_size_inches()
    bottom = 0.55 + 0.24 * legend_rows
    top = 0.55 if title else 0.35
    # a long legend grows the figure: every row of panels keeps MIN_PANEL inches
    spec = fig.axes[0].get_subplotspec() if fig.axes else None
    rows = spec.get_gridspec().nrows if spec is not None else 1
    needed = bottom + top + rows * MIN_PANEL + (rows - 1) * 0.6
    if needed > height:
        height = needed
        fig.set_size_inches(width, height)
    fig.subplots_adjust(
        left=0.8 / width,
        right=1 - 0.2 / width,
        bottom=bottom / height,
        top=1 - top / height,
        wspace=0.32,
        hspace=0.42,  # room for the upper row's x label and the lower row's title
    )


def positive(values: np.ndarray) -> np.ndarray:
    v = np.asarray(values, float).copy()
    v[~np.isfinite(v)] = np.nan
    return np.maximum(v, FLOOR)


def _until(s: Series, t_end: float | None) -> np.ndarray:
    """The tip samples up to t_end [s] (all when None), finite ones only."""
    keep = np.all(np.isfinite(s.tip), axis=1)
    if t_end is not None:
        keep &= s.times <= t_end + 1e-9
    return s.tip[keep]


def tip_window(
    series: Sequence[Series], truth: Series | None, t_end: float | None
) -> tuple[np.ndarray, float] | None:
    """The tip panel's square window: its centre (2,) [m] and half width [m], around the
    truth's path (the calm runs' paths without a truth); None when there is no path."""
    ref = [truth] if truth is not None else [s for s in series if s.blew_up_at is None]
    return _square([_until(r, t_end) for r in ref])


def _square(parts: Sequence[np.ndarray]) -> tuple[np.ndarray, float] | None:
    """A square window around the points of ``parts`` (each (k, 2) [m]) with a 4 % margin:
    centre (2,) [m] and half width [m] (at least 0.5 mm); None without points."""
    pts = np.concatenate(parts) if parts else np.zeros((0, 2))
    if not len(pts):
        return None
    lo, hi = pts.min(0), pts.max(0)
    return (lo + hi) / 2, 0.54 * max(float(np.max(hi - lo)), 1e-3)


def _panel_tip(
    ax: Axes,
    series: list[Series],
    truth: Series | None,
    t_end: float | None = None,
    styles: Mapping[str, Stroke] | None = None,
) -> None:
    """Tip paths (up to t_end [s] for chaotic scenarios, where later paths diverge)."""
    for rank, s in enumerate(series):
        tip = _until(s, t_end)
        st = stroke(s.label, rank, styles)
        ax.plot(tip[:, 0], tip[:, 1], color=colour(s.label), lw=st.lw, ls=st.ls, zorder=2 + rank)
        if s.blew_up_at is not None and len(tip) and (t_end is None or s.blew_up_at <= t_end):
            ax.plot(*tip[-1], marker="x", color=colour(s.label), ms=7, mew=2)
    if truth is not None:
        tip = _until(truth, t_end)
        ax.plot(tip[:, 0], tip[:, 1], "k--", lw=1.2, zorder=50)
    _plane(
        ax,
        tip_window(series, truth, t_end),
        "tip path" if t_end is None else f"tip path, first {t_end:.2g} s (chaotic)",
    )


def _plane(ax: Axes, window: tuple[np.ndarray, float] | None, title: str) -> None:
    """A panel of the plane shown: the square ``window`` (centre, half width [m]; equal
    scales, no sliver), axis labels in metres, ``title``."""
    if window is not None:
        mid, half = window
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("height [m]")
    ax.set_title(title)


STILL_TIP = 0.25  # a tip path shorter than this share of the body's size says little


def final_shape(cell: CellRecord) -> np.ndarray | None:
    """The last stored frame of ``cell``, shape (n, 2) [m], or None (no frames, or a last
    frame that is not finite)."""
    frames = cell.frames.get("positions")
    if frames is None or not len(frames) or not np.all(np.isfinite(frames[-1])):
        return None
    return np.asarray(frames[-1], float)


def tip_is_still(cells: Sequence[CellRecord], truth: CellRecord | None) -> bool:
    """Whether the tip barely moves (a hanging or settling shape): every run's tip path
    spans less than STILL_TIP of the final shape's extent (the truth's, else the first
    run's). Decided from the stored series and frames alone."""
    ref = final_shape(truth) if truth is not None else None
    if ref is None:
        ref = next((f for c in cells if (f := final_shape(c)) is not None), None)
    if ref is None or len(ref) < 3:
        return False
    size = float(np.linalg.norm(ref.max(0) - ref.min(0)))
    spans = []
    for c in [*cells, *([truth] if truth is not None else [])]:
        tip = c.series.get("tip")
        if tip is None or not len(tip):
            continue
        tip = tip[np.all(np.isfinite(tip), axis=1)]
        if len(tip):
            spans.append(float(np.linalg.norm(tip.max(0) - tip.min(0))))
    return bool(spans) and max(spans) < STILL_TIP * size


def _panel_shape(
    ax: Axes,
    cells: Sequence[CellRecord],
    truth: CellRecord | None,
    styles: Mapping[str, Stroke] | None = None,
) -> None:
    """Each run's final shape (every particle, its bonds) against the truth's final shape
    (black dashed), from the frames the runs stored. A shape within COINCIDE of the window
    of one drawn before it is drawn dashed over it (final shapes often agree to mm)."""
    shapes = [(c, f) for c in cells if (f := final_shape(c)) is not None]
    ref = final_shape(truth) if truth is not None else None
    window = _square([ref] if ref is not None else [f for _, f in shapes])
    drawn: list[np.ndarray] = []
    for rank, (c, shape) in enumerate(shapes):
        seg = _segments(shape, c.bonds)
        st = stroke(c.label, rank, styles)
        if window is not None and any(
            d.shape == shape.shape and np.max(np.abs(d - shape)) < COINCIDE * 2 * window[1]
            for d in drawn
        ):
            st = Stroke(OVER, st.lw)
        ax.plot(*seg.T, color=colour(c.label), lw=st.lw, ls=st.ls, zorder=2 + rank)
        ax.plot(*shape.T, "o", color=colour(c.label), ms=2.5, zorder=2 + rank)
        drawn.append(shape)
    if ref is not None and truth is not None:
        ax.plot(*_segments(ref, truth.bonds).T, "k--", lw=1.2, zorder=50)
    end = max((c.duration or 0.0) for c in cells) if cells else 0.0
    _plane(
        ax, window, f"final shape (t = {end:.3g} s)" + (" vs the truth" if ref is not None else "")
    )


def _segments(shape: np.ndarray, bonds: np.ndarray) -> np.ndarray:
    """The bonds (m, 2) of a shape (n, 2) [m] as one polyline broken by NaN rows, (3m, 2)."""
    seg = np.full((len(bonds) * 3, 2), np.nan)
    seg[0::3], seg[1::3] = shape[bonds[:, 0]], shape[bonds[:, 1]]
    return seg


# Two curves coincide when they stay closer than the line width over the whole panel: a
# 2 px line on an axis about 300 px tall (a 3.5 in panel at 110 dpi) is 1/150 of its span.
COINCIDE = 1 / 150


def _panel_values(s: Series, attr: str, lim: tuple[float, float] | None) -> np.ndarray | None:
    """What a time panel draws of ``s`` as a share of the panel's span (log axes: in
    decades over the panel's decades), shape (k,); None when it draws nothing."""
    y = getattr(s, attr)
    if y is None or lim is None or len(y) < 2:
        return None
    y = np.asarray(y[1:], float)
    y = np.clip(np.where(np.isfinite(y), y, lim[1]), lim[0], lim[1])
    # below ROUND_OFF every value is round-off, as the tables tie them: one level
    return np.log10(np.maximum(y, ROUND_OFF)) / np.log10(lim[1] / lim[0])


def coincidences(
    series: Sequence[Series],
    truth: Series | None,
    t_end: float | None = None,
    shapes: Mapping[str, np.ndarray] | None = None,
    window: tuple[np.ndarray, float] | None = None,
) -> dict[str, str]:
    """later label -> the earlier label whose curves it covers: in every panel of the
    scenario figure the two both appear in (tip path, or with ``shapes`` (label -> final
    shape (n, 2) [m]) the final shape in ``window``; error, energy, strain), they differ
    by less than COINCIDE of the panel's span at every sample (values below ROUND_OFF count
    as one: round-off noise, as the tables tie it). Runs that blew up, or
    stored on other time grids, are never matched. Decided from the plotted data only."""
    if shapes is None:
        window = tip_window(series, truth, t_end)
    limits = {a: _limits(list(series), a) for a in ("error", "energy", "strain")}

    def panels(s: Series) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        tip = _until(s, t_end) if shapes is None else shapes.get(s.label)
        if window is not None and tip is not None and len(tip):
            out["tip"] = tip / (2 * window[1])
        for attr, lim in limits.items():
            v = _panel_values(s, attr, lim)
            if v is not None:
                out[attr] = v
        return out

    drawn = [(s, panels(s)) for s in series]
    found: dict[str, str] = {}
    for j, (b, pb) in enumerate(drawn):
        if b.blew_up_at is not None:
            continue
        for a, pa in drawn[:j]:
            if a.blew_up_at is not None or a.label in found or a.times.shape != b.times.shape:
                continue
            shared = [k for k in pa if k in pb and pa[k].shape == pb[k].shape]
            if shared and all(np.max(np.abs(pa[k] - pb[k])) < COINCIDE for k in shared):
                found[b.label] = a.label
                break
    return found


def table_series(table: Table) -> tuple[list[CellRecord], list[Series], Series | None]:
    """The runs a scenario figure draws (`representatives`), their series, the truth's."""
    cells = [c for c in representatives(table) if series_of(c) is not None]
    truth = series_of(table.truth_cell, "truth") if table.truth_cell is not None else None
    return cells, [s for c in cells if (s := series_of(c)) is not None], truth


def table_coincidences(table: Table) -> dict[str, str]:
    """`coincidences` of the runs the table's scenario figure draws."""
    cells, series, truth = table_series(table)
    return figure_coincidences(cells, series, truth, table.truth_cell)


def figure_coincidences(
    cells: Sequence[CellRecord],
    series: Sequence[Series],
    truth: Series | None,
    truth_cell: CellRecord | None,
) -> dict[str, str]:
    """`coincidences` over the panels the scenario figure draws: the final shapes where
    the tip is still (`tip_is_still`), the tip paths otherwise."""
    if not tip_is_still(cells, truth_cell):
        return coincidences(series, truth, _chaotic_window(cells))
    shapes = {c.label: f for c in cells if (f := final_shape(c)) is not None}
    ref = final_shape(truth_cell) if truth_cell is not None else None
    window = _square([ref] if ref is not None else list(shapes.values()))
    return coincidences(series, truth, None, shapes, window)


def coincide_line(table: Table) -> str:
    """One sentence naming the runs whose curves coincide in the scenario figure, or ''."""
    pairs = table_coincidences(table)
    if not pairs:
        return ""
    said = "; ".join(f"{b} coincides with {a}" for b, a in pairs.items())
    return (
        f"In the figure, {said} (closer than the line width in every panel); "
        + ("it is" if len(pairs) == 1 else "each is")
        + " drawn dashed over the line it covers."
    )


@dataclass(frozen=True)
class Stroke:
    """How a run's line is drawn in the scenario figure: line style, width [pt]."""

    ls: object
    lw: float


COVERED_WIDTH = 2.2  # [pt] a line another one is dashed over: wide enough to show between


def stroke(label: str, rank: int, styles: Mapping[str, Stroke] | None) -> Stroke:
    """The stroke of run ``label``, the ``rank``-th drawn: from ``styles`` (`strokes`), or
    solid and thinner the later it is drawn."""
    return (styles or {}).get(label) or Stroke("-", _width(rank))


def strokes(labels: Sequence[str], pairs: Mapping[str, str]) -> dict[str, Stroke]:
    """Every run's stroke, in draw order: solid, thinner the later (`_width`); a run that
    covers another (``pairs``: later -> earlier, `coincidences`) is drawn dashed at the
    width of the one it covers, which is at least COVERED_WIDTH, so both colours show."""
    out = {lab: Stroke("-", _width(rank)) for rank, lab in enumerate(labels)}
    for later, earlier in pairs.items():
        width = max(out[earlier].lw, COVERED_WIDTH)
        out[earlier] = Stroke(out[earlier].ls, width)
        out[later] = Stroke(OVER, width)
    return out


def _width(rank: int) -> float:
    """Line widths that shrink with the draw order, so identical runs stay visible."""
    return max(0.9, 3.0 - 0.6 * rank)


def draw_line(
    ax: Axes,
    x: Sequence[float],
    y: Sequence[float],
    key: str,
    rank: int,
    covers: bool = False,
    **kw: object,
) -> None:
    """A marked line in the colour and dash of label ``key``, thinner the later it is drawn;
    one that ``covers`` another (`marked_coincidences`) is dashed with open markers, at
    COVERED_WIDTH, so the line under it shows between its dashes and inside its markers."""
    if covers:
        style = {"ls": OVER, "lw": COVERED_WIDTH, "mfc": "white", "ms": 6, "zorder": 3}
    else:
        style = {"ls": dash(key), "lw": max(0.9, 2.6 - 0.4 * rank), "ms": 4}
    ax.plot(x, y, marker="o", color=colour(key), **{**style, **kw})


def marked_coincidences(
    lines: Mapping[str, tuple[Sequence[float], Sequence[float]]], log_y: bool = True
) -> dict[str, str]:
    """later name -> the earlier name whose marked line (x, y) it covers: the same x values
    and, at every point, y closer than COINCIDE of the panel's y span (log axes: in
    decades; values below ROUND_OFF count as one level). Decided from the plotted data."""
    ys = [np.asarray(y, float) for _, y in lines.values()]
    pool = np.concatenate(ys or [np.zeros(0)])
    pool = pool[np.isfinite(pool) & ((pool > 0) if log_y else True)]
    if pool.size < 2:
        return {}

    def level(y: Sequence[float]) -> np.ndarray:
        v = np.asarray(y, float)
        return np.log10(np.maximum(v, ROUND_OFF)) if log_y else v

    span = float(np.ptp(level(pool))) or 1.0
    names = list(lines)
    found: dict[str, str] = {}
    for j, b in enumerate(names):
        xb, yb = lines[b]
        for a in names[:j]:
            xa, ya = lines[a]
            if a in found or len(xa) != len(xb) or not np.allclose(xa, xb, rtol=1e-12):
                continue
            if np.all(np.abs(level(ya) - level(yb)) < COINCIDE * span):
                found[b] = a
                break
    return found


def dt_axis(ax: Axes, dts: Sequence[float]) -> None:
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


def _panel_time(
    ax: Axes,
    series: list[Series],
    attr: str,
    ylabel: str,
    title: str,
    styles: Mapping[str, Stroke] | None = None,
) -> None:
    """attr vs time on a log axis; the t = 0 sample (zero by construction) is left out, a
    run that blew up is clipped at the top of the axis from then on and marked x where it
    ends, and a value missing otherwise (the truth stopped early) is a gap."""
    lim = _limits(series, attr)
    for rank, s in enumerate(series):
        y = getattr(s, attr)
        if y is None or lim is None or len(y) < 2:
            continue
        y = np.asarray(y[1:], float)
        t = s.times[1:]
        if s.blew_up_at is not None:  # past its blow-up: at the top of the axis
            y = np.where(~np.isfinite(y) & (t >= s.blew_up_at - 1e-12), lim[1], y)
        # other gaps (no truth there: a truth that stopped early) stay gaps
        ax.plot(
            t,
            np.clip(y, lim[0], lim[1]),
            color=colour(s.label),
            lw=stroke(s.label, rank, styles).lw,
            ls=stroke(s.label, rank, styles).ls,
            zorder=2 + rank,
        )
        if s.blew_up_at is not None:
            ax.plot(t[-1], min(y[-1], lim[1]), "x", color=colour(s.label), ms=8, mew=2)
    if lim is not None:
        ax.set_ylim(*lim)
    ax.set_yscale("log")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)


RELEASE_COLOUR = "0.35"  # the release marker: grey, apart from every engine's colour


def _mark_release_in_time(ax: Axes, at: float) -> None:
    """A dotted vertical line at the release time ``at`` [s] of a panel against time."""
    ax.axvline(at, color=RELEASE_COLOUR, ls=":", lw=1.2, zorder=1)
    ax.annotate(
        f"release {at:g} s",
        (at, 1.0),
        xycoords=("data", "axes fraction"),
        xytext=(3, -3),
        textcoords="offset points",
        ha="left",
        va="top",
        fontsize=7,
        color=RELEASE_COLOUR,
    )


def _mark_release_on_path(ax: Axes, path: Series, at: float) -> None:
    """A star where ``path`` (the truth's tip path, else the first run's: the released
    particle, `experiments.scoring.tip_index`) is at the release time ``at`` [s]."""
    times, tip = path.times, path.tip
    if not len(times) or at > times[-1]:
        return
    point = [float(np.interp(at, times, tip[:, k])) for k in (0, 1)]
    ax.plot(*point, marker="*", ms=11, color=RELEASE_COLOUR, zorder=60, ls="none")
    ax.annotate(
        f"released at {at:g} s",
        point,
        xytext=(-8, -4),
        textcoords="offset points",
        ha="right",
        va="top",
        fontsize=7,
        color=RELEASE_COLOUR,
    )


def _chaotic_window(cells: Sequence[CellRecord]) -> float | None:
    """For a chaotic scenario, the time [s] up to which tip paths are worth comparing:
    the median predictability horizon of the runs (at least 1 s); None otherwise."""
    if not cells or not cells[0].scene.get("chaotic"):
        return None
    horizons = [h for c in cells if (h := c.value("predictability_horizon")) is not None]
    t = max(1.0, float(np.median(horizons))) if horizons else 1.0
    end = max((c.duration or 0.0) for c in cells)
    return None if end and t >= end else t


def representatives(table: Table) -> list[CellRecord]:
    """One run per engine + variant label of a table, the finest one where the group
    varies dt, iterations or substeps (smallest dt, then most iterations and substeps)."""
    best: dict[str, CellRecord] = {}
    for row in table.rows:
        c = row.cell
        if c is None or not c.has_trajectory:
            continue

        def fineness(x: CellRecord) -> tuple[float, int, int]:
            return (x.dt, -x.iterations, -int(x.settings.get("substeps", 1) or 1))

        if c.label not in best or fineness(c) < fineness(best[c.label]):
            best[c.label] = c
    return list(best.values())


def scenario_figure(table: Table, path: Path) -> Path | None:
    """Tip path (or, where the tip barely moves, the final shape against the truth's),
    position error, energy error and strain vs time for one table's scenario (panels
    without data are left out): one line per engine + variant; a line that coincides
    with an earlier one (`coincidences`) is drawn dashed over it."""
    cells, series, truth = table_series(table)
    if not series:
        return None
    window = _chaotic_window(cells)
    release = next(
        (t for c in [*cells, table.truth_cell] if c is not None and (t := c.release_time)),
        None,
    )
    if window is not None and release is not None:  # the tip is the released particle: show
        end = max((c.duration or 0.0) for c in cells)  # it move after the release too
        window = None if release + window >= end else release + window
    styles = strokes(
        [s.label for s in series], figure_coincidences(cells, series, truth, table.truth_cell)
    )
    still = tip_is_still(cells, table.truth_cell)
    panels = ["shape" if still else "tip"]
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
            _panel_tip(ax, series, truth, window, styles)
            if release is not None:
                _mark_release_on_path(ax, truth or series[0], release)
        elif name == "shape":
            _panel_shape(ax, cells, table.truth_cell, styles)
        elif name == "error":
            _panel_time(
                ax, series, "error", "position error [m]", "distance from the truth", styles
            )
        elif name == "energy":
            damped = any(float(c.scene.get("drag", 0.0) or 0.0) > 0 for c in cells[:1])
            title = "energy change (drag removes energy)" if damped else "energy error"
            _panel_time(ax, series, "energy", "|E − E₀| / (E₀ − V_min)", title, styles)
        else:
            _panel_time(ax, series, "strain", "max |l − l₀| / l₀", "constraint strain", styles)
        if release is not None and name not in ("tip", "shape"):
            _mark_release_in_time(ax, release)
    for ax in list(axes.flat)[len(panels) :]:
        ax.remove()
    fig.suptitle(f"{table.group}: {table.title}")
    labels = [s.label for s in series]
    layout(
        fig,
        legend_below(fig, labels, truth is not None, {k: v.ls for k, v in styles.items()}),
        title=True,
    )
    return save_png(fig, path)
