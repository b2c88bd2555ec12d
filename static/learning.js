// Airship Studio dashboard: the learning panel.
// Train a learner on the recordings ticked in the recordings panel (POST /api/training
// with their ids; window.airshipDataset of recordings.js), follow the job
// over server-sent events (GET /api/jobs/{id}/events), fly a headless mission
// (POST /api/missions) and let the learner fly the live airship with takeover
// (POST /api/flight/start, input "learner": a pilot stick beyond 50 µs takes over); the
// tuned controller flies the live airship the same way (input "controller").
// Practice (POST /api/learners/{id}/practice): the learner practises the task in the
// simulator; the job's progress data.curve (the greedy whole-task return after each
// flight) is plotted as it comes in, with the imitation return (the greedy return before
// practice, in the job's result) as a dashed line; the practised learner joins the list.
"use strict";
// Uses app.js (loaded first): api(), el(), TOKEN, chosenTask() (the one task choice of
// the Task section: the same task and the same error as Start).

(() => {
  const q = TOKEN ? `?token=${encodeURIComponent(TOKEN)}` : "";
  // the learning-curve plot: an SVG of W × H user units, the axes inside the margins M
  const W = 300, H = 160, M = { left: 50, right: 8, top: 10, bottom: 26 };
  const NS = "http://www.w3.org/2000/svg";
  const svg = (tag, attrs = {}, text) => {
    const e = document.createElementNS(NS, tag);
    for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
    if (text !== undefined) e.textContent = text;
    return e;
  };

  const learners = el("select", { id: "learn-learner", "aria-label": "learner" });
  const takeover = el("select", { id: "learn-takeover", title: "the input whose sticks take over" });
  for (const s of ["sliders", "serial", "api"]) takeover.append(el("option", { value: s, textContent: s }));
  const progress = el("progress", { id: "learn-progress", max: 1, value: 0, hidden: true });
  const msg = el("p", { className: "hint", id: "learn-message", role: "status" });
  const trainBtn = el("button", { textContent: "train on the ticked recordings", id: "learn-train",
    disabled: true });  // until the recordings panel has listed the dataset
  document.addEventListener("airship-dataset", (ev) => {
    const n = ev.detail.length;
    trainBtn.textContent = `train on the ${n} ticked recording${n === 1 ? "" : "s"}`;
    trainBtn.disabled = n === 0;
  });
  const missionBtn = el("button", { textContent: "mission (headless)", id: "learn-mission" });
  const flyBtn = el("button", { textContent: "▶ learner flies", id: "learn-fly", className: "go" });
  const ctrlBtn = el("button", { textContent: "▶ controller flies", id: "learn-controller", className: "go",
    title: "the tuned feedback controller flies the task live: watch good flying, take over with a stick" });
  const info = el("p", { className: "hint", id: "learn-info" });
  const flights = el("input", { id: "learn-flights", type: "number", min: 1, max: 200, value: 30,
    title: "practice flights (1-200)" });
  const practiceBtn = el("button", { textContent: "practise the task", id: "learn-practice" });
  const cancelBtn = el("button", { textContent: "■ cancel", id: "learn-practice-cancel", hidden: true });
  const plot = svg("svg", { id: "learn-curve", viewBox: `0 0 ${W} ${H}`, role: "img",
    "aria-label": "learning curve: greedy return after each practice flight" });
  const plotBox = el("div", { className: "learn-plot", hidden: true }, plot,
    el("div", { className: "hint" }, el("span", { className: "key greedy" }), "greedy return after each flight ",
      el("span", { className: "key imitation" }), "imitation (before practice)"));
  const pmsg = el("p", { className: "hint", id: "learn-practice-message", role: "status" });
  // the comparison: each learner × task beside the pilot (GET /api/learners/comparison)
  const tableBody = el("tbody");
  const table = el("table", { id: "learn-table" }, el("thead", {}, el("tr", {},
    el("th", { textContent: "who" }), el("th", { textContent: "return", title: "whole-task return (Eq. 2.1)" }),
    el("th", { textContent: "gap", title: "return as a fraction of the pilot → controller gap: 0 = the pilot, 1 = the tuned controller" }),
    el("th", { textContent: "at end", title: "in the final box at the end of the flight" }),
    el("th", { textContent: "reached", title: "first time in the final box" }))), tableBody);
  const tableMsg = el("p", { className: "hint", id: "learn-table-message", role: "status" });
  const section = el("section", { id: "learn-section" },
    el("h2", { textContent: "Learning" }),
    el("div", { className: "row-buttons" }, trainBtn),
    el("label", { className: "row" }, "learner ", learners),
    info,
    el("div", { className: "row-buttons" }, missionBtn, flyBtn, ctrlBtn),
    el("label", { className: "row" }, "take over with ", takeover),
    progress, msg,
    el("h3", { textContent: "Practice" }),
    el("div", { className: "learn-practice" },
      el("label", { className: "row" }, "flights ", flights), practiceBtn, cancelBtn),
    plotBox, pmsg,
    el("h3", { textContent: "Learners × tasks" }), table, tableMsg);
  document.head.append(el("link", { rel: "stylesheet", href: "learning.css" }));
  const footer = document.querySelector("#panel footer");
  footer ? footer.before(section) : document.body.append(section);
  const say = (text) => { msg.textContent = text || ""; };
  // tone: "ok" (done), "info" (a job's progress) or "bad" (refused, failed, cancelled)
  const sayPractice = (text, tone = "bad") => {
    pmsg.textContent = text || "";
    pmsg.style.color = { ok: "var(--go)", info: "var(--muted)", bad: "var(--warn)" }[tone];
  };

  let known = [];  // the learners' summaries, newest first
  async function refreshLearners(select) {
    let rows;
    try { rows = await api("GET", "/api/learners"); } catch (e) { say(`learners: ${e.message}`); return; }
    const keep = select || learners.value;
    known = rows.reverse();
    learners.innerHTML = "";
    for (const r of known) {
      const n = (r.recordings || []).length;
      const what = r.parent_id ? `practised from ${r.parent_id}` : `${n} recording${n === 1 ? "" : "s"}`;
      const sizes = r.dataset_sizes ? `, ${r.dataset_sizes.longitudinal} longitudinal + ${r.dataset_sizes.lateral} lateral samples` : "";
      learners.append(el("option", { value: r.id, textContent: `${r.id} · ${what}`,
        title: `${r.id}: ${what}${sizes}`, selected: r.id === keep }));
    }
    showLearner();
  }
  // what the chosen learner is: trained on which recordings, or practised from which learner
  function showLearner() {
    const r = known.find((x) => x.id === learners.value);
    if (!r) { info.textContent = ""; return; }
    const practice = (r.practice || []).at(-1);
    if (r.parent_id && practice) {
      const end = practice.curve.length ? practice.curve.at(-1) : practice.imitation_return;
      info.textContent = `practised from ${r.parent_id} on ${practice.task}: ` +
        `${practice.curve.length} flights, return ${practice.imitation_return.toFixed(1)} → ${end.toFixed(1)}`;
    } else {
      const n = (r.recordings || []).length;
      info.textContent = `trained on ${n} recording${n === 1 ? "" : "s"}`;
    }
  }
  learners.addEventListener("change", showLearner);

  // " · about 1 min 20 s left": the time so far scaled by the progress still to come,
  // once the job has run 2 s and made 2 % of its progress; "" before.
  function timeLeft(since, fraction) {
    const ran = (performance.now() - since) / 1000;
    if (since === null || ran < 2 || fraction < 0.02 || fraction >= 1) return "";
    const s = Math.max(1, Math.round((ran * (1 - fraction)) / fraction));
    return ` · about ${s >= 60 ? `${Math.floor(s / 60)} min ${s % 60} s` : `${s} s`} left`;
  }
  // Follow a job over server-sent events: the bar and ``tell`` show its progress and
  // message (and a tone), ``onJob`` sees every record, ``onEnd`` the end of following,
  // ``done`` the result of a job that succeeded.
  function follow(jobId, done, { bar = progress, tell = say, onJob = () => {}, onEnd = () => {} } = {}) {
    bar.hidden = false;
    bar.value = 0;
    const events = new EventSource(`/api/jobs/${encodeURIComponent(jobId)}/events${q}`);
    let runningSince = null;  // ms, when this page first saw the job running
    events.addEventListener("job", (ev) => {
      const job = JSON.parse(ev.data);
      bar.value = job.progress;
      onJob(job);
      if (job.status === "running" && runningSince === null) runningSince = performance.now();
      const left = job.status === "running" ? timeLeft(runningSince, job.progress) : "";
      tell((job.message && job.message !== job.status ? `${job.kind} ${job.status}: ${job.message}`
        : `${job.kind} ${job.status}`) + left, ["failed", "cancelled"].includes(job.status) ? "bad" : "info");
      if (["succeeded", "failed", "cancelled"].includes(job.status)) {
        events.close();
        bar.hidden = true;
        onEnd();
        if (job.status === "succeeded") {
          done(job.result);
          document.dispatchEvent(new Event("airship-job-done"));
        }
      }
    });
    events.onerror = () => {
      events.close(); bar.hidden = true; onEnd();
      tell(`lost the events of job ${jobId}`);
    };
  }

  trainBtn.onclick = async () => {
    const ids = window.airshipDataset ? window.airshipDataset.ids() : [];
    if (!ids.length) { say("tick the pilot recordings to train on (Recordings & dataset)"); return; }
    try {
      const { job_id } = await api("POST", "/api/training", { recordings: ids });
      follow(job_id, async (r) => {
        await refreshLearners(r.learner_id);
        say(`trained ${r.learner_id} on ${r.recordings.length} recording${r.recordings.length === 1 ? "" : "s"}`);
      });
    } catch (e) { say(`training: ${e.message}`); }
  };
  // where the airship was at the end, and when it first reached the box
  const reachedText = (r) => (r.reached
    ? `in the box at the end${r.time_to_reach_s === null ? "" : ` (first reached at t = ${r.time_to_reach_s.toFixed(1)} s)`}`
    : r.time_to_reach_s === null ? "never reached the box"
      : `reached the box at t = ${r.time_to_reach_s.toFixed(1)} s but not in it at the end`);
  missionBtn.onclick = async () => {
    if (!learners.value) { say("train a learner first"); return; }
    try {
      const { job_id } = await api("POST", "/api/missions", { learner: learners.value, task: chosenTask() });
      follow(job_id, (r) => {
        say(`mission done, ${r.recording_id}: return ${r.return.toFixed(1)}, ${reachedText(r)}` +
          (r.left_hangar_s === null || r.left_hangar_s === undefined ? "" : ` · ${r.message}`));
        if (window.airshipRecordings) window.airshipRecordings.refresh();
      });
    } catch (e) { say(`mission: ${e.message}`); }
  };
  flyBtn.onclick = async () => {
    if (!learners.value) { say("train a learner first"); return; }
    try {
      const r = await api("POST", "/api/flight/start", { task: chosenTask(), input: "learner",
        learner: learners.value, takeover: takeover.value });
      say(`the learner flies (${r.recording_id}); move a ${takeover.value} stick to take over`);
    } catch (e) { say(`learner flight: ${e.message}`); }
  };
  ctrlBtn.onclick = async () => {
    try {
      const r = await api("POST", "/api/flight/start", { task: chosenTask(), input: "controller",
        takeover: takeover.value, pilot: $("pilot").value });
      say(`the controller flies (${r.recording_id}); move a ${takeover.value} stick to take over`);
    } catch (e) { say(`controller flight: ${e.message}`); }
  };

  // -- the learning curve -----------------------------------------------------------
  // Round tick values 1, 2 or 5 × 10^k apart covering [lo, hi], and their decimals.
  function ticks(lo, hi, n) {
    const raw = (hi - lo) / n, mag = 10 ** Math.floor(Math.log10(raw));
    const step = [1, 2, 5, 10].map((m) => m * mag).find((v) => v >= raw * (1 - 1e-9));
    const values = [];
    for (let v = Math.ceil(lo / step - 1e-9) * step; v <= hi + step * 1e-9; v += step) values.push(v);
    return { values, decimals: Math.max(0, -Math.floor(Math.log10(step) + 1e-9)) };
  }
  const num = (v, d) => v.toFixed(d).replace("-", "−");

  // Draw ``curve`` {flights, points: greedy return after flight 1..n, imitation: the
  // return before practice or null}: x = practice flight 0..flights, y = whole-task return.
  function drawCurve(curve) {
    plot.replaceChildren();
    const x0 = M.left, x1 = W - M.right, y0 = H - M.bottom, y1 = M.top;
    const values = [...curve.points, ...(curve.imitation === null ? [] : [curve.imitation])];
    plot.append(svg("rect", { x: x0, y: y1, width: x1 - x0, height: y0 - y1, class: "frame" }));
    const xs = ticks(0, curve.flights, Math.min(curve.flights, 5));
    const X = (i) => x0 + ((x1 - x0) * i) / curve.flights;
    for (const v of xs.values) {
      plot.append(svg("text", { x: X(v), y: y0 + 12, class: "tick", "text-anchor": "middle" }, num(v, 0)));
    }
    plot.append(svg("text", { x: (x0 + x1) / 2, y: H - 2, class: "axis", "text-anchor": "middle" },
      "practice flight"));
    plot.append(svg("text", { x: 10, y: (y0 + y1) / 2, class: "axis", "text-anchor": "middle",
      transform: `rotate(-90 10 ${(y0 + y1) / 2})` }, "return"));
    if (!values.length) {
      plot.append(svg("text", { x: (x0 + x1) / 2, y: (y0 + y1) / 2, class: "tick", "text-anchor": "middle" },
        "flying: the first point comes after flight 1"));
      return;
    }
    // the y range: the values, at least 1 % of their size (or 1) wide, 10 % margin
    let lo = Math.min(...values), hi = Math.max(...values);
    const span = Math.max(hi - lo, 0.01 * Math.max(Math.abs(lo), Math.abs(hi)), 1);
    const mid = (lo + hi) / 2;
    lo = mid - 0.6 * span; hi = mid + 0.6 * span;
    const Y = (v) => y0 + ((y1 - y0) * (v - lo)) / (hi - lo);
    const ys = ticks(lo, hi, 4);
    for (const v of ys.values) {
      plot.append(svg("line", { x1: x0, x2: x1, y1: Y(v), y2: Y(v), class: "grid" }));
      plot.append(svg("text", { x: x0 - 4, y: Y(v) + 3.5, class: "tick", "text-anchor": "end" }, num(v, ys.decimals)));
    }
    if (curve.imitation !== null) {
      const y = Y(curve.imitation);
      plot.append(svg("line", { x1: x0, x2: x1, y1: y, y2: y, class: "imitation" }));
      plot.append(svg("text", { x: x1 - 3, y: y + 11, class: "imitation-label", "text-anchor": "end" },
        `imitation ${num(curve.imitation, 1)}`));
    }
    const pts = curve.points.map((v, i) => [X(i + 1), Y(v)]);
    if (curve.imitation !== null) pts.unshift([X(0), Y(curve.imitation)]);
    plot.append(svg("polyline", { points: pts.map((p) => p.join(",")).join(" "), class: "greedy" }));
    curve.points.forEach((v, i) => {
      const dot = svg("circle", { cx: X(i + 1), cy: Y(v), r: 2.6, class: "point" });
      dot.append(svg("title", {}, `flight ${i + 1}: greedy return ${num(v, 2)}`));
      plot.append(dot);
    });
  }

  // -- practice ----------------------------------------------------------------
  const ppBar = el("progress", { id: "learn-practice-progress", max: 1, value: 0, hidden: true });
  plotBox.after(ppBar);
  let practiceJob = null;
  practiceBtn.onclick = async () => {
    if (!learners.value) { sayPractice("train a learner first"); return; }
    const n = Number(flights.value);
    if (!Number.isInteger(n) || n < 1 || n > 200) { sayPractice("flights: a whole number from 1 to 200"); return; }
    let job_id;
    try {
      ({ job_id } = await api("POST", `/api/learners/${encodeURIComponent(learners.value)}/practice`,
        { task: chosenTask(), flights: n }));
    } catch (e) { sayPractice(`practice: ${e.message}`); return; }
    practiceJob = job_id;
    const curve = { flights: n, points: [], imitation: null };
    drawCurve(curve);
    plotBox.hidden = false;
    practiceBtn.disabled = true;
    cancelBtn.hidden = false;
    const ended = () => { practiceBtn.disabled = false; cancelBtn.hidden = true; practiceJob = null; };
    follow(job_id, async (r) => {
      curve.points = r.curve;
      curve.imitation = r.imitation_return;
      drawCurve(curve);
      await refreshLearners(r.learner_id);  // the practised learner, chosen for missions
      const end = r.curve.length ? r.curve.at(-1) : r.imitation_return;
      sayPractice(`practised ${r.learner_id} (from ${r.parent_id}): return ` +
        `${r.imitation_return.toFixed(1)} → ${end.toFixed(1)}` +
        (r.final && r.final.left_hangar_s !== null ? `, left the hangar at t = ${r.final.left_hangar_s.toFixed(1)} s` : ""), "ok");
    }, { bar: ppBar, tell: sayPractice, onJob: (job) => {
      if (job.data && Array.isArray(job.data.curve) && job.data.curve.length !== curve.points.length) {
        curve.points = job.data.curve;
        drawCurve(curve);
      }
    }, onEnd: ended });
  };
  cancelBtn.onclick = async () => {
    if (!practiceJob) return;
    try { await api("DELETE", `/api/jobs/${encodeURIComponent(practiceJob)}`); } catch (e) { sayPractice(`cancel: ${e.message}`); }
  };

  // -- the learners × tasks table --------------------------------------------------
  const shortId = (id) => id.replace(/^\d{8}T\d{6}-/, "");
  const whoText = (row) => (row.who === "pilot" ? "pilot" : row.who === "controller" ? "controller (reference)"
    : `${shortId(row.learner_id)}${row.flown === "mission" ? "" : ` (${row.flown})`}`);
  const gapText = (g) => (g === null || g === undefined ? "—" : num(g, 2));
  let tableAsked = 0; // only the newest answer is drawn: an older, slower one never overwrites it
  async function refreshTable() {
    const asked = ++tableAsked;
    let tasks;
    try { tasks = await api("GET", "/api/learners/comparison"); } catch (e) { if (asked === tableAsked) tableMsg.textContent = `table: ${e.message}`; return; }
    if (asked !== tableAsked) return;
    tableBody.replaceChildren();
    tableMsg.textContent = tasks.length ? "" : "no learner has flown a task yet: fly a mission or practise";
    for (const t of tasks) {
      const pilot = t.rows.find((r) => r.who === "pilot");
      const best = t.rows.find((r) => r.who === "learner" && r.recording_id);
      const head = el("td", { colSpan: 5, className: "learn-task" }, t.task);
      if (pilot && best) {
        const replay = el("button", { textContent: "▶ replay best beside the pilot", className: "learn-replay-best" });
        replay.onclick = async () => {
          try {
            await api("POST", "/api/replay", { recordings: [pilot.recording_id, best.recording_id] });
            tableMsg.textContent = `replaying ${best.recording_id} beside the pilot's ${pilot.recording_id}`;
          } catch (e) { tableMsg.textContent = `replay: ${e.message}`; }
        };
        head.append(" ", replay);
      }
      tableBody.append(el("tr", { className: "learn-task-row" }, head));
      // the pilot, the controller (the reference: the gap's 1), then the learners best first
      const rows = t.controller ? [...t.rows.filter((r) => r.who === "pilot"), t.controller,
        ...t.rows.filter((r) => r.who !== "pilot")] : t.rows;
      rows.forEach((r) => {
        const tr = el("tr", { className: r.who === "learner" ? "" : `is-${r.who}` },
          el("td", { className: "who", textContent: whoText(r),
            title: r.who === "controller" ? "the tuned feedback controller flying the same task" : r.learner_id || r.recording_id || "" }),
          el("td", { className: "num", textContent: num(r.return, 1) }),
          el("td", { className: "num gap", textContent: gapText(r.gap_fraction) }),
          el("td", { textContent: r.reached ? "in box" : "out" }),
          el("td", { className: "num", textContent: r.time_to_reach_s === null ? "never" : `${r.time_to_reach_s.toFixed(1)} s` }));
        tr.dataset.task = t.task;
        tr.dataset.who = r.learner_id || r.who;
        tableBody.append(tr);
      });
    }
  }
  for (const b of [trainBtn, missionBtn, practiceBtn]) b.addEventListener("click", () => { tableMsg.textContent = ""; });
  document.addEventListener("airship-job-done", refreshTable);

  refreshLearners();
  refreshTable();
})();
