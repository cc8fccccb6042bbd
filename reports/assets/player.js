// Trajectory player: replays the embedded motion of every engine side by side.
// Data: a JSON <script id="player-data"> with {scenes: [{title, times, bounds, bonds,
// pinned, runs: [{label, colour, note, frames: [[x0, y0, x1, y1, ...] | null]}]}]}.
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("player-data").textContent);
  var canvas = document.getElementById("player-canvas");
  var slider = document.getElementById("player-slider");
  var button = document.getElementById("player-play");
  var select = document.getElementById("player-scene");
  var label = document.getElementById("player-time");
  if (!canvas || !data.scenes.length) { return; }
  var ctx = canvas.getContext("2d");
  var scene = data.scenes[0];
  var timer = null;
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
      scene.pinned.forEach(function (i) { ctx.fillRect(px(i) - 4, py(i) - 4, 8, 8); });
    });
    label.textContent = "t = " + scene.times[frame].toFixed(2) + " s";
  }

  function stop() {
    if (timer !== null) { clearInterval(timer); timer = null; }
    button.textContent = "play";
  }

  button.addEventListener("click", function () {
    if (timer !== null) { stop(); return; }
    button.textContent = "pause";
    timer = setInterval(function () {
      var next = (Number(slider.value) + 1) % scene.times.length;
      slider.value = String(next);
      draw(next);
    }, 1000 / 30);
  });
  slider.addEventListener("input", function () { draw(Number(slider.value)); });
  select.addEventListener("change", function () {
    stop();
    scene = data.scenes[Number(select.value)];
    slider.value = "0";
    draw(0);
  });
  draw(0);
})();
