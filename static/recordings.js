// Airship Studio dashboard: the recordings panel: the dataset a training uses, tags,
// replay side by side.
// Lists GET /api/recordings, filtered by task, pilot, source and return; each row has a
// "use" tick (the pilot recordings a training uses: ticked unless tagged bad, read by
// learning.js through window.airshipDataset), its tags (good / bad / a note,
// PUT /api/recordings/{id}/tags), a replay role (pilot or ghost, chosen explicitly),
// download and delete. Upload an .mcap (POST /api/recordings, raw body). Replay
// (POST /api/replay: the pilot first, then the ghosts in the order chosen) with
// play / pause / scrub / speed (PUT /api/replay) and stop (DELETE /api/replay).
"use strict";
// Uses app.js (loaded first): api(), el(), TOKEN, tasks (the catalogue).

(() => {
  // -- the panel -----------------------------------------------------------
  document.head.append(el("link", { rel: "stylesheet", href: "recordings.css" }));
  const tbody = el("tbody");
  const msg = el("p", { className: "hint", id: "rec-message", role: "status" });
  const upload = el("input", { type: "file", accept: ".mcap", id: "rec-upload", hidden: true });
  const uploadBtn = el("button", { textContent: "upload .mcap…", id: "rec-upload-btn" });
  const replayBtn = el("button", { textContent: "▶ replay pilot + ghosts", id: "rec-replay-btn" });
  const playBtn = el("button", { textContent: "▮▮", id: "rec-play", title: "play / pause" });
  const scrub = el("input", { type: "range", min: 0, max: 1, step: 0.02, value: 0, id: "rec-scrub" });
  const speed = el("select", { id: "rec-speed", title: "speed" });
  for (const s of ["0.25", "0.5", "1", "2", "4", "8"]) speed.append(el("option", { value: s, textContent: `${s}×`, selected: s === "1" }));
  const stopBtn = el("button", { textContent: "■ end replay", id: "rec-stop" });
  const legend = el("div", { id: "rec-replay-legend" });
  const replayBox = el("div", { id: "rec-replay", hidden: true }, playBtn, scrub, speed, legend, stopBtn);
  // filters: task, pilot, source, the least return
  const fTask = el("select", { id: "rec-filter-task", "aria-label": "filter by task" });
  const fPilot = el("select", { id: "rec-filter-pilot", "aria-label": "filter by pilot" });
  const fSource = el("select", { id: "rec-filter-source", "aria-label": "filter by source" });
  for (const [v, t] of [["", "any source"], ["pilot", "pilot"], ["learner", "learner"]]) fSource.append(el("option", { value: v, textContent: t }));
  const fReturn = el("input", { id: "rec-filter-return", type: "number", placeholder: "return ≥", title: "the least return shown" });
  const tickShown = el("button", { textContent: "tick shown", id: "rec-tick-shown", title: "use every shown pilot recording not tagged bad" });
  const untickShown = el("button", { textContent: "untick shown", id: "rec-untick-shown" });
  const datasetInfo = el("p", { className: "hint", id: "rec-dataset" });
  const section = el("section", { id: "rec-section" },
    el("h2", { textContent: "Recordings & dataset" }),
    el("div", { className: "row-buttons" }, replayBtn, uploadBtn, upload),
    el("div", { className: "rec-filters" }, fTask, fPilot, fSource, fReturn),
    el("div", { className: "row-buttons" }, tickShown, untickShown),
    datasetInfo,
    el("div", { className: "rec-list" },
      el("table", {}, el("thead", {}, el("tr", {},
        el("th", { textContent: "use", title: "train on it" }), el("th", { textContent: "flight" }),
        el("th", { textContent: "s" }), el("th", { textContent: "return" }),
        el("th", { textContent: "replay" }), el("th", { textContent: "" }))), tbody)),
    replayBox, msg);
  const footer = document.querySelector("#panel footer");
  footer ? footer.before(section) : document.body.append(section);

  const say = (text, ok = false) => { msg.textContent = text || ""; msg.style.color = ok ? "var(--go)" : "var(--warn)"; };

  // -- state kept across refreshes: the pilot's choices ----------------------
  let rows = [];             // the listing, newest first
  const use = new Map();     // id → ticked for training, where the pilot changed the default
  const roles = new Map();   // id → "pilot" / "ghost" (insertion order: the order chosen)
  const usable = (r) => r.source === "pilot";
  const ticked = (r) => usable(r) && (use.has(r.id) ? use.get(r.id) : r.tags.quality !== "bad");

  // a task spec as words: the catalogue id when it is one, else kind and fields
  const canon = (o) => JSON.stringify(o, Object.keys(o).sort());
  function taskLabel(spec) {
    if (!spec || !spec.kind) return "unknown task";
    const known = (typeof tasks !== "undefined" ? tasks : []).find((t) => canon(t.spec) === canon(spec));
    if (known) return known.id;
    if (spec.kind === "mission") {
      return "mission: " + (spec.legs || []).map((leg) => Object.entries(leg).map(([k, v]) => `${k.replace("_", " ")} ${v}`).join("")).join(", ");
    }
    return [spec.kind, ...Object.entries(spec).filter(([k]) => k !== "kind").map(([k, v]) => `${k} ${v}`)].join(" ");
  }
  const pilotLabel = (r) => r.pilot || "unnamed pilot";

  function fillFilter(select, values, anyText) {
    const keep = select.value;
    select.replaceChildren(el("option", { value: "", textContent: anyText }),
      ...[...new Set(values)].sort().map((v) => el("option", { value: v, textContent: v })));
    select.value = [...select.options].some((o) => o.value === keep) ? keep : "";
  }
  function shown(r) {
    const least = fReturn.value === "" ? -Infinity : Number(fReturn.value);
    return (!fTask.value || taskLabel(r.task) === fTask.value) && (!fPilot.value || pilotLabel(r) === fPilot.value) &&
      (!fSource.value || r.source === fSource.value) && r.return >= least;
  }
  // the recordings a training uses: ticked and shown (window.airshipDataset, for learning.js)
  const trainingIds = () => rows.filter((r) => shown(r) && ticked(r)).map((r) => r.id);
  window.airshipDataset = { ids: trainingIds };
  function showDataset() {
    const ids = trainingIds();
    const bad = rows.filter((r) => shown(r) && usable(r) && r.tags.quality === "bad").length;
    datasetInfo.textContent = `training uses ${ids.length} ticked pilot recording${ids.length === 1 ? "" : "s"}` +
      (bad ? ` · ${bad} tagged bad left out` : "");
    document.dispatchEvent(new CustomEvent("airship-dataset", { detail: ids }));
  }

  // -- list ----------------------------------------------------------------
  let listed = "";
  async function refresh(force = false) {
    let got;
    try { got = await api("GET", "/api/recordings"); } catch (e) { say(`recordings: ${e.message}`); return; }
    const key = JSON.stringify(got.map((r) => [r.id, r.size_bytes, r.tags]));
    if (key === listed && !force) return;
    listed = key;
    got.sort((a, b) => (b.started_at || "").localeCompare(a.started_at || "") || a.id.localeCompare(b.id));
    rows = got;
    for (const id of [...roles.keys()]) if (!rows.some((r) => r.id === id)) roles.delete(id);
    fillFilter(fTask, rows.map((r) => taskLabel(r.task)), "any task");
    fillFilter(fPilot, rows.map(pilotLabel), "any pilot");
    render();
  }
  async function tag(r, quality, note) {
    try {
      await api("PUT", `/api/recordings/${encodeURIComponent(r.id)}/tags`, { quality, note });
      use.delete(r.id);  // a new quality sets the default tick again (bad: left out)
      say(`tagged ${r.id}${quality ? ` ${quality}` : ""}${note ? `: ${note}` : ""}`, true);
      await refresh(true);
    } catch (e) { say(`tag: ${e.message}`); }
  }
  function render() {
    tbody.replaceChildren();
    const q = TOKEN ? `?token=${encodeURIComponent(TOKEN)}` : "";
    for (const r of rows.filter(shown)) {
      const tick = el("input", { type: "checkbox", value: r.id, checked: ticked(r), disabled: !usable(r),
        className: "rec-use", title: usable(r) ? "train on it" : "a learner's flight: only pilot recordings train" });
      tick.onchange = () => { use.set(r.id, tick.checked); showDataset(); };
      const role = el("select", { className: "rec-role", "aria-label": `replay role of ${r.id}` });
      for (const [v, t] of [["", "—"], ["pilot", "pilot"], ["ghost", "ghost"]]) role.append(el("option", { value: v, textContent: t }));
      role.value = roles.get(r.id) || "";
      role.onchange = () => {
        roles.delete(r.id);
        if (role.value === "pilot") for (const [id, v] of roles) if (v === "pilot") roles.delete(id);
        if (role.value) roles.set(r.id, role.value);
        render();
      };
      const quality = r.tags.quality;
      const good = el("button", { textContent: "good", className: `rec-good${quality === "good" ? " on" : ""}`, title: "tag good (click again: untag)" });
      good.onclick = () => tag(r, quality === "good" ? null : "good", r.tags.note);
      const badBtn = el("button", { textContent: "bad", className: `rec-bad${quality === "bad" ? " on" : ""}`, title: "tag bad: left out of training (click again: untag)" });
      badBtn.onclick = () => tag(r, quality === "bad" ? null : "bad", r.tags.note);
      const note = el("button", { textContent: "note…", className: "rec-note-btn", title: "write a note" });
      note.onclick = () => {
        const text = prompt(`A note on ${r.id}`, r.tags.note);
        if (text !== null) tag(r, quality, text);
      };
      const del = el("button", { textContent: "✕", title: "delete" });
      del.onclick = async () => {
        if (!confirm(`Delete recording ${r.id}?`)) return;
        try { await api("DELETE", `/api/recordings/${encodeURIComponent(r.id)}`); say(`deleted ${r.id}`, true); refresh(); }
        catch (e) { say(e.message); }
      };
      const sub = el("div", { className: "rec-sub",
        textContent: `${taskLabel(r.task)} · ${pilotLabel(r)} · ${r.source}${r.recovered ? " · recovered" : ""}` });
      if (quality) sub.prepend(el("span", { className: `rec-quality ${quality}`, textContent: quality }), " ");
      const tr = el("tr", { className: quality === "bad" ? "is-bad" : "" },
        el("td", {}, tick),
        el("td", {}, el("div", { className: "rec-id", textContent: r.id, title: r.id }), sub,
          r.tags.note ? el("div", { className: "rec-note", textContent: `“${r.tags.note}”` }) : "",
          el("div", { className: "rec-actions" }, good, badBtn, note)),
        el("td", { className: "num", textContent: r.duration_s.toFixed(1) }),
        el("td", { className: "num", textContent: r.return.toFixed(1) }),
        el("td", {}, role),
        el("td", {}, el("div", { className: "rec-actions" },
          el("a", { href: `/api/recordings/${encodeURIComponent(r.id)}/mcap${q}`, textContent: "⤓", title: `download (${(r.size_bytes / 1e3).toFixed(0)} kB)`, download: `${r.id}.mcap` }),
          del)));
      tr.dataset.id = r.id;
      tbody.append(tr);
    }
    showDataset();
  }
  for (const f of [fTask, fPilot, fSource]) f.onchange = render;
  fReturn.oninput = render;
  tickShown.onclick = () => { for (const r of rows.filter((x) => shown(x) && usable(x))) use.set(r.id, r.tags.quality !== "bad"); render(); };
  untickShown.onclick = () => { for (const r of rows.filter((x) => shown(x) && usable(x))) use.set(r.id, false); render(); };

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
    } catch (e) { say(`upload of ${file.name} refused: ${e.message}`); }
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
    playBtn.textContent = st.playing ? "▮▮" : "▶";
    speed.value = String(st.speed);
    legend.innerHTML = "";
    for (const r of st.recordings) {
      legend.append(el("span", { className: "rec-tag", style: `background:${r.color}` }),
        `${r.id} (${r.role}, R = ${r.return.toFixed(1)})  `);
    }
    legend.append(`t = ${st.t_s.toFixed(1)} / ${st.duration_s.toFixed(1)} s`);
  }
  replayBtn.onclick = async () => {
    const pilot = [...roles].filter(([, v]) => v === "pilot").map(([id]) => id);
    const ghosts = [...roles].filter(([, v]) => v === "ghost").map(([id]) => id);
    if (pilot.length !== 1) { say("choose the pilot's recording (replay: pilot) and up to three ghosts"); return; }
    if (ghosts.length > 3) { say(`${ghosts.length} ghosts chosen: at most three`); return; }
    try { showReplay({ state: "replaying", ...(await api("POST", "/api/replay", { recordings: [...pilot, ...ghosts] })) }); say("replaying", true); }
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
  document.addEventListener("airship-tasks", () => refresh(true));  // task labels by catalogue id
  window.airshipRecordings = { refresh: () => refresh(true) };
  refresh();
  poll();
  setInterval(refresh, 5000);
  setInterval(() => { if (replaying) poll(); }, 250);
  setInterval(() => { if (!replaying) poll(); }, 3000);
})();
