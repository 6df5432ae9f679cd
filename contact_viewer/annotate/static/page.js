// The annotate page: the Rerun web viewer (the notebook widget's widget.js, driven through a
// small stand-in for the anywidget model) beside the tune session's controls. Every action
// goes to the server (POST api/action), which runs it on the session, logs the new generation
// into the recording the viewer shows, saves the label file and answers with the new state.
// Times on the page are seconds from the bag's first message. Under the viewer, the aligned
// editing strip (strip.js) draws the same cursor and intervals on one time axis.

import { Strip } from "./strip.js";

const CONFIG = JSON.parse(document.getElementById("config").textContent);
const PAGE_ID = (crypto.randomUUID ? crypto.randomUUID() : String(Math.random()).slice(2));
const API = CONFIG.base + "/api/";
const POLL_MS = 1000;
// Seconds after the session is ready before the edits are enabled even if the viewer never
// confirmed it holds the recording (a browser without WebGL shows no viewer at all).
const VIEWER_WAIT_S = 60;
// Tries of the seek to the open time, 300 ms apart: until the viewer answers (a busy machine
// takes long to stream the recording into it).
const OPEN_TRIES = 200;

// Class colours of the viewer's lanes (the server's segments.classes.CLASS_COLORS; unknown: grey).
const classColor = (label) => page.state?.colors?.[label] || "#9e9e9e";

// Shortcuts: the keys `contact-viewer tune` binds on a terminal, sent by the server
// (CONFIG.keys: session/tune_input.py's table): actions, key -> the action it sends (an edit
// names the edit; editAction adds where), and nudges, key -> seconds the cursor moves.
const KEYS = CONFIG.keys.actions;
const NUDGES = CONFIG.keys.nudges;

const page = {
  state: null,        // the server's last state
  // the viewer's time cursor, seconds from the bag's first message (?t=SECONDS: where it opens)
  cursor_s: Number(new URLSearchParams(location.search).get("t")) || 0,
  timeline: null,     // the viewer's active timeline
  lastTimeCtrl: null, // the last time_ctrl message sent to the viewer
  viewerReady: false,
  opened: false,      // the viewer has opened the recording
  viewer_s: null,     // the time the viewer last reported
  seeking: null,      // a seek sent until the viewer reports it
  events: [],         // the viewer's events seen (tests read them)
  busy: false,
  answers: 0,         // the server's answers to actions so far, and the last one
  lastAnswer: null,
  latencies: [],      // ms from a control's change to the server's answer (relogged and saved)
  networkLatencies: [], // the same requests' ms from sent to answered, as the network saw them
  userMoved: new URLSearchParams(location.search).has("t"), // the cursor was placed (?t=)
  viewerHasData: false, // the viewer opened the recording and moved its cursor to the open time
  readySince: null,   // performance.now() when the session was first seen ready
  selected: null,     // the interval selected in the strip (the edits act on it), or null
  strip: null,        // the editing strip (strip.js)
  stripGeneration: null, // the generation whose strip data is shown
  dropLatencies: [],  // ms from releasing a dragged edge to the lane redrawn in the strip
};
window.annotatePage = page;
page.seekTo = (t_s) => userSeek(t_s);  // for scripts driving the page

const $ = (id) => document.getElementById(id);

// -- the web viewer -------------------------------------------------------------------------

// The widget's model: the anywidget interface it uses (get, set, on, send, save_changes).
class WidgetModel {
  constructor(attrs) { this.attrs = attrs; this.handlers = new Map(); }
  get(key) { return this.attrs[key]; }
  set(key, value) {
    this.attrs[key] = value;
    for (const h of this.handlers.get("change:" + key) || []) h(null, value);
  }
  on(name, handler) {
    if (!this.handlers.has(name)) this.handlers.set(name, []);
    this.handlers.get(name).push(handler);
  }
  off(name, handler) {
    const list = this.handlers.get(name) || [];
    this.handlers.set(name, handler ? list.filter((h) => h !== handler) : []);
  }
  save_changes() {}
  send(message) { onViewerMessage(message); }   // widget -> page
  post(message) {                                // page -> widget ("msg:custom")
    for (const h of this.handlers.get("msg:custom") || []) h(message, []);
  }
}

const model = new WidgetModel({
  _url: CONFIG.grpc_url, _width: "auto", _height: viewerHeight(), _panel_states: null,
  _theme: null, _fallback_token: null,
});

function viewerHeight() { return Math.max(200, Math.floor($("viewer").clientHeight || window.innerHeight)); }
window.addEventListener("resize", () => model.set("_height", viewerHeight()));

function onViewerMessage(message) {
  if (message === "ready") { page.viewerReady = true; return; }
  let event;
  try { event = typeof message === "string" ? JSON.parse(message) : message; } catch { return; }
  event.page_ms = Math.round(performance.now());  // when the page got it
  page.events.push(event);
  if (page.events.length > 500) page.events.shift();
  if (event.type === "timeline_change") {
    // Another timeline (the user's choice, or a layout sent after a change): each has a
    // cursor of its own, so put the new one at the page's instant.
    page.timeline = event.timeline;
    page.viewer_s = null;
    seek(page.cursor_s);
    return;
  }
  if (event.type === "time_update" && event.time != null) {
    // Bag nanoseconds do not fit a double: take the integer from the event's text.
    const m = typeof message === "string" ? /"time"\s*:\s*(-?\d+)(?![.\deE])/.exec(message) : null;
    const ns = m ? BigInt(m[1]) : BigInt(Math.round(Number(event.time)));
    const t = viewerTimeToSeconds(ns, page.timeline);
    if (t == null) return;
    page.viewer_s = t;
    if (page.seeking && Math.abs(t - page.seeking.t_s) >= 1e-6) return;  // not there yet
    page.seeking = null;
    page.cursor_s = t;
    if (page.opened && !page.viewerHasData && page.openTarget != null &&
        Math.abs(t - page.openTarget) < 1e-6) {
      page.viewerHasData = true;  // the viewer has the recording and its time at the open
      render(page.state);
    }
    showCursor();
  }
  if (event.type === "recording_open" && !page.opened) {
    page.opened = true;  // start paused at the bag's start, not following the live data
    setTimeout(() => seek(page.cursor_s, page.openTarget != null ? OPEN_TRIES : 10), 500);
  }
}

// The viewer's time on a timeline (BigInt nanoseconds: bag time, or from the bag's start),
// in seconds from the bag's first message.
function viewerTimeToSeconds(ns, timeline) {
  const st = page.state;
  if (!st) return null;
  const kind = st.timelines[timeline || defaultTimeline(st)];
  if (kind === "timestamp") return Number(ns - BigInt(st.start_ns)) / 1e9;
  if (kind === "duration") return Number(ns) / 1e9;
  return null;
}

// The timeline the layouts show until the viewer names one: seconds from the bag's start (a
// duration timeline) where the recording has it, else the bag's wall clock. A seek on another
// timeline would switch the viewer to it.
function defaultTimeline(st) {
  const seconds = Object.keys(st.timelines).find((name) => st.timelines[name] === "duration");
  return seconds || "bag_time";
}

// A seek the user asked for (the open no longer moves the cursor to the first frame).
function userSeek(t_s) { page.userMoved = true; seek(t_s); }

function seek(t_s, tries = 10) {
  const st = page.state;
  if (!st) return;
  t_s = Math.min(Math.max(0, t_s), st.duration_s ?? t_s);
  page.cursor_s = t_s;
  showCursor();
  const ns = BigInt(Math.round(t_s * 1e9));
  const timeline = page.timeline && st.timelines[page.timeline] ? page.timeline
    : defaultTimeline(st);
  const msg = { type: "time_ctrl", timeline, play: false };
  if (st.timelines[timeline] === "duration") msg.duration_nanos = ns.toString();
  else msg.timestamp_nanos = (BigInt(st.start_ns) + ns).toString();
  page.seeking = { t_s, msg, tries: 0, most: tries };
  sendSeek();
}

// Send the pending seek until the viewer reports its cursor there (a viewer still receiving
// the recording may not have the time yet, or may be following the live data).
function sendSeek() {
  const pending = page.seeking;
  if (!pending) return;
  if (pending.tries > 0 && page.viewer_s != null && Math.abs(page.viewer_s - pending.t_s) < 1e-6) {
    page.seeking = null;
    return;
  }
  if (pending.tries >= pending.most) { page.seeking = null; return; }
  pending.tries += 1;
  if (page.viewerReady) { model.post(pending.msg); page.lastTimeCtrl = pending.msg; }
  setTimeout(sendSeek, 300);
}

async function startViewer() {
  const mod = await import(CONFIG.base + "/viewer/widget.js");
  mod.default.render({ model, el: $("viewer") });
}

// -- the server -----------------------------------------------------------------------------

async function fetchState() {
  const r = await fetch(API + "state?page=" + PAGE_ID, { cache: "no-store" });
  if (!r.ok) throw new Error("the server answered " + r.status);
  return r.json();
}

async function act(action) {
  if (page.busy) return null;
  page.busy = true;
  const started = performance.now();
  const url = new URL(API + "action?page=" + PAGE_ID + "&n=" + page.answers, location.href).href;
  try {
    const r = await fetch(url, {
      method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(action),
    });
    const answer = await r.json();
    const ms = performance.now() - started;
    if (answer.ok && answer.shown_ms != null) {
      page.latencies.push(ms);
      // The network's view of the same request (not delayed by a busy main thread).
      const timing = performance.getEntriesByName(url).pop();
      if (timing) page.networkLatencies.push(timing.responseEnd - timing.startTime);
    }
    if (answer.state) render(answer.state);
    showMessage(answer.message, answer.ok);
    page.lastAnswer = answer;
    page.answers += 1;
    return answer;
  } catch (err) {
    showMessage("the server does not answer: " + err, false);
    return null;
  } finally {
    page.busy = false;
  }
}

// An edit acts on the selected interval (its start / end moved to the cursor; the others at
// the cursor where it lies in the selection, else at the selection's middle), or, with none
// selected, at the cursor.
function editAction(name) {
  const sel = selectedInterval();
  let action = { op: "edit", name, t: page.cursor_s };
  if (sel && (name === "start" || name === "end")) {
    action = { op: "move", t: name === "start" ? sel.start_s : sel.end_s, to: page.cursor_s };
  } else if (sel && !(sel.start_s < page.cursor_s && page.cursor_s < sel.end_s)) {
    action.t = (sel.start_s + sel.end_s) / 2;
  }
  if (name === "relabel") action.label = $("relabel-class").value;
  return act(action);
}

function selectedInterval() {
  const i = page.strip?.selected;
  return i != null ? page.state?.intervals?.[i] ?? null : null;
}

// -- the strip ------------------------------------------------------------------------------

function startStrip() {
  $("strip-loading").remove();
  page.strip = new Strip($("strip-box"), {
    seek: (t) => userSeek(t),
    move: (t, to) => moveEdge(t, to),
    select: (i) => { page.selected = i; showCursor(); },
    color: (label) => classColor(label),
  });
}

async function moveEdge(t, to) {
  const released = page.strip.released;
  const answer = await act({ op: "move", t, to });
  if (answer?.ok) page.dropLatencies.push(page.strip.lastDrawn - released);
  else { page.strip.pending = null; page.strip.draw(); }
}

// The strip's rows for the current generation (fetched once a generation).
async function fetchStrip(generation) {
  if (page.stripGeneration === generation) return;
  page.stripGeneration = generation;
  const r = await fetch(API + "strip", { cache: "no-store" });
  if (!r.ok) { page.stripGeneration = null; return; }
  const data = await r.json();
  if (!page.strip) startStrip();
  page.strip.setData(data, API + "mel.png");
  if (page.state) page.strip.setIntervals(page.state.intervals);
}

// -- rendering ------------------------------------------------------------------------------

const fmt = (x) => Number(x).toFixed(3);

function showMessage(text, ok) {
  const box = $("message");
  box.textContent = text || "\u00a0";
  box.classList.toggle("refused", !ok);
}

function intervalAt(t) {
  const rows = page.state?.intervals || [];
  let i = rows.findIndex((s) => s.start_s <= t && t < s.end_s);
  if (i < 0) i = rows.findIndex((s) => s.end_s === t);
  return i;
}

function showCursor() {
  const input = $("cursor");
  if (document.activeElement !== input) input.value = fmt(page.cursor_s);
  const i = intervalAt(page.cursor_s);
  const card = $("current");
  const rows = page.state?.intervals || [];
  if (i < 0) {
    card.textContent = `no interval at ${fmt(page.cursor_s)} s`;
    card.style.borderLeftColor = "#555";
  } else {
    const s = rows[i];
    card.innerHTML = "";
    const b = document.createElement("b");
    b.textContent = s.label;
    card.append(b, ` #${i + 1}  ${fmt(s.start_s)}\u2013${fmt(s.end_s)} s  (${fmt(s.end_s - s.start_s)} s)  ${s.source}`);
    card.style.borderLeftColor = classColor(s.label);
  }
  card.dataset.index = String(i);
  const sel = page.strip?.selected ?? null;
  for (const tr of document.querySelectorAll("#intervals tbody tr")) {
    tr.classList.toggle("current", Number(tr.dataset.index) === i);
    tr.classList.toggle("selected", Number(tr.dataset.index) === sel);
  }
  const chosen = selectedInterval();
  $("edit-target").textContent = chosen
    ? `on #${sel + 1} ${chosen.label} ${fmt(chosen.start_s)}\u2013${fmt(chosen.end_s)} s (click it again to deselect)`
    : "at the cursor";
  page.strip?.setCursor(page.cursor_s);
}

function render(st) {
  const first = page.state === null;
  page.state = st;
  if (st.phase === "ready" && st.open_s !== undefined && page.readySince === null) {
    // Everything is logged: put the cursor on the first camera frame (the frame shown); the
    // viewer's answer at that time says it has the recording.
    page.readySince = performance.now();
    page.openTarget = page.userMoved ? page.cursor_s : st.open_s;
    setTimeout(() => seek(page.openTarget, OPEN_TRIES), 0);
    setTimeout(() => {
      if (page.viewerHasData) return;
      page.viewerHasData = true;
      page.viewerUnconfirmed = true;
      render(page.state);
    }, VIEWER_WAIT_S * 1000);
  }
  $("bag-name").textContent = st.bag_name;
  document.title = `${st.bag_name} \u2013 annotate`;
  const banner = $("banner");
  if (st.phase === "failed") {
    banner.hidden = false; banner.className = "banner error"; banner.textContent = st.error;
  } else if (st.phase === "loading") {
    banner.hidden = false; banner.className = "banner"; banner.textContent = "loading: " + st.message;
  } else if (st.params !== undefined && !page.viewerHasData) {
    banner.hidden = false; banner.className = "banner";
    banner.textContent = "loading: the viewer is receiving the bag; the edits wait for it";
  } else if (page.viewerUnconfirmed && !page.opened) {
    banner.hidden = false; banner.className = "banner";
    banner.textContent = `the viewer has not opened the recording after ${VIEWER_WAIT_S} s; the edits work, the viewer may not show them`;
  } else if (st.read_only) {
    banner.hidden = false; banner.className = "banner"; banner.textContent = "read-only: " + st.read_only;
  } else {
    banner.hidden = true;
  }
  const saved = st.saved === undefined ? "" : st.saved ? "saved" : "UNSAVED";
  $("label-state").textContent = st.label_path ? `${saved} \u2013 ${st.label_path}` : "";
  $("label-state").dataset.saved = String(st.saved);
  const editable = st.phase === "ready" && !st.read_only && st.params !== undefined &&
    page.viewerHasData;
  page.editable = editable;
  for (const el of document.querySelectorAll("#edit-box button, #edit-box select, #params-box input, #params-box select")) {
    el.disabled = !editable;
  }
  if (st.can_undo !== undefined) { $("undo").disabled = !editable || !st.can_undo; $("redo").disabled = !editable || !st.can_redo; }
  renderParams(st, editable);
  renderIntervals(st);
  if (st.phase === "ready" && st.params === undefined && $("strip-loading")) {
    $("strip-loading").textContent = "no editing strip: this page only shows the bag (read-only)";
  }
  if (st.params !== undefined && st.generation !== undefined) {
    if (page.strip) { page.strip.setEditable(editable); page.strip.setIntervals(st.intervals); }
    fetchStrip(st.generation).then(() => page.strip?.setEditable(page.editable));
  }
  if (st.t_contact !== undefined) {
    const lat = st.latency_ms != null ? `; last change shown in ${st.latency_ms.toFixed(0)} ms` : "";
    $("thresholds").textContent = `T_contact ${st.t_contact.toPrecision(3)}, T_non-contact ${st.t_non_contact.toPrecision(3)} (generation ${st.generation}${lat})`;
  }
  if (first) {
    const sel = $("relabel-class");
    for (const c of st.classes) sel.append(new Option(c, c));
    if (st.label && st.classes.includes(st.label)) sel.value = st.label;
  }
  showCursor();
}

function renderParams(st, editable) {
  const box = $("params");
  const preset = $("preset");
  if (st.presets && preset.options.length === 0) {
    preset.append(new Option("(custom)", ""));
    for (const p of st.presets) preset.append(new Option(p, p));
  }
  preset.value = st.preset && st.presets.includes(st.preset) ? st.preset : "";
  if (!st.params) return;
  for (const p of st.params) {
    let row = box.querySelector(`[data-param="${p.name}"]`);
    if (!row) {
      row = document.createElement("div");
      row.className = "param";
      row.dataset.param = p.name;
      const label = document.createElement("label");
      label.textContent = p.name + (p.unit ? ` (${p.unit})` : "");
      const range = document.createElement("input");
      range.type = "range"; range.id = "range-" + p.name;
      const number = document.createElement("input");
      number.type = "number"; number.id = "value-" + p.name;
      range.addEventListener("input", () => { number.value = range.value; });
      // A released slider (or a typed value) is one change: one entry in the history.
      range.addEventListener("change", () => setParam(p.name, Number(range.value)));
      number.addEventListener("change", () => setParam(p.name, Number(number.value)));
      label.htmlFor = range.id;
      row.append(label, range, number);
      box.append(row);
    }
    const [range, number] = row.querySelectorAll("input");
    range.min = p.min; range.max = p.max; range.step = p.step;
    number.step = p.step;
    if (document.activeElement !== range) range.value = p.value;
    if (document.activeElement !== number) number.value = p.value;
    range.disabled = number.disabled = !editable;
  }
}

function setParam(name, value) {
  const current = page.state?.params?.find((p) => p.name === name);
  if (!current || current.value === value || !Number.isFinite(value)) return;
  act({ op: "set", param: name, value });
}

function renderIntervals(st) {
  const body = $("intervals").querySelector("tbody");
  const rows = st.intervals || [];
  $("count").textContent = `${rows.length}`;
  body.innerHTML = "";
  rows.forEach((s, i) => {
    const tr = document.createElement("tr");
    tr.dataset.index = String(i);
    const sw = `<span class="swatch" style="background:${classColor(s.label)}"></span>`;
    tr.innerHTML = `<td>${i + 1}</td><td>${sw}</td><td>${fmt(s.start_s)}</td><td>${fmt(s.end_s)}</td><td>${s.source}</td>`;
    tr.children[1].append(s.label);
    tr.addEventListener("click", () => {
      userSeek((s.start_s + s.end_s) / 2);
      page.strip?.select(i);
    });
    body.append(tr);
  });
}

// -- controls -------------------------------------------------------------------------------

function wire() {
  for (const b of document.querySelectorAll("[data-edit]")) {
    b.addEventListener("click", () => editAction(b.dataset.edit));
  }
  $("undo").addEventListener("click", () => act({ op: "undo" }));
  $("redo").addEventListener("click", () => act({ op: "redo" }));
  $("save").addEventListener("click", () => act({ op: "save" }));
  $("preset").addEventListener("change", () => { if ($("preset").value) act({ op: "preset", name: $("preset").value }); });
  $("cursor").addEventListener("change", () => userSeek(Number($("cursor").value)));
  for (const [id, dt] of [["nudge-1", -1], ["nudge-01", -0.1], ["nudge+01", 0.1], ["nudge+1", 1]]) {
    $(id).addEventListener("click", () => userSeek(page.cursor_s + dt));
  }
  document.addEventListener("keydown", (e) => {
    const tag = (e.target && e.target.tagName) || "";
    if (tag === "INPUT" || tag === "SELECT" || tag === "TEXTAREA" || e.altKey || e.metaKey) return;
    if (e.ctrlKey) {  // ctrl+r: redo, not the browser's reload
      const k = KEYS["ctrl+" + e.key];
      if (k) { e.preventDefault(); keyAction(k); }
      return;
    }
    if (page.strip && page.strip.key(e)) { e.preventDefault(); return; }
    if (e.key in NUDGES) { userSeek(page.cursor_s + NUDGES[e.key]); e.preventDefault(); return; }
    const k = KEYS[e.key];
    if (!k || !page.editable) return;
    e.preventDefault();
    keyAction(k);
  });
}

function keyAction(k) {
  if (k.op === "edit") editAction(k.name);
  else act(k);
}

async function poll() {
  try {
    const st = await fetchState();
    // The polls' timings are not read: dropped, so the browser's buffer (250 entries by
    // default) keeps room for the actions' (act reads each right after its answer).
    if (!page.busy) { performance.clearResourceTimings(); render(st); }
  } catch (err) {
    const banner = $("banner");
    banner.hidden = false; banner.className = "banner error";
    banner.textContent = "the annotate server has stopped (" + err.message + "); the label file holds every change made";
  }
  setTimeout(poll, POLL_MS);
}

wire();
render(await fetchState());
setTimeout(poll, POLL_MS);
startViewer().catch((err) => {
  const box = $("fatal"); box.hidden = false; box.textContent = "The viewer could not start: " + err;
});
