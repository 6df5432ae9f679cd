// The aligned editing strip: the envelope (dB) with both thresholds, the interval lanes (the
// labels; the force check's contact and disagreement), |F| and the whole-bag mel, drawn on
// one canvas with ONE time -> x mapping (xOf), so an instant is the same column in every row.
// Row names, legends and y ticks live in the left gutter, never over the data.
//
// Mouse: click or drag the background to move the time cursor; drag an interval's edge in
// the labels lane to move it (snapped to envelope frames, the new time shown, Esc cancels);
// click an interval to select it; wheel zooms about the mouse (shift-wheel pans); shift-drag
// or a drag on the time axis pans. Keys (handled through Strip.key): + / - zoom, arrows pan,
// 0 or Home shows the whole bag. Times are seconds from the bag's first message.

export const CURSOR_COLOR = "#00ffff";  // the cursor's colour: found in screenshots by tests
const GUTTER = 124;     // px of the left gutter (row labels, legends, ticks)
const RIGHT = 12;       // px right of the plot
const GAP = 3;          // px between rows
const EDGE_GRAB_PX = 6; // how near an edge a press grabs it
const MIN_SPAN_S = 0.5; // the narrowest view
const THRESHOLD_COLORS = { contact: "#ff7043", non_contact: "#ffd54f" };
const DISAGREEMENT_COLORS = { audio_only: "#e53935", force_only: "#8e24aa" };

const ROWS = [
  { key: "axis", h: 18, label: "" },
  { key: "envelope", h: 96, label: "envelope E (dB)" },
  { key: "labels", h: 26, label: "labels" },
  { key: "prediction", h: 12, label: "model prediction", needs: "model" },
  { key: "errors", h: 12, label: "model errors (truth -> prediction)", needs: "model" },
  { key: "force_contact", h: 12, label: "force contact", needs: "force" },
  { key: "force_check", h: 12, label: "force vs audio disagreement", needs: "force" },
  { key: "force", h: 58, label: "|F| (N, bias-free)", needs: "force" },
  { key: "mel", h: 66, label: "mel spectrogram (whole bag)", needs: "mel" },
];
const ERROR_COLOR = "#e53935";

const clamp = (x, lo, hi) => Math.min(Math.max(x, lo), hi);
const fmt = (t) => Number(t).toFixed(3);

export class Strip {
  // box: the element to draw in; hooks: {seek(t), move(t, to), select(i|null), color(label)}.
  constructor(box, hooks) {
    this.box = box;
    this.hooks = hooks;
    this.canvas = document.createElement("canvas");
    this.canvas.id = "strip-canvas";
    this.canvas.tabIndex = 0;
    this.labels = document.createElement("div");
    this.labels.className = "strip-labels";
    this.readout = document.createElement("div");
    this.readout.className = "strip-readout";
    this.readout.hidden = true;
    box.append(this.canvas, this.labels, this.readout);
    this.ctx = this.canvas.getContext("2d");
    this.data = null;        // the server's strip payload (api/strip)
    this.intervals = [];     // the current intervals (from the page's state: newest first)
    this.cursor_s = 0;
    this.t0 = 0; this.t1 = 1; // the visible span
    this.selected = null;    // index of the selected interval
    this.drag = null;        // {kind: "edge"|"seek"|"pan"|"select", ...}
    this.pending = null;     // a dropped edge {t, to} drawn until the server answers
    this.editable = false;
    this.mel = null;         // the mel image, once loaded
    this.draws = 0;          // frames drawn (tests and the benchmark read it)
    this.lastDrawn = 0;      // performance.now() after the last frame
    this.rows = [];
    this._pending = false;
    this._wire();
    new ResizeObserver(() => this.layout()).observe(box);
  }

  // -- data ---------------------------------------------------------------------------------

  setData(data, melUrl) {
    const first = this.data === null;
    this.data = data;
    const env = data.envelope;
    const values = env.db || env.max_db || [];
    const lows = env.db || env.min_db || [];
    let hi = -Infinity, lo = Infinity;
    for (const v of values) hi = Math.max(hi, v);
    const sorted = Float64Array.from(lows).sort();
    lo = sorted.length ? sorted[Math.floor(sorted.length * 0.01)] : -100;
    const th = data.thresholds_db;
    this.envRange = [Math.min(lo, th.non_contact) - 6, Math.max(hi, th.contact) + 4];
    if (data.force) {
      const f = data.force.n || data.force.max_n || [];
      let fmax = data.force.threshold_n || 0;
      for (const v of f) fmax = Math.max(fmax, v);
      this.forceMax = fmax * 1.08 || 1;
    }
    if (first) {
      this.t0 = 0; this.t1 = Math.max(data.duration_s, MIN_SPAN_S);
      if (data.mel && melUrl) {
        const img = new Image();
        img.onload = () => { this.mel = img; this.draw(); };
        img.src = melUrl;
      }
      this.layout();  // the rows this bag has
    }
    this._legends();
    this.draw();
  }

  setIntervals(intervals) {
    this.pending = null;  // the server's intervals replace a move drawn ahead of them
    const before = this.selected != null ? this.intervals[this.selected] : null;
    this.intervals = intervals || [];
    if (before) {  // keep the selection on the interval it was (its edges may have moved)
      const mid = (before.start_s + before.end_s) / 2;
      const i = this.intervals.findIndex((s) => s.start_s === before.start_s && s.end_s === before.end_s);
      const j = i >= 0 ? i : this.intervals.findIndex((s) => s.start_s <= mid && mid < s.end_s);
      this.selected = j >= 0 ? j : null;
    }
    this.draw();
  }

  setCursor(t) {
    this.cursor_s = t;
    if (!this.drag && (t < this.t0 || t > this.t1)) {  // follow the cursor out of the view
      const span = this.t1 - this.t0;
      this._view(t - span / 2, t + span / 2);
    }
    this.schedule();
  }

  setEditable(editable) { this.editable = editable; }

  select(i) {
    this.selected = i;
    this.hooks.select?.(i);
    this.draw();
  }

  // -- geometry -----------------------------------------------------------------------------

  get plotW() { return Math.max(10, this.width - GUTTER - RIGHT); }
  xOf(t) { return GUTTER + (t - this.t0) / (this.t1 - this.t0) * this.plotW; }
  tOf(x) { return this.t0 + (x - GUTTER) / this.plotW * (this.t1 - this.t0); }
  column(t) { return Math.round(this.xOf(t)); }  // the pixel column an instant is drawn in

  // What tests measure: the plot's place on the page and each row's, CSS pixels.
  geometry() {
    const r = this.canvas.getBoundingClientRect();
    return { left: r.left, top: r.top, gutter: GUTTER, plotW: this.plotW, t0: this.t0, t1: this.t1,
      rows: this.rows.map((row) => ({ key: row.key, top: r.top + row.top, h: row.h })) };
  }

  layout() {
    const rows = [];
    let y = 0;
    for (const row of ROWS) {
      if (row.needs && !(this.data && this.data[row.needs])) continue;
      rows.push({ ...row, top: y });
      y += row.h + GAP;
    }
    this.rows = rows;
    this.width = Math.max(200, Math.floor(this.box.clientWidth));
    this.height = y;
    const dpr = window.devicePixelRatio || 1;
    this.canvas.width = Math.round(this.width * dpr);
    this.canvas.height = Math.round(this.height * dpr);
    this.canvas.style.width = this.width + "px";
    this.canvas.style.height = this.height + "px";
    this.ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    this._legends();
    this.draw();
  }

  row(key) { return this.rows.find((r) => r.key === key); }

  _view(t0, t1) {
    const dur = Math.max(this.data?.duration_s ?? 1, MIN_SPAN_S);
    let span = clamp(t1 - t0, MIN_SPAN_S, dur);
    let a = (t0 + t1) / 2 - span / 2;
    a = clamp(a, 0, dur - span);
    this.t0 = a; this.t1 = a + span;
    this.schedule();
  }

  zoom(factor, about) {
    const t = about ?? this.cursor_s;
    this._view(t - (t - this.t0) * factor, t + (this.t1 - t) * factor);
  }

  pan(fraction) {
    const d = (this.t1 - this.t0) * fraction;
    this._view(this.t0 + d, this.t1 + d);
  }

  whole() { this._view(0, this.data?.duration_s ?? 1); }

  // The envelope frame edge nearest t (where the automatic boundaries lie).
  snap(t) {
    const f = this.data?.frame;
    if (!f) return t;
    return f.edge0_s + Math.round((t - f.edge0_s) / f.hop_s) * f.hop_s;
  }

  // -- input --------------------------------------------------------------------------------

  key(e) {  // true when the strip used the key
    if (e.key === "Escape" && this.drag) { this.cancel(); return true; }
    if (e.key === "+" || e.key === "=") { this.zoom(0.5); return true; }
    if (e.key === "-" || e.key === "_") { this.zoom(2); return true; }
    if (e.key === "ArrowLeft") { this.pan(-0.2); return true; }
    if (e.key === "ArrowRight") { this.pan(0.2); return true; }
    if (e.key === "0" || e.key === "Home") { this.whole(); return true; }
    return false;
  }

  cancel() {
    this.drag = null;
    this.readout.hidden = true;
    this.draw();
  }

  _edgeAt(x) {  // the boundary within EDGE_GRAB_PX of x in the labels lane, or null
    let best = null;
    for (const s of this.intervals) {
      for (const t of [s.start_s, s.end_s]) {
        const d = Math.abs(this.xOf(t) - x);
        if (d <= EDGE_GRAB_PX && (!best || d < best.d)) best = { t, d };
      }
    }
    return best ? best.t : null;
  }

  _intervalAt(t) { return this.intervals.findIndex((s) => s.start_s <= t && t < s.end_s); }

  _wire() {
    const c = this.canvas;
    const pos = (e) => { const r = c.getBoundingClientRect(); return [e.clientX - r.left, e.clientY - r.top]; };
    const rowAt = (y) => this.rows.find((r) => y >= r.top && y < r.top + r.h + GAP);
    c.addEventListener("mousedown", (e) => {
      if (e.button !== 0 || !this.data) return;
      const [x, y] = pos(e);
      const row = rowAt(y);
      c.focus({ preventScroll: true });
      e.preventDefault();
      if (e.shiftKey || row?.key === "axis" || x < GUTTER) {
        this.drag = { kind: "pan", x, t0: this.t0, t1: this.t1 };
        return;
      }
      if (row?.key === "labels") {
        const edge = this.editable ? this._edgeAt(x) : null;
        if (edge != null) {
          this.drag = { kind: "edge", t: edge, to: edge, x };
          this._readout(x);
          this.draw();
          return;
        }
        const i = this._intervalAt(this.tOf(x));
        this.drag = { kind: "select", x, i };
        return;
      }
      this.drag = { kind: "seek" };
      this.hooks.seek(clamp(this.tOf(x), 0, this.data.duration_s));
    });
    window.addEventListener("mousemove", (e) => {
      const d = this.drag;
      if (!d) return;
      const [x] = pos(e);
      if (d.kind === "pan") {
        const dt = (x - d.x) / this.plotW * (d.t1 - d.t0);
        this._view(d.t0 - dt, d.t1 - dt);
      } else if (d.kind === "edge") {
        d.to = this.snap(clamp(this.tOf(x), 0, this.data.duration_s));
        this._readout(this.xOf(d.to));
        this.schedule();
      } else if (d.kind === "seek") {
        this.hooks.seek(clamp(this.tOf(x), 0, this.data.duration_s));
      } else if (d.kind === "select" && Math.abs(x - d.x) > 3) {
        this.drag = { kind: "seek" };  // a drag along the lane moves the cursor
      }
    });
    window.addEventListener("mouseup", () => {
      const d = this.drag;
      if (!d) return;
      this.drag = null;
      this.readout.hidden = true;
      if (d.kind === "edge") {
        this.released = performance.now();
        if (Math.abs(d.to - d.t) > 1e-9) {
          this.pending = { t: d.t, to: d.to };  // drawn there until the server answers
          this.hooks.move(d.t, d.to);
        }
        this.draw();
      } else if (d.kind === "select") {
        this.select(d.i >= 0 && d.i !== this.selected ? d.i : null);
      }
    });
    c.addEventListener("wheel", (e) => {
      if (!this.data) return;
      e.preventDefault();
      const [x] = pos(e);
      if (e.shiftKey || Math.abs(e.deltaX) > Math.abs(e.deltaY)) {
        this.pan((e.deltaX || e.deltaY) / 500);
      } else {
        this.zoom(Math.exp(e.deltaY / 300), this.tOf(clamp(x, GUTTER, GUTTER + this.plotW)));
      }
    }, { passive: false });
    c.addEventListener("mousemove", (e) => {  // the full text of what is under the mouse
      if (this.drag || !this.data) return;
      const [x, y] = pos(e);
      const row = rowAt(y);
      const t = this.tOf(x);
      let text = x >= GUTTER ? `${fmt(t)} s` : "";
      if (row?.key === "labels") {
        const i = this._intervalAt(t);
        const s = this.intervals[i];
        if (s) text = `#${i + 1} ${s.label} ${fmt(s.start_s)}\u2013${fmt(s.end_s)} s (${s.source})`;
        if (this.editable && this._edgeAt(x) != null) { c.style.cursor = "ew-resize"; text += "; drag the edge to move it"; }
        else c.style.cursor = "pointer";
      } else if (row?.key === "prediction" || row?.key === "errors") {
        const w = this.data.model[row.key].find(([a, b]) => a <= t && t < b);
        if (w) text = `${row.key === "errors" ? "error" : "predicted"}: ${w[2]} ${fmt(w[0])}\u2013${fmt(w[1])} s`;
        c.style.cursor = "crosshair";
      } else c.style.cursor = row?.key === "axis" ? "grab" : "crosshair";
      c.title = text;
    });
  }

  _readout(x) {
    const d = this.drag;
    this.readout.hidden = false;
    const delta = d.to - d.t;
    this.readout.textContent = `${fmt(d.to)} s (${delta >= 0 ? "+" : "\u2212"}${(Math.abs(delta) * 1e3).toFixed(1)} ms)`;
    this.readout.style.left = `${clamp(x + 6, GUTTER, this.width - 150)}px`;
  }

  // -- drawing ------------------------------------------------------------------------------

  schedule() {
    if (this._pending) return;
    this._pending = true;
    requestAnimationFrame(() => { this._pending = false; this.draw(); });
  }

  _legends() {  // row names and legends in the gutter, as HTML (a title holds the full text)
    this.labels.innerHTML = "";
    for (const row of this.rows) {
      if (!row.label) continue;
      const div = document.createElement("div");
      div.className = "strip-label";
      div.dataset.row = row.key;
      div.style.top = row.top + "px";
      div.style.height = row.h + "px";
      div.style.width = (GUTTER - 34) + "px";
      const name = document.createElement("span");
      name.textContent = row.label;
      name.title = row.label;
      div.append(name);
      if (row.key === "envelope" && this.data) {
        const th = this.data.thresholds_db;
        for (const [k, text] of [["contact", "T_contact"], ["non_contact", "T_non-contact"]]) {
          const item = document.createElement("span");
          item.className = "legend";
          item.style.color = THRESHOLD_COLORS[k];
          item.textContent = `\u2504 ${text} ${th[k].toFixed(1)}`;
          item.title = `${text}: ${th[k].toFixed(2)} dB (dashed line)`;
          div.append(item);
        }
      }
      this.labels.append(div);
    }
  }

  draw() {
    if (!this.data || !this.rows.length) return;
    const ctx = this.ctx;
    ctx.clearRect(0, 0, this.width, this.height);
    for (const row of this.rows) {
      ctx.save();
      ctx.fillStyle = "#181818";
      ctx.fillRect(GUTTER, row.top, this.plotW, row.h);
      ctx.beginPath();
      ctx.rect(GUTTER, row.top, this.plotW, row.h);
      ctx.clip();
      this["_draw_" + row.key]?.(row);
      ctx.restore();
      this._cursor(row);
    }
    this.draws += 1;
    this.lastDrawn = performance.now();
  }

  _cursor(row) {  // 1 px in CURSOR_COLOR at the cursor's column (and the dragged edge's)
    const ctx = this.ctx;
    const col = this.column(this.cursor_s);
    if (col >= GUTTER && col < GUTTER + this.plotW) {
      ctx.fillStyle = CURSOR_COLOR;
      ctx.fillRect(col, row.top, 1, row.h);
    }
    if (this.drag?.kind === "edge") {
      ctx.fillStyle = "#ffeb3b";
      ctx.fillRect(this.column(this.drag.to), row.top, 1, row.h);
    }
  }

  _draw_axis(row) {
    const ctx = this.ctx;
    const span = this.t1 - this.t0;
    const steps = [0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 30, 60, 120, 300, 600];
    const step = steps.find((s) => s * this.plotW / span >= 70) ?? 1200;
    const digits = step < 0.01 ? 3 : step < 0.1 ? 2 : step < 1 ? 1 : 0;
    ctx.fillStyle = "#9ab"; ctx.strokeStyle = "#556";
    ctx.font = "11px system-ui, sans-serif";
    ctx.textBaseline = "top";
    for (let t = Math.ceil(this.t0 / step) * step; t <= this.t1; t += step) {
      const x = this.column(t) + 0.5;
      ctx.beginPath(); ctx.moveTo(x, row.top + row.h - 5); ctx.lineTo(x, row.top + row.h); ctx.stroke();
      ctx.fillText(t.toFixed(digits) + " s", x + 3, row.top + 2);
    }
  }

  _y(row, v, lo, hi) { return row.top + row.h - 2 - (v - lo) / (hi - lo) * (row.h - 4); }

  // A series of values (one every dt from t0, or min/max buckets) as a line, or as one
  // vertical min-max bar a pixel column where more than one value falls in it.
  _series(row, t0, dt, lows, highs, lo, hi, color) {
    const ctx = this.ctx;
    const n = highs.length;
    const i0 = clamp(Math.floor((this.t0 - t0) / dt) - 1, 0, n);
    const i1 = clamp(Math.ceil((this.t1 - t0) / dt) + 2, 0, n);
    ctx.strokeStyle = color; ctx.fillStyle = color; ctx.lineWidth = 1;
    const perPx = (i1 - i0) / this.plotW;
    ctx.beginPath();
    if (perPx > 1) {
      let col = -1, mn = 0, mx = 0;
      const flush = () => { if (col >= 0) ctx.fillRect(col, this._y(row, mx, lo, hi), 1, Math.max(1, this._y(row, mn, lo, hi) - this._y(row, mx, lo, hi))); };
      for (let i = i0; i < i1; i++) {
        const c = Math.floor(this.xOf(t0 + i * dt));
        if (c !== col) { flush(); col = c; mn = lows[i]; mx = highs[i]; }
        else { mn = Math.min(mn, lows[i]); mx = Math.max(mx, highs[i]); }
      }
      flush();
    } else {
      for (let i = i0; i < i1; i++) {
        const x = this.xOf(t0 + i * dt);
        ctx.lineTo(x, this._y(row, highs[i], lo, hi));
        if (lows !== highs) ctx.lineTo(x, this._y(row, lows[i], lo, hi));
      }
      ctx.stroke();
    }
  }

  _hline(row, v, lo, hi, color, label) {
    const ctx = this.ctx;
    const y = Math.round(this._y(row, v, lo, hi)) + 0.5;
    ctx.strokeStyle = color; ctx.setLineDash([5, 3]); ctx.lineWidth = 1;
    ctx.beginPath(); ctx.moveTo(GUTTER, y); ctx.lineTo(GUTTER + this.plotW, y); ctx.stroke();
    ctx.setLineDash([]);
    if (label) {  // tick value in the gutter, outside the plot
      ctx.restore(); ctx.save();
      ctx.fillStyle = color; ctx.font = "10px system-ui, sans-serif"; ctx.textAlign = "right";
      ctx.textBaseline = "middle";
      ctx.fillText(label, GUTTER - 3, y);
      ctx.beginPath(); ctx.rect(GUTTER, row.top, this.plotW, row.h); ctx.clip();
    }
  }

  _draw_envelope(row) {
    const env = this.data.envelope;
    const [lo, hi] = this.envRange;
    const th = this.data.thresholds_db;
    this._series(row, env.t0_s, env.dt_s, env.db || env.min_db, env.db || env.max_db, lo, hi, "#64b5f6");
    this._hline(row, th.contact, lo, hi, THRESHOLD_COLORS.contact, th.contact.toFixed(0));
    this._hline(row, th.non_contact, lo, hi, THRESHOLD_COLORS.non_contact, th.non_contact.toFixed(0));
  }

  _shown() {  // the intervals as drawn: a dragged (or released, unanswered) edge at its place
    const d = this.drag?.kind === "edge" ? this.drag : this.pending;
    if (!d) return this.intervals;
    return this.intervals.map((s) => ({
      ...s,
      start_s: Math.abs(s.start_s - d.t) < 1e-9 ? d.to : s.start_s,
      end_s: Math.abs(s.end_s - d.t) < 1e-9 ? d.to : s.end_s,
    }));
  }

  _draw_labels(row) {
    const ctx = this.ctx;
    const shown = this._shown();
    const hatch = this._hatch();
    ctx.font = "11px system-ui, sans-serif"; ctx.textBaseline = "middle";
    shown.forEach((s, i) => {
      const x0 = this.xOf(s.start_s), x1 = this.xOf(s.end_s);
      if (x1 < GUTTER || x0 > GUTTER + this.plotW) return;
      const left = Math.round(x0), w = Math.max(1, Math.round(x1) - left);
      ctx.globalAlpha = s.contact ? (i % 2 ? 0.82 : 1) : (i % 2 ? 0.32 : 0.45);
      ctx.fillStyle = this.hooks.color(s.label);
      ctx.fillRect(left, row.top + 2, w, row.h - 4);
      ctx.globalAlpha = 1;
      if (s.manual || s.source === "manual") {  // manual: hatched and outlined
        ctx.fillStyle = hatch;
        ctx.fillRect(left, row.top + 2, w, row.h - 4);
        ctx.strokeStyle = "#fff"; ctx.lineWidth = 1;
        ctx.strokeRect(left + 0.5, row.top + 2.5, w - 1, row.h - 5);
      }
      // Every interval's edges, so two adjacent ones of one class (a split) show as two.
      ctx.fillStyle = "#000";
      ctx.fillRect(left, row.top + 2, 1, row.h - 4);
      if (i === this.selected) {
        ctx.strokeStyle = "#ffffff"; ctx.lineWidth = 2;
        ctx.strokeRect(left + 1, row.top + 1, w - 2, row.h - 2);
      }
      const visible0 = Math.max(left, GUTTER), visible1 = Math.min(left + w, GUTTER + this.plotW);
      if (visible1 - visible0 > 26) {
        ctx.fillStyle = "#fff";
        const text = s.label + (s.source === "manual" ? " \u270e" : "");
        ctx.fillText(this._fit(text, visible1 - visible0 - 8), visible0 + 4, row.top + row.h / 2);
      }
    });
  }

  _fit(text, width) {  // text shortened with an ellipsis to fit width px
    const ctx = this.ctx;
    if (ctx.measureText(text).width <= width) return text;
    let n = text.length;
    while (n > 1 && ctx.measureText(text.slice(0, n) + "\u2026").width > width) n -= 1;
    return text.slice(0, n) + "\u2026";
  }

  _hatch() {
    if (!this._hatchPattern) {
      const p = document.createElement("canvas");
      p.width = p.height = 8;
      const g = p.getContext("2d");
      g.strokeStyle = "rgba(255,255,255,0.45)"; g.lineWidth = 1.5;
      g.beginPath(); g.moveTo(0, 8); g.lineTo(8, 0); g.stroke();
      this._hatchPattern = this.ctx.createPattern(p, "repeat");
    }
    return this._hatchPattern;
  }

  _spans(row, spans, color) {
    const ctx = this.ctx;
    for (const [a, b, kind] of spans) {
      ctx.fillStyle = typeof color === "function" ? color(kind) : color;
      const left = Math.round(this.xOf(a));
      ctx.fillRect(left, row.top + 1, Math.max(1, Math.round(this.xOf(b)) - left), row.h - 2);
    }
  }

  _draw_force_contact(row) {
    this._spans(row, this.data.force.intervals || [], this.hooks.color(this.data.label));
  }

  _draw_force_check(row) {
    const spans = (this.data.force.disagreements || []).map((d) => [d.start_s, d.end_s, d.kind]);
    this._spans(row, spans, (k) => DISAGREEMENT_COLORS[k] || "#999");
  }

  _draw_prediction(row) {
    this._spans(row, this.data.model.prediction, (k) => this.hooks.color(k));
  }

  _draw_errors(row) {
    this._spans(row, this.data.model.errors, ERROR_COLOR);
  }

  _draw_force(row) {
    const f = this.data.force;
    const hi = this.forceMax;
    const t = f.t_s;
    const ctx = this.ctx;
    const n = t.length;
    const lows = f.n || f.min_n, highs = f.n || f.max_n;
    // Force samples are not evenly spaced: draw through their own times.
    let i0 = 0, i1 = n;
    while (i0 < n - 1 && t[i0 + 1] < this.t0) i0++;
    while (i1 > i0 + 1 && t[i1 - 2] > this.t1) i1--;
    ctx.strokeStyle = "#ba68c8"; ctx.fillStyle = "#ba68c8"; ctx.lineWidth = 1;
    if ((i1 - i0) / this.plotW > 1) {
      let col = -1, mn = 0, mx = 0;
      const flush = () => { if (col >= 0) ctx.fillRect(col, this._y(row, mx, 0, hi), 1, Math.max(1, this._y(row, mn, 0, hi) - this._y(row, mx, 0, hi))); };
      for (let i = i0; i < i1; i++) {
        const c = Math.floor(this.xOf(t[i]));
        if (c !== col) { flush(); col = c; mn = lows[i]; mx = highs[i]; }
        else { mn = Math.min(mn, lows[i]); mx = Math.max(mx, highs[i]); }
      }
      flush();
    } else {
      ctx.beginPath();
      for (let i = i0; i < i1; i++) ctx.lineTo(this.xOf(t[i]), this._y(row, highs[i], 0, hi));
      ctx.stroke();
    }
    if (f.threshold_n != null) this._hline(row, f.threshold_n, 0, hi, "#ffd54f", f.threshold_n.toFixed(1));
  }

  _draw_mel(row) {
    const m = this.data.mel;
    if (!this.mel || !m) return;
    // Columns k..k+1 of the image span t0_s + k*w .. t0_s + (k+1)*w: crop the visible ones.
    const w = (m.t1_s - m.t0_s) / m.columns;
    const c0 = clamp((this.t0 - m.t0_s) / w, 0, m.columns);
    const c1 = clamp((this.t1 - m.t0_s) / w, 0, m.columns);
    if (c1 <= c0) return;
    const ctx = this.ctx;
    ctx.imageSmoothingEnabled = false;
    const x0 = this.xOf(m.t0_s + c0 * w), x1 = this.xOf(m.t0_s + c1 * w);
    ctx.drawImage(this.mel, c0, 0, c1 - c0, m.rows, x0, row.top, x1 - x0, row.h);
  }
}
