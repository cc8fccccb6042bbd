// Trajectory player: replays the embedded motion of every engine side by side.
// Data: a JSON <script id="player-data"> with {scenes: [{title, times, note, bounds, bonds,
// pinned, releases: [[t, particle]], runs: [{label, colour, note, frames: [[x0, y0, x1,
// y1, ...] | null]}]}]}. A pin is drawn until its release time, and the time line says it.
// Playback is in real time times the chosen speed: a simulated clock advances by the wall
// time between animation frames times the speed, and the frame shown is the last stored
// one at or before it (times are the run's own). window.verletPlayer.advance(ms) moves
// the clock as that many wall milliseconds would (the tests drive it so).
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("player-data").textContent);
  var canvas = document.getElementById("player-canvas");
  var slider = document.getElementById("player-slider");
  var button = document.getElementById("player-play");
  var select = document.getElementById("player-scene");
  var label = document.getElementById("player-time");
  var speed = document.getElementById("player-speed");
  var note = document.getElementById("player-note");
  if (!canvas || !data.scenes.length) { return; }
  var ctx = canvas.getContext("2d");
  var scene = data.scenes[0];
  var timer = null;  // the pending animation frame while playing
  var clock = 0;  // simulated time [s] since the scene's first frame
  var last = null;  // the wall time [ms] of the previous animation frame
  var PANEL = 190, HEAD = 22, PAD = 10;

  data.scenes.forEach(function (s, k) {
    var opt = document.createElement("option");
    opt.value = String(k);
    opt.textContent = s.title;
    select.appendChild(opt);
  });

  function layout() {
    var cols = Math.min(5, scene.runs.length);
    var rows = Math.ceil(scene.runs.length / cols);
    canvas.width = cols * PANEL;
    canvas.height = rows * (PANEL + HEAD);
    slider.max = String(scene.times.length - 1);
    return cols;
  }

  function draw(frame) {
    var cols = layout();
    var b = scene.bounds;
    var span = Math.max(b[1] - b[0], b[3] - b[2], 1e-3);
    var scale = (PANEL - 2 * PAD) / span;
    var cx = (b[0] + b[1]) / 2, cy = (b[2] + b[3]) / 2;
    ctx.fillStyle = "#ffffff";
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    scene.runs.forEach(function (run, k) {
      var ox = (k % cols) * PANEL, oy = Math.floor(k / cols) * (PANEL + HEAD);
      ctx.strokeStyle = "#d0d0d0";
      ctx.strokeRect(ox + 0.5, oy + HEAD + 0.5, PANEL - 1, PANEL - 1);
      ctx.fillStyle = run.colour;
      ctx.font = "13px sans-serif";
      ctx.fillText(run.label, ox + 6, oy + 15);
      var f = run.frames[frame];
      function px(i) { return ox + PANEL / 2 + (f[2 * i] - cx) * scale; }
      function py(i) { return oy + HEAD + PANEL / 2 - (f[2 * i + 1] - cy) * scale; }
      if (!f) {
        ctx.fillStyle = "#b00020";
        ctx.fillText(run.note || "no data", ox + 10, oy + HEAD + PANEL / 2);
        return;
      }
      ctx.strokeStyle = run.colour;
      ctx.lineWidth = 1.5;
      ctx.beginPath();
      scene.bonds.forEach(function (ij) {
        ctx.moveTo(px(ij[0]), py(ij[0]));
        ctx.lineTo(px(ij[1]), py(ij[1]));
      });
      ctx.stroke();
      ctx.fillStyle = run.colour;
      for (var i = 0; i < f.length / 2; i++) {
        ctx.beginPath();
        ctx.arc(px(i), py(i), f.length > 40 ? 2 : 4, 0, 2 * Math.PI);
        ctx.fill();
      }
      ctx.fillStyle = "#000000";
      scene.pinned.forEach(function (i) {
        if (!released(i, scene.times[frame])) { ctx.fillRect(px(i) - 4, py(i) - 4, 8, 8); }
      });
    });
    var gone = (scene.releases || []).filter(function (r) { return released(r[1], scene.times[frame]); });
    label.textContent = "t = " + scene.times[frame].toFixed(2) + " s" + gone.map(function (r) {
      return " (pin " + r[1] + " released at " + r[0] + " s)";
    }).join("");
  }

  function released(i, t) {  // whether pinned particle i has been let go by time t [s]
    return (scene.releases || []).some(function (r) { return r[1] === i && t >= r[0] - 1e-9; });
  }

  function rate() { return Number(speed ? speed.value : 1) || 1; }

  function frameAt(t) {  // the last frame stored at or before t [s] after the first
    var times = scene.times, t0 = times[0], lo = 0, hi = times.length - 1;
    while (lo < hi) {
      var mid = Math.ceil((lo + hi) / 2);
      if (times[mid] - t0 <= t + 1e-9) { lo = mid; } else { hi = mid - 1; }
    }
    return lo;
  }

  function advance(ms) {  // move the simulated clock by ms of wall time at the chosen speed
    var span = scene.times[scene.times.length - 1] - scene.times[0];
    clock += ms / 1000 * rate();
    if (clock > span + 1e-9) { clock = span > 0 ? clock % span : 0; }
    var k = frameAt(clock);
    slider.value = String(k);
    draw(k);
    label.textContent += " (" + rate() + "x)";
    return k;
  }

  function tick(now) {
    if (last !== null) { advance(now - last); }
    last = now;
    timer = requestAnimationFrame(tick);
  }

  function stop() {
    if (timer !== null) { cancelAnimationFrame(timer); timer = null; }
    last = null;
    button.textContent = "play";
  }

  function showScene() {
    note.textContent = scene.note || "";
    clock = 0;
    slider.value = "0";
    draw(0);
  }

  button.addEventListener("click", function () {
    if (timer !== null) { stop(); return; }
    button.textContent = "pause";
    timer = requestAnimationFrame(tick);
  });
  slider.addEventListener("input", function () {
    var k = Number(slider.value);
    clock = scene.times[k] - scene.times[0];
    draw(k);
  });
  select.addEventListener("change", function () {
    stop();
    scene = data.scenes[Number(select.value)];
    showScene();
  });
  window.verletPlayer = { advance: advance, stop: stop };
  showScene();
})();
