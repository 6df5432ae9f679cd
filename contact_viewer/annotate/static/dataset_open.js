// Opening a bag from the dataset page (a row, an error, or n / p on a bag's page): the server
// switches its editing page to the bag (POST dataset/api/open), and the browser goes there
// once the bag is read: a web viewer that connects while the recording is still being logged
// can miss it, so the page (and its viewer) is loaded when the recording is complete.

const WAIT_MS = 250;

// POST `body` as JSON to `url`; resolves to the server's answer ({ok, message, ...}), or, when
// the server cannot be reached, to a refusal saying so (the one POST of the dataset pages).
export async function postJSON(url, body) {
  try {
    const r = await fetch(url, {
      method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body || {}),
    });
    return await r.json();
  } catch (err) {
    return { ok: false, message: "the server does not answer: " + err };
  }
}

// Open row `index`; `say(text, ok)` shows progress; `t_s`: the viewer's time there (seconds
// from the bag's first message). Resolves to the server's answer (not ok: nothing happened).
export async function openBag(base, index, say, t_s = null) {
  const api = base + "/dataset/api/";
  const answer = await postJSON(api + "open", { index });
  say(answer.message, answer.ok);
  if (!answer.ok) return answer;
  const started = performance.now();
  for (;;) {
    const st = await (await fetch(base + "/api/state", { cache: "no-store" })).json();
    if (st.phase !== "loading") break;
    say(`${answer.message}: ${st.message} (${((performance.now() - started) / 1000).toFixed(0)} s)`, true);
    await new Promise((ok) => setTimeout(ok, WAIT_MS));
  }
  location.href = base + "/bag" + (t_s != null ? "?t=" + encodeURIComponent(t_s) : "");
  return answer;
}
