"""Acceptance 2: index.html in headless Chromium: images load, the player draws, the
slider moves the frame, the console stays clean. Fails (never skips) without chromium."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from tests.reports.browser import chromium

# JS: a digest of the canvas pixels: count of non-white pixels and a rolling checksum.
CANVAS_DIGEST = """
const c = document.getElementById('player-canvas');
const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
let ink = 0, sum = 0;
for (let i = 0; i < d.length; i += 4) {
  if (d[i] < 250 || d[i + 1] < 250 || d[i + 2] < 250) {
    ink += 1;
    sum = (sum * 31 + i) % 1000000007;
  }
}
return [ink, sum, c.width, c.height];
"""

# JS: the headline tables' number cells, and how many of them lay out on more than one line
NUMBER_LINES = """
const cells = Array.from(document.querySelectorAll('table.headline td.num'));
let wrapped = 0;
for (const td of cells) {
  const r = document.createRange();
  r.selectNodeContents(td);
  const tops = new Set(Array.from(r.getClientRects()).map(x => Math.round(x.top)));
  if (tops.size > 1) wrapped += 1;
}
return [cells.length, wrapped];
"""

SET_SLIDER = """
const s = document.getElementById('player-slider');
s.value = arguments[0];
s.dispatchEvent(new Event('input'));
return [Number(s.max), document.getElementById('player-time').textContent];
"""


def wait_for(driver: object, script: str, timeout: float = 20.0) -> object:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = driver.execute_script(script)
        if value:
            return value
        time.sleep(0.1)
    return driver.execute_script(script)


@pytest.mark.parametrize(
    "report",
    ["fixture_report", "custom_report", "standard_report"],
    ids=["fixture", "custom", "standard"],
)
def test_page_renders_in_chromium(report: str, request: pytest.FixtureRequest):
    root: Path = request.getfixturevalue(report)
    with chromium() as driver:
        driver.get((root / "index.html").resolve().as_uri())
        assert wait_for(driver, "return document.readyState === 'complete'")
        images = driver.execute_script(
            "return Array.from(document.images).map(i => [i.getAttribute('src'), "
            "i.complete, i.naturalWidth]);"
        )
        assert len(images) >= 6
        for src, complete, width in images:
            assert complete and width > 0, src

        ink0, sum0, w, h = driver.execute_script(CANVAS_DIGEST)
        assert w > 0 and h > 0
        # a frame draws every engine's particles and bonds: well over 100 coloured pixels
        assert ink0 > 100, "the player canvas is blank"

        top, label = driver.execute_script(SET_SLIDER, "0")
        assert top > 10 and label == "t = 0.00 s"
        _, label = driver.execute_script(SET_SLIDER, str(top // 2))
        assert label != "t = 0.00 s"
        ink1, sum1, _, _ = driver.execute_script(CANVAS_DIGEST)
        assert ink1 > 100
        assert sum1 != sum0, "moving the slider did not change the frame"

        # the scene selector switches to another scenario and draws it
        n_scenes = driver.execute_script(
            "const s = document.getElementById('player-scene');"
            "s.value = String(s.options.length - 1);"
            "s.dispatchEvent(new Event('change')); return s.options.length;"
        )
        assert n_scenes >= 3
        ink2, _, _, _ = driver.execute_script(CANVAS_DIGEST)
        assert ink2 > 100

        # in a narrow window the tables scroll or squeeze, but no number breaks in two
        # (at the exponent's "-": "1.11e-" / "16")
        driver.set_window_size(640, 900)
        cells, wrapped = driver.execute_script(NUMBER_LINES)
        assert cells > 10 and wrapped == 0, (cells, wrapped)

        logs = driver.get_log("browser")
        errors = [entry for entry in logs if entry["level"] in ("SEVERE", "ERROR")]
        assert not errors, errors


PLAY = """
const speed = document.getElementById('player-speed');
speed.value = arguments[0];
const k = window.verletPlayer.advance(arguments[1]);
return [k, Number(document.getElementById('player-slider').value),
        document.getElementById('player-time').textContent,
        Array.from(speed.options).map(o => o.textContent)];
"""


def test_the_player_plays_the_runs_time_at_the_chosen_speed(fixture_report: Path):
    import json
    import re

    page = (fixture_report / "index.html").read_text()
    data = json.loads(re.search(r'id="player-data"[^>]*>(.*?)</script>', page, re.S).group(1))
    times = data["scenes"][0]["times"]  # the first scene: the frames' stored times [s]

    def frame_at(t: float) -> int:  # the last stored frame at or before t
        return max(k for k, x in enumerate(times) if x - times[0] <= t + 1e-9)

    with chromium() as driver:
        driver.get((fixture_report / "index.html").resolve().as_uri())
        assert wait_for(driver, "return document.readyState === 'complete'")
        # 500 ms of wall time at 2x: one simulated second
        k, slider, label, options = driver.execute_script(PLAY, "2", 500)
        assert options == ["0.25x", "0.5x", "1x", "2x", "4x"]
        assert k == slider == frame_at(1.0) and label == f"t = {times[k]:.2f} s (2x)"
        # then 400 ms at 0.25x: a tenth of a simulated second more
        k, _, label, _ = driver.execute_script(PLAY, "0.25", 400)
        assert k == frame_at(1.1) and label.endswith("(0.25x)")
        # 1x is real time: 300 ms more is 0.3 simulated seconds
        k, _, label, _ = driver.execute_script(PLAY, "1", 300)
        assert k == frame_at(1.4) and label == f"t = {times[k]:.2f} s (1x)"
        # a short scene has every frame real time needs: no capped note
        assert (
            driver.execute_script("return document.getElementById('player-note').textContent") == ""
        )
        driver.find_element("id", "player-play").click()
        assert driver.find_element("id", "player-play").text == "pause"
        driver.execute_script("window.verletPlayer.stop();")
        errors = [e for e in driver.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
        assert not errors, errors
