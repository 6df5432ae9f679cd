// The dataset page: one row per bag (the server's annotate.dataset rows), sorted and filtered
// on every column, a "review first" order the server defines (its rule is shown), and, with an
// evaluation, a table of every error. A click on a bag (or an error) asks the server to make
// it the editing page's bag, then opens that page (/bag, at the error's time: ?t=SECONDS).
// The view (sort, filters, selection) is kept in sessionStorage, so coming back restores it,
// and the order shown is what the bag page's n / p walk through.

import { openBag as open, postJSON } from "./dataset_open.js";

const CONFIG = JSON.parse(document.getElementById("config").textContent);
const API = CONFIG.base + "/dataset/api/";
const STORE = "cv-dataset:" + CONFIG.token.slice(0, 8);

const $ = (id) => document.getElementById(id);
const fmt = (x, d = 2) => (x == null ? "" : Number(x).toFixed(d));

// Columns: key, title, kind (text | num | state), the value sorted and filtered on, and what
// is shown.
const COLUMNS = [
  { key: "select", title: "", kind: "select" },
  { key: "name", title: "bag", kind: "text", value: (r) => r.name },
  { key: "label", title: "class", kind: "text", value: (r) => r.label || "" },
  { key: "embodiment", title: "embodiment", kind: "text", value: (r) => r.embodiment },
  { key: "duration_s", title: "duration s", kind: "num", value: (r) => r.duration_s, show: (r) => fmt(r.duration_s, 1) },
  { key: "contacts", title: "contacts", kind: "num", value: (r) => r.contacts, show: (r) => r.contacts ?? "" },
  { key: "state", title: "label file", kind: "state", value: (r) => r.state },
  { key: "n_warnings", title: "warnings", kind: "num", value: (r) => r.n_warnings, show: (r) => r.n_warnings || "" },
  { key: "disagreement_s", title: "audio-force s", kind: "num", value: (r) => r.disagreement_s, show: (r) => fmt(r.disagreement_s) },
  { key: "reviewed", title: "reviewed", kind: "text", value: (r) => (r.reviewed_by ? `${r.reviewed_by} ${r.reviewed_at}` : "") },
  { key: "errors", title: "errors", kind: "num", value: (r) => r.errors, show: (r) => (r.windows ? `${r.errors}/${r.windows}` : ""), evaluation: true },
];

const view = {
  table: null,     // the server's table
  errors: null,    // the server's errors
  sort: { key: "review", desc: false },
  filters: {},     // column key -> text
  selected: [],    // row indices
  order: [],       // row indices as shown
  answers: 0,      // answers to requests so far (tests wait on it)
  lastAnswer: null,
  opening: null,   // the request that opens a bag, and where the page goes then
};
window.datasetPage = view;

function restore() {
  try {
    const saved = JSON.parse(sessionStorage.getItem(STORE) || "{}");
    if (saved.sort) view.sort = saved.sort;
    if (saved.filters) view.filters = saved.filters;
    if (saved.selected) view.selected = saved.selected;
  } catch { /* a fresh view */ }
}

function keep() {
  sessionStorage.setItem(STORE, JSON.stringify({
    sort: view.sort, filters: view.filters, selected: view.selected, order: view.order,
  }));
}

async function getJSON(name) {
  const r = await fetch(API + name, { cache: "no-store" });
  if (!r.ok) throw new Error("the server answered " + r.status);
  return r.json();
}

async function post(name, body) {
  const answer = await postJSON(API + name, body);
  showMessage(answer.message, answer.ok);
  view.lastAnswer = answer;
  view.answers += 1;
  return answer;
}

function showMessage(text, ok) {
  const box = $("message");
  box.textContent = text || "\u00a0";
  box.classList.toggle("refused", !ok);
}

// -- filtering and sorting ------------------------------------------------------------------

// A number filter: "> 2", "<=0.5", "=3", or a number (equal); a text filter: a substring.
function passes(col, row, text) {
  if (!text) return true;
  const v = col.value(row);
  if (col.kind === "num") {
    const m = /^\s*(<=|>=|<|>|=)?\s*(-?[\d.]+)\s*$/.exec(text);
    if (!m) return String(v ?? "").includes(text);
    if (v == null) return false;
    const x = Number(m[2]);
    switch (m[1]) {
      case "<": return v < x;
      case "<=": return v <= x;
      case ">": return v > x;
      case ">=": return v >= x;
      default: return Math.abs(v - x) < 1e-9;
    }
  }
  if (col.kind === "state") return v === text;
  return String(v).toLowerCase().includes(text.toLowerCase());
}

function compare(a, b) {
  if (a == null && b == null) return 0;
  if (a == null) return 1;  // unknown last, both ways
  if (b == null) return -1;
  return typeof a === "number" && typeof b === "number" ? a - b : String(a).localeCompare(String(b));
}

function visibleOrder() {
  const rows = view.table.rows;
  const cols = activeColumns().filter((c) => c.value);
  let order = view.sort.key === "review" ? [...view.table.review_order] : rows.map((r) => r.index);
  if (view.sort.key !== "review") {
    const col = COLUMNS.find((c) => c.key === view.sort.key);
    if (col) {
      order.sort((i, j) => {
        const a = col.value(rows[i]), b = col.value(rows[j]);
        if (a == null || b == null) return compare(a, b);
        return (view.sort.desc ? -1 : 1) * compare(a, b) || compare(rows[i].name, rows[j].name);
      });
    }
  }
  order = order.filter((i) => cols.every((c) => passes(c, rows[i], view.filters[c.key])));
  return order;
}

const activeColumns = () => COLUMNS.filter((c) => !c.evaluation || view.table?.evaluation);

// -- rendering ------------------------------------------------------------------------------

function renderHeads() {
  const heads = $("heads"), filters = $("filters");
  heads.innerHTML = ""; filters.innerHTML = "";
  for (const col of activeColumns()) {
    const th = document.createElement("th");
    th.textContent = col.title;
    th.dataset.key = col.key;
    if (col.value) {
      th.classList.toggle("sorted", view.sort.key === col.key);
      th.classList.toggle("desc", view.sort.key === col.key && view.sort.desc);
      th.title = "sort by " + col.title;
      th.addEventListener("click", () => {
        view.sort = { key: col.key, desc: view.sort.key === col.key ? !view.sort.desc : false };
        render();
      });
    }
    heads.append(th);
    const cell = document.createElement("th");
    if (col.kind === "state") {
      const sel = document.createElement("select");
      sel.innerHTML = `<option value="">any</option>` + view.table.states.map((s) => `<option value="${s}">${s}</option>`).join("");
      sel.value = view.filters[col.key] || "";
      sel.addEventListener("change", () => { view.filters[col.key] = sel.value; render(); });
      sel.dataset.filter = col.key;
      cell.append(sel);
    } else if (col.value) {
      const input = document.createElement("input");
      input.placeholder = col.kind === "num" ? "> 0" : "filter";
      input.value = view.filters[col.key] || "";
      input.dataset.filter = col.key;
      input.addEventListener("input", () => { view.filters[col.key] = input.value; renderBody(); });
      cell.append(input);
    }
    filters.append(cell);
  }
}

function renderBody() {
  const body = $("bags").querySelector("tbody");
  const rows = view.table.rows;
  view.order = visibleOrder();
  keep();
  body.innerHTML = "";
  for (const i of view.order) {
    const r = rows[i];
    const tr = document.createElement("tr");
    tr.dataset.index = String(i);
    tr.classList.toggle("current", view.table.current === i);
    for (const col of activeColumns()) {
      const td = document.createElement("td");
      if (col.kind === "select") {
        const box = document.createElement("input");
        box.type = "checkbox";
        box.checked = view.selected.includes(i);
        box.addEventListener("click", (e) => {
          e.stopPropagation();
          view.selected = box.checked ? [...view.selected, i] : view.selected.filter((k) => k !== i);
          keep(); renderSelection();
        });
        td.append(box);
      } else if (col.kind === "state") {
        const span = document.createElement("span");
        span.className = "state state-" + r.state.replace(/ /g, "-");
        span.textContent = r.state;
        span.title = r.detail || "";
        td.append(span);
      } else if (col.key === "reviewed") {
        td.textContent = r.reviewed_by ? `${r.reviewed_by}, ${r.reviewed_at.slice(0, 16).replace("T", " ")}` : "";
        const b = document.createElement("button");
        b.textContent = r.reviewed_by ? "unmark" : "mark";
        b.dataset.review = String(i);
        b.disabled = r.state === "none" || r.state === "held" || r.state === "unreadable";
        b.addEventListener("click", async (e) => {
          e.stopPropagation();
          const answer = await post("review", { index: i, reviewed: !r.reviewed_by });
          if (answer.ok) await refresh();
        });
        td.append(" ", b);
      } else {
        td.textContent = col.show ? col.show(r) : col.value(r);
        if (col.kind === "num") td.className = "num";
        if (col.key === "n_warnings" && r.n_warnings) { td.classList.add("warn"); td.title = r.warnings.join("\n"); }
      }
      tr.append(td);
    }
    tr.addEventListener("click", () => openBag(i));
    body.append(tr);
  }
  $("count").textContent = `${view.order.length} of ${rows.length} bags`;
}

function renderSelection() {
  $("selected").textContent = view.selected.length ? `${view.selected.length} selected` : "";
  $("review-selected").disabled = view.selected.length === 0;
}

function renderErrors() {
  const errs = view.errors;
  if (!errs || !errs.errors.length) { $("errors-box").hidden = !view.table.evaluation; return; }
  $("errors-box").hidden = false;
  $("model").textContent = errs.model ? `model: ${errs.model}` : "";
  const kind = $("error-kind");
  if (kind.options.length === 1) {
    for (const k of errs.kinds) kind.append(new Option(k, k));
  }
  const shown = errs.errors.filter((e) => !kind.value || e.kind === kind.value);
  $("errors-count").textContent = `${shown.length} of ${errs.errors.length}, most confident first`;
  const body = $("errors").querySelector("tbody");
  body.innerHTML = "";
  shown.forEach((e) => {
    const tr = document.createElement("tr");
    tr.dataset.bag = e.bag;
    tr.dataset.start = String(e.start_s);
    tr.innerHTML = `<td></td><td class="num">${fmt(e.start_s)}&ndash;${fmt(e.end_s)}</td><td></td><td class="num">${fmt(e.confidence)}</td>`;
    tr.children[0].textContent = e.bag;
    tr.children[2].textContent = e.kind;
    if (e.index == null) tr.title = "this bag is not in the dataset";
    else tr.addEventListener("click", () => openBag(e.index, e.start_s));
    body.append(tr);
  });
}

function render() {
  renderHeads();
  renderBody();
  renderSelection();
  renderErrors();
  $("rule").textContent = view.sort.key === "review" ? "Sorted " + view.table.review_rule : "";
}

// -- actions --------------------------------------------------------------------------------

async function openBag(index, t_s) {
  view.opening = { index, t_s };
  keep();
  const answer = await open(CONFIG.base, index, showMessage, t_s ?? null);
  view.lastAnswer = answer;
  view.answers += 1;
}
view.openBag = openBag;

async function refresh() {
  view.table = await getJSON("table");
  render();
}

function wire() {
  $("review-first").addEventListener("click", () => { view.sort = { key: "review", desc: false }; render(); });
  $("clear-filters").addEventListener("click", () => { view.filters = {}; render(); });
  $("review-selected").addEventListener("click", async () => {
    for (const i of view.selected) await post("review", { index: i, reviewed: true });
    await refresh();
  });
  $("error-kind").addEventListener("change", renderErrors);
}

restore();
wire();
view.table = await getJSON("table");
view.errors = await getJSON("errors");
render();
view.ready = true;
// #open=N: a bag's page asked for bag N (its n / p keys, "reviewed").
const asked = /^#open=(\d+)$/.exec(location.hash);
if (asked) {
  history.replaceState(null, "", location.pathname + location.search);
  openBag(Number(asked[1]));
}
