// Airship Studio dashboard: the learning panel (issue 7).
// Train a learner from every pilot recording (POST /api/training), follow the job
// over server-sent events (GET /api/jobs/{id}/events), fly a headless mission
// (POST /api/missions) and let the learner fly the live airship with takeover
// (POST /api/flight/start, input "learner": a pilot stick beyond 50 µs takes over).
"use strict";
// Uses app.js (loaded first): api(), el(), TOKEN.

(() => {
  const q = TOKEN ? `?token=${encodeURIComponent(TOKEN)}` : "";

  const learners = el("select", { id: "learn-learner", "aria-label": "learner" });
  const takeover = el("select", { id: "learn-takeover", title: "the input whose sticks take over" });
  for (const s of ["sliders", "serial", "api"]) takeover.append(el("option", { value: s, textContent: s }));
  const progress = el("progress", { id: "learn-progress", max: 1, value: 0, hidden: true });
  const msg = el("p", { className: "hint", id: "learn-message", role: "status" });
  const trainBtn = el("button", { textContent: "train on all pilot recordings", id: "learn-train" });
  const missionBtn = el("button", { textContent: "mission (headless)", id: "learn-mission" });
  const flyBtn = el("button", { textContent: "▶ learner flies", id: "learn-fly", className: "go" });
  const section = el("section", { id: "learn-section" },
    el("h2", { textContent: "Learning" }),
    el("div", { className: "row-buttons" }, trainBtn),
    el("label", { className: "row" }, "learner ", learners),
    el("div", { className: "row-buttons" }, missionBtn, flyBtn),
    el("label", { className: "row" }, "take over with ", takeover),
    progress, msg);
  const footer = document.querySelector("#panel footer");
  footer ? footer.before(section) : document.body.append(section);
  const say = (text) => { msg.textContent = text || ""; };
  const task = () => {
    const spec = document.getElementById("task-spec");
    if (spec && spec.value.trim()) { try { return JSON.parse(spec.value); } catch { /* use the id */ } }
    const sel = document.getElementById("task");
    return sel ? sel.value : "waypoint-x+7.0";
  };

  async function refreshLearners(select) {
    let rows;
    try { rows = await api("GET", "/api/learners"); } catch (e) { say(`learners: ${e.message}`); return; }
    const keep = select || learners.value;
    learners.innerHTML = "";
    for (const r of rows.reverse()) {
      const sizes = r.dataset_sizes ? ` (${r.dataset_sizes.longitudinal}+${r.dataset_sizes.lateral})` : "";
      learners.append(el("option", { value: r.id, textContent: `${r.id}${sizes}`, selected: r.id === keep }));
    }
  }

  function follow(jobId, done) {
    progress.hidden = false;
    progress.value = 0;
    const events = new EventSource(`/api/jobs/${encodeURIComponent(jobId)}/events${q}`);
    events.addEventListener("job", (ev) => {
      const job = JSON.parse(ev.data);
      progress.value = job.progress;
      say(`${job.kind} ${job.status}: ${job.message}`);
      if (["succeeded", "failed", "cancelled"].includes(job.status)) {
        events.close();
        progress.hidden = true;
        if (job.status === "succeeded") done(job.result);
      }
    });
    events.onerror = () => { events.close(); progress.hidden = true; };
  }

  trainBtn.onclick = async () => {
    try {
      const { job_id } = await api("POST", "/api/training", {});
      follow(job_id, (r) => { say(`trained ${r.learner_id}`); refreshLearners(r.learner_id); });
    } catch (e) { say(`training: ${e.message}`); }
  };
  missionBtn.onclick = async () => {
    if (!learners.value) { say("train a learner first"); return; }
    try {
      const { job_id } = await api("POST", "/api/missions", { learner: learners.value, task: task() });
      follow(job_id, (r) => say(`mission done, ${r.recording_id}: return ${r.return.toFixed(1)}, ` +
        `reached ${r.reached}` + (r.time_to_reach_s === null ? "" : ` at ${r.time_to_reach_s.toFixed(1)} s`)));
    } catch (e) { say(`mission: ${e.message}`); }
  };
  flyBtn.onclick = async () => {
    if (!learners.value) { say("train a learner first"); return; }
    try {
      const r = await api("POST", "/api/flight/start", { task: task(), input: "learner",
        learner: learners.value, takeover: takeover.value });
      say(`the learner flies (${r.recording_id}); move a ${takeover.value} stick to take over`);
    } catch (e) { say(`learner flight: ${e.message}`); }
  };
  refreshLearners();
})();
