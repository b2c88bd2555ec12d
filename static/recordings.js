// Airship Studio dashboard: the recordings panel (issue 6) and replay controls (issue 7).
// Lists GET /api/recordings with download and delete, uploads an .mcap
// (POST /api/recordings, raw body), replays the ticked recordings side by side
// (POST /api/replay: the first ticked is the pilot, the others ghosts) with
// play / pause / scrub / speed (PUT /api/replay) and stop (DELETE /api/replay).
"use strict";
// Uses app.js (loaded first): api(), el(), TOKEN.

(() => {
  // -- the panel -----------------------------------------------------------
  const css = el("link", { rel: "stylesheet", href: "recordings.css" });
  document.head.append(css);
  const tbody = el("tbody");
  const msg = el("p", { className: "hint", id: "rec-message", role: "status" });
  const upload = el("input", { type: "file", accept: ".mcap", id: "rec-upload", hidden: true });
  const uploadBtn = el("button", { textContent: "upload .mcap…", id: "rec-upload-btn" });
  const replayBtn = el("button", { textContent: "▶ replay ticked", id: "rec-replay-btn" });
  const playBtn = el("button", { textContent: "⏸", id: "rec-play", title: "play / pause" });
  const scrub = el("input", { type: "range", min: 0, max: 1, step: 0.02, value: 0, id: "rec-scrub" });
  const speed = el("select", { id: "rec-speed", title: "speed" });
  for (const s of ["0.25", "0.5", "1", "2", "4", "8"]) speed.append(el("option", { value: s, textContent: `${s}×`, selected: s === "1" }));
  const stopBtn = el("button", { textContent: "■ end replay", id: "rec-stop" });
  const legend = el("div", { id: "rec-replay-legend" });
  const replayBox = el("div", { id: "rec-replay", hidden: true }, playBtn, scrub, speed, legend, stopBtn);
  const section = el("section", { id: "rec-section" },
    el("h2", { textContent: "Recordings" }),
    el("div", { className: "row-buttons" }, replayBtn, uploadBtn, upload),
    el("div", { className: "rec-list" },
      el("table", {}, el("thead", {}, el("tr", {},
        el("th", { textContent: "" }), el("th", { textContent: "flight" }),
        el("th", { textContent: "s" }), el("th", { textContent: "return" }),
        el("th", { textContent: "" }))), tbody)),
    replayBox, msg);
  const footer = document.querySelector("#panel footer");
  footer ? footer.before(section) : document.body.append(section);

  const say = (text, ok = false) => { msg.textContent = text || ""; msg.style.color = ok ? "var(--go)" : "var(--warn)"; };
  const ticked = () => [...tbody.querySelectorAll("input[type=checkbox]:checked")].map((c) => c.value);

  // -- list ----------------------------------------------------------------
  let shown = "";
  async function refresh() {
    let rows;
    try { rows = await api("GET", "/api/recordings"); } catch (e) { say(`recordings: ${e.message}`); return; }
    const key = JSON.stringify(rows.map((r) => [r.id, r.size_bytes]));
    if (key === shown) return;
    shown = key;
    const keep = new Set(ticked());
    tbody.innerHTML = "";
    rows.sort((a, b) => (b.started_at || "").localeCompare(a.started_at || "") || a.id.localeCompare(b.id));
    for (const r of rows) {
      const task = r.task && r.task.kind ? Object.entries(r.task).map(([k, v]) => (k === "kind" ? v : `${k} ${JSON.stringify(v)}`)).join(" ") : "?";
      const q = TOKEN ? `?token=${encodeURIComponent(TOKEN)}` : "";
      const del = el("button", { textContent: "✕", title: "delete" });
      del.onclick = async () => {
        if (!confirm(`Delete recording ${r.id}?`)) return;
        try { await api("DELETE", `/api/recordings/${encodeURIComponent(r.id)}`); say(`deleted ${r.id}`, true); refresh(); }
        catch (e) { say(e.message); }
      };
      const tr = el("tr", {},
        el("td", {}, el("input", { type: "checkbox", value: r.id, checked: keep.has(r.id), title: "tick to replay" })),
        el("td", {}, el("div", { className: "rec-id", textContent: r.id }),
          el("div", { className: "rec-sub", textContent: `${task} · ${r.pilot || "?"} · ${r.source}${r.recovered ? " · recovered" : ""}` })),
        el("td", { className: "num", textContent: r.duration_s.toFixed(1) }),
        el("td", { className: "num", textContent: r.return.toFixed(1) }),
        el("td", {}, el("div", { className: "rec-actions" },
          el("a", { href: `/api/recordings/${encodeURIComponent(r.id)}/mcap${q}`, textContent: "⤓", title: `download (${(r.size_bytes / 1e3).toFixed(0)} kB)`, download: `${r.id}.mcap` }),
          del)));
      tr.dataset.id = r.id;
      tbody.append(tr);
    }
  }

  // -- upload --------------------------------------------------------------
  uploadBtn.onclick = () => upload.click();
  upload.onchange = async () => {
    const file = upload.files[0];
    if (!file) return;
    const id = file.name.replace(/\.mcap$/i, "").replace(/[^A-Za-z0-9_-]/g, "_").slice(0, 64);
    try {
      const r = await api("POST", `/api/recordings?id=${encodeURIComponent(id)}`, await file.arrayBuffer(), true);
      say(`uploaded ${r.id}`, true);
      refresh();
    } catch (e) { say(`upload refused: ${e.message}`); }
    upload.value = "";
  };

  // -- replay --------------------------------------------------------------
  let replaying = false;
  let scrubbing = false;
  function showReplay(st) {
    replaying = st.state === "replaying";
    replayBox.hidden = !replaying;
    if (!replaying) return;
    scrub.max = st.duration_s;
    if (!scrubbing) scrub.value = st.t_s;
    playBtn.textContent = st.playing ? "⏸" : "▶";
    speed.value = String(st.speed);
    legend.innerHTML = "";
    for (const r of st.recordings) {
      legend.append(el("span", { className: "rec-tag", style: `background:${r.color}` }),
        `${r.id} (${r.role}, R = ${r.return.toFixed(1)})  `);
    }
    legend.append(`t = ${st.t_s.toFixed(1)} / ${st.duration_s.toFixed(1)} s`);
  }
  replayBtn.onclick = async () => {
    const ids = ticked();
    if (!ids.length) { say("tick one recording (pilot) and up to three more (ghosts)"); return; }
    try { showReplay({ state: "replaying", ...(await api("POST", "/api/replay", { recordings: ids })) }); say("replaying", true); }
    catch (e) { say(`replay: ${e.message}`); }
  };
  const control = async (body) => { try { showReplay(await api("PUT", "/api/replay", body)); } catch (e) { say(e.message); } };
  playBtn.onclick = () => control({ playing: playBtn.textContent === "▶" });
  speed.onchange = () => control({ speed: Number(speed.value) });
  scrub.oninput = () => { scrubbing = true; };
  scrub.onchange = async () => { await control({ t_s: Number(scrub.value) }); scrubbing = false; };
  stopBtn.onclick = async () => {
    try { await api("DELETE", "/api/replay"); showReplay({ state: "idle" }); say("replay ended", true); }
    catch (e) { say(e.message); }
  };

  async function poll() {
    try { showReplay(await api("GET", "/api/replay")); } catch (e) { /* server away: keep the panel */ }
  }
  refresh();
  poll();
  setInterval(refresh, 5000);
  setInterval(() => { if (replaying) poll(); }, 250);
  setInterval(() => { if (!replaying) poll(); }, 3000);
})();
