// The bar of a bag's editing page opened from the dataset page (annotate DIR): back to the
// dataset (Esc), the previous and next bag in the order the dataset page showed (p, n),
// "reviewed" (saved in the label file, then the next bag), and the open bag's thresholds
// carried to the bags of its embodiment or to the rows selected on the dataset page: a
// preview first (what would change, from labels apply-params' library), then the write, with
// progress. Every request goes to /dataset/api/ (commands.annotate_dataset.DatasetRun).

import { postJSON } from "./dataset_open.js";

const CONFIG = JSON.parse(document.getElementById("config").textContent);
const API = CONFIG.base + "/dataset/api/";
const STORE = "cv-dataset:" + CONFIG.token.slice(0, 8);
const POLL_MS = 400;

const bar = { table: null, answers: 0, lastAnswer: null, job: null, preview: null };
window.bagBar = bar;

function saved() {
  try { return JSON.parse(sessionStorage.getItem(STORE) || "{}"); } catch { return {}; }
}

async function post(name, body) {
  const answer = await postJSON(API + name, body);
  say(answer.message || (answer.ok ? "" : "refused"), answer.ok);
  bar.lastAnswer = answer;
  bar.answers += 1;
  return answer;
}

function say(text, ok = true) {
  const box = document.getElementById("bar-message");
  box.textContent = text || "\u00a0";
  box.classList.toggle("refused", !ok);
}

function neighbour(step) {
  const t = bar.table;
  if (!t || t.current == null) return null;
  const order = (saved().order || []).filter((i) => i < t.rows.length);
  const walk = order.includes(t.current) ? order : t.rows.map((r) => r.index);
  const k = walk.indexOf(t.current) + step;
  return k >= 0 && k < walk.length ? walk[k] : null;
}

async function go(step) {
  const next = neighbour(step);
  if (next == null) { say(step > 0 ? "this is the last bag" : "this is the first bag", false); return; }
  viaTable(next);
}
bar.go = go;

// Another bag: by the dataset page, which asks the server to switch and waits for the bag to
// be read (this page's own polling would otherwise claim the next bag's editing page).
function viaTable(index) {
  location.href = CONFIG.base + "/?token=" + encodeURIComponent(CONFIG.token) + "#open=" + index;
}

const back = () => { location.href = CONFIG.base + "/?token=" + encodeURIComponent(CONFIG.token); };

async function reviewed() {
  const t = bar.table;
  if (!t || t.current == null) return;
  const next = neighbour(1);
  const answer = await post("review", { index: t.current, reviewed: true });
  if (!answer.ok) return;
  if (next == null) { back(); return; }
  viaTable(next);
}

// -- thresholds to other bags -----------------------------------------------------------

async function waitJob() {
  for (;;) {
    const r = await fetch(API + "job", { cache: "no-store" });
    const job = await r.json();
    bar.job = job;
    const box = document.getElementById("bar-job");
    box.hidden = false;
    box.querySelector(".progress").textContent = job.finished ? "" :
      `${job.kind === "apply" ? "writing" : "previewing"}: ${job.done} of ${job.total || "?"} bags`;
    if (job.finished) return job;
    await new Promise((ok) => setTimeout(ok, POLL_MS));
  }
}

async function preview(selectedOnly) {
  const body = selectedOnly ? { indices: saved().selected || [] } : {};
  const answer = await post("preview", body);
  if (!answer.ok) return;
  const job = await waitJob();
  const box = document.getElementById("bar-job");
  box.querySelector(".summary").textContent = job.error ? "error: " + job.error : job.summary;
  const list = box.querySelector(".changes");
  list.innerHTML = "";
  for (const c of job.changes) {
    const li = document.createElement("li");
    li.textContent = c.line;
    list.append(li);
  }
  bar.preview = job.error ? null : job;
  document.getElementById("bar-write").disabled = !bar.preview;
}

async function write() {
  const answer = await post("apply", {});
  if (!answer.ok) return;
  document.getElementById("bar-write").disabled = true;
  const job = await waitJob();
  const box = document.getElementById("bar-job");
  box.querySelector(".summary").textContent = job.error ? "error: " + job.error : "written: " + job.summary;
  bar.preview = null;
}

// -- the bar ----------------------------------------------------------------------------

function build() {
  const el = document.createElement("section");
  el.id = "dataset-bar";
  el.innerHTML = `
    <div class="buttons">
      <button id="bar-back" title="Esc">&larr; dataset <kbd>Esc</kbd></button>
      <button id="bar-prev" title="p">&lsaquo; previous <kbd>p</kbd></button>
      <button id="bar-next" title="n">next <kbd>n</kbd> &rsaquo;</button>
      <button id="bar-reviewed" title="saved in the label file; then the next bag">reviewed &#10003;</button>
    </div>
    <div class="buttons">
      <button id="bar-embodiment">apply thresholds to the <span id="bar-emb">same embodiment</span>&hellip;</button>
      <button id="bar-selected">&hellip; to the selected rows (<span id="bar-nsel">0</span>)</button>
    </div>
    <div id="bar-job" hidden>
      <div class="summary"></div><div class="progress muted"></div>
      <ul class="changes"></ul>
      <div class="buttons"><button id="bar-write" disabled>write these label files</button>
        <button id="bar-cancel">close</button></div>
    </div>
    <div id="bar-message" class="message">&nbsp;</div>`;
  const panel = document.getElementById("panel");
  (panel || document.body).prepend(el);
  document.getElementById("bar-back").addEventListener("click", back);
  document.getElementById("bar-prev").addEventListener("click", () => go(-1));
  document.getElementById("bar-next").addEventListener("click", () => go(1));
  document.getElementById("bar-reviewed").addEventListener("click", reviewed);
  document.getElementById("bar-embodiment").addEventListener("click", () => preview(false));
  document.getElementById("bar-selected").addEventListener("click", () => preview(true));
  document.getElementById("bar-write").addEventListener("click", write);
  document.getElementById("bar-cancel").addEventListener("click", () => {
    document.getElementById("bar-job").hidden = true; bar.preview = null;
  });
  document.addEventListener("keydown", (e) => {
    const tag = (e.target && e.target.tagName) || "";
    if (tag === "INPUT" || tag === "SELECT" || tag === "TEXTAREA" || e.altKey || e.metaKey || e.ctrlKey) return;
    if (e.key === "n") { e.preventDefault(); go(1); }
    else if (e.key === "p") { e.preventDefault(); go(-1); }
    else if (e.key === "Escape") { e.preventDefault(); back(); }
  });
  const style = document.createElement("style");
  style.textContent = `#dataset-bar { border-top: none; padding-bottom: 4px; }
    #bar-job { margin: 6px 0; padding: 6px 8px; background: #222; border-radius: 4px; }
    #bar-job ul { margin: 4px 0; padding-left: 18px; max-height: 160px; overflow-y: auto; font-size: 11px; }`;
  document.head.append(style);
}

// ?t=SECONDS (an error opened from the dataset page): the viewer's time there once the bag is
// read and the viewer has its recording (a seek sent earlier finds no data yet), sent again
// until the viewer reports its cursor there (at most 5 times: a busy viewer is not flooded).
const openAt = new URLSearchParams(location.search).get("t");
bar.openAt = openAt == null ? null : Number(openAt);
bar.openSeeks = 0;
function keepOpenAt() {
  const p = window.annotatePage;
  if (bar.openAt == null || !Number.isFinite(bar.openAt) || bar.openSeeks >= 5) return;
  if (p && p.state?.phase === "ready" && p.opened && !p.seeking) {
    if (p.viewer_s != null && Math.abs(p.viewer_s - bar.openAt) < 1e-6) { bar.openAt = null; return; }
    bar.openSeeks += 1;
    p.seekTo(bar.openAt);
  }
  setTimeout(keepOpenAt, 1000);
}
keepOpenAt();

build();
bar.table = await (await fetch(API + "table", { cache: "no-store" })).json();
const t = bar.table;
if (t.current != null) {
  const row = t.rows[t.current];
  const same = t.rows.filter((r) => r.embodiment === row.embodiment).length - 1;
  document.getElementById("bar-emb").textContent = `other ${row.embodiment} bags (${same})`;
}
document.getElementById("bar-nsel").textContent = String((saved().selected || []).length);
document.getElementById("bar-selected").disabled = !(saved().selected || []).length;
bar.ready = true;
