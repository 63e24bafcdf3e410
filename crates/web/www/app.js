// The airloop playground (issue 12): pick or paste a system, move a control, see the supply
// simulated again. Plain ES module, no framework; uPlot (vendor/) draws the plots.
//
// All computing happens in Web Workers (worker.js): one answers the interactive simulations, a
// second one runs sweeps, so neither a long run nor a sweep can freeze the page. The numbers
// come from crates/web/src/api.rs, compiled to WebAssembly or behind `airloop serve`'s JSON API;
// this file only asks, draws and formats. It holds no physics and no unit rule of its own
// beyond turning the file's values into slider positions.

/* global uPlot */

const $ = (sel) => document.querySelector(sel);
const el = (tag, attrs = {}, ...kids) => {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k === "class") e.className = v;
    else if (k === "text") e.textContent = v;
    else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v === true ? "" : v);
  }
  for (const kid of kids) if (kid !== null && kid !== undefined) e.append(kid);
  return e;
};

const MECHANISMS = ["dido", "iear", "eear", "iear+eear"];
const mechLabel = (m) => (m === "custom" ? "custom" : String(m).toUpperCase());

// ---------------------------------------------------------------------------------------------
// Units: the file's value of a control, in the control's unit, to place the slider. The engine
// parses what is sent back (always "<number> <unit>"), so a unit this table lacks only leaves
// that slider at its default position, never a wrong simulation.

const UNITS = {
  // quantity: { unit name: factor to the control's unit }, and `si`: factor of a bare number
  // Gauge, as a system file writes them ("75 kPa"); an absolute one ("176 kPa abs") waits for
  // the engine's answer, which gives every working point gauge.
  pressure: { kPa: 1, Pa: 1e-3, MPa: 1e3, bar: 100, mbar: 0.1, hPa: 0.1, si: 1e-3 },
  volume: { L: 1, l: 1, mL: 1e-3, ml: 1e-3, dm3: 1, cm3: 1e-3, m3: 1e3, si: 1e3 },
  flow: { "L/min": 1, "l/min": 1, "mL/min": 1e-3, "L/s": 60, "dm3/s": 60, "m3/s": 6e4, "m3/h": 1e3 / 60, si: 6e4 },
  time: { ms: 1, s: 1e3, min: 6e4, us: 1e-3, si: 1e3 },
  conductance: { "dm3/(s*bar)": 1, "L/(s*bar)": 1, si: 1e8 },
  seconds: { s: 1, ms: 1e-3, min: 60, h: 3600, si: 1 },
};

function inUnit(value, quantity) {
  const table = UNITS[quantity];
  if (!table) return null;
  if (typeof value === "number") return value * table.si;
  const m = String(value).trim().match(/^([-+]?[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(.*)$/);
  if (!m) return null;
  const unit = m[2].replace(/\s+/g, "");
  const f = table[unit];
  return f === undefined ? null : Number(m[1]) * f;
}

// ---------------------------------------------------------------------------------------------
// A small reader of the system file, only to find which paths the controls edit (the tank's
// name, the valves' type and flow law) and their current values. It reads tables, arrays of
// tables and inline tables; anything it does not understand it leaves out, and the control
// whose path it did not find is disabled with the reason.

function tomlValue(src) {
  const s = src.trim();
  if (s.startsWith('"')) {
    const m = s.match(/^"((?:[^"\\]|\\.)*)"/);
    return m ? JSON.parse(`"${m[1]}"`) : undefined;
  }
  if (s.startsWith("'")) {
    const m = s.match(/^'([^']*)'/);
    return m ? m[1] : undefined;
  }
  if (s.startsWith("{")) {
    const inner = s.slice(1, s.lastIndexOf("}"));
    const out = {};
    for (const part of splitTop(inner)) {
      const kv = part.match(/^\s*([A-Za-z0-9_-]+)\s*=\s*(.+)$/);
      if (kv) out[kv[1]] = tomlValue(kv[2]);
    }
    return out;
  }
  if (s === "true" || s === "false") return s === "true";
  const n = Number(s.replace(/_/g, ""));
  return Number.isFinite(n) ? n : undefined;
}

// Splits at commas outside quotes and braces.
function splitTop(s) {
  const parts = [];
  let depth = 0, quote = null, start = 0;
  for (let i = 0; i < s.length; i++) {
    const c = s[i];
    if (quote) {
      if (c === "\\" && quote === '"') i++;
      else if (c === quote) quote = null;
    } else if (c === '"' || c === "'") quote = c;
    else if (c === "{" || c === "[") depth++;
    else if (c === "}" || c === "]") depth--;
    else if (c === "," && depth === 0) {
      parts.push(s.slice(start, i));
      start = i + 1;
    }
  }
  parts.push(s.slice(start));
  return parts.filter((p) => p.trim());
}

function stripComment(line) {
  let quote = null;
  for (let i = 0; i < line.length; i++) {
    const c = line[i];
    if (quote) {
      if (c === "\\" && quote === '"') i++;
      else if (c === quote) quote = null;
    } else if (c === '"' || c === "'") quote = c;
    else if (c === "#") return line.slice(0, i);
  }
  return line;
}

/** The system file as {tables: {"controller": {...}}, arrays: {"node": [{...}]}}. */
function scanToml(text) {
  const tables = { "": {} };
  const arrays = {};
  let cur = tables[""];
  for (const raw of text.split(/\r?\n/)) {
    const line = stripComment(raw).trim();
    if (!line) continue;
    let m = line.match(/^\[\[\s*([A-Za-z0-9_.-]+)\s*\]\]$/);
    if (m) {
      cur = {};
      (arrays[m[1]] ||= []).push(cur);
      continue;
    }
    m = line.match(/^\[\s*([A-Za-z0-9_.-]+)\s*\]$/);
    if (m) {
      // [valve_type.solenoid], or [pump.flow] as toml's serializer writes an inline table:
      // each level is reachable from its parent.
      const keys = m[1].split(".");
      let parent = null;
      for (let i = 1; i <= keys.length; i++) {
        const name = keys.slice(0, i).join(".");
        const t = (tables[name] ||= parent?.[keys[i - 1]] ?? {});
        if (parent) parent[keys[i - 1]] = t;
        parent = t;
      }
      cur = parent;
      continue;
    }
    m = line.match(/^([A-Za-z0-9_-]+)\s*=\s*(.+)$/);
    if (m) {
      const v = tomlValue(m[2]);
      if (v !== undefined) cur[m[1]] = v;
    }
  }
  return { tables, arrays };
}

/** Which parts of this system the controls edit: the paths of `set`, and the file's values. */
function systemParts(text) {
  const { tables, arrays } = scanToml(text);
  const nodes = arrays.node || [];
  const tank = nodes.find((n) => n.kind === "tank");
  const valved = (arrays.passage || []).find((p) => typeof p.valve === "string");
  const valveType = valved ? valved.valve : Object.keys(tables).find((k) => k.startsWith("valve_type."))?.slice(11);
  const law = valved && typeof valved.law === "string" ? valved.law : null;
  const get = (path) => {
    const [head, ...rest] = path.split(".");
    let v;
    if (head === "node") {
      v = nodes.find((n) => n.name === rest[0]);
      rest.shift();
    } else v = tables[head];
    for (const k of rest) v = v && typeof v === "object" ? v[k] : undefined;
    return v;
  };
  return { tank: tank?.name ?? null, valveType: valveType ?? null, law, get, duration: tables.simulation?.duration };
}

// ---------------------------------------------------------------------------------------------
// The controls. `path(parts)` is the system-file path `set` edits (airloop_config's paths, the
// same as the Python package's System.set); pressures are gauge, as in the file.

const CONTROLS = [
  { id: "p_high", label: "p_high", title: "inflation threshold (gauge)", unit: "kPa", min: 20, max: 200, step: 1,
    quantity: "pressure",
    path: () => "controller.p_high", fromSystem: (s) => s.p_high_pa / 1e3 },
  { id: "p_low", label: "p_low", title: "venting threshold (gauge)", unit: "kPa", min: -20, max: 80, step: 1,
    quantity: "pressure",
    path: () => "controller.p_low", fromSystem: (s) => s.p_low_pa / 1e3 },
  { id: "dp", label: "Δp", title: "IEAR: recirculation stops when the chambers differ by Δp", unit: "kPa", min: 0.5, max: 50, step: 0.5,
    quantity: "pressure",
    path: () => "controller.dp", fromSystem: (s) => (s.dp_pa == null ? null : s.dp_pa / 1e3) },
  { id: "tank", label: "tank volume", unit: "L", min: 0.05, max: 5, step: 0.05, quantity: "volume",
    path: (p) => (p.tank ? `node.${p.tank}.volume` : null) },
  { id: "flow", label: "pump free flow", title: "ANR flow at zero outlet pressure", unit: "L/min", min: 0.25, max: 10, step: 0.05, quantity: "flow",
    path: () => "pump.flow.free_flow" },
  { id: "tau_on", label: "valve τ_ON", title: "opening time constant of the valves", unit: "ms", min: 5, max: 1000, step: 5, quantity: "time",
    path: (p) => (p.valveType ? `valve_type.${p.valveType}.tau_on` : null) },
  { id: "tau_off", label: "valve τ_OFF", title: "closing time constant of the valves", unit: "ms", min: 5, max: 1000, step: 5, quantity: "time",
    path: (p) => (p.valveType ? `valve_type.${p.valveType}.tau_off` : null) },
  { id: "C", label: "valve conductance C", title: "ISO 6358 sonic conductance of the valves' flow law", unit: "dm3/(s*bar)", min: 0.01, max: 1, step: 0.005, quantity: "conductance",
    path: (p) => (p.law ? `flow_law.${p.law}.C` : null) },
  { id: "duration", label: "duration", title: "simulated time of each run", unit: "s", min: 5, max: 300, step: 1, quantity: "seconds",
    path: () => null, request: "duration_s", fromSystem: (s) => s.duration_s },
];

// ---------------------------------------------------------------------------------------------
// The engine client: a worker, its pending calls, and a watchdog that says when a call takes
// long and lets the user stop it (the worker is then replaced).

class Engine {
  constructor(prefer) {
    this.prefer = prefer;
    this.nextId = 1;
    this.pending = new Map();
    this.spawn();
  }
  spawn() {
    this.worker = new Worker(new URL("worker.js", import.meta.url), { type: "module" });
    this.worker.onmessage = (ev) => {
      const p = this.pending.get(ev.data.id);
      if (!p) return;
      if (ev.data.progress) {
        p.onProgress?.(ev.data.progress);
        return;
      }
      this.pending.delete(ev.data.id);
      p.resolve(ev.data);
      if (ev.data.fatal) this.restart(`the engine stopped (${ev.data.error.message}); it was started again`);
    };
    this.worker.onerror = (ev) => {
      for (const p of this.pending.values()) p.resolve({ ok: false, error: { message: `the worker failed: ${ev.message}` } });
      this.pending.clear();
    };
    this.ready = this.call("init", { prefer: this.prefer });
  }
  call(op, data = {}, onProgress) {
    const id = this.nextId++;
    return new Promise((resolve) => {
      this.pending.set(id, { resolve, onProgress });
      this.worker.postMessage({ id, op, ...data });
    });
  }
  /** Ends whatever runs (the calls answer "stopped") and starts a fresh worker. */
  restart(why) {
    this.worker.terminate();
    for (const p of this.pending.values()) p.resolve({ ok: false, stopped: true, error: { message: why } });
    this.pending.clear();
    this.spawn();
  }
}

// ---------------------------------------------------------------------------------------------
// State, and the URL that holds it.

const query = new URLSearchParams(location.search);
const PREFER = ["wasm", "api"].includes(query.get("engine")) ? query.get("engine") : "auto";

const state = {
  system: null, // the embedded system's name, or null for a pasted/uploaded file
  base: null, // {text, label}: the system file as loaded (set edits apply on top)
  parts: null, // systemParts(base.text)
  touched: {}, // control id -> value in the control's unit
  mechanisms: null, // null: the system's compare set
  view: null, // the mechanism of the valve plot
  sweep: { from: 50, to: 100, step: 10 },
  last: null, // the last successful simulate response
  lastReq: null,
};

const b64url = {
  enc: (bytes) => btoa(String.fromCharCode(...bytes)).replace(/\+/g, "-").replace(/\//g, "_").replace(/=+$/, ""),
  dec: (s) => Uint8Array.from(atob(s.replace(/-/g, "+").replace(/_/g, "/")), (c) => c.charCodeAt(0)),
};
async function deflate(text) {
  const stream = new Blob([text]).stream().pipeThrough(new CompressionStream("deflate-raw"));
  return b64url.enc(new Uint8Array(await new Response(stream).arrayBuffer()));
}
async function inflate(s) {
  const stream = new Blob([b64url.dec(s)]).stream().pipeThrough(new DecompressionStream("deflate-raw"));
  return await new Response(stream).text();
}

let hashWritten = "";
async function writeUrl() {
  const h = new URLSearchParams();
  if (state.system) h.set("system", state.system);
  else if (state.base) {
    h.set("toml", await deflate(state.base.text));
    h.set("label", state.base.label);
  }
  if (state.mechanisms) h.set("mech", state.mechanisms.join(","));
  for (const [k, v] of Object.entries(state.touched)) h.set(k, String(v));
  if (state.view) h.set("view", state.view);
  const sw = state.sweep;
  if (sw.from !== 50 || sw.to !== 100 || sw.step !== 10) h.set("sweep", `${sw.from},${sw.to},${sw.step}`);
  hashWritten = "#" + h.toString();
  if (location.hash !== hashWritten) history.replaceState(null, "", location.pathname + location.search + hashWritten);
}

async function readUrl() {
  const h = new URLSearchParams(location.hash.slice(1));
  const out = { system: h.get("system"), touched: {}, mechanisms: null, view: h.get("view") };
  if (h.get("toml")) {
    try {
      out.base = { text: await inflate(h.get("toml")), label: h.get("label") || "pasted.toml" };
    } catch (e) {
      showError({ message: `the link's TOML cannot be read (${e.message})` });
    }
  }
  if (h.get("mech")) out.mechanisms = h.get("mech").split(",").filter(Boolean);
  for (const c of CONTROLS) {
    const v = h.get(c.id);
    if (v !== null && Number.isFinite(Number(v))) out.touched[c.id] = Number(v);
  }
  const sw = (h.get("sweep") || "").split(",").map(Number);
  if (sw.length === 3 && sw.every(Number.isFinite)) out.sweep = { from: sw[0], to: sw[1], step: sw[2] };
  return out;
}

// ---------------------------------------------------------------------------------------------
// Status, errors, stalls.

function setStatus(text, cls = "") {
  const s = $("#status");
  s.textContent = text;
  s.className = `status ${cls}`;
}

/** A request error: the CLI's message, at its line and column of the file when it has them. */
function showError(err, text) {
  const box = $("#error");
  box.replaceChildren();
  document.querySelectorAll(".param.invalid").forEach((p) => p.classList.remove("invalid"));
  if (!err) {
    box.hidden = true;
    delete box.dataset.line;
    $("#results").classList.remove("stale");
    return;
  }
  $("#results").classList.add("stale");
  let msg = err.message || String(err);
  const label = state.base?.label;
  if (err.line != null && label && !msg.includes(`:${err.line}:`)) msg = `${label}:${err.line}:${err.column ?? 1}: ${msg}`;
  box.append(el("strong", { text: "error" }), el("pre", { class: "msg", text: msg }));
  if (err.line != null) {
    box.dataset.line = err.line;
    box.dataset.column = err.column ?? "";
    if (text) {
      const lines = text.split(/\r?\n/);
      const from = Math.max(1, err.line - 2), to = Math.min(lines.length, err.line + 1);
      const width = String(to).length;
      const pre = el("pre", { class: "excerpt" });
      for (let n = from; n <= to; n++) {
        const row = el("span", { class: n === err.line ? "hl" : "", text: `${String(n).padStart(width)} | ${lines[n - 1]}\n` });
        pre.append(row);
        if (n === err.line && err.column) pre.append(el("span", { class: "caret", text: `${" ".repeat(width)} | ${" ".repeat(err.column - 1)}^\n` }));
      }
      box.append(pre);
      selectLine(err.line, err.column);
    }
  }
  if (err.path) {
    const c = CONTROLS.find((c) => state.parts && c.path(state.parts) === err.path);
    if (c) document.querySelector(`.param[data-id="${c.id}"]`)?.classList.add("invalid");
  }
  box.hidden = false;
}

function selectLine(line, column) {
  const ta = $("#toml");
  const lines = ta.value.split("\n");
  if (line > lines.length) return;
  const start = lines.slice(0, line - 1).reduce((n, l) => n + l.length + 1, 0);
  $("#toml-box").open = true;
  ta.focus({ preventScroll: true });
  ta.setSelectionRange(start + Math.max(0, (column || 1) - 1), start + lines[line - 1].length);
  ta.scrollTop = Math.max(0, (line - 4) * (ta.scrollHeight / Math.max(1, lines.length)));
}

// ---------------------------------------------------------------------------------------------
// Building the controls for the loaded system.

function fileValue(c) {
  if (c.id === "duration") return inUnit(state.parts.duration, "seconds");
  const path = c.path(state.parts);
  if (!path || !c.quantity) return null;
  return inUnit(state.parts.get(path), c.quantity);
}

function buildControls() {
  const box = $("#params");
  box.replaceChildren();
  for (const c of CONTROLS) {
    const path = c.path(state.parts);
    const usable = c.request ? true : path && (c.fromSystem || state.parts.get(path) !== undefined);
    const range = el("input", { type: "range", id: `r-${c.id}`, min: c.min, max: c.max, step: c.step, disabled: !usable, "aria-label": c.label });
    const num = el("input", { type: "number", id: `n-${c.id}`, min: c.min, max: c.max, step: "any", disabled: !usable, "aria-label": `${c.label} (${c.unit})` });
    const row = el("div", { class: "param", "data-id": c.id, title: c.title || "" },
      el("label", { for: `r-${c.id}`, text: c.label }), range, num, el("span", { class: "unit", text: c.unit }),
      el("code", { class: "path", text: usable ? path || c.request : `not in this file (${path || "no such part"})` }));
    box.append(row);
    const commit = (v, ev) => {
      if (!Number.isFinite(v)) return;
      state.touched[c.id] = v;
      placeControl(c, v, ev.target);
      simulateSoon(ev);
    };
    range.addEventListener("input", (ev) => commit(Number(range.value), ev));
    num.addEventListener("change", (ev) => commit(Number(num.value), ev));
  }
  for (const c of CONTROLS) {
    const v = state.touched[c.id] ?? fileValue(c);
    if (v != null) placeControl(c, v);
  }
}

function placeControl(c, v, except) {
  const range = $(`#r-${c.id}`), num = $(`#n-${c.id}`);
  if (!range) return;
  // A value outside the slider's span widens it rather than being clamped.
  if (v > Number(range.max)) range.max = v;
  if (v < Number(range.min)) range.min = v;
  if (range !== except) range.value = v;
  // A number the user is typing is theirs: an answer landing meanwhile (the file's value of an
  // untouched control) must not overwrite it, or their Enter would commit nothing.
  if (num !== except && num !== document.activeElement) num.value = Number(v.toPrecision(6));
}

function buildMechanisms(supported, active) {
  const box = $("#mechanisms");
  box.replaceChildren();
  for (const m of supported) {
    const cb = el("input", { type: "checkbox", value: m, checked: active.includes(m) });
    cb.addEventListener("change", (ev) => {
      // "custom" is the file's own phase list: what runs when no mechanism is asked for.
      if (m === "custom") {
        if (cb.checked) box.querySelectorAll("input").forEach((i) => (i.checked = i === cb));
        state.mechanisms = null;
      } else {
        const custom = box.querySelector('input[value="custom"]');
        if (custom) custom.checked = false;
        state.mechanisms = [...box.querySelectorAll("input:checked")].map((i) => i.value);
      }
      simulateSoon(ev);
    });
    box.append(el("label", { class: "mech" }, cb, ` ${mechLabel(m)}`));
  }
}

// ---------------------------------------------------------------------------------------------
// Simulation requests: at most one in flight; a newer change replaces the queued one.

let simEngine = null;
let sweepEngine = null;
let engineKind = null;
let seq = 0;
let inflight = null;
let queued = null;
let watchdog = null;
window.airloop = { state, seq: 0, charts: null, timings: [] };

function traceHz(duration) {
  // About 3000 samples a run: the plots are at most ~1500 px wide, and the trace is the bulk of
  // the answer (its JSON is parsed on every move).
  return Math.min(1000, Math.max(20, Math.round(3000 / duration)));
}

function buildRequest(extra = {}) {
  const set = {};
  let duration_s;
  for (const c of CONTROLS) {
    const v = state.touched[c.id];
    if (v === undefined) continue;
    if (c.request === "duration_s") duration_s = v;
    else {
      const path = c.path(state.parts);
      if (path) set[path] = `${v} ${c.unit}`;
    }
  }
  const req = { toml: state.base.text, label: state.base.label, set };
  if (state.mechanisms) req.mechanisms = state.mechanisms;
  if (duration_s !== undefined) req.duration_s = duration_s;
  req.trace_hz = traceHz(duration_s ?? fileValue(CONTROLS.find((c) => c.id === "duration")) ?? 60);
  return Object.assign(req, extra);
}

function simulateSoon(ev) {
  if (!state.base) return;
  writeUrl();
  if (state.mechanisms && state.mechanisms.length === 0) {
    showError({ message: "choose at least one mechanism" });
    return;
  }
  // The table shows the paper's indicators only: core rows, the same digits and the same plot
  // at about half the work of a full row (no exergy account, no Figure S1, and no volumes,
  // flows, θ or Γ at every sample of the indicators' record).
  queued = { req: buildRequest({ row: "core" }), seq: ++seq, t0: ev && ev.timeStamp ? ev.timeStamp : performance.now() };
  window.airloop.seq = seq;
  pump();
}

function pump() {
  if (inflight || !queued) return;
  const job = (inflight = queued);
  queued = null;
  state.lastReq = job.req;
  setStatus("computing…", "busy");
  const started = performance.now();
  clearInterval(watchdog);
  watchdog = setInterval(() => {
    const s = ((performance.now() - started) / 1e3).toFixed(0);
    const st = $("#status");
    st.replaceChildren(`still computing (${s} s)… `, el("button", { type: "button", text: "stop", onclick: () => simEngine.restart("stopped by you") }));
    st.className = "status busy";
  }, 2000);
  simEngine.call("simulate", { req: JSON.stringify(job.req) }).then((res) => {
    clearInterval(watchdog);
    inflight = null;
    pump(); // the next change computes while this one is drawn
    if (res.stopped) {
      setStatus(`stopped: ${res.error.message}`, "bad");
      return;
    }
    render(job, res);
  });
}

function render(job, res) {
  const t1 = performance.now();
  if (!res.ok) {
    setStatus(queued || inflight ? "computing…" : "the request was refused", "bad");
    const noEdits = Object.keys(job.req.set).length === 0;
    showError(res.error, noEdits ? job.req.toml : null);
    redrawn(job, res, t1);
    return;
  }
  showError(null);
  state.last = res;
  syncPressureControls(res.system);
  const present = res.runs.map((r) => r.mechanism);
  // The engine may list the mechanisms the layout supports; otherwise all four are offered and
  // one the layout cannot run is refused with the engine's message.
  const supported = [...new Set([...(res.system.custom_phases ? ["custom"] : []), ...(res.system.mechanisms || MECHANISMS), ...present])];
  buildMechanisms(supported, state.mechanisms || present);
  $("#description").textContent = summary(res);
  drawTable(res);
  drawStall(res);
  drawPlots(res);
  const draw_ms = performance.now() - t1;
  const tm = res.timing || {};
  setStatus(
    `${res.runs.length} run${res.runs.length > 1 ? "s" : ""} simulated in ${fmtMs(tm.engine_ms)} ms` +
      ` (${(tm.bytes / 1e6).toFixed(1)} MB of JSON, parsed in ${fmtMs(tm.parse_ms)} ms), drawn in ${fmtMs(draw_ms)} ms`,
    "ok",
  );
  redrawn(job, res, t1, draw_ms);
}

function redrawn(job, res, t1, draw_ms) {
  const drawn = performance.now();
  requestAnimationFrame(() => {
    const detail = {
      seq: job.seq,
      ok: res.ok,
      input_to_draw_ms: drawn - job.t0,
      input_to_paint_ms: performance.now() - job.t0,
      engine_ms: res.timing?.engine_ms,
      parse_ms: res.timing?.parse_ms,
      draw_ms,
      bytes: res.timing?.bytes,
      engine: engineKind,
    };
    window.airloop.timings.push(detail);
    window.dispatchEvent(new CustomEvent("airloop:redrawn", { detail }));
  });
}

const fmtMs = (x) => (x == null ? "?" : x.toFixed(0));

function syncPressureControls(system) {
  for (const c of CONTROLS) {
    if (!c.fromSystem || state.touched[c.id] !== undefined) continue;
    const v = c.fromSystem(system);
    if (v != null && Number.isFinite(v)) placeControl(c, v);
  }
}

function summary(res) {
  const s = res.system;
  const kpa = (pa) => `${Number((pa / 1e3).toPrecision(6))} kPa`;
  const parts = [`p_high = ${kpa(s.p_high_pa)}`, `p_low = ${kpa(s.p_low_pa)}`];
  if (s.dp_pa != null) parts.push(`Δp = ${Number((s.dp_pa / 1e3).toPrecision(6))} kPa`);
  return `${s.name}${s.description ? ": " + s.description : ""} — ${parts.join(", ")}; ${s.duration_s} s per run`;
}

// ---------------------------------------------------------------------------------------------
// The indicator table. Printed digits: the test compares them with `airloop compare --json`.

const COLS = [
  { field: "frequency_hz", digits: 4 },
  { delta: "f_change_pct" },
  { field: "tank_pressure_kpa", digits: 1 },
  { field: "power_w", digits: 2 },
  { field: "energy_mwh_per_cycle", digits: 3 },
  { delta: "e_change_pct" },
  { field: "steady" },
  { field: "cycles" },
];

function fmtNum(v, digits) {
  return v == null || !Number.isFinite(v) ? "—" : v.toFixed(digits);
}

function drawTable(res) {
  const tbody = $("#indicators tbody");
  tbody.replaceChildren();
  const deltas = Object.fromEntries((res.vs_dido || []).map((d) => [d.mechanism, d]));
  for (const run of res.runs) {
    const tr = el("tr", { "data-mechanism": run.mechanism, class: run.error ? "failed" : "" });
    tr.append(el("th", { text: mechLabel(run.mechanism) }));
    for (const c of COLS) {
      let text;
      if (run.error) text = "—";
      else if (c.delta) {
        const d = deltas[run.mechanism]?.[c.delta];
        text = d == null ? "" : `${d >= 0 ? "+" : ""}${d.toFixed(1)} %`;
      } else if (c.field === "steady") text = run.row.steady ? "yes" : "no";
      else if (c.field === "cycles") text = run.row.cycles == null ? "—" : String(run.row.cycles);
      else text = fmtNum(run.row[c.field], c.digits);
      tr.append(el("td", { "data-field": c.field || c.delta, text }));
    }
    tbody.append(tr);
  }
}

/** A run that stalled (or failed) says so in words, the CLI's message. */
function drawStall(res) {
  const box = $("#stall");
  box.replaceChildren();
  const items = [];
  for (const run of res.runs) {
    const msg = run.error || run.row?.note;
    if (msg) items.push(el("li", { "data-mechanism": run.mechanism, class: run.stall || /stall/.test(msg) ? "stalled" : "" }, el("b", { text: `${mechLabel(run.mechanism)}: ` }), msg));
  }
  box.hidden = items.length === 0;
  if (items.length) box.append(el("strong", { text: items.some((i) => i.classList.contains("stalled")) ? "stalled" : "note" }), el("ul", {}, ...items));
}

// ---------------------------------------------------------------------------------------------
// Plots (uPlot). The charts are kept and fed new data when the shape stays (same runs, nodes and
// valves), rebuilt otherwise.

const PALETTE = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f"];
let charts = { key: null, pressure: [], valve: null, valveKey: null };

function plotWidth(box, cols) {
  const w = box.clientWidth || 800;
  return Math.max(280, Math.floor((w - (cols - 1) * 12) / cols));
}

function pressureSeries(run, sys) {
  const tr = run.trace;
  const nodes = fileOrder(Object.keys(tr.p_gauge_kpa), sys.nodes);
  const n = tr.t_s.length;
  const line = (v) => new Float64Array(n).fill(v);
  const data = [tr.t_s, ...nodes.map((k) => tr.p_gauge_kpa[k]), line(sys.p_high_pa / 1e3), line(sys.p_low_pa / 1e3)];
  const series = [{ label: "t (s)" },
    ...nodes.map((k, i) => ({ label: k, stroke: k === sys.tank ? "#000" : PALETTE[i % PALETTE.length], width: 1.5 })),
    { label: "p_high", stroke: "#999", dash: [6, 4], width: 1 },
    { label: "p_low", stroke: "#bbb", dash: [2, 4], width: 1 }];
  return { nodes, data, series };
}

/** `keys` in the order of `order` (the system's own order of nodes or valves), others after. */
function fileOrder(keys, order) {
  if (!Array.isArray(order)) return keys;
  const at = (k) => (order.indexOf(k) < 0 ? order.length : order.indexOf(k));
  return [...keys].sort((a, b) => at(a) - at(b));
}

function drawPlots(res) {
  const runs = res.runs.filter((r) => r.trace);
  const pbox = $("#pressure-plots");
  const key = runs.map((r) => `${r.mechanism}:${Object.keys(r.trace.p_gauge_kpa).join(",")}`).join("|");
  const cols = runs.length > 1 ? 2 : 1;
  if (key !== charts.key) {
    charts.pressure.forEach((c) => c.destroy());
    pbox.replaceChildren();
    pbox.classList.toggle("two", cols === 2);
    charts.pressure = runs.map((run) => {
      const { data, series } = pressureSeries(run, res.system);
      const box = el("div", { class: "plot", "data-mechanism": run.mechanism });
      pbox.append(box);
      return new uPlot({
        title: mechLabel(run.mechanism), width: plotWidth(pbox, cols), height: 260,
        scales: { x: { time: false } }, series,
        axes: [{ label: "t (s)" }, { label: "p (kPa, gauge)" }],
      }, data, box);
    });
    charts.key = key;
  } else {
    runs.forEach((run, i) => charts.pressure[i].setData(pressureSeries(run, res.system).data));
  }
  // The valve plot: one mechanism (the selector), one lane per valve.
  const options = runs.map((r) => r.mechanism);
  const sel = $("#valve-mech");
  if ([...sel.options].map((o) => o.value).join() !== options.join()) {
    sel.replaceChildren(...options.map((m) => el("option", { value: m, text: mechLabel(m) })));
  }
  if (!options.includes(state.view)) state.view = options.includes("iear") ? "iear" : options[0];
  sel.value = state.view;
  drawValves(runs.find((r) => r.mechanism === state.view));
  window.airloop.charts = charts;
}

function valveLanes(run, sys) {
  const tr = run.trace;
  const names = fileOrder(Object.keys(tr.command), sys?.valves);
  const n = names.length;
  const lanes = names.map((_, i) => n - 1 - i);
  const shift = (arr, k) => Float64Array.from(arr, (v) => k + 0.8 * v);
  const data = [tr.t_s];
  const series = [{ label: "t (s)" }];
  names.forEach((name, i) => {
    const color = PALETTE[i % PALETTE.length];
    data.push(shift(tr.command[name], lanes[i]));
    series.push({ label: `${name} cmd`, stroke: color, dash: [5, 3], width: 1, paths: uPlot.paths.stepped({ align: 1 }) });
    data.push(shift(tr.open_degree[name] ?? tr.command[name], lanes[i]));
    series.push({ label: `${name} Γ`, stroke: color, width: 1.5 });
  });
  return { names, n, lanes, data, series };
}

const VALVE_WINDOW_S = 8;

function drawValves(run) {
  const vbox = $("#valve-plot");
  if (!run) {
    charts.valve?.destroy();
    charts.valve = null;
    charts.valveKey = null;
    vbox.replaceChildren();
    return;
  }
  const v = valveLanes(run, state.last?.system);
  const key = `${run.mechanism}:${v.names.join(",")}`;
  // The last seconds, where each opening's ramp (τ_ON) and closing (τ_OFF) can be seen, as in
  // Fig. S2d; a double click shows the whole run, a drag zooms.
  const t = v.data[0];
  const window_ = () => charts.valve.setScale("x", { min: Math.max(t[0], t[t.length - 1] - VALVE_WINDOW_S), max: t[t.length - 1] });
  if (key === charts.valveKey) {
    charts.valve.setData(v.data, false);
    window_();
    return;
  }
  charts.valve?.destroy();
  vbox.replaceChildren();
  const box = el("div", { class: "plot", "data-mechanism": run.mechanism });
  vbox.append(box);
  charts.valve = new uPlot({
    title: `${mechLabel(run.mechanism)}: valve commands and open degrees (the last ${VALVE_WINDOW_S} s; double-click: all)`, width: plotWidth(vbox, 1), height: 40 + 34 * v.n,
    scales: { x: { time: false }, y: { range: [-0.15, v.n] } },
    series: v.series,
    legend: { show: false },
    axes: [{ label: "t (s)" }, {
      size: 80,
      splits: () => v.lanes.map((k) => k + 0.4),
      values: (u, splits) => splits.map((s) => v.names[v.n - 1 - Math.round(s - 0.4)]),
      grid: { show: false },
    }],
  }, v.data, box);
  charts.valveKey = key;
  window_();
}

window.addEventListener("resize", () => {
  const pbox = $("#pressure-plots");
  const cols = charts.pressure.length > 1 ? 2 : 1;
  charts.pressure.forEach((c) => c.setSize({ width: plotWidth(pbox, cols), height: 260 }));
  if (charts.valve) charts.valve.setSize({ width: plotWidth($("#valve-plot"), 1), height: charts.valve.height });
  sweepCharts.forEach((c) => c.setSize({ width: plotWidth($("#sweep-plots"), 2), height: 260 }));
});

// ---------------------------------------------------------------------------------------------
// The sweep view: f and e against p_high, one curve per mechanism, computed point by point in
// its own worker (progress after each point; "stop" ends the worker).

let sweepCharts = [];
let sweepRunning = false;

async function runSweep() {
  if (!state.base || sweepRunning) return;
  const from = Number($("#sw-from").value), to = Number($("#sw-to").value), step = Number($("#sw-step").value);
  state.sweep = { from, to, step };
  writeUrl();
  // The sweep's working points replace p_high; the other edits stay.
  const req = buildRequest({ p_high: { from: `${from} kPa`, to: `${to} kPa`, step: `${step} kPa` } });
  delete req.trace_hz;
  delete req.set["controller.p_high"];
  // The view shows f and e only: core rows (the same digits, under half a full row's cost).
  req.row = "core";
  const rows = [];
  const progress = $("#sw-progress");
  sweepRunning = true;
  $("#sw-run").disabled = true;
  $("#sw-stop").disabled = false;
  progress.value = 0;
  $("#sw-status").textContent = "starting…";
  $("#sweep-plots").dataset.state = "running";
  const t0 = performance.now();
  await sweepEngine.ready;
  const res = await sweepEngine.call("sweep", { req: JSON.stringify(req) }, (p) => {
    rows.push(p.row);
    progress.max = p.of;
    progress.value = p.done;
    $("#sw-status").textContent = `${p.done} of ${p.of} runs`;
    drawSweep(rows);
  });
  sweepRunning = false;
  $("#sw-run").disabled = false;
  $("#sw-stop").disabled = true;
  if (!res.ok) {
    $("#sw-status").textContent = res.stopped ? "stopped" : `error: ${res.error.message}`;
    $("#sweep-plots").dataset.state = res.stopped ? "stopped" : "error";
    return;
  }
  drawSweep(res.rows);
  $("#sw-status").textContent = `${res.of} runs in ${((performance.now() - t0) / 1e3).toFixed(1)} s`;
  $("#sweep-plots").dataset.state = "done";
}

function drawSweep(rows) {
  const box = $("#sweep-plots");
  const xs = [...new Set(rows.map((r) => r.p_high_kpa))].sort((a, b) => a - b);
  const curves = [...new Set(rows.map((r) => `${r.mechanism}|${r.dp_kpa ?? ""}`))];
  const label = (c) => {
    const [m, dp] = c.split("|");
    return dp ? `${mechLabel(m)} Δp=${dp} kPa` : mechLabel(m);
  };
  const col = (c, field) => xs.map((x) => {
    const r = rows.find((r) => `${r.mechanism}|${r.dp_kpa ?? ""}` === c && r.p_high_kpa === x);
    return r && Number.isFinite(r[field]) ? r[field] : null;
  });
  const series = [{ label: "p_high (kPa)" }, ...curves.map((c, i) => ({ label: label(c), stroke: PALETTE[i % PALETTE.length], width: 2, points: { show: true, size: 7 } }))];
  const key = curves.join(";");
  const specs = [["frequency_hz", "f (Hz)"], ["energy_mwh_per_cycle", "e (mWh/cycle)"]];
  if (box.dataset.key !== key) {
    sweepCharts.forEach((c) => c.destroy());
    box.replaceChildren();
    sweepCharts = specs.map(([field, ylabel]) => {
      const div = el("div", { class: "plot", "data-field": field });
      box.append(div);
      return new uPlot({
        title: `${ylabel.split(" ")[0]} against p_high`, width: plotWidth(box, 2), height: 260,
        scales: { x: { time: false } }, series: series.map((s) => ({ ...s, points: s.points && { ...s.points } })),
        axes: [{ label: "p_high (kPa, gauge)" }, { label: ylabel }],
      }, [xs, ...curves.map((c) => col(c, field))], div);
    });
    box.dataset.key = key;
  } else {
    specs.forEach(([field], i) => sweepCharts[i].setData([xs, ...curves.map((c) => col(c, field))]));
  }
  const tbody = $("#sweep-table tbody");
  tbody.replaceChildren(...rows.map((r) => el("tr", { "data-mechanism": r.mechanism, "data-p-high": r.p_high_kpa, "data-dp": r.dp_kpa ?? "" },
    el("th", { text: mechLabel(r.mechanism) }),
    el("td", { "data-field": "p_high_kpa", text: String(r.p_high_kpa) }),
    el("td", { "data-field": "dp_kpa", text: r.dp_kpa == null ? "—" : String(r.dp_kpa) }),
    el("td", { "data-field": "frequency_hz", text: fmtNum(r.frequency_hz, 4) }),
    el("td", { "data-field": "energy_mwh_per_cycle", text: fmtNum(r.energy_mwh_per_cycle, 3) }),
    el("td", { "data-field": "tank_pressure_kpa", text: fmtNum(r.tank_pressure_kpa, 1) }),
    el("td", { "data-field": "power_w", text: fmtNum(r.power_w, 2) }),
    el("td", { "data-field": "steady", text: r.steady ? "yes" : "no" }),
    el("td", { "data-field": "note", text: r.note || "" }))));
}

// ---------------------------------------------------------------------------------------------
// Downloads: the edited TOML, a trace as CSV (simulated again at 1 kHz), the plots as PNG (the
// charts' canvases) or SVG (drawn here from the same data).

function download(name, blob) {
  const a = el("a", { href: URL.createObjectURL(blob), download: name });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 10_000);
}

const baseName = () => state.last?.system?.name || (state.base?.label || "system").replace(/\.toml$/, "");

async function downloadCsv() {
  if (!state.last) return;
  const mech = state.view;
  setStatus(`simulating ${mechLabel(mech)} again at 1 kHz for the CSV…`, "busy");
  const req = buildRequest({ mechanisms: [mech], trace_hz: 1000, row: "core" });
  const res = await simEngine.call("simulate", { req: JSON.stringify(req) });
  const run = res.ok && res.runs.find((r) => r.trace);
  if (!run) {
    setStatus(`no trace to write: ${res.error?.message || res.runs?.[0]?.error || "the run failed"}`, "bad");
    return;
  }
  const tr = run.trace;
  const nodes = fileOrder(Object.keys(tr.p_gauge_kpa), res.system.nodes);
  const valves = fileOrder(Object.keys(tr.command), res.system.valves);
  const head = ["t_s", ...nodes.map((n) => `p_${n}_kpa`), ...valves.map((v) => `valve_${v}`), ...valves.map((v) => `open_${v}`)];
  const cols = [tr.t_s, ...nodes.map((n) => tr.p_gauge_kpa[n]), ...valves.map((v) => tr.command[v]), ...valves.map((v) => tr.open_degree[v] ?? tr.command[v])];
  const lines = [head.join(",")];
  for (let i = 0; i < tr.t_s.length; i++) lines.push(cols.map((c) => c[i]).join(","));
  download(`${baseName()}_${mech.replace("+", "_")}.csv`, new Blob([lines.join("\n") + "\n"], { type: "text/csv" }));
  setStatus(`wrote ${tr.t_s.length} samples of ${mechLabel(mech)} (pressures gauge kPa, valve commands, open degrees Γ)`, "ok");
}

function allPlotCharts() {
  return [...charts.pressure, charts.valve].filter(Boolean);
}

function downloadPng() {
  const list = allPlotCharts();
  if (!list.length) return;
  const dpr = devicePixelRatio || 1;
  const titleH = Math.round(24 * dpr);
  const cvs = list.map((c) => c.ctx.canvas);
  const cols = charts.pressure.length > 1 ? 2 : 1;
  const rowsP = Math.ceil(charts.pressure.length / cols);
  const pw = charts.pressure[0]?.ctx.canvas.width || 0, ph = charts.pressure[0]?.ctx.canvas.height || 0;
  const valveC = charts.valve?.ctx.canvas;
  const W = Math.max(pw * cols, valveC?.width || 0);
  const H = rowsP * (ph + titleH) + (valveC ? valveC.height + titleH : 0);
  const out = el("canvas", { width: W, height: H });
  const g = out.getContext("2d");
  g.fillStyle = "#fff";
  g.fillRect(0, 0, W, H);
  g.fillStyle = "#000";
  g.font = `${Math.round(15 * dpr)}px sans-serif`;
  list.forEach((c, i) => {
    const isValve = c === charts.valve;
    const x = isValve ? 0 : (i % cols) * pw;
    const y = isValve ? rowsP * (ph + titleH) : Math.floor(i / cols) * (ph + titleH);
    const title = c.root.querySelector(".u-title")?.textContent || "";
    g.fillStyle = "#000";
    g.fillText(title, x + 8 * dpr, y + 17 * dpr);
    if (!isValve) {
      // The legend (uPlot's is HTML, not on the canvas): a coloured mark and name per series.
      let lx = x + 16 * dpr + g.measureText(title).width;
      c.series.slice(1).forEach((s, k) => {
        const color = typeof s.stroke === "function" ? s.stroke(c, k + 1) : s.stroke;
        g.fillStyle = color;
        g.fillRect(lx, y + 11 * dpr, 14 * dpr, 3 * dpr);
        g.fillStyle = "#333";
        g.fillText(s.label, lx + 18 * dpr, y + 17 * dpr);
        lx += 26 * dpr + g.measureText(s.label).width;
      });
    }
    g.drawImage(cvs[i], x, y + titleH);
  });
  out.toBlob((blob) => download(`${baseName()}_plots.png`, blob), "image/png");
}

const esc = (s) => String(s).replace(/[<>&"]/g, (c) => ({ "<": "&lt;", ">": "&gt;", "&": "&amp;", '"': "&quot;" })[c]);

function niceTicks(lo, hi, n = 6) {
  const span = hi - lo || 1;
  const raw = span / n, mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 2.5, 5, 10].map((k) => k * mag).find((s) => span / s <= n) || 10 * mag;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-9 * span; v += step) out.push(Number(v.toPrecision(10)));
  return out;
}

/** One panel of an SVG: axes, ticks, and the series as paths (flat runs of samples merged). */
function svgPanel(x0, y0, w, h, panel) {
  const m = { l: 70, r: 12, t: 26, b: 40 };
  const iw = w - m.l - m.r, ih = h - m.t - m.b;
  const xs = panel.x;
  const xlo = xs[0], xhi = xs[xs.length - 1];
  let ylo = panel.yRange?.[0] ?? Infinity, yhi = panel.yRange?.[1] ?? -Infinity;
  if (!panel.yRange) for (const s of panel.series) for (const v of s.y) if (Number.isFinite(v)) { ylo = Math.min(ylo, v); yhi = Math.max(yhi, v); }
  if (!(yhi > ylo)) { ylo -= 1; yhi += 1; }
  const pad = panel.yRange ? 0 : (yhi - ylo) * 0.05;
  ylo -= pad; yhi += pad;
  const X = (v) => (x0 + m.l + ((v - xlo) / (xhi - xlo || 1)) * iw).toFixed(1);
  const Y = (v) => (y0 + m.t + ih - ((v - ylo) / (yhi - ylo)) * ih).toFixed(1);
  const parts = [`<text x="${x0 + m.l}" y="${y0 + 17}" font-size="14" font-weight="bold">${esc(panel.title)}</text>`,
    `<rect x="${x0 + m.l}" y="${y0 + m.t}" width="${iw}" height="${ih}" fill="none" stroke="#888"/>`];
  for (const t of niceTicks(xlo, xhi)) parts.push(`<line x1="${X(t)}" x2="${X(t)}" y1="${y0 + m.t + ih}" y2="${y0 + m.t + ih + 4}" stroke="#888"/><text x="${X(t)}" y="${y0 + m.t + ih + 16}" font-size="11" text-anchor="middle">${t}</text>`);
  const yt = panel.yTicks || niceTicks(ylo, yhi).map((t) => [t, t]);
  for (const [t, label] of yt) parts.push(`<line x1="${x0 + m.l - 4}" x2="${x0 + m.l}" y1="${Y(t)}" y2="${Y(t)}" stroke="#888"/><text x="${x0 + m.l - 6}" y="${Number(Y(t)) + 4}" font-size="11" text-anchor="end">${esc(label)}</text>`);
  parts.push(`<text x="${x0 + m.l + iw / 2}" y="${y0 + h - 6}" font-size="12" text-anchor="middle">${esc(panel.xLabel)}</text>`);
  if (panel.yLabel) parts.push(`<text transform="translate(${x0 + 14},${y0 + m.t + ih / 2}) rotate(-90)" font-size="12" text-anchor="middle">${esc(panel.yLabel)}</text>`);
  let ly = y0 + m.t + 12;
  for (const s of panel.series) {
    let d = "";
    const y = s.y;
    for (let i = 0; i < xs.length; i++) {
      if (!Number.isFinite(y[i])) continue;
      // A sample equal to both neighbours adds nothing to the path: exact for steps, small files.
      if (i > 0 && i < xs.length - 1 && y[i] === y[i - 1] && y[i] === y[i + 1]) continue;
      if (s.step && d && i > 0 && y[i] !== y[i - 1]) d += `L${X(xs[i])},${Y(y[i - 1])}`;
      d += `${d ? "L" : "M"}${X(xs[i])},${Y(y[i])}`;
    }
    parts.push(`<path d="${d}" fill="none" stroke="${s.color}" stroke-width="${s.width || 1.5}"${s.dash ? ` stroke-dasharray="${s.dash.join(",")}"` : ""}/>`);
    if (s.legend !== false) {
      parts.push(`<line x1="${x0 + m.l + iw - 110}" x2="${x0 + m.l + iw - 90}" y1="${ly - 4}" y2="${ly - 4}" stroke="${s.color}" stroke-width="2"${s.dash ? ` stroke-dasharray="${s.dash.join(",")}"` : ""}/><text x="${x0 + m.l + iw - 86}" y="${ly}" font-size="11">${esc(s.label)}</text>`);
      ly += 14;
    }
  }
  return parts.join("\n");
}

function downloadSvg() {
  const res = state.last;
  if (!res) return;
  const runs = res.runs.filter((r) => r.trace);
  const W = 1200, cols = runs.length > 1 ? 2 : 1, pw = W / cols, ph = 300;
  const panels = [];
  runs.forEach((run, i) => {
    const { nodes, data, series } = pressureSeries(run, res.system);
    panels.push(svgPanel((i % cols) * pw, Math.floor(i / cols) * ph, pw, ph, {
      title: mechLabel(run.mechanism), x: data[0], xLabel: "t (s)", yLabel: "p (kPa, gauge)",
      series: series.slice(1).map((s, k) => ({ label: s.label, color: s.stroke, dash: s.dash, width: s.width, y: data[k + 1], legend: k < nodes.length || undefined })),
    }));
  });
  let H = Math.ceil(runs.length / cols) * ph;
  const vrun = runs.find((r) => r.mechanism === state.view);
  if (vrun) {
    const v = valveLanes(vrun, res.system);
    // The same last seconds as the page's valve plot.
    const t = v.data[0];
    const from = t.findIndex((x) => x >= t[t.length - 1] - VALVE_WINDOW_S);
    v.data = v.data.map((col) => col.slice(from));
    const vh = 80 + 34 * v.n;
    panels.push(svgPanel(0, H, W, vh, {
      title: `${mechLabel(vrun.mechanism)}: valve commands (dashed) and open degrees Γ (solid), the last ${VALVE_WINDOW_S} s`, x: v.data[0], xLabel: "t (s)",
      yRange: [-0.15, v.n], yTicks: v.lanes.map((k, i) => [k + 0.4, v.names[i]]),
      series: v.series.slice(1).map((s, k) => ({ label: s.label, color: s.stroke, dash: s.dash, width: s.width, step: k % 2 === 0, y: v.data[k + 1], legend: false })),
    }));
    H += vh;
  }
  const svg = `<svg xmlns="http://www.w3.org/2000/svg" width="${W}" height="${H}" viewBox="0 0 ${W} ${H}" font-family="DejaVu Sans, sans-serif">\n<rect width="100%" height="100%" fill="#fff"/>\n${panels.join("\n")}\n</svg>\n`;
  download(`${baseName()}_plots.svg`, new Blob([svg], { type: "image/svg+xml" }));
}

// ---------------------------------------------------------------------------------------------
// Loading a system: embedded by name, or a file's text.

async function loadEmbedded(name, keep = {}) {
  const res = await simEngine.call("system_toml", { name });
  if (!res.ok) {
    showError(res.error);
    return;
  }
  state.system = name;
  $("#system").value = name;
  useToml(res.toml, res.label || `${name}.toml`, keep);
}

function useToml(text, label, keep = {}) {
  state.base = { text, label };
  state.parts = systemParts(text);
  state.touched = keep.touched || {};
  state.mechanisms = keep.mechanisms || null;
  state.view = keep.view || null;
  $("#toml").value = text;
  charts.key = null; // new system: new chart shapes
  buildControls();
  simulateSoon();
}

function useCustom(text, label) {
  state.system = null;
  $("#system").value = "";
  useToml(text, label);
}

// ---------------------------------------------------------------------------------------------
// Start.

async function start() {
  simEngine = new Engine(PREFER);
  const init = await simEngine.ready;
  const badge = $("#engine");
  if (!init.ok) {
    badge.textContent = "engine: none";
    badge.dataset.engine = "none";
    setStatus(`no engine could be loaded: ${init.error.message}`, "bad");
    return;
  }
  engineKind = init.engine;
  badge.dataset.engine = engineKind;
  badge.textContent = engineKind === "wasm" ? "engine: WebAssembly (in your browser)" : "engine: airloop serve (JSON API)";
  if (init.why) badge.title = `WebAssembly not used: ${init.why}`;
  window.airloop.engine = engineKind;
  // The sweep computes with the engine the page shows.
  sweepEngine = new Engine(engineKind);

  const sys = await simEngine.call("systems");
  const list = sys.ok && Array.isArray(sys.systems) ? sys.systems : [];
  $("#system").replaceChildren(...list.map((s) => el("option", { value: s.name, text: s.name, title: s.description || "" })),
    el("option", { value: "", text: "(your file)" }));

  $("#system").addEventListener("change", (ev) => ev.target.value && loadEmbedded(ev.target.value));
  $("#upload").addEventListener("change", async (ev) => {
    const f = ev.target.files[0];
    if (f) useCustom(await f.text(), f.name);
  });
  $("#apply-toml").addEventListener("click", () => useCustom($("#toml").value, "pasted.toml"));
  $("#reset").addEventListener("click", () => useToml(state.base.text, state.base.label));
  $("#valve-mech").addEventListener("change", (ev) => {
    state.view = ev.target.value;
    writeUrl();
    if (state.last) drawValves(state.last.runs.find((r) => r.mechanism === state.view && r.trace));
  });
  $("#dl-toml").addEventListener("click", () => {
    const text = state.last?.toml ?? state.base?.text;
    if (text) download(`${baseName()}.toml`, new Blob([text], { type: "application/toml" }));
  });
  $("#dl-csv").addEventListener("click", downloadCsv);
  $("#dl-png").addEventListener("click", downloadPng);
  $("#dl-svg").addEventListener("click", downloadSvg);
  $("#sw-run").addEventListener("click", runSweep);
  $("#sw-stop").addEventListener("click", () => {
    sweepEngine.restart("stopped by you");
  });

  const fromUrl = await readUrl();
  if (fromUrl.sweep) state.sweep = fromUrl.sweep;
  $("#sw-from").value = state.sweep.from;
  $("#sw-to").value = state.sweep.to;
  $("#sw-step").value = state.sweep.step;
  const keep = { touched: fromUrl.touched, mechanisms: fromUrl.mechanisms, view: fromUrl.view };
  if (fromUrl.base) {
    state.system = null;
    $("#system").value = "";
    useToml(fromUrl.base.text, fromUrl.base.label, keep);
  } else {
    const name = list.some((s) => s.name === fromUrl.system) ? fromUrl.system : list.find((s) => s.name === "double_bellows") ? "double_bellows" : list[0]?.name;
    if (name) await loadEmbedded(name, keep);
  }
  window.addEventListener("hashchange", () => {
    if (location.hash !== hashWritten) location.reload();
  });
}

// Offline after the first visit: a service worker keeps the page's files (network first, so a
// new version is used when the network is there). Optional: without it the page still computes
// locally with the wasm engine once loaded.
if ("serviceWorker" in navigator && !query.has("nosw")) {
  navigator.serviceWorker.register(new URL("sw.js", import.meta.url)).catch(() => {});
}

start().catch((e) => setStatus(`the page failed to start: ${e.message}`, "bad"));
