// schemabot's view: draws what the server sends (see view/server.py for the protocol).
// Plain canvas, no library. The world is drawn as view/frame.py draws it, same colours.
"use strict";

const params = new URLSearchParams(location.search);
const $ = (id) => document.getElementById(id);
const HEAT = ["#440154", "#3b528b", "#21918c", "#5ec962", "#fde725"];  // viridis stops; the best region is the last
const MOMENT_COLOURS = { action: "#1f5fbf", contact: "#e07b00", catch: "#c62828", eaten: "#2a9d3a" };
const VIEW_MARGIN = 0.5;  // [m] as frame.py
let hello = null, socket = null, last = null, curve = [];

function connect() {
  const scheme = location.protocol === "https:" ? "wss:" : "ws:";
  socket = new WebSocket(`${scheme}//${location.host}${location.pathname.replace(/[^/]*$/, "")}ws`);
  socket.onmessage = (event) => {
    const msg = JSON.parse(event.data);
    if (msg.type === "hello") start(msg);
    else if (msg.type === "frame") { show(msg); send({ cmd: "ack" }); }
    else if (msg.type === "end") finish(msg);
  };
  socket.onclose = () => { $("status").dataset.closed = "1"; };
}

function send(msg) { if (socket && socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify(msg)); }

function start(msg) {
  hello = msg;
  curve = msg.curve ? msg.curve.slice() : [];
  const info = msg.info || {};
  $("info").textContent = `${info.scenario || "?"} · seed ${info.seed} · ${msg.mode}` +
    (msg.mode === "live" ? ` · ${msg.clock} clock` : "") + (info.duration ? ` · ${info.duration} s` : "");
  $("notes").textContent = (msg.notes || []).join(" · ");
  const replay = msg.mode === "replay";
  $("replay-controls").classList.toggle("hidden", !replay);
  $("timeline-box").classList.toggle("hidden", !replay);
  $("back").classList.toggle("hidden", !replay);
  const follows = msg.mode === "live" && msg.clock !== "virtual";
  for (const id of ["play", "step", "speed"]) $(id).disabled = follows;
  $("grid-size").textContent = `${msg.grid.p1_bands} × ${msg.grid.p2_bands}`;
  if (!msg.regions) $("competition-note").textContent = msg.mode === "live"
    ? "this controller has no region competition to show"
    : "no region values in this trace: record with --set controller.publish_region_values=true";
  if (replay) {
    $("timeline").min = msg.first; $("timeline").max = msg.ticks - 1;
    drawMarks();
  }
  const pace = params.get("pace");
  if (pace !== null) $("speed").value = pace === "max" ? "0" : pace;
  if (msg.mode === "live" && msg.clock === "virtual") {
    if (params.get("paused") === "1") send({ cmd: "pause" });
    else send({ cmd: "pace", speed: Number($("speed").value) });
  } else if (replay && params.get("play") === "1") {
    send({ cmd: "play", speed: Number($("speed").value) });
  }
}

// -- the world -----------------------------------------------------------------------

function viewBox(canvas) {
  const half = hello.world.region_half_size + VIEW_MARGIN;
  return canvas.width >= canvas.height ? [half * canvas.width / canvas.height, half] : [half, half * canvas.height / canvas.width];
}

function toPixel(canvas, x, y) {  // world_to_pixel in frame.py
  const [hx, hy] = viewBox(canvas);
  return [(x + hx) / (2 * hx) * canvas.width, (hy - y) / (2 * hy) * canvas.height];
}

function disc(ctx, canvas, x, y, r, colour) {
  const [px, py] = toPixel(canvas, x, y);
  const [hx] = viewBox(canvas);
  ctx.beginPath(); ctx.arc(px, py, r * canvas.width / (2 * hx), 0, 2 * Math.PI);
  ctx.fillStyle = colour; ctx.fill();
}

function line(ctx, canvas, points, colour, width) {
  ctx.beginPath();
  points.forEach(([x, y], i) => { const [px, py] = toPixel(canvas, x, y); i ? ctx.lineTo(px, py) : ctx.moveTo(px, py); });
  ctx.strokeStyle = colour; ctx.lineWidth = width; ctx.stroke();
}

function drawWorld(f) {
  const canvas = $("world"), ctx = canvas.getContext("2d"), w = hello.world, c = hello.colours;
  const [hx] = viewBox(canvas), pxPerM = canvas.width / (2 * hx);
  ctx.fillStyle = c.background; ctx.fillRect(0, 0, canvas.width, canvas.height);
  const s = w.region_half_size;
  line(ctx, canvas, [[-s, -s], [s, -s], [s, s], [-s, s], [-s, -s]], c.region, 1);
  ctx.lineCap = "round";
  for (const [x1, y1, x2, y2] of w.walls) line(ctx, canvas, [[x1, y1], [x2, y2]], c.wall, Math.max(1, 2 * w.wall_radius * pxPerM));
  ctx.lineCap = "butt";
  if (f.trail.length > 1) line(ctx, canvas, f.trail, c.trail, 1.5);
  const [x, y, h] = f.robot, n = f.rays.length;
  for (let i = 0; i < n; i++) {
    const a = h + 2 * Math.PI * i / n, reach = w.robot_radius + f.rays[i];
    const end = [x + reach * Math.cos(a), y + reach * Math.sin(a)];
    line(ctx, canvas, [[x + w.robot_radius * Math.cos(a), y + w.robot_radius * Math.sin(a)], end], c.ray, 0.8);
    if (f.rays[i] < w.ray_range) disc(ctx, canvas, end[0], end[1], 0.1, c.hit);
  }
  for (const [px, py] of f.prey) disc(ctx, canvas, px, py, w.prey_radius, c.prey);
  for (const [px, py] of f.predators) disc(ctx, canvas, px, py, w.predator_radius, c.predator);
  for (const e of f.events) {
    if (e.kind === "action") continue;
    const [px, py] = toPixel(canvas, e.x, e.y);
    ctx.beginPath(); ctx.arc(px, py, 2.2 * w.robot_radius * pxPerM, 0, 2 * Math.PI);
    ctx.strokeStyle = c[e.kind] || c.text; ctx.lineWidth = 2; ctx.stroke();
  }
  disc(ctx, canvas, x, y, w.robot_radius, c.robot);
  line(ctx, canvas, [[x + 0.45 * w.robot_radius * Math.cos(h), y + 0.45 * w.robot_radius * Math.sin(h)],
                     [x + w.robot_radius * Math.cos(h), y + w.robot_radius * Math.sin(h)]], c.heading, Math.max(1, 0.12 * pxPerM));
  ctx.fillStyle = c.text; ctx.font = "13px monospace";
  ctx.fillText(`t = ${f.t.toFixed(2)} s   reward ${f.accumulated.toFixed(3)}`, 8, 18);
}

// -- the competition -------------------------------------------------------------------

function mix(a, b, u) {
  const p = (s, i) => parseInt(s.slice(1 + 2 * i, 3 + 2 * i), 16);
  return `rgb(${[0, 1, 2].map((i) => Math.round(p(a, i) + (p(b, i) - p(a, i)) * u)).join(",")})`;
}

function heat(u) {  // u in [0, 1]; 1 is exactly the last stop
  if (u >= 1) return HEAT[HEAT.length - 1];
  const x = Math.max(0, u) * (HEAT.length - 1), i = Math.floor(x);
  return mix(HEAT[i], HEAT[i + 1], x - i);
}

// regions r = i1 * p2_bands + i2 (actors/region_grid.py): (column: p2 band, row: p1 band from the top)
function cellOf(region) {
  const g = hello.grid;
  return [region % g.p2_bands, g.p1_bands - 1 - Math.floor(region / g.p2_bands)];
}

function drawHeatmap(f) {
  const canvas = $("heatmap"), ctx = canvas.getContext("2d");
  const cw = canvas.width / hello.grid.p2_bands, ch = canvas.height / hello.grid.p1_bands;
  ctx.fillStyle = "#ddd"; ctx.fillRect(0, 0, canvas.width, canvas.height);
  if (!f.regions) return;
  const known = f.regions.filter((v) => v !== null);
  const lo = Math.min(...known), hi = Math.max(...known);
  f.regions.forEach((v, r) => {
    const [col, row] = cellOf(r);
    ctx.fillStyle = v === null ? "#bbb" : heat(hi > lo ? (v - lo) / (hi - lo) : 1);
    ctx.fillRect(col * cw, row * ch, cw, ch);
  });
  ctx.lineWidth = 2;
  for (const r of f.selected) {  // refined this tick: outlined, with its current action as a dot
    const [col, row] = cellOf(r);
    ctx.strokeStyle = "#ffffff"; ctx.strokeRect(col * cw + 2, row * ch + 2, cw - 4, ch - 4);
    const [p1, p2] = f.actions[r];
    ctx.fillStyle = "#000"; ctx.fillRect((p2 + 1) / 2 * canvas.width - 1.5, (1 - p1) * canvas.height - 1.5, 3, 3);
  }
  ctx.fillStyle = "#ffffff";  // the refined regions' local candidates (white points)
  for (const points of Object.values(f.candidates || {})) {
    for (const [p1, p2] of points.slice(1)) ctx.fillRect((p2 + 1) / 2 * canvas.width - 1, (1 - p1) * canvas.height - 1, 2, 2);
  }
  if (f.executing) {
    const [col, row] = cellOf(f.executing.region);
    ctx.strokeStyle = "#ff2d55"; ctx.lineWidth = 3; ctx.strokeRect(col * cw + 1.5, row * ch + 1.5, cw - 3, ch - 3);
  }
}

function drawExecuting(f) {
  const e = f.executing;
  $("executing").textContent = e ? `executing #${e.action}: region ${e.region}, p = (${e.p[0].toFixed(3)}, ${e.p[1].toFixed(3)}), value ${e.value.toFixed(4)}, DMP ${(100 * e.progress).toFixed(0)} %` : "idle";
  $("executing").dataset.region = e ? e.region : -1;
  $("progress").style.width = `${e ? 100 * e.progress : 0}%`;
}

// -- rewards ---------------------------------------------------------------------------------

function drawRewards(f) {
  if (hello.mode === "live" && (!curve.length || f.t > curve[curve.length - 1][0])) {
    curve.push([f.t, f.accumulated, ...f.rewards]);
    if (curve.length > 6000) curve.splice(0, curve.length - 6000);
  }
  const canvas = $("rewards"), ctx = canvas.getContext("2d"), W = canvas.width, H = canvas.height;
  ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, W, H);
  if (!curve.length) return;
  const t0 = curve[0][0], t1 = Math.max(curve[curve.length - 1][0], t0 + 1);
  const half = H / 2 - 4;
  const acc = curve.map((p) => p[1]), accLo = Math.min(0, ...acc), accHi = Math.max(0.001, ...acc);
  const X = (t) => (t - t0) / (t1 - t0) * (W - 4) + 2;
  const series = (k, colour, lo, hi, top, height) => {
    ctx.beginPath();
    curve.forEach((p, i) => { const yy = top + height - (p[k] - lo) / (hi - lo || 1) * height; i ? ctx.lineTo(X(p[0]), yy) : ctx.moveTo(X(p[0]), yy); });
    ctx.strokeStyle = colour; ctx.lineWidth = 1.2; ctx.stroke();
  };
  series(1, "#222", accLo, accHi, 2, half);  // accumulated (top half)
  ctx.strokeStyle = "#ccc"; ctx.beginPath(); ctx.moveTo(0, H / 2); ctx.lineTo(W, H / 2); ctx.stroke();
  // modal rewards (bottom half, -1..1), one per modality, in the modalities' order
  const colour = (name) => hello.colours[name === "obstacles" ? "wall" : name] || hello.colours.text;
  hello.modalities.forEach((name, i) => series(2 + i, colour(name), -1, 1, H / 2 + 2, half));
  ctx.strokeStyle = "#1f5fbf"; ctx.beginPath(); ctx.moveTo(X(f.t), 0); ctx.lineTo(X(f.t), H); ctx.stroke();
  ctx.fillStyle = "#555"; ctx.font = "11px sans-serif";
  ctx.fillText(`accumulated ${accLo.toFixed(2)} … ${accHi.toFixed(2)}`, 4, 12);
  ctx.fillText(`${hello.modalities.join(" · ")} (−1 … 1)`, 4, H / 2 + 13);
  const now = hello.modalities.map((name, i) => `${name} ${f.rewards[i].toFixed(3)}`).join("  ");
  $("reward-now").textContent = `now: ${now}   accumulated ${f.accumulated.toFixed(3)} reward·s`;
}

// -- the action log ----------------------------------------------------------------------------

function drawLog(f) {
  const body = $("log").tBodies[0];
  body.textContent = "";
  f.log.slice().reverse().forEach((e, i) => {
    const row = body.insertRow();
    if (i === 0) row.className = "latest";
    Object.assign(row.dataset, { tick: e.tick, kind: e.kind, action: e.action, region: e.region });
    for (const text of [e.t.toFixed(2), e.action, e.kind, e.region, e.p1.toFixed(3), e.p2.toFixed(3), e.value.toFixed(4)]) row.insertCell().textContent = text;
  });
}

function drawMarks() {
  const canvas = $("marks"), ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const span = Math.max(1, hello.ticks - 1 - hello.first);
  for (const [tick, kind] of hello.moments) {
    ctx.fillStyle = MOMENT_COLOURS[kind] || "#000";
    ctx.fillRect((tick - hello.first) / span * (canvas.width - 2), kind === "action" ? 0 : 5, 2, 5);
  }
}

function show(f) {
  last = f;
  drawWorld(f); drawHeatmap(f); drawExecuting(f); drawRewards(f); drawLog(f);
  const st = f.state || {};
  $("status").textContent = `tick ${f.tick} · t = ${f.t.toFixed(3)} s` + (f.dropped ? ` · ${f.dropped} frames skipped` : "");
  Object.assign($("status").dataset, { tick: f.tick, t: f.t, paused: st.paused ? "1" : "0" });
  $("play").textContent = st.paused ? "play" : "pause";
  if (hello.mode === "replay") $("timeline").value = f.tick;
}

function finish(msg) {
  $("end").textContent = `run ${msg.outcome} after ${msg.sim_seconds} s`;
  $("status").dataset.ended = "1";
  for (const id of ["play", "step", "speed"]) $(id).disabled = true;
}

$("play").onclick = () => {
  const paused = last && last.state && last.state.paused;
  send(paused ? { cmd: "play", speed: Number($("speed").value) } : { cmd: "pause" });
};
$("step").onclick = () => send({ cmd: "step" });
$("back").onclick = () => send({ cmd: "step", direction: -1 });
$("speed").onchange = () => { if (!(last && last.state && last.state.paused)) send({ cmd: "pace", speed: Number($("speed").value) }); };
const kinds = () => ($("moment-kind").value === "all" ? undefined : [$("moment-kind").value]);
$("next").onclick = () => send({ cmd: "next", kinds: kinds() });
$("prev").onclick = () => send({ cmd: "prev", kinds: kinds() });
$("timeline").oninput = () => send({ cmd: "seek", t: Number($("timeline").value) * hello.tick_seconds });
connect();
