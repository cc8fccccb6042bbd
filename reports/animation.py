"""GIFs of the engines side by side, for the chain and the cloth.

The panels, titles and pins are drawn once; each frame restores that background and draws
only the moving artists (matplotlib blitting), and Pillow writes the frames.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from PIL import Image

FPS = 12
MAX_PANELS = 10
COLUMNS = 5
DPI = 65


def write_gif(scene: Mapping[str, Any], path: Path, frames: int = 36) -> Path | None:
    """Animate one player scene (`reports.player.scene`) to ``path``; None if it is empty.

    Frames are taken evenly from the scene's frames; each engine gets a panel.
    """
    runs = list(scene["runs"])[:MAX_PANELS]
    if not runs:
        return None
    times = np.asarray(scene["times"])
    picks = np.unique(np.linspace(0, len(times) - 1, min(frames, len(times))).round().astype(int))
    x0, x1, y0, y1 = scene["bounds"]
    pad = 0.08 * max(x1 - x0, y1 - y0, 1e-3)
    bonds = np.asarray(scene["bonds"], int).reshape(-1, 2)
    cols = min(COLUMNS, len(runs))
    rows = -(-len(runs) // cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(2.3 * cols, 2.3 * rows + 0.4), squeeze=False, dpi=DPI
    )
    for ax in list(axes.flat)[len(runs) :]:
        ax.remove()
    pinned = np.asarray(scene.get("pinned", []), int)
    artists = []
    for ax, run in zip(axes.flat, runs, strict=False):
        ax.set_xlim(x0 - pad, x1 + pad)
        ax.set_ylim(y0 - pad, y1 + pad)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(run["label"], color=run["colour"], fontsize=9)
        lines = ax.plot(*np.zeros((2, 0)), color=run["colour"], lw=1.2, animated=True)[0]
        dots = ax.plot([], [], "o", color=run["colour"], ms=2.5, animated=True)[0]
        pins = []  # drawn every frame, after the moving lines, so they stay on top
        if pinned.size and run["frames"][0] is not None:
            p0 = np.asarray(run["frames"][0]).reshape(-1, 2)[pinned]
            pins = ax.plot(p0[:, 0], p0[:, 1], "ks", ms=4, animated=True)
        note = ax.text(
            0.5,
            0.5,
            "",
            transform=ax.transAxes,
            ha="center",
            color="#b00020",
            fontsize=8,
            animated=True,
        )
        artists.append((run, lines, dots, note, pins))
    stamp = fig.suptitle("", fontsize=10, animated=True)
    height = 2.3 * rows + 0.4
    fig.subplots_adjust(
        left=0.02, right=0.98, bottom=0.02, top=1 - 0.55 / height, hspace=0.25, wspace=0.08
    )

    def update(k: int) -> list[Any]:
        out: list[Any] = [stamp]
        stamp.set_text(f"{scene['title']}   t = {times[k]:.2f} s")
        for run, lines, dots, note, pins in artists:
            f = run["frames"][k]
            if f is None:
                lines.set_data([], [])
                dots.set_data([], [])
                note.set_text(run["note"] or "no data")
            else:
                p = np.asarray(f).reshape(-1, 2)
                seg = np.full((len(bonds) * 3, 2), np.nan)
                seg[0::3], seg[1::3] = p[bonds[:, 0]], p[bonds[:, 1]]
                lines.set_data(seg[:, 0], seg[:, 1])
                dots.set_data(p[:, 0], p[:, 1])
                note.set_text("")
            out += [lines, dots, note, *pins]
        return out

    canvas = fig.canvas
    canvas.draw()  # everything but the animated artists
    background = canvas.copy_from_bbox(fig.bbox)
    frames_rgb = []
    for k in picks:
        canvas.restore_region(background)
        for artist in update(int(k)):
            fig.draw_artist(artist)
        frames_rgb.append(
            Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba()).convert("RGB")
        )
    plt.close(fig)
    palette = _palette(frames_rgb)
    images = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames_rgb]
    path.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(
        path,
        save_all=True,
        append_images=images[1:],
        duration=round(1000 / FPS),
        loop=0,
        optimize=False,
    )
    return path


def _palette(frames: list[Image.Image]) -> Image.Image:
    """One 255-colour palette for every frame, chosen (median cut) from the first, middle
    and last frames side by side: a palette per frame cost 0.1 s each, nine tenths of a GIF."""
    picks = [frames[0], frames[len(frames) // 2], frames[-1]]
    w, h = picks[0].size
    strip = Image.new("RGB", (w * len(picks), h))
    for i, frame in enumerate(picks):
        strip.paste(frame, (i * w, 0))
    return strip.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
