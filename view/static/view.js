// schemabot's view: draws what the server sends (see view/server.py for the protocol).
// Plain canvas, no library. The world is drawn as view/frame.py draws it, same colours.
"use strict";

const params = new URLSearchParams(location.search);
const $ = (id) => document.getElementById(id);
const HEAT = ["#440154", "#3b528b", "#21918c", "#5ec962", "#fde725"];  // viridis stops; the best region is the last
const MOMENT_COLOURS = { action: "#1f5fbf", contact: "#e07b00", catch: "#c62828", eaten: "#2a9d3a" };
const VIEW_MARGIN = 0.5;  // [m] as frame.py
const FIT_MARGIN = 2.0;  // [m] as frame.py: what the fitted view shows around the robot
const MARKER_INSET = 0.06;  // as frame.py: an off-screen marker sits this fraction of the half-width inside the edge
const ZOOM_STEP = 1.25, ZOOM_MIN = 0.02, ZOOM_MAX = 50;  // ours
let hello = null, socket = null, last = null, curve = [];
// The camera (frame.py's three, and a free one that zoom and pan leave): fit frames the central
// region and the robot however far it went; follow centres the robot; region shows the region.
const camera = { mode: ["fit", "follow", "region"].includes(params.get("camera")) ? params.get("camera") : "fit", zoom: 1, cx: 0, cy: 0 };
const layers = { rays: true, trail: true, heatmap: true, creatures: true, learning: true };
// The learning layer exists when the run's schemas learn (the hello's learning is not null).
const learningShown = () => Boolean(hello && hello.learning && layers.learning);
const modalityColour = (name) => hello.colours[name === "obstacles" ? "wall" : name] || hello.colours.text;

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
    : "no region values in this recording: its controller has no region competition, or it was recorded with controller.record_region_values=false";
  $("layer-learning-label").classList.toggle("hidden", !msg.learning);
  $("layer-learning").disabled = !msg.learning;
  showCompetitionBoxes();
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

function viewBox(canvas) {  // [cx, cy, hx, hy] in metres: view_box in frame.py, and zoom and pan
  const half = hello.world.region_half_size + VIEW_MARGIN;
  const [x, y] = last ? last.robot : [0, 0];
  let cx, cy, hx, hy;
  if (camera.mode === "fit") {
    const reach = hello.world.robot_radius + FIT_MARGIN;
    const left = Math.min(-half, x - reach), right = Math.max(half, x + reach);
    const bottom = Math.min(-half, y - reach), top = Math.max(half, y + reach);
    [cx, cy, hx, hy] = [(left + right) / 2, (bottom + top) / 2, (right - left) / 2, (top - bottom) / 2];
  } else {
    [cx, cy] = camera.mode === "follow" ? [x, y] : camera.mode === "region" ? [0, 0] : [camera.cx, camera.cy];
    hx = hy = half / camera.zoom;
  }
  if (hx * canvas.height < hy * canvas.width) hx = hy * canvas.width / canvas.height;
  else hy = hx * canvas.height / canvas.width;
  return [cx, cy, hx, hy];
}

function toPixel(canvas, x, y) {  // world_to_pixel in frame.py
  const [cx, cy, hx, hy] = viewBox(canvas);
  return [(x - cx + hx) / (2 * hx) * canvas.width, (cy + hy - y) / (2 * hy) * canvas.height];
}

function disc(ctx, canvas, x, y, r, colour) {
  const [px, py] = toPixel(canvas, x, y);
  const hx = viewBox(canvas)[2];
  ctx.beginPath(); ctx.arc(px, py, Math.max(r * canvas.width / (2 * hx), 1), 0, 2 * Math.PI);
  ctx.fillStyle = colour; ctx.fill();
}

function line(ctx, canvas, points, colour, width) {
  ctx.beginPath();
  points.forEach(([x, y], i) => { const [px, py] = toPixel(canvas, x, y); i ? ctx.lineTo(px, py) : ctx.moveTo(px, py); });
  ctx.strokeStyle = colour; ctx.lineWidth = width; ctx.stroke();
}

function offscreen(canvas, f) {  // offscreen_markers in frame.py: [kind, x, y, angle, metres beyond the edge]
  const [cx, cy, hx, hy] = viewBox(canvas), found = [];
  for (const [kind, [px, py]] of [["robot", f.robot], ...f.predators.map((p) => ["predator", p])]) {
    const dx = px - cx, dy = py - cy;
    if (Math.abs(dx) <= hx && Math.abs(dy) <= hy) continue;
    const scale = Math.min(dx ? hx * (1 - MARKER_INSET) / Math.abs(dx) : Infinity, dy ? hy * (1 - MARKER_INSET) / Math.abs(dy) : Infinity);
    const inside = Math.min(dx ? hx / Math.abs(dx) : Infinity, dy ? hy / Math.abs(dy) : Infinity);
    found.push([kind, cx + dx * scale, cy + dy * scale, Math.atan2(dy, dx), Math.hypot(dx, dy) * (1 - inside)]);
  }
  return found;
}

function drawWorld(f) {
  const canvas = $("world"), ctx = canvas.getContext("2d"), w = hello.world, c = hello.colours;
  const box = viewBox(canvas), pxPerM = canvas.width / (2 * box[2]);
  Object.assign(canvas.dataset, { camera: camera.mode, view: box.map((v) => v.toFixed(4)).join(",") });
  ctx.fillStyle = c.background; ctx.fillRect(0, 0, canvas.width, canvas.height);
  const s = w.region_half_size;
  line(ctx, canvas, [[-s, -s], [s, -s], [s, s], [-s, s], [-s, -s]], c.region, 1);
  ctx.lineCap = "round";
  for (const [x1, y1, x2, y2] of w.walls) line(ctx, canvas, [[x1, y1], [x2, y2]], c.wall, Math.max(1, 2 * w.wall_radius * pxPerM));
  ctx.lineCap = "butt";
  if (layers.trail && f.trail.length > 1) line(ctx, canvas, f.trail, c.trail, 1.5);
  const [x, y, h] = f.robot, n = f.rays.length;
  if (layers.rays) {
    for (let i = 0; i < n; i++) {
      const a = h + 2 * Math.PI * i / n, reach = w.robot_radius + f.rays[i];
      const end = [x + reach * Math.cos(a), y + reach * Math.sin(a)];
      line(ctx, canvas, [[x + w.robot_radius * Math.cos(a), y + w.robot_radius * Math.sin(a)], end], c.ray, 0.8);
      if (f.rays[i] < w.ray_range) disc(ctx, canvas, end[0], end[1], 0.1, c.hit);
    }
  }
  if (layers.creatures) {
    for (const [px, py] of f.prey) disc(ctx, canvas, px, py, w.prey_radius, c.prey);
    for (const [px, py] of f.predators) disc(ctx, canvas, px, py, w.predator_radius, c.predator);
  }
  for (const e of f.events) {
    if (e.kind === "action") continue;
    const [px, py] = toPixel(canvas, e.x, e.y);
    ctx.beginPath(); ctx.arc(px, py, 2.2 * w.robot_radius * pxPerM, 0, 2 * Math.PI);
    ctx.strokeStyle = c[e.kind] || c.text; ctx.lineWidth = 2; ctx.stroke();
  }
  disc(ctx, canvas, x, y, w.robot_radius, c.robot);
  line(ctx, canvas, [[x + 0.45 * w.robot_radius * Math.cos(h), y + 0.45 * w.robot_radius * Math.sin(h)],
                     [x + w.robot_radius * Math.cos(h), y + w.robot_radius * Math.sin(h)]], c.heading, Math.max(1, 0.12 * pxPerM));
  const markers = offscreen(canvas, { ...f, predators: layers.creatures ? f.predators : [] });
  for (const [kind, mx, my, angle, beyond] of markers) {  // what is out of the picture, and where
    const [px, py] = toPixel(canvas, mx, my), tip = 10;
    ctx.beginPath();  // a triangle pointing at it (canvas y grows downwards)
    for (const da of [0, 2.5, -2.5]) ctx.lineTo(px + tip * Math.cos(angle + da), py - tip * Math.sin(angle + da));
    ctx.closePath(); ctx.fillStyle = c[kind]; ctx.fill();
    ctx.font = "11px sans-serif"; ctx.textAlign = "center"; ctx.textBaseline = "middle";
    ctx.fillText(`${beyond.toFixed(0)} m`, px - 2.4 * tip * Math.cos(angle), py + 2.4 * tip * Math.sin(angle));
  }
  ctx.textAlign = "start"; ctx.textBaseline = "alphabetic";
  canvas.dataset.offscreen = markers.map((m) => m[0]).join(",");
  ctx.fillStyle = c.text; ctx.font = "13px monospace";
  ctx.fillText(`t = ${f.t.toFixed(2)} s   reward ${f.accumulated.toFixed(3)}`, 8, 18);
}

// The camera's controls: buttons, the wheel to zoom (about the pointer), a drag to pan.
function setCamera(mode) {
  if (mode === "free" && camera.mode !== "free") {  // keep what is shown: the free camera starts there
    const [cx, cy, hx, hy] = viewBox($("world"));
    Object.assign(camera, { cx, cy, zoom: (hello.world.region_half_size + VIEW_MARGIN) / Math.min(hx, hy) });
  }
  camera.mode = mode;
  if (mode !== "free" && mode !== "follow") camera.zoom = 1;
  for (const name of ["fit", "follow", "region"]) $(`camera-${name}`).classList.toggle("on", camera.mode === name);
  if (last) drawWorld(last);
}

function zoomBy(factor, px, py) {
  const canvas = $("world");
  const [cx, cy, hx, hy] = viewBox(canvas);
  if (camera.mode !== "follow") setCamera("free");
  const zoom = Math.min(ZOOM_MAX, Math.max(ZOOM_MIN, camera.zoom * factor));
  if (camera.mode === "free" && px !== undefined) {  // the point under the pointer stays under it
    const wx = cx - hx + px / canvas.width * 2 * hx, wy = cy + hy - py / canvas.height * 2 * hy, k = camera.zoom / zoom;
    camera.cx = wx + (camera.cx - wx) * k; camera.cy = wy + (camera.cy - wy) * k;
  }
  camera.zoom = zoom;
  if (last) drawWorld(last);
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

function drawScale(lo, hi) {  // the heatmap's colour scale: the tick's lowest value to its highest
  const canvas = $("heat-scale"), ctx = canvas.getContext("2d"), W = canvas.width, bar = 8;
  ctx.clearRect(0, 0, W, canvas.height);
  for (let px = 0; px < W; px++) { ctx.fillStyle = heat(px / (W - 1)); ctx.fillRect(px, 0, 1, bar); }
  ctx.fillStyle = "#444"; ctx.font = "11px sans-serif"; ctx.textBaseline = "top";
  const known = lo !== null && Number.isFinite(lo);
  ctx.textAlign = "left"; ctx.fillText(known ? lo.toPrecision(3) : "–", 0, bar + 2);
  ctx.textAlign = "right"; ctx.fillText(known ? hi.toPrecision(3) : "–", W, bar + 2);
  ctx.textAlign = "center"; ctx.fillText("region value this tick [reward]", W / 2, bar + 2);
  ctx.textAlign = "start"; ctx.textBaseline = "alphabetic";
  Object.assign(canvas.dataset, { lo: known ? lo : "", hi: known ? hi : "" });
}

function drawHeatmap(f) {
  const canvas = $("heatmap"), ctx = canvas.getContext("2d");
  const cw = canvas.width / hello.grid.p2_bands, ch = canvas.height / hello.grid.p1_bands;
  ctx.fillStyle = "#ddd"; ctx.fillRect(0, 0, canvas.width, canvas.height);
  if (!layers.heatmap) {  // the learning layer alone: the regions on grey
    ctx.strokeStyle = "#fff"; ctx.lineWidth = 1;
    for (let i = 1; i < hello.grid.p2_bands; i++) ctx.strokeRect(i * cw, -1, 0, canvas.height + 2);
    for (let i = 1; i < hello.grid.p1_bands; i++) ctx.strokeRect(-1, i * ch, canvas.width + 2, 0);
    return;
  }
  if (!f.regions) { drawScale(null, null); return; }
  const known = f.regions.filter((v) => v !== null);
  const lo = known.length ? Math.min(...known) : null, hi = known.length ? Math.max(...known) : null;
  drawScale(lo, hi);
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

// The learning layer, over the heatmap: each region's sample count (the fewest of its schemas':
// they learn from the same actions), bold once it reaches min_samples (its schemas predict with
// their own fit), and a bar per modality, its recent prediction error; each modality on its own
// scale (its highest on the grid: full height), since their percepts have different units and ranges.
function drawLearning(f) {
  const canvas = $("heatmap"), ctx = canvas.getContext("2d"), g = hello.grid, L = f.learning;
  const cw = canvas.width / g.p2_bands, ch = canvas.height / g.p1_bands, n = g.p1_bands * g.p2_bands;
  const names = L ? L.modalities : hello.modalities, counts = [];
  const scales = names.map((_, i) => (L ? Math.max(0, ...L.error[i].filter((e) => e !== null)) : 0));
  const text = cw >= 24 && ch >= 24;  // a finer grid's cells show the bars only
  const bw = (cw - 6) / names.length;
  for (let r = 0; r < n; r++) {
    const [col, row] = cellOf(r), x = col * cw, y = row * ch;
    const count = L ? Math.min(...L.samples.map((samples) => samples[r])) : 0;
    counts.push(count);
    if (L) {
      names.forEach((name, i) => {
        const e = L.error[i][r];
        if (e === null) return;
        const h = Math.max(1, (scales[i] > 0 ? e / scales[i] : 0) * 0.5 * ch);
        ctx.fillStyle = modalityColour(name); ctx.fillRect(x + 3 + i * bw, y + ch - 3 - h, bw - 1, h);
        ctx.strokeStyle = "#000"; ctx.lineWidth = 0.5; ctx.strokeRect(x + 3 + i * bw, y + ch - 3 - h, bw - 1, h);
      });
    }
    if (text) {
      ctx.font = `${count >= hello.learning.min_samples ? "bold " : ""}11px sans-serif`;
      ctx.textAlign = "left"; ctx.textBaseline = "top"; ctx.lineJoin = "round";
      ctx.lineWidth = 3; ctx.strokeStyle = "#000"; ctx.strokeText(String(count), x + 4, y + 3);
      ctx.fillStyle = "#fff"; ctx.fillText(String(count), x + 4, y + 3);
    }
  }
  ctx.textAlign = "start"; ctx.textBaseline = "alphabetic";
  Object.assign(canvas.dataset, { samples: counts.join(","), errorScales: scales.join(",") });
  const full = names.map((name, i) => `${name} ${scales[i] ? scales[i].toPrecision(3) : "–"}`).join(" · ");
  $("learning-note").textContent = `learning (${hello.learning.mode}): each region's samples (bold: ≥ ${hello.learning.min_samples}, ` +
    `its own fit); bars: recent prediction RMSE per modality [percept units], full height: ${full}`;
}

function showCompetitionBoxes() {  // the grid's canvas shows while either of its layers does
  $("heatmap-box").classList.toggle("hidden", !(layers.heatmap || learningShown()));
  $("heat-scale").classList.toggle("hidden", !layers.heatmap);
  $("learning-note").classList.toggle("hidden", !learningShown());
}

function drawCompetition(f) {
  if (!layers.heatmap && !learningShown()) return;
  drawHeatmap(f);
  if (learningShown()) drawLearning(f);
}

function drawExecuting(f) {
  const e = f.executing;
  $("executing").textContent = e ? `executing #${e.action}: region ${e.region}, p = (${e.p[0].toFixed(3)}, ${e.p[1].toFixed(3)}), value ${e.value.toFixed(4)}, DMP ${(100 * e.progress).toFixed(0)} %` : "idle";
  $("executing").dataset.region = e ? e.region : -1;
  $("progress").style.width = `${e ? 100 * e.progress : 0}%`;
}

// -- rewards ---------------------------------------------------------------------------------

function niceStep(span, most) {  // a round step giving at most `most` ticks over `span`
  for (const step of [0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 30, 60, 120, 300, 600, 1200, 3600]) if (span / step <= most) return step;
  return span / most;
}

function drawRewards(f) {
  if (hello.mode === "live" && (!curve.length || f.t > curve[curve.length - 1][0])) {
    curve.push([f.t, f.accumulated, ...f.rewards]);
    if (curve.length > 6000) curve.splice(0, curve.length - 6000);
  }
  const canvas = $("rewards"), ctx = canvas.getContext("2d"), W = canvas.width, H = canvas.height;
  ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, W, H);
  if (!curve.length) return;
  // Two panels, each under its own title strip, and a shared time axis at the bottom: no label on a curve.
  const left = 46, right = 8, title = 13, bottom = 20, gap = 6;
  const panel = (H - bottom - 2 * title - gap) / 2;
  const top1 = title, top2 = title + panel + gap + title;
  const t0 = curve[0][0], t1 = Math.max(curve[curve.length - 1][0], t0 + 1);
  const acc = curve.map((p) => p[1]), accLo = Math.min(0, ...acc), accHi = Math.max(0.001, ...acc);
  const modal = curve.flatMap((p) => p.slice(2)), modLo = Math.min(-1, ...modal), modHi = Math.max(1, ...modal);
  const X = (t) => left + (t - t0) / (t1 - t0) * (W - left - right);
  const Y = (v, lo, hi, top) => top + panel - (v - lo) / (hi - lo || 1) * panel;
  ctx.font = "11px sans-serif"; ctx.fillStyle = "#555"; ctx.strokeStyle = "#e4e4e4"; ctx.lineWidth = 1;
  const step = niceStep(t1 - t0, 6), ticks = [];
  for (let t = Math.ceil(t0 / step) * step; t <= t1 + 1e-9; t += step) ticks.push(t);
  ctx.textAlign = "center";
  for (const t of ticks) {  // the time axis: gridlines through both panels, labels under them
    ctx.beginPath(); ctx.moveTo(X(t), top1); ctx.lineTo(X(t), top2 + panel); ctx.stroke();
    ctx.fillText(`${Number(t.toFixed(1))}`, X(t), H - bottom + 12);
  }
  ctx.textAlign = "right"; ctx.fillText("t [s]", W - right, H - 2);
  const axis = (lo, hi, top, labels) => {  // a panel's frame and its value labels, left of it
    ctx.strokeStyle = "#bbb"; ctx.strokeRect(left, top, W - left - right, panel);
    ctx.textAlign = "right"; ctx.textBaseline = "middle"; ctx.fillStyle = "#555";
    for (const v of labels) ctx.fillText(v.toFixed(Math.abs(v) < 10 ? 2 : 0), left - 4, Y(v, lo, hi, top));
    if (lo < 0 && hi > 0) { ctx.strokeStyle = "#ddd"; ctx.beginPath(); ctx.moveTo(left, Y(0, lo, hi, top)); ctx.lineTo(W - right, Y(0, lo, hi, top)); ctx.stroke(); }
    ctx.textBaseline = "alphabetic";
  };
  axis(accLo, accHi, top1, [accLo, accHi]);
  axis(modLo, modHi, top2, [...new Set([modLo, -1, 0, 1, modHi])]);
  const series = (k, colour, lo, hi, top) => {
    ctx.save(); ctx.beginPath(); ctx.rect(left, top, W - left - right, panel); ctx.clip();  // inside its panel
    ctx.beginPath();
    curve.forEach((p, i) => { const yy = Y(p[k], lo, hi, top); i ? ctx.lineTo(X(p[0]), yy) : ctx.moveTo(X(p[0]), yy); });
    ctx.strokeStyle = colour; ctx.lineWidth = 1.2; ctx.stroke();
    ctx.restore();
  };
  series(1, "#222", accLo, accHi, top1);
  // the modal rewards, one per modality, in the modalities' order
  hello.modalities.forEach((name, i) => series(2 + i, modalityColour(name), modLo, modHi, top2));
  ctx.strokeStyle = "#1f5fbf"; ctx.lineWidth = 1; ctx.beginPath(); ctx.moveTo(X(f.t), top1); ctx.lineTo(X(f.t), top2 + panel); ctx.stroke();
  ctx.textAlign = "left"; ctx.fillStyle = "#555";
  ctx.fillText("accumulated reward [reward·s]", left, top1 - 3);
  ctx.fillText(`modal rewards now: ${hello.modalities.join(" · ")}`, left, top2 - 3);
  Object.assign(canvas.dataset, { t0, t1, ticks: ticks.join(",") });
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
  drawWorld(f); drawCompetition(f); drawExecuting(f); drawRewards(f); drawLog(f);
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
for (const name of ["fit", "follow", "region"]) $(`camera-${name}`).onclick = () => setCamera(name);
$("zoom-in").onclick = () => zoomBy(ZOOM_STEP);
$("zoom-out").onclick = () => zoomBy(1 / ZOOM_STEP);
$("world").addEventListener("wheel", (event) => {
  event.preventDefault();
  const r = $("world").getBoundingClientRect();
  zoomBy(event.deltaY < 0 ? ZOOM_STEP : 1 / ZOOM_STEP, event.clientX - r.left, event.clientY - r.top);
}, { passive: false });
let dragging = null;  // a drag pans: the world point under the pointer stays under it
$("world").addEventListener("mousedown", (event) => { if (hello) { setCamera("free"); dragging = [event.clientX, event.clientY]; } });
window.addEventListener("mouseup", () => { dragging = null; });
window.addEventListener("mousemove", (event) => {
  if (!dragging || !last) return;
  const canvas = $("world"), hx = viewBox(canvas)[2], perPixel = 2 * hx / canvas.width;
  camera.cx -= (event.clientX - dragging[0]) * perPixel; camera.cy += (event.clientY - dragging[1]) * perPixel;
  dragging = [event.clientX, event.clientY];
  drawWorld(last);
});
for (const name of Object.keys(layers)) {
  $(`layer-${name}`).onchange = () => {
    layers[name] = $(`layer-${name}`).checked;
    showCompetitionBoxes();
    if (last) { drawWorld(last); drawCompetition(last); }
  };
}
setCamera(camera.mode);
connect();
