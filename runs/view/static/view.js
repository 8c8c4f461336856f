// testbed view: draws a run's scene and states on one canvas; asks the server for one state at a time.
// window.viewState holds the state last drawn and window.viewFps the frames drawn per second (for tests).
"use strict";

const FATE_COLOURS = {received: "#2a9d3a", noise: "#999999", collision: "#d62728", busy: "#ff9f1c",
                      host_drop: "#7b3fa0", duplicate: "#1f77b4"};
const ROBOT_COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                       "#bcbd22", "#17becf"];
const LINE_S = 0.3;  // a radio line fades over this many simulated seconds

const canvas = document.getElementById("canvas");
const ctx = canvas.getContext("2d");
let scene = null, state = null, view = null, hovered = null;
let playing = false, speed = 1, t = 0, pending = false, lastWall = null, ended = null;
let frames = 0, fpsSince = performance.now();
window.viewState = null;
window.viewFps = 0;

const ws = new WebSocket(`ws://${location.host}/ws`);
ws.onmessage = (event) => {
  const msg = JSON.parse(event.data);
  if (msg.kind === "state") {
    pending = false;
    state = msg;
    if (scene.live) t = msg.t_s;
    if (scene.live && msg.scene !== undefined && msg.scene > scene.version) loadScene();  // the arena came late
    draw();
    if (scene.live && !ended) ask();
  } else if (msg.kind === "robot") {
    const {kind, ...details} = msg;
    document.getElementById("details").textContent = JSON.stringify(details, null, 1).replace(/[{}"]/g, "");
  } else if (msg.kind === "end") {
    ended = msg;
    document.getElementById("status").textContent = `run ended: ${msg.status} at t = ${(+msg.t_s).toFixed(1)} s`;
    window.viewEnded = msg;
  }
};
ws.onclose = () => { if (!ended) document.getElementById("status").textContent = "disconnected"; };

function ask() {
  if (pending || ws.readyState !== WebSocket.OPEN) return;
  pending = true;
  ws.send(JSON.stringify({want: "state", t_s: t}));
}

// --- geometry ------------------------------------------------------------------------------------
function fit() {
  const rect = canvas.getBoundingClientRect();
  canvas.width = rect.width * devicePixelRatio;
  canvas.height = rect.height * devicePixelRatio;
  let [x0, y0, x1, y1] = scene.arena.table_bounds_m;
  for (const [x, y] of Object.values(scene.nodes)) {
    x0 = Math.min(x0, x); y0 = Math.min(y0, y); x1 = Math.max(x1, x); y1 = Math.max(y1, y);
  }
  const pad = 0.05 * Math.max(x1 - x0, y1 - y0);
  x0 -= pad; y0 -= pad; x1 += pad; y1 += pad;
  const scale = Math.min(canvas.width / (x1 - x0), canvas.height / (y1 - y0));
  view = {scale, x0, y1, ox: (canvas.width - scale * (x1 - x0)) / 2, oy: (canvas.height - scale * (y1 - y0)) / 2};
}
const px = (x) => view.ox + (x - view.x0) * view.scale;
const py = (y) => view.oy + (view.y1 - y) * view.scale;  // y up, as in the simulator
window.viewPx = px;  // canvas pixels of a point, for tests that read the drawing back
window.viewPy = py;

function position(id) {
  if (scene.nodes[id]) return scene.nodes[id];
  const r = state.byId[id];
  return r ? [r[1], r[2]] : null;
}

// --- drawing -------------------------------------------------------------------------------------
function drawScene() {
  const a = scene.arena, [x0, y0, x1, y1] = a.table_bounds_m;
  ctx.fillStyle = "#f4f1ea"; ctx.strokeStyle = "#555"; ctx.lineWidth = 2;
  ctx.fillRect(px(x0), py(y1), (x1 - x0) * view.scale, (y1 - y0) * view.scale);
  ctx.strokeRect(px(x0), py(y1), (x1 - x0) * view.scale, (y1 - y0) * view.scale);
  if (a.lines) {
    const w = a.line_width_m;
    ctx.strokeStyle = "#111"; ctx.lineWidth = Math.max(1, w * view.scale);
    ctx.strokeRect(px(-w / 2), py(a.area_m[1] + w / 2), (a.area_m[0] + w) * view.scale, (a.area_m[1] + w) * view.scale);
  }
  ctx.strokeStyle = "#444"; ctx.lineWidth = Math.max(2, a.wall_thickness_m * view.scale);
  for (const [ax, ay, bx, by] of a.walls) { ctx.beginPath(); ctx.moveTo(px(ax), py(ay)); ctx.lineTo(px(bx), py(by)); ctx.stroke(); }
  ctx.fillStyle = "#777";
  for (const poly of a.obstacles) polygon(poly.map(([x, y]) => [x, y]), true);
  const moved = Object.fromEntries((state.movables || []).map((m) => [m[0], m]));
  ctx.fillStyle = "#c8a26b"; ctx.strokeStyle = "#6b4f2a"; ctx.lineWidth = 1;
  for (const m of a.movables) {
    const [, mx, my, ma] = moved[m.name] || [m.name, ...m.position_m, m.angle_rad];
    const c = Math.cos(ma), s = Math.sin(ma);
    polygon(m.vertices_m.map(([vx, vy]) => [mx + c * vx - s * vy, my + s * vx + c * vy]), true, true);
  }
  const r = scene.robot_radius_m;
  scene.targets.forEach((group, k) => {
    ctx.setLineDash(k === 0 ? [6, 4] : [2, 3]);
    for (const [tx, ty] of group.points_m) {
      const filled = state.robots.some((q) => Math.hypot(q[1] - tx, q[2] - ty) < scene.target_tolerance_m);
      ctx.beginPath(); ctx.arc(px(tx), py(ty), r * view.scale, 0, 2 * Math.PI);
      ctx.fillStyle = filled ? "rgba(42,157,58,0.25)" : "rgba(0,0,0,0)"; ctx.fill();
      ctx.strokeStyle = "#333"; ctx.lineWidth = 1; ctx.stroke();
    }
  });
  ctx.setLineDash([]);
  for (const [id, [nx, ny, name]] of Object.entries(scene.nodes)) {
    ctx.fillStyle = "#222"; ctx.fillRect(px(nx) - 5, py(ny) - 5, 10, 10);
    const right = px(nx) > canvas.width / 2;  // the label on the side with room
    ctx.font = "11px sans-serif"; ctx.textAlign = right ? "right" : "left";
    ctx.fillText(`${name} (node ${id})`, px(nx) + (right ? -8 : 8), py(ny) + 4); ctx.textAlign = "left";
  }
}

function polygon(points, fill, stroke) {
  ctx.beginPath();
  points.forEach(([x, y], i) => (i ? ctx.lineTo(px(x), py(y)) : ctx.moveTo(px(x), py(y))));
  ctx.closePath();
  if (fill) ctx.fill();
  if (stroke) ctx.stroke();
}

function drawRadio() {
  // each line its own short path: Chromium's software rasterizer strokes many one-segment paths faster than
  // one path of thousands of segments (bench/view.py measured 18 against 6 frames/s with 2,000 lines)
  ctx.lineWidth = 1.5;
  for (const [source, receiver, fate, age] of state.radio || []) {
    const a = position(source), b = position(receiver);
    if (!a || !b) continue;
    ctx.globalAlpha = Math.max(0.1, 1 - age / LINE_S);
    ctx.strokeStyle = FATE_COLOURS[fate] || "#000";
    ctx.beginPath(); ctx.moveTo(px(a[0]), py(a[1])); ctx.lineTo(px(b[0]), py(b[1])); ctx.stroke();
  }
  ctx.globalAlpha = 1;
}

function drawRobots() {
  // one path per fill colour, one for the outlines, one for the LED rings and one for the headings
  const r = Math.max(2, scene.robot_radius_m * view.scale), many = state.robots.length > 200;
  const fills = new Map(), outline = new Path2D(), leds = new Path2D(), headings = new Path2D();
  for (const [id, x, y, h, led, alive] of state.robots) {
    const cx = px(x), cy = py(y), colour = alive ? ROBOT_COLOURS[id % 10] : "#bbb";
    if (!fills.has(colour)) fills.set(colour, new Path2D());
    const disc = new Path2D();
    disc.arc(cx, cy, r, 0, 2 * Math.PI);
    fills.get(colour).addPath(disc);
    (led ? leds : outline).addPath(disc);
    headings.moveTo(cx, cy); headings.lineTo(cx + r * Math.cos(h), cy - r * Math.sin(h));
  }
  for (const [colour, path] of fills) { ctx.fillStyle = colour; ctx.fill(path); }
  ctx.strokeStyle = "#222"; ctx.lineWidth = 1; ctx.stroke(outline);
  ctx.strokeStyle = "#ffd400"; ctx.lineWidth = 3; ctx.stroke(leds);
  ctx.strokeStyle = "#000"; ctx.lineWidth = 1; ctx.stroke(headings);
  if (!many && r > 6) {
    ctx.fillStyle = "#fff"; ctx.font = `bold ${Math.min(12, r)}px sans-serif`; ctx.textAlign = "center";
    for (const [id, x, y] of state.robots) ctx.fillText(String(id), px(x), py(y) + Math.min(12, r) / 3);
    ctx.textAlign = "start";
  }
  const mark = hovered !== null && state.byId[hovered];
  if (mark) { ctx.strokeStyle = "#000"; ctx.lineWidth = 2; ctx.beginPath(); ctx.arc(px(mark[1]), py(mark[2]), r + 4, 0, 2 * Math.PI); ctx.stroke(); }
  ctx.strokeStyle = "#e4007c"; ctx.lineWidth = 2;
  for (const [, fx, fy] of state.fixes || []) {
    const cx = px(fx), cy = py(fy);
    ctx.beginPath(); ctx.moveTo(cx - 5, cy - 5); ctx.lineTo(cx + 5, cy + 5); ctx.moveTo(cx + 5, cy - 5); ctx.lineTo(cx - 5, cy + 5); ctx.stroke();
  }
}

function draw() {
  if (!scene || !state) return;
  const began = performance.now();
  state.byId = {};
  for (const r of state.robots) state.byId[r[0]] = r;
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  drawScene();
  drawRadio();
  drawRobots();
  const rtf = state.rtf == null ? "" : `, ${state.rtf.toFixed(1)}x real time`;
  document.getElementById("clock").textContent = `t = ${state.t_s.toFixed(2)} s${rtf}`;
  if (!scene.live && document.activeElement !== seek) seek.value = state.t_s;
  window.viewState = {t_s: state.t_s, robots: state.robots.map((q) => ({id: q[0], x_m: q[1], y_m: q[2], heading_rad: q[3], led: q[4]})),
                      radio: (state.radio || []).length, fixes: (state.fixes || []).length, px_per_m: view.scale};
  frames += 1;
  const now = performance.now();
  window.viewDrawMs = 0.9 * (window.viewDrawMs || now - began) + 0.1 * (now - began);  // for bench/view.py
  if (now - fpsSince > 1000) { window.viewFps = frames * 1000 / (now - fpsSince); frames = 0; fpsSince = now; }
}

// --- controls ------------------------------------------------------------------------------------
const seek = document.getElementById("seek"), play = document.getElementById("play");
seek.addEventListener("input", () => { t = +seek.value; ask(); });
document.getElementById("speed").addEventListener("change", (e) => { speed = +e.target.value; });
play.addEventListener("click", () => {
  playing = !playing; play.textContent = playing ? "Pause" : "Play"; lastWall = null;
  if (playing && t >= scene.duration_s) t = 0;
});

function tick(now) {
  if (playing && !scene.live) {
    if (lastWall !== null) t = Math.min(scene.duration_s, t + (now - lastWall) / 1000 * speed);
    lastWall = now;
    if (t >= scene.duration_s) { playing = false; play.textContent = "Play"; }
    ask();
  }
  requestAnimationFrame(tick);
}

function robotAt(event) {
  if (!state) return null;
  const rect = canvas.getBoundingClientRect();
  const cx = (event.clientX - rect.left) * devicePixelRatio, cy = (event.clientY - rect.top) * devicePixelRatio;
  const reach = Math.max(6, scene.robot_radius_m * view.scale);
  let best = null, bestD = reach;
  for (const [id, x, y] of state.robots) {
    const d = Math.hypot(px(x) - cx, py(y) - cy);
    if (d <= bestD) { best = id; bestD = d; }
  }
  return best;
}
function details(event) {
  const id = robotAt(event);
  if (id === null || ws.readyState !== WebSocket.OPEN) return;
  hovered = id;
  ws.send(JSON.stringify({want: "robot", robot: id, t_s: t}));
  draw();
}
canvas.addEventListener("mousemove", details);
canvas.addEventListener("click", details);
window.addEventListener("resize", () => { if (scene) { fit(); draw(); } });

function legend() {
  const keys = [];
  keys.push(`<div class="key"><span class="dot" style="background:${ROBOT_COLOURS[0]}"></span>robot, line: heading</div>`);
  keys.push(`<div class="key"><span class="dot" style="background:${ROBOT_COLOURS[1]};border:3px solid #ffd400"></span>LED on</div>`);
  keys.push(`<div class="key"><span class="dot" style="background:#bbb"></span>robot stopped (dead or lost)</div>`);
  scene.targets.forEach((group, k) => keys.push(`<div class="key"><span class="dot" style="border-style:${k ? "dotted" : "dashed"}"></span>${group.label} (shaded: filled)</div>`));
  if (Object.keys(scene.nodes).length) keys.push(`<div class="key"><span class="dot" style="border-radius:0;background:#222"></span>fixed radio node</div>`);
  if (scene.live || scene.has_fixes) keys.push(`<div class="key"><span style="color:#e4007c;font-weight:bold">x</span>tracker fix</div>`);
  if (scene.live || scene.has_radio) {
    for (const fate of scene.fates) keys.push(`<div class="key"><span class="swatch" style="background:${FATE_COLOURS[fate]}"></span>frame: ${fate}</div>`);
  }
  document.getElementById("legend").innerHTML = keys.join("");
}

function loadScene() {
  scene.version = Infinity;  // asked once
  fetch("/scene").then((r) => r.json()).then((s) => { scene = s; fit(); legend(); draw(); });
}

fetch("/scene").then((r) => r.json()).then((s) => {
  scene = s;
  document.getElementById("title").textContent = s.title;
  document.title = `testbed view: ${s.title}`;
  if (s.live) {
    for (const el of [play, seek, document.getElementById("speed")]) el.style.display = "none";
    document.getElementById("status").textContent = "live: following the run";
  } else {
    seek.max = s.duration_s;
    document.getElementById("status").textContent = `replay of ${s.duration_s.toFixed(1)} s` +
      (s.has_radio ? ", with its message log" : " (no message log recorded)");
  }
  fit(); legend();
  const start = () => { ask(); requestAnimationFrame(tick); };
  if (ws.readyState === WebSocket.OPEN) start(); else ws.addEventListener("open", start);
}).catch((e) => { document.getElementById("error").textContent = `cannot load the scene: ${e}`; });
