"""``mhpsim view``: one self-contained HTML file that replays a recorded trial in 3D.

No JavaScript library and no network request: the page carries its data as JSON and
draws with the canvas 2D API (its own perspective projection, back-face culling and
painter's ordering of the robot's outer faces).  Controls: drag to orbit, wheel to
zoom, play/pause, a scrubber, and a speed menu.  The page reports its own state in
``document.body.dataset`` (``status``, ``errors``, ``painted``) so a headless browser
can check it (tests/test_viewer.py).
"""
from __future__ import annotations

import base64
import html
import json

import numpy as np

from mhpsim.errors import MhpsimError
from mhpsim.model.robot import Robot
from mhpsim.engine.recording import goal_at, goal_path
from mhpsim.viz.pictures import _face_corners


def _bits(a: np.ndarray) -> str:
    return base64.b64encode(np.packbits(a.astype(bool), bitorder="little").tobytes()).decode()


def page(rec: dict, robot: Robot, trial: int = 0, max_frames: int = 600) -> str:
    valid = rec["valid"]
    if not 0 <= trial < len(valid):
        raise MhpsimError(f"trial {trial} is not in the recording (it has {len(valid)})")
    steps = np.nonzero(valid[trial])[0]
    if len(steps) > max_frames:
        steps = steps[np.linspace(0, len(steps) - 1, max_frames).round().astype(int)]
    act = np.nonzero(robot.ext_active)[0]
    corners = _face_corners(robot, act)
    meta = rec["meta"]
    data = {
        "controller": meta["controller"], "robot": meta.get("robot", ""), "goal": meta["goal"],
        "dim": robot.dim, "size": float(robot.bounding_radius),
        "corners": np.round(corners, 5).reshape(len(act), 12).tolist(),
        "normals": robot.ext_normal[act].astype(int).tolist(),
        "pref": (robot.ext_face[act] == 0).astype(int).tolist(),
        "frames": [{"t": round(float(rec["t"][j]), 3),
                    "p": [round(float(x), 5) for x in rec["pos"][trial, j]],
                    "q": [round(float(x), 7) for x in rec["quat"][trial, j]],
                    "pumps": _bits(rec["pumps"][trial, j]), "d": _bits(rec["d"][trial, j]),
                    "lines": "".join("1" if b else "0" for b in rec["lines"][trial, j]),
                    "g": [round(float(x), 5) for x in goal_at(rec, trial, j)]}
                   for j in steps],
    }
    path = goal_path(rec, trial)
    data["goal_path"] = [] if path is None else np.round(path[:: max(1, len(path) // 2000)], 4).tolist()
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    title = html.escape(f"mhpsim: {meta['controller']} trial {trial}")
    return _TEMPLATE.replace("__TITLE__", title).replace("__DATA__", payload)


def write(path, rec: dict, robot: Robot, trial: int = 0) -> None:
    """Write the page atomically (an existing file is replaced only by a complete page)."""
    from mhpsim.fileio import atomic_output
    text = page(rec, robot, trial)
    with atomic_output(path) as tmp:
        tmp.write_text(text)


_TEMPLATE = r"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>__TITLE__</title>
<style>
body{margin:0;font-family:sans-serif;background:#fafafa}
#bar{padding:6px 10px;display:flex;gap:10px;align-items:center;background:#eee}
#scrub{flex:1}
canvas{display:block;background:#fff;cursor:grab}
#info{font-size:13px;min-width:260px}
</style></head>
<body data-status="loading" data-errors="" data-painted="0">
<div id="bar"><button id="play">pause</button>
<select id="speed"><option value="0.5">0.5x</option><option value="1" selected>1x</option>
<option value="2">2x</option><option value="4">4x</option><option value="16">16x</option></select>
<input id="scrub" type="range" min="0" value="0" step="1"><span id="info"></span></div>
<canvas id="c" width="900" height="640"></canvas>
<script id="data" type="application/json">__DATA__</script>
<script>
"use strict";
window.onerror = function (msg) { document.body.dataset.errors += msg + ";"; };
const consoleError = console.error.bind(console);
console.error = function () { document.body.dataset.errors += Array.from(arguments).join(" ") + ";"; consoleError(...arguments); };
window.addEventListener("unhandledrejection", e => { document.body.dataset.errors += String(e.reason) + ";"; });
const D = JSON.parse(document.getElementById("data").textContent);
const F = D.corners.length, N = D.frames.length;
const cv = document.getElementById("c"), ctx = cv.getContext("2d");
const scrub = document.getElementById("scrub"), info = document.getElementById("info");
scrub.max = String(N - 1);
function unbits(s) { const b = atob(s), out = new Uint8Array(F);
  for (let i = 0; i < F; i++) out[i] = (b.charCodeAt(i >> 3) >> (i & 7)) & 1; return out; }
const frames = D.frames.map(f => ({t: f.t, p: f.p, q: f.q, pumps: unbits(f.pumps), d: unbits(f.d), lines: f.lines}));
function rotm(q) { const [w, x, y, z] = q; return [
  [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]; }
function mv(R, v) { return [R[0][0] * v[0] + R[0][1] * v[1] + R[0][2] * v[2],
  R[1][0] * v[0] + R[1][1] * v[1] + R[1][2] * v[2], R[2][0] * v[0] + R[2][1] * v[1] + R[2][2] * v[2]]; }
let yaw = -0.9, pitch = 0.5, zoom = 1.0, playing = true, speed = 1, cur = 0, last = null, simT = frames[0].t;
function camera() { const cp = Math.cos(pitch);
  const eye = [cp * Math.cos(yaw), cp * Math.sin(yaw), Math.sin(pitch)];
  const right = [-Math.sin(yaw), Math.cos(yaw), 0];
  const up = [-Math.sin(pitch) * Math.cos(yaw), -Math.sin(pitch) * Math.sin(yaw), cp];
  return {eye, right, up}; }
function draw(k) {
  const f = frames[k], R = rotm(f.q), cam = camera();
  const L = 3.2 * D.size / zoom, dist = 4 * L, scale = Math.min(cv.width, cv.height) * 0.5 / L;
  const c = f.p;
  function proj(w) { const v = [w[0] - c[0], w[1] - c[1], w[2] - c[2]];
    const x = v[0] * cam.right[0] + v[1] * cam.right[1] + v[2] * cam.right[2];
    const y = v[0] * cam.up[0] + v[1] * cam.up[1] + v[2] * cam.up[2];
    const z = v[0] * cam.eye[0] + v[1] * cam.eye[1] + v[2] * cam.eye[2];
    const s = dist / (dist - z);
    return [cv.width / 2 + x * s * scale, cv.height / 2 - y * s * scale, z]; }
  ctx.fillStyle = "#ffffff"; ctx.fillRect(0, 0, cv.width, cv.height);
  const polys = [];
  for (let i = 0; i < F; i++) {
    const n = mv(R, D.normals[i]);
    if (D.dim === 3 && n[0] * cam.eye[0] + n[1] * cam.eye[1] + n[2] * cam.eye[2] <= 1e-9) continue;
    const cs = D.corners[i], pts = [];
    let depth = 0;
    for (let j = 0; j < 4; j++) { const b = mv(R, [cs[3 * j], cs[3 * j + 1], cs[3 * j + 2]]);
      const p = proj([b[0] + c[0], b[1] + c[1], b[2] + c[2]]); pts.push(p); depth += p[2]; }
    polys.push({pts, depth, i});
  }
  polys.sort((a, b) => a.depth - b.depth);
  for (const P of polys) {
    ctx.beginPath(); ctx.moveTo(P.pts[0][0], P.pts[0][1]);
    for (let j = 1; j < 4; j++) ctx.lineTo(P.pts[j][0], P.pts[j][1]);
    ctx.closePath();
    ctx.fillStyle = f.pumps[P.i] ? "#1f5fbf" : (f.d[P.i] ? "#f2c418" : "#c8c8c8"); ctx.fill();
    ctx.strokeStyle = D.pref[P.i] ? "#1a9a3a" : "#7a7a7a"; ctx.lineWidth = D.pref[P.i] ? 1.2 : 0.3; ctx.stroke();
  }
  if (D.goal_path.length > 1) {          // a moving goal's path (orange, thin)
    ctx.strokeStyle = "rgba(240,127,18,0.55)"; ctx.lineWidth = 1; ctx.beginPath();
    D.goal_path.forEach((w, i) => { const p = proj(w); if (i === 0) ctx.moveTo(p[0], p[1]); else ctx.lineTo(p[0], p[1]); });
    ctx.stroke(); }
  const g = f.g || D.goal, gv = [g[0] - c[0], g[1] - c[1], g[2] - c[2]], gd = Math.hypot(gv[0], gv[1], gv[2]);
  const far = gd > L, end = far ? [c[0] + gv[0] / gd * L * 0.9, c[1] + gv[1] / gd * L * 0.9, c[2] + gv[2] / gd * L * 0.9] : g;
  const a = proj(c), e = proj(end);
  ctx.setLineDash([6, 4]); ctx.strokeStyle = "#f07f12"; ctx.lineWidth = 1.5;
  ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(e[0], e[1]); ctx.stroke(); ctx.setLineDash([]);
  ctx.fillStyle = "#f07f12";
  if (!far) { ctx.beginPath(); ctx.arc(e[0], e[1], Math.max(3, 0.5 * scale), 0, 2 * Math.PI); ctx.fill(); }
  else { ctx.font = "12px sans-serif"; ctx.fillText("goal " + gd.toFixed(1) + " cm", e[0] + 4, e[1]); }
  info.textContent = D.controller + "   t = " + f.t.toFixed(1) + " s   lines " + (f.lines || "-");
  scrub.value = String(k);
  document.body.dataset.painted = String(Number(document.body.dataset.painted) + 1);
}
function tick(now) {
  // at 1x the whole trial plays in about 20 s of real time
  if (last !== null && playing && N > 1) {
    const span = frames[N - 1].t - frames[0].t || 1;
    simT += (now - last) / 1000 * speed * span / 20;
    if (simT > frames[N - 1].t) simT = frames[0].t;
    while (cur < N - 1 && frames[cur + 1].t <= simT) cur++;
    if (frames[cur].t > simT) cur = 0;
  }
  last = now; draw(cur);
  const px = ctx.getImageData(0, 0, cv.width, cv.height).data;
  let coloured = 0;
  for (let i = 0; i < px.length; i += 64) if (px[i] !== 255 || px[i + 1] !== 255 || px[i + 2] !== 255) coloured++;
  document.body.dataset.status = coloured > 50 ? "ok" : "blank";
}
// timers (not requestAnimationFrame) drive playback: 25 frames per second, and they
// also advance under a headless browser's virtual time
function loop() { tick(performance.now()); setTimeout(loop, 40); }
document.getElementById("play").onclick = function () { playing = !playing; this.textContent = playing ? "pause" : "play"; };
document.getElementById("speed").onchange = function () { speed = Number(this.value); };
scrub.oninput = function () { cur = Number(this.value); simT = frames[cur].t; draw(cur); };
let drag = null;
cv.onmousedown = e => { drag = [e.clientX, e.clientY, yaw, pitch]; };
window.onmouseup = () => { drag = null; };
window.onmousemove = e => { if (!drag) return; yaw = drag[2] - (e.clientX - drag[0]) * 0.01;
  pitch = Math.max(-1.5, Math.min(1.5, drag[3] + (e.clientY - drag[1]) * 0.01)); };
cv.onwheel = e => { e.preventDefault(); zoom *= e.deltaY < 0 ? 1.1 : 1 / 1.1; };
loop();
</script></body></html>
"""
