// forestnav serve: the planning page. Plain script, no build step; it talks to /api/*.
//
// Cells are (x, y): x = column, y = row from the top. The canvas box is exactly the
// map at one uniform scale, so cell (x, y) lies at ((x + 0.5) / W, (y + 0.5) / H) of it.
"use strict";

const $ = (id) => document.getElementById(id);
// the first colour is the chosen planner's; the grid path and the pruned polyline have their own
// one colour per planner (the chosen one first): as many as the registry has, none the grid
// path's orange or the pruned polyline's grey
const PALETTE = ["#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf",
  "#bcbd22", "#393b79", "#aec7e8", "#98df8a", "#ff9896"];
const STAGES = {
  raw: { color: "#ff7f0e", width: 1.2, dash: [5, 4], label: "grid path (search)" },
  pruned: { color: "#4d4d4d", width: 1.2, dash: [], dots: true, label: "pruned polyline" },
  smoothed: { color: null, width: 2.6, dash: [], label: "smoothed curve" },
};
const VALIDITY = ["clearance_m", "corner_cutting"];
// the mission's legs, waypoint to waypoint: thin magenta dashes, the path shown beneath
const MISSION = { color: "#d000d0", under: "#ffffff", width: 1.6, dash: [6, 5], label: "mission legs" };

const state = {
  map: null, planners: {}, mission: null, W: 0, H: 0,
  masks: {}, margin: null, marginKey: "", distance: null,
  start: null, goal: null, results: [], seq: 0, base: null, compare: new Set(),
  expanded: null, // { key, count, image }: the chosen planner's expanded cells
  view: { z: 1, ox: 0, oy: 0 }, // zoom z and the canvas pixel at the top-left corner
};

// ------------------------------------------------------------------ requests
async function request(path, body) {
  const init = body === undefined ? {} : {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
  };
  const r = await fetch(path, init);
  if (!r.ok) {
    let message = `${r.status} ${r.statusText}`, field = null;
    try { const e = await r.json(); message = e.error || message; field = e.field || null; } catch (_) { /* not JSON */ }
    const err = new Error(message);
    err.field = field;
    throw err;
  }
  return r;
}
const getJSON = async (path, body) => (await request(path, body)).json();

function unpack(b64, n) {
  const out = new Uint8Array(n);
  if (!b64) return out;
  const bin = atob(b64);
  for (let i = 0; i < n; i++) out[i] = (bin.charCodeAt(i >> 3) >> (7 - (i & 7))) & 1;
  return out;
}

function showError(text) { $("error").textContent = text || ""; }
function hint(text) { $("hint").textContent = text; }

// ---------------------------------------------------------------- the base image
function heat(t) { // a viridis-like ramp, t in [0, 1]
  const stops = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  const u = Math.min(Math.max(t, 0), 1) * (stops.length - 1);
  const i = Math.min(Math.floor(u), stops.length - 2), f = u - i;
  return stops[i].map((a, k) => Math.round(a + (stops[i + 1][k] - a) * f));
}

function on(id) { return $(id).checked; }

function buildBase() {
  const { W, H, masks } = state;
  const img = new ImageData(W, H);
  const px = img.data;
  const dist = on("layer-distance") && state.distance;
  const margin = on("layer-margin") && state.margin;
  for (let i = 0; i < W * H; i++) {
    let c = [255, 255, 255];
    if (dist) c = heat(dist.values[i] / 255);
    if (margin && margin[i]) c = dist ? [c[0] * 0.5 + 122, c[1] * 0.5 + 90, c[2] * 0.5 + 40] : [246, 196, 140];
    if (on("layer-obstacles") && masks.occupancy[i]) c = masks.obstacles && !masks.obstacles[i] ? [125, 138, 130] : [31, 42, 36];
    if (on("layer-unknown") && masks.unknown[i]) c = [178, 184, 198];
    px[4 * i] = c[0]; px[4 * i + 1] = c[1]; px[4 * i + 2] = c[2]; px[4 * i + 3] = 255;
  }
  const off = document.createElement("canvas");
  off.width = W; off.height = H;
  off.getContext("2d").putImageData(img, 0, 0);
  state.base = off;
}

// ---------------------------------------------------------------------- drawing
function layout() {
  const view = $("view"), canvas = $("map");
  const pad = view.clientWidth < 500 ? 8 : 20; // narrow screens: every pixel for the map
  const s = Math.min((view.clientWidth - pad) / state.W, (view.clientHeight - pad) / state.H);
  canvas.style.width = `${state.W * s}px`;
  canvas.style.height = `${state.H * s}px`;
  const dpr = window.devicePixelRatio || 1;
  canvas.width = Math.max(1, Math.round(state.W * s * dpr));
  canvas.height = Math.max(1, Math.round(state.H * s * dpr));
  draw();
}

function polyline(ctx, pts, style, sx, sy) {
  if (!pts || pts.length === 0) return;
  ctx.strokeStyle = style.color; ctx.lineWidth = style.width * (window.devicePixelRatio || 1);
  ctx.setLineDash(style.dash || []); ctx.lineJoin = "round"; ctx.lineCap = "round";
  ctx.beginPath();
  pts.forEach(([x, y], i) => (i ? ctx.lineTo : ctx.moveTo).call(ctx, (x + 0.5) * sx, (y + 0.5) * sy));
  ctx.stroke();
  ctx.setLineDash([]);
  if (style.dots) {
    ctx.fillStyle = style.color;
    for (const [x, y] of pts) { ctx.beginPath(); ctx.arc((x + 0.5) * sx, (y + 0.5) * sy, 2.5, 0, 7); ctx.fill(); }
  }
}

function marker(ctx, cell, color, sx, sy, star) {
  const x = (cell[0] + 0.5) * sx, y = (cell[1] + 0.5) * sy, r = 7 * (window.devicePixelRatio || 1);
  ctx.fillStyle = color; ctx.strokeStyle = "#000"; ctx.lineWidth = 1;
  ctx.beginPath();
  if (star) {
    for (let k = 0; k < 10; k++) {
      const a = -Math.PI / 2 + k * Math.PI / 5, rr = k % 2 ? r * 0.45 : r * 1.2;
      ctx.lineTo(x + rr * Math.cos(a), y + rr * Math.sin(a));
    }
    ctx.closePath();
  } else ctx.arc(x, y, r * 0.8, 0, 7);
  ctx.fill(); ctx.stroke();
}

function draw() {
  const canvas = $("map"), ctx = canvas.getContext("2d");
  if (!state.base) return;
  const sx = canvas.width / state.W, sy = canvas.height / state.H;
  const v = state.view;
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  ctx.setTransform(v.z, 0, 0, v.z, -v.ox * v.z, -v.oy * v.z);
  canvas.dataset.zoom = String(v.z);
  ctx.imageSmoothingEnabled = false;
  ctx.drawImage(state.base, 0, 0, canvas.width, canvas.height);
  const ex = state.expanded;
  if (on("layer-expanded") && ex && ex.image && ex.key === queryKey()) {
    ctx.drawImage(ex.image, 0, 0, canvas.width, canvas.height);
  }
  // the chosen planner's stages, its final path, then the baselines thinner on top
  const main = state.results.find((r) => r.main && r.doc && r.doc.path.length);
  if (main) {
    const stages = main.doc.stages || { raw: main.doc.path };
    const last = Object.keys(stages).pop();
    for (const name of ["raw", "pruned", "smoothed"]) {
      if (!stages[name] || !on(`layer-${name}`)) continue;
      const style = name === last
        ? { ...STAGES[name], color: main.color, width: 3.4, dash: [] }
        : { ...STAGES[name], color: STAGES[name].color || main.color };
      polyline(ctx, stages[name], style, sx, sy);
    }
  }
  for (const r of state.results) {
    if (!r.main && r.doc && r.doc.path.length) polyline(ctx, r.doc.path, { color: r.color, width: 1.8, dash: [] }, sx, sy);
  }
  // the legs the mission flies, once its preview is of the query and options shown
  const route = state.missionRoute;
  if (on("layer-mission") && route && route.key === missionKey()) {
    polyline(ctx, route.cells, MISSION, sx, sy);
    const s = 2.5 * (window.devicePixelRatio || 1);
    ctx.fillStyle = MISSION.color; ctx.strokeStyle = MISSION.under; ctx.lineWidth = 1;
    for (const [x, y] of route.cells) {
      ctx.fillRect((x + 0.5) * sx - s, (y + 0.5) * sy - s, 2 * s, 2 * s);
      ctx.strokeRect((x + 0.5) * sx - s, (y + 0.5) * sy - s, 2 * s, 2 * s);
    }
  }
  if (state.start) marker(ctx, state.start, "#32cd32", sx, sy, false);
  if (state.goal) marker(ctx, state.goal, "#e8262b", sx, sy, true);
}

// ---------------------------------------------------------------- parameter forms
function rangeText(p) {
  if (p.min === null && p.max === null) return "";
  const lo = p.min === null ? "-inf" : p.min, hi = p.max === null ? "inf" : p.max;
  return `${p.min_open || p.min === null ? "(" : "["}${lo}, ${hi}${p.max_open || p.max === null ? ")" : "]"}`;
}

// "max_lateral_accel_mps2" -> "Max lateral accel": the unit is shown beside the field
const UNIT_SUFFIXES = ["_mps2", "_mps", "_deg", "_m", "_s"];
function prettyName(name) {
  let base = name;
  for (const s of UNIT_SUFFIXES) {
    if (base.endsWith(s) && base.length > s.length) { base = base.slice(0, -s.length); break; }
  }
  base = base.replace(/_/g, " ").replace(/\b(uav|wpnav|rrt|apf)\b/g, (w) => w.toUpperCase());
  return base.charAt(0).toUpperCase() + base.slice(1);
}

function field(name, p, value) {
  const row = document.createElement("div");
  row.className = "row";
  const label = document.createElement("label");
  label.textContent = prettyName(name);
  label.dataset.name = name;
  const code = document.createElement("code");
  code.className = "libname";
  code.textContent = name;  // the name the CLI's --set and the Python API take
  if (label.textContent.toLowerCase() !== name) label.append(" ", code);
  label.title = `${name}: ${p.doc || ""}`;
  let input;
  if (p.choices) {
    input = document.createElement("select");
    p.choices.forEach((c, i) => {
      const o = new Option(String(c), String(i));
      o.selected = JSON.stringify(c) === JSON.stringify(value);
      input.add(o);
    });
    input.dataset.choices = JSON.stringify(p.choices);
  } else if (p.type === "bool") {
    input = document.createElement("input");
    input.type = "checkbox"; input.checked = !!value;
  } else if (/^(float|int)/.test(p.type)) {
    input = document.createElement("input");
    input.type = "number"; input.step = p.type.startsWith("int") ? "1" : "any";
    if (p.min !== null) input.min = p.min;
    if (p.max !== null) input.max = p.max;
    input.value = value === null ? "" : value;
    if (p.type.endsWith("None")) input.placeholder = "none";
  } else {
    input = document.createElement("input");
    input.type = "text"; input.value = value === null ? "" : value;
    input.placeholder = "none";
  }
  input.name = name; input.id = `${name}-input`; input.title = p.doc || "";
  input.dataset.type = p.type; input.dataset.default = JSON.stringify(p.default);
  label.htmlFor = input.id;
  const cell = document.createElement("span");
  cell.append(input);
  const unit = document.createElement("span");
  unit.className = "unit";
  unit.textContent = ` ${p.unit || ""} ${rangeText(p)}`;
  cell.append(unit);
  row.append(label, cell);
  return row;
}

function readForm(form) { // only the values that differ from the defaults
  const out = {};
  for (const el of form.elements) {
    if (!el.name) continue;
    let v;
    if (el.dataset.choices) v = JSON.parse(el.dataset.choices)[Number(el.value)];
    else if (el.type === "checkbox") v = el.checked;
    else if (el.type === "number") v = el.value === "" ? null : Number(el.value);
    else v = el.value === "" ? null : el.value;
    if (JSON.stringify(v) !== el.dataset.default) out[el.name] = v;
  }
  return out;
}

function buildParams() {
  const form = $("params"), name = $("planner").value, spec = state.planners[name];
  const keep = readForm(form); // validity settings carry over to the next planner
  form.innerHTML = "";
  for (const [p, info] of Object.entries(spec.parameters)) {
    let value = VALIDITY.includes(p) && p in keep ? keep[p] : info.default;
    // the page starts with the margin a mission keeps: the vehicle's radius plus its margin
    if (p === "clearance_m" && !(p in keep) && !state.started) value = state.mission.default_clearance_m;
    form.append(field(p, info, value));
  }
  state.started = true;
  $("summary").textContent = spec.summary;
}

function buildMission() {
  const form = $("mission-options");
  for (const [name, info] of Object.entries(state.mission.options)) {
    form.append(field(name, info, info.default));
  }
  for (const fmt of state.mission.formats) {
    const b = document.createElement("button");
    b.type = "button"; b.textContent = fmt; b.dataset.format = fmt;
    b.title = `download the mission of the shown path as ${fmt}`;
    b.addEventListener("click", () => download(fmt));
    $("downloads").append(b);
  }
}

function buildCompare() {
  const box = $("compare");
  box.innerHTML = "";
  for (const name of Object.keys(state.planners)) {
    if (name === $("planner").value) continue;
    const label = document.createElement("label");
    const cb = document.createElement("input");
    cb.type = "checkbox"; cb.value = name; cb.id = `compare-${name}`;
    cb.checked = state.compare.has(name);
    cb.addEventListener("change", () => {
      cb.checked ? state.compare.add(name) : state.compare.delete(name);
      planAll();
    });
    label.append(cb, ` ${name}`);
    box.append(label);
  }
}

function markInvalid(fieldName, message) {
  for (const el of document.querySelectorAll("form .invalid")) el.classList.remove("invalid");
  for (const el of document.querySelectorAll("form .field-error")) el.remove();
  const el = fieldName && document.querySelector(`#params [name="${fieldName}"], #mission-options [name="${fieldName}"]`);
  if (!el) return;
  el.classList.add("invalid");
  // the server's one line beside the field it names (the form may be folded: open it)
  const box = el.closest("details");
  if (box) box.open = true;
  if (message) {
    const note = document.createElement("div");
    note.className = "field-error"; note.setAttribute("role", "alert"); note.textContent = message;
    (el.closest(".row") || el).after(note);
  }
}

// ---------------------------------------------------------------------- planning
function validity(params) {
  const out = {};
  for (const k of VALIDITY) if (k in params) out[k] = params[k];
  return out;
}

async function refreshMargin(params) {
  const v = validity(params);
  const key = JSON.stringify(v);
  if (key === state.marginKey) return;
  const q = new URLSearchParams(Object.entries(v).map(([k, x]) => [k, String(x)]));
  try {
    const doc = await getJSON(`/api/margin?${q}`);
    state.margin = unpack(doc.margin, state.W * state.H);
    state.marginKey = key;
    buildBase();
  } catch (err) { /* the plan request reports the bad value */ }
}

function queryKey() {
  return JSON.stringify([state.start, state.goal, $("planner").value, readForm($("params"))]);
}

// a mission depends on the query and on its own options
function missionKey() { return JSON.stringify([queryKey(), readForm($("mission-options"))]); }

// true when two paths (cells) are the same points
function samePath(a, b) {
  if (!a || !b || a.length !== b.length) return false;
  return a.every((p, i) => p.length === b[i].length && p.every((v, k) => Math.abs(v - b[i][k]) < 1e-6));
}

async function refreshExpanded() {
  // the chosen planner's expanded cells, fetched when the layer is on and the query is new
  const main = $("planner").value, spec = state.planners[main];
  if (!on("layer-expanded") || !state.start || !state.goal || !spec) return;
  const key = queryKey();
  if (state.expanded && state.expanded.key === key) return;
  const box = $("metrics");
  if (!spec.records_expanded) {
    state.expanded = { key, count: null, image: null };
    box.dataset.expanded = "";
    hint(`${main} records no expanded cells (the A* family and its presets do)`);
    draw();
    return;
  }
  const body = { start: state.start, goal: state.goal, planner: main, params: readForm($("params")) };
  try {
    const doc = await getJSON("/api/expanded", body);
    if (key !== queryKey()) return; // a newer query meanwhile
    const mask = unpack(doc.mask, state.W * state.H);
    const img = new ImageData(state.W, state.H);
    for (let i = 0; i < mask.length; i++) {
      if (!mask[i]) continue;
      img.data[4 * i] = 255; img.data[4 * i + 1] = 200; img.data[4 * i + 2] = 0; img.data[4 * i + 3] = 150;
    }
    const off = document.createElement("canvas");
    off.width = state.W; off.height = state.H;
    off.getContext("2d").putImageData(img, 0, 0);
    state.expanded = { key, count: doc.expanded, image: off };
    box.dataset.expanded = String(doc.expanded);
  } catch (err) {
    state.expanded = { key, count: null, image: null };
    box.dataset.expanded = "";
    showError(`expanded nodes: ${err.message}`);
  }
  draw();
}

async function planAll() {
  if (!state.start || !state.goal) return;
  const seq = ++state.seq;
  const main = $("planner").value, params = readForm($("params"));
  const names = [main, ...Object.keys(state.planners).filter((n) => n !== main && state.compare.has(n))];
  hint("planning ...");
  // one after the other, so that no plan's wall time includes another's
  const answers = [];
  for (const [i, name] of names.entries()) {
    const body = { start: state.start, goal: state.goal, planner: name, params: i ? validity(params) : params };
    const others = Object.keys(state.planners).filter((n) => n !== main); // a colour each
    const color = i ? PALETTE[1 + (others.indexOf(name) % (PALETTE.length - 1))] : PALETTE[0];
    try { answers.push({ name, color, main: i === 0, doc: await getJSON("/api/plan", body) }); }
    catch (err) { answers.push({ name, color, main: i === 0, error: err }); }
    if (seq !== state.seq) return;
  }
  if (seq !== state.seq) return; // a newer query was started meanwhile
  const first = answers[0];
  markInvalid(first.error && first.error.field, first.error && first.error.message);
  showError(answers.filter((a) => a.error).map((a) => `${a.name}: ${a.error.message}`).join("\n"));
  if (!first.error) await refreshMargin(params);
  if (seq !== state.seq) return;
  state.results = answers;
  draw();
  showMetrics();
  hint(first.doc ? `${main}: ${first.doc.status}. Click to set a new start.` : "bad request; see below");
  refreshExpanded();
  refreshMission();
}

function fmt(v, digits) { return v === null || v === undefined ? "-" : Number(v).toFixed(digits); }

function showMetrics() {
  const box = $("metrics"), first = state.results[0];
  if (first && first.doc) {
    box.dataset.status = first.doc.status;
    box.dataset.planner = first.name;
    box.dataset.length = "length" in first.doc.metrics ? String(first.doc.metrics.length) : "";
  } else {
    for (const k of ["status", "planner", "length"]) delete box.dataset[k];
  }
  box.dataset.seq = String(state.seq); // tests wait for a new answer by this count
  const head = ["planner", "status", "length (m)", "turning (deg)", "turns", "nodes", "time (ms)", "min clear. (m)"];
  const rows = state.results.filter((r) => r.doc).map((r) => {
    const m = r.doc.metrics;
    return [r.name, r.doc.status, fmt(m.length_m, 2), fmt(m.total_turning_angle_deg, 1), m.turning_points ?? "-",
      m.nodes_expanded ?? "-", fmt(m.time_s * 1e3, 2), fmt(m.min_clearance_m, 3)];
  });
  const table = document.createElement("table");
  table.innerHTML = `<thead><tr>${head.map((h) => `<th>${h}</th>`).join("")}</tr></thead>`;
  const body = table.createTBody();
  state.results.filter((r) => r.doc).forEach((r, i) => {
    const tr = body.insertRow();
    if (r.main) tr.className = "main";
    rows[i].forEach((v, k) => {
      const td = tr.insertCell();
      td.textContent = String(v);
      if (k === 0) td.style.color = r.color;
    });
  });
  box.replaceChildren(table);
  const failed = first && first.doc && first.doc.message;
  if (failed) {
    const p = document.createElement("p");
    p.className = "doc"; p.textContent = first.doc.message;
    box.append(p);
  }
  showLegend();
}

function showLegend() {
  const ul = $("legend");
  ul.innerHTML = "";
  const item = (color, text, dash) => {
    const li = document.createElement("li");
    const sw = document.createElement("span");
    sw.className = "swatch";
    sw.style.background = dash ? `repeating-linear-gradient(90deg, ${color} 0 5px, transparent 5px 9px)` : color;
    li.append(sw, text);
    ul.append(li);
  };
  for (const r of state.results) if (r.doc && r.doc.path.length) item(r.color, r.name);
  if (state.missionRoute && on("layer-mission")) item(MISSION.color, MISSION.label, true);
  const main = state.results[0];
  if (main && main.doc && main.doc.stages) {
    if (main.doc.stages.raw) item(STAGES.raw.color, "grid path (search)", true);
    if (main.doc.stages.smoothed && main.doc.stages.pruned) item(STAGES.pruned.color, "pruned polyline");
  }
}

// ---------------------------------------------------------------------- missions
async function download(format) {
  const main = state.results[0];
  if (!main || !main.doc || main.doc.status !== "success") { showError("plan a path first"); return; }
  const body = {
    start: state.start, goal: state.goal, planner: main.name, params: readForm($("params")),
    format, options: readForm($("mission-options")),
  };
  try {
    const r = await request("/api/mission", body);
    const name = (/filename="([^"]+)"/.exec(r.headers.get("content-disposition") || "") || [])[1] || `mission${format}`;
    const a = document.createElement("a");
    a.href = URL.createObjectURL(await r.blob());
    a.download = name;
    document.body.append(a); a.click(); a.remove();
    showError("");
    markInvalid(null);
  } catch (err) { showError(`mission: ${err.message}`); markInvalid(err.field, err.message); }
}

// the mission of the shown path: summary lines, the altitude profile and the waypoint list
async function refreshMission() {
  const box = $("mission-preview"), main = state.results[0];
  const seq = state.seq;
  const clear = (text) => {
    box.dataset.seq = String(seq);
    box.dataset.waypoints = "0";
    box.innerHTML = `<p class="doc"></p>`;
    box.firstChild.textContent = text;
    box.dataset.routeDiffers = "0";
    $("waypoints").replaceChildren();
    if (state.missionRoute) { state.missionRoute = null; draw(); showLegend(); }
    const c = $("profile"); c.getContext("2d").clearRect(0, 0, c.width, c.height);
  };
  if (!main || !main.doc || main.doc.status !== "success") { clear("No mission: plan a path first."); return; }
  const body = {
    start: state.start, goal: state.goal, planner: main.name, params: readForm($("params")),
    options: readForm($("mission-options")),
  };
  const key = missionKey();
  let doc;
  try { doc = await getJSON("/api/mission/preview", body); }
  catch (err) {
    if (seq !== state.seq) return;
    clear(`No mission: ${err.message}`);
    markInvalid(err.field, err.message);
    return;
  }
  if (seq !== state.seq) return;
  const s = doc.summary, f = s.flight || {}, safety = s.safety || {};
  const lines = [
    `${s.waypoints} waypoints (${s.mission_items} items), ${fmt(f.distance_m, 1)} m in ${fmt(f.time_s, 1)} s, ${fmt(f.energy_wh, 2)} Wh`,
    `altitude: ${(s.altitude && s.altitude.mode) || "-"}`,
    `safety: every leg and corner keeps ${fmt(s.clearance_margin_m, 2)} m (closest ${fmt(safety.min_clearance_cells_m ?? s.worst_leg_clearance_m, 3)} m to the obstacle cells)`,
  ];
  // the mission is planned on its own checker: round ground the export cannot use
  const differs = !samePath(doc.route, main.doc.path);
  if (differs) {
    const blocked = doc.ground_blocked && doc.ground_blocked.cells;
    lines.push(blocked
      ? `route: the mission goes round ${blocked} cells over ground the export cannot use, so it flies the dashed legs on the map, not the path shown`
      : "route: the mission was planned again and its route differs from the path shown; it flies the dashed legs on the map");
  }
  if (s.warnings && s.warnings.length) lines.push(...s.warnings.map((w) => `warning: ${w}`));
  box.replaceChildren(...lines.map((t) => { const p = document.createElement("p"); p.className = "line"; p.textContent = t; return p; }));
  box.dataset.seq = String(seq);
  box.dataset.waypoints = String(doc.waypoints.length);
  box.dataset.timeS = String(f.time_s);
  box.dataset.routeDiffers = differs ? "1" : "0";
  state.missionRoute = { key, cells: doc.waypoints.map((w) => w.cell) };
  draw(); showLegend();
  drawProfile(doc);
  const geo = doc.waypoints.length && "lat" in doc.waypoints[0];
  const head = ["#", geo ? "lat" : "X (m)", geo ? "lon" : "Y (m)", "alt (m)", "radius (m)"];
  const table = document.createElement("table");
  table.innerHTML = `<thead><tr>${head.map((h) => `<th>${h}</th>`).join("")}</tr></thead>`;
  const tb = table.createTBody();
  doc.waypoints.forEach((w, i) => {
    const tr = tb.insertRow();
    const cells = [i + 1, geo ? fmt(w.lat, 7) : fmt(w.world[0], 2), geo ? fmt(w.lon, 7) : fmt(w.world[1], 2),
      fmt(w.altitude_m, 2), fmt(w.acceptance_radius_m, 2)];
    for (const v of cells) tr.insertCell().textContent = String(v);
  });
  $("waypoints").replaceChildren(table);
}

function drawProfile(doc) {
  const c = $("profile"), ctx = c.getContext("2d");
  const dpr = window.devicePixelRatio || 1;
  c.width = Math.round(c.clientWidth * dpr) || c.width; c.height = Math.round(120 * dpr);
  ctx.clearRect(0, 0, c.width, c.height);
  // without a ground model: the flight height above take-off at each waypoint, ground at 0
  let dist, flight, ground;
  if (doc.profile) { dist = doc.profile.distance_m; flight = doc.profile.flight_m; ground = doc.profile.ground_m; }
  else {
    dist = [0];
    for (let i = 1; i < doc.waypoints.length; i++) {
      const a = doc.waypoints[i - 1].world, b = doc.waypoints[i].world;
      dist.push(dist[i - 1] + Math.hypot(b[0] - a[0], b[1] - a[1]));
    }
    flight = doc.waypoints.map((w) => w.altitude_m);
    ground = doc.waypoints.map(() => 0);
  }
  if (dist.length < 2) return;
  const lo = Math.min(...ground, ...flight), hi = Math.max(...ground, ...flight);
  const pad = 6 * dpr, span = Math.max(hi - lo, 1), dmax = Math.max(dist[dist.length - 1], 1e-9);
  const X = (d) => pad + (d / dmax) * (c.width - 2 * pad);
  const top = 16 * dpr; // the label's line
  const Y = (z) => c.height - pad - ((z - lo) / span) * (c.height - pad - top);
  const line = (zs, color, width) => {
    ctx.beginPath(); ctx.strokeStyle = color; ctx.lineWidth = width * dpr;
    zs.forEach((z, i) => (i ? ctx.lineTo(X(dist[i]), Y(z)) : ctx.moveTo(X(dist[i]), Y(z))));
    ctx.stroke();
  };
  line(ground, "#8c6d46", 1.5);
  line(flight, PALETTE[0], 2);
  ctx.fillStyle = "#44524a"; ctx.font = `${10 * dpr}px system-ui`;
  ctx.fillText(`${fmt(dmax, 0)} m, altitude ${fmt(lo, 1)}..${fmt(hi, 1)} m`, pad, 10 * dpr + pad / 2);
}

// ------------------------------------------------------------------ the pointer
function cellAt(ev) {
  const r = $("map").getBoundingClientRect(), v = state.view;
  // the screen point, then the map through the zoom: fractions of the map's width and height
  const fx = ((ev.clientX - r.left) / r.width) / v.z + v.ox / $("map").width;
  const fy = ((ev.clientY - r.top) / r.height) / v.z + v.oy / $("map").height;
  const clamp = (v, n) => Math.min(Math.max(v, 0), n - 1);
  return { cell: [clamp(Math.floor(fx * state.W), state.W), clamp(Math.floor(fy * state.H), state.H)], fx, fy };
}

function pointer(ev) {
  const { cell, fx, fy } = cellAt(ev), m = state.map;
  const X = m.origin[0] + fx * state.W * m.resolution, Y = m.origin[1] + (1 - fy) * state.H * m.resolution;
  let text = `cell ${cell[0]}, ${cell[1]} \u00b7 X ${X.toFixed(2)}, Y ${Y.toFixed(2)} (map units, m)`;
  const g = m.georef;
  if (g && g.lon) {
    const lon = g.lon[0] + g.lon[1] * X + g.lon[2] * Y, lat = g.lat[0] + g.lat[1] * X + g.lat[2] * Y;
    text += ` \u00b7 lat ${lat.toFixed(7)}, lon ${lon.toFixed(7)}`;
  }
  $("pointer").textContent = text;
}

function click(ev) {
  if (state.dragged) { state.dragged = false; return; } // the end of a drag, not a click
  const { cell } = cellAt(ev);
  if (!state.start || state.goal) {
    state.start = cell; state.goal = null; state.results = [];
    hint("start set; click the goal");
    showQuery();
    draw();
    return;
  }
  state.goal = cell;
  showQuery();
  planAll();
}

// dragging the start or the goal marker moves it; the plan follows on release
function nearMarker(ev) {
  const r = $("map").getBoundingClientRect(), v = state.view, canvas = $("map");
  const px = (r.width / state.W) * v.z;
  for (const which of ["start", "goal"]) {
    const c = state[which];
    if (!c) continue;
    const x = r.left + ((c[0] + 0.5) / state.W - v.ox / canvas.width) * v.z * r.width;
    const y = r.top + ((c[1] + 0.5) / state.H - v.oy / canvas.height) * v.z * r.height;
    if (Math.hypot(ev.clientX - x, ev.clientY - y) <= Math.max(8, px)) return which;
  }
  return null;
}

function dragStart(ev) {
  const which = state.start && state.goal ? nearMarker(ev) : null;
  if (!which) {
    // a drag on the map pans it when it is zoomed in
    if (state.view.z > 1) state.pan = { x: ev.clientX, y: ev.clientY, ox: state.view.ox, oy: state.view.oy, moved: false };
    return;
  }
  state.drag = which;
  ev.preventDefault();
}

function clampView() {
  const v = state.view, c = $("map");
  v.ox = Math.min(Math.max(v.ox, 0), c.width - c.width / v.z);
  v.oy = Math.min(Math.max(v.oy, 0), c.height - c.height / v.z);
}

function zoom(ev) {
  ev.preventDefault();
  const c = $("map"), r = c.getBoundingClientRect(), v = state.view;
  const px = ((ev.clientX - r.left) / r.width) * c.width, py = ((ev.clientY - r.top) / r.height) * c.height;
  const wx = px / v.z + v.ox, wy = py / v.z + v.oy; // the map point under the pointer stays there
  const z = Math.min(Math.max(v.z * (ev.deltaY < 0 ? 1.25 : 0.8), 1), 32);
  Object.assign(v, { z, ox: wx - px / z, oy: wy - py / z });
  clampView();
  draw();
}

function resetZoom() { Object.assign(state.view, { z: 1, ox: 0, oy: 0 }); draw(); }

function dragMove(ev) {
  const pan = state.pan;
  if (pan) {
    const c = $("map"), r = c.getBoundingClientRect(), v = state.view;
    const dx = ev.clientX - pan.x, dy = ev.clientY - pan.y;
    if (!pan.moved && Math.hypot(dx, dy) < 4) return;
    pan.moved = true;
    v.ox = pan.ox - (dx / r.width) * c.width / v.z;
    v.oy = pan.oy - (dy / r.height) * c.height / v.z;
    clampView();
    draw();
    return;
  }
  if (!state.drag) return;
  const { cell } = cellAt(ev);
  const c = state[state.drag];
  if (c[0] === cell[0] && c[1] === cell[1]) return;
  state[state.drag] = cell;
  state.moved = true;
  showQuery();
  draw();
}

function dragEnd() {
  if (state.pan) {
    if (state.pan.moved) state.dragged = true; // the end of a pan is not a click
    state.pan = null;
  }
  if (!state.drag) return;
  const moved = state.moved;
  state.drag = null; state.moved = false;
  if (moved) { state.dragged = true; planAll(); }
}

// the typed start and goal: cells, map metres or lat/lon (through the map's georeference)
function unitsOf() { return $("query-units").value; }

function toText(cell) {
  const m = state.map, units = unitsOf();
  if (units === "cells") return `${cell[0]},${cell[1]}`;
  const X = m.origin[0] + (cell[0] + 0.5) * m.resolution, Y = m.origin[1] + (state.H - 0.5 - cell[1]) * m.resolution;
  if (units === "metres") return `${X.toFixed(2)},${Y.toFixed(2)}`;
  const g = m.georef;
  return `${(g.lat[0] + g.lat[1] * X + g.lat[2] * Y).toFixed(7)},${(g.lon[0] + g.lon[1] * X + g.lon[2] * Y).toFixed(7)}`;
}

function fromText(text, what) {
  const parts = String(text).split(",").map((t) => Number(t.trim()));
  if (parts.length !== 2 || !parts.every(Number.isFinite)) throw new Error(`${what} must be two numbers a,b`);
  const m = state.map, units = unitsOf();
  let X, Y;
  if (units === "cells") {
    if (!parts.every(Number.isInteger)) throw new Error(`${what} must be integer cells x,y`);
    X = m.origin[0] + (parts[0] + 0.5) * m.resolution; Y = m.origin[1] + (state.H - 0.5 - parts[1]) * m.resolution;
  } else if (units === "metres") { [X, Y] = parts; }
  else { // invert lat = a0 + a1 X + a2 Y, lon = b0 + b1 X + b2 Y
    const g = m.georef, [lat, lon] = parts;
    const a1 = g.lat[1], a2 = g.lat[2], b1 = g.lon[1], b2 = g.lon[2], det = a1 * b2 - a2 * b1;
    const u = lat - g.lat[0], v = lon - g.lon[0];
    X = (u * b2 - a2 * v) / det; Y = (a1 * v - u * b1) / det;
  }
  const cell = [Math.floor((X - m.origin[0]) / m.resolution), Math.floor(state.H - (Y - m.origin[1]) / m.resolution)];
  if (!(cell[0] >= 0 && cell[0] < state.W && cell[1] >= 0 && cell[1] < state.H)) {
    throw new Error(`${what} ${text} lies off the map (${units === "latlon" ? "lat, lon" : units})`);
  }
  return cell;
}

function showQuery() {
  $("start-input").value = state.start ? toText(state.start) : "";
  $("goal-input").value = state.goal ? toText(state.goal) : "";
}

function typedQuery(ev) {
  ev.preventDefault();
  for (const id of ["start-input", "goal-input"]) $(id).classList.remove("invalid");
  try {
    const start = fromText($("start-input").value, "start");
    let goal;
    try { goal = fromText($("goal-input").value, "goal"); }
    catch (err) { $("goal-input").classList.add("invalid"); throw err; }
    state.start = start; state.goal = goal;
    showError("");
    showQuery();
    planAll();
  } catch (err) {
    if (!$("goal-input").classList.contains("invalid")) $("start-input").classList.add("invalid");
    showError(err.message);
  }
}

// ------------------------------------------------------------------------ start
async function init() {
  const [map, planners, mission] = await Promise.all([
    getJSON("/api/map"), getJSON("/api/planners"), getJSON("/api/mission"),
  ]);
  Object.assign(state, { map, planners, mission, W: map.width, H: map.height, compare: new Set() });
  const n = map.width * map.height;
  state.masks = {
    occupancy: unpack(map.occupancy, n),
    obstacles: map.obstacles ? unpack(map.obstacles, n) : null,
    unknown: unpack(map.unknown, n),
  };
  state.margin = new Uint8Array(n);
  $("map-name").textContent = `${map.name}: ${map.width} x ${map.height} cells of ${map.resolution} m` +
    (map.crs ? `, ${map.crs.length > 40 ? map.crs.slice(0, 40) + "..." : map.crs}` : "");
  const select = $("planner");
  for (const [name, spec] of Object.entries(planners)) select.add(new Option(name, name));
  const recommended = Object.keys(planners).find((name) => planners[name].recommended);
  select.value = recommended || ("improved" in planners ? "improved" : Object.keys(planners)[0]);
  for (const opt of select.options) if (opt.value === recommended) opt.text = `${opt.value} (recommended)`;
  for (const name of ["astar", "theta_star"]) if (name in planners && name !== select.value) state.compare.add(name);
  buildParams(); buildCompare(); buildMission();
  select.addEventListener("change", () => { buildParams(); buildCompare(); planAll(); });
  $("params").addEventListener("change", planAll);
  $("params").addEventListener("submit", (e) => e.preventDefault());
  $("mission-options").addEventListener("submit", (e) => e.preventDefault());
  $("mission-options").addEventListener("change", refreshMission);
  for (const id of ["layer-obstacles", "layer-unknown", "layer-margin"]) $(id).addEventListener("change", () => { buildBase(); draw(); });
  for (const id of ["layer-raw", "layer-pruned", "layer-smoothed"]) $(id).addEventListener("change", draw);
  $("layer-mission").addEventListener("change", () => { draw(); showLegend(); });
  $("layer-expanded").addEventListener("change", () => { refreshExpanded(); draw(); });
  $("layer-distance").addEventListener("change", async () => {
    if ($("layer-distance").checked && !state.distance) {
      const d = await getJSON("/api/distance");
      const bin = d.data ? atob(d.data) : "";
      state.distance = { max: d.max_m, values: Uint8Array.from(bin, (c) => c.charCodeAt(0)) };
      if (!d.data) state.distance.values = new Uint8Array(n).fill(255);
    }
    buildBase(); draw();
  });
  const canvas = $("map");
  canvas.addEventListener("click", click);
  canvas.addEventListener("mousedown", dragStart);
  canvas.addEventListener("wheel", zoom, { passive: false });
  $("zoom-reset").addEventListener("click", resetZoom);
  window.addEventListener("mousemove", dragMove);
  window.addEventListener("mouseup", dragEnd);
  $("query").addEventListener("submit", typedQuery);
  $("query-units").addEventListener("change", showQuery);
  if (!(map.georef && map.georef.lon)) $("query-units").querySelector("option[value=latlon]").disabled = true;
  canvas.addEventListener("mousemove", pointer);
  window.addEventListener("resize", layout);
  buildBase();
  layout();
  hint("click the start, then the goal");
  document.body.dataset.ready = "1";
}

init().catch((err) => { showError(`cannot load the map: ${err.message}`); hint("failed"); });
