// Airship Studio dashboard: task picker, flight controls, input source, gamepad,
// serial link and calibration, HUD. Talks to the HTTP API of DESIGN.md §5.
"use strict";

const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);
if (params.get("token")) sessionStorage.setItem("airship-token", params.get("token"));
const TOKEN = sessionStorage.getItem("airship-token");

// The one HTTP helper of the dashboard's scripts (app, recordings, learning panels): JSON
// in and out (``raw``: the body is sent as bytes), the error detail as the Error's message.
async function api(method, path, body, raw = false) {
  const headers = {};
  if (TOKEN) headers.Authorization = `Bearer ${TOKEN}`;
  if (body !== undefined) headers["Content-Type"] = raw ? "application/octet-stream" : "application/json";
  const res = await fetch(path, { method, headers,
    body: body === undefined ? undefined : raw ? body : JSON.stringify(body) });
  if (res.status === 204) return {};
  const data = await res.json().catch(() => ({}));
  if (!res.ok) {
    let detail = data.detail;
    if (Array.isArray(detail)) detail = detail.map((d) => `${d.loc.slice(1).join(".")}: ${d.msg}`).join("; ");
    throw new Error(detail || `${res.status} ${res.statusText}`);
  }
  return data;
}

// A DOM element with properties and children (the panels build their markup with it).
const el = (tag, props = {}, ...children) => {
  const e = Object.assign(document.createElement(tag), props);
  for (const c of children) e.append(c);
  return e;
};

function say(text, ok = false) {
  const m = $("message");
  m.textContent = text || "";
  m.style.color = ok ? "var(--go)" : "var(--warn)";
}

const fmt = (v, d = 2) => (v === null || v === undefined || Number.isNaN(v) ? "—" : (v >= 0 ? "+" : "") + v.toFixed(d));
const deg = (rad) => (rad * 180) / Math.PI;

// -- the 3D view --------------------------------------------------------------
async function loadView() {
  const view = await api("GET", "/api/flight/view");
  const frame = $("viser");
  if (view.viser_path) {
    // off localhost: the viser client and its websocket through the token-checked proxy
    const t = encodeURIComponent(TOKEN || "");
    const ws = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/viser/ws?token=${t}`;
    frame.src = `${view.viser_path}?token=${t}&websocket=${encodeURIComponent(ws)}`;
  }
  else if (view.viser_port) frame.src = `${location.protocol}//${location.hostname}:${view.viser_port}/`;
  if (view.serial_port) $("serial-port").value = view.serial_port;
}

// -- tasks --------------------------------------------------------------------
let tasks = [];
async function loadTasks() {
  tasks = await api("GET", "/api/tasks");
  const sel = $("task");
  sel.innerHTML = "";
  const groups = {};
  for (const t of tasks) {
    const kind = t.spec.kind;
    if (!groups[kind]) {
      groups[kind] = document.createElement("optgroup");
      groups[kind].label = { speed: "speed commands (Ch. 6.1.1)", waypoint: "waypoints (Ch. 6.1.2)", mission: "missions (Ch. 6.3)" }[kind] || kind;
      sel.appendChild(groups[kind]);
    }
    const o = document.createElement("option");
    o.value = t.id;
    o.textContent = t.id;
    groups[kind].appendChild(o);
  }
  // the typed spec is one more choice of the same list: it flies only while chosen here
  const own = document.createElement("optgroup");
  own.label = "your own";
  own.append(Object.assign(document.createElement("option"), { value: TYPED, textContent: "typed spec (JSON)…" }));
  sel.appendChild(own);
  const saved = localStorage.getItem("airship-task");
  sel.value = saved === TYPED || tasks.some((t) => t.id === saved) ? saved : "waypoint-x+7.0";
  $("task-spec").value = localStorage.getItem("airship-task-spec") || "";
  showTask();
  document.dispatchEvent(new Event("airship-tasks"));
}
const TYPED = "typed";
function showTask() {
  const typed = $("task").value === TYPED;
  $("task-typed").hidden = !typed;
  const t = tasks.find((x) => x.id === $("task").value);
  $("task-desc").textContent = typed ? "Start, the mission and the learner fly the spec typed above."
    : t ? `${t.description} · ${t.duration_s.toFixed(0)} s` : "";
  localStorage.setItem("airship-task", $("task").value);
}
$("task").addEventListener("change", showTask);
$("task-spec").addEventListener("input", () => localStorage.setItem("airship-task-spec", $("task-spec").value));

// The task every action flies (Start, the headless mission, the live learner, practice):
// the list's id, or the typed spec when the list says "typed spec"; an Error naming the
// problem of a typed spec that is not a JSON object (the server checks the rest).
function chosenTask() {
  if ($("task").value !== TYPED) return $("task").value;
  const typed = $("task-spec").value.trim();
  if (!typed) throw new Error("task spec: type a JSON object, e.g. {\"kind\": \"waypoint\", \"x\": 5}");
  let spec;
  try { spec = JSON.parse(typed); } catch (e) { throw new Error(`task spec is not JSON: ${e.message}`); }
  if (spec === null || typeof spec !== "object" || Array.isArray(spec)) throw new Error("task spec: a JSON object, e.g. {\"kind\": \"waypoint\", \"x\": 5}");
  return spec;
}

// -- input source ---------------------------------------------------------------
const HINTS = {
  sliders: "Sliders are in the 3D view's panel (Sticks).",
  serial: "RC transmitter → receiver → Arduino → USB serial (see the README).",
  gamepad: "Gamepad or RC transmitter in USB-joystick mode, read by this page.",
  keyboard: "Keys fly the airship while this page has the focus.",
  api: "A program sends PUT /api/flight/sticks.",
};
function inputChoice() { return document.querySelector("input[name=input]:checked").value; }
for (const r of document.querySelectorAll("input[name=input]")) {
  r.addEventListener("change", () => {
    $("input-hint").textContent = HINTS[inputChoice()];
    const choice = inputChoice();
    $("gamepad-section").hidden = choice !== "gamepad" && choice !== "keyboard";
    $("sticks-title").textContent = choice === "keyboard" ? "Keyboard" : "Gamepad";
    $("gamepad-name").hidden = $("gamepad-options").hidden = choice !== "gamepad";
    $("keyboard-help").hidden = choice !== "keyboard";
    if (inputChoice() === "serial") $("serial-section").open = true;
  });
}

// -- controls -------------------------------------------------------------------
let lastStart = null;
let device = null;  // "gamepad" / "keyboard" while this page flies them through the api input
async function start() {
  try {
    const choice = inputChoice();
    const viaApi = choice === "gamepad" || choice === "keyboard";  // both send PUT /sticks
    const body = { task: chosenTask(), input: viaApi ? "api" : choice, pilot: $("pilot").value };
    const out = await api("POST", "/api/flight/start", body);
    lastStart = body;
    device = viaApi ? choice : null;
    say(out.recording_id ? `recording ${out.recording_id}` : "flying (not recorded)", true);
  } catch (e) { say(e.message); }
  poll();
}
async function stop() {
  try {
    const out = await api("POST", "/api/flight/stop");
    say(`stopped after ${out.duration_s.toFixed(1)} s${out.recording_id ? ` · saved ${out.recording_id}` : ""}`, true);
  } catch (e) { say(e.message); }
  poll();
}
async function reset() {
  try { await api("POST", "/api/flight/stop"); } catch (e) { /* not flying */ }
  if (lastStart) {
    try { await api("POST", "/api/flight/start", lastStart); say("reset: the same task from the start", true); } catch (e) { say(e.message); }
  } else await start();
  poll();
}
$("start").addEventListener("click", start);
$("stop").addEventListener("click", stop);
$("reset").addEventListener("click", reset);

// -- status polling -------------------------------------------------------------
let polling = false;
let lastState = null;
async function poll() {
  if (polling) return;
  polling = true;
  try {
    const f = await api("GET", "/api/flight");
    $("health").className = "dot ok";
    if (lastState === "flying" && f.state === "idle" && f.finished) {
      const saved = f.recording_id ? ` · saved ${f.recording_id}` : "";
      if (f.left_hangar_s !== null && f.left_hangar_s !== undefined) say(`left the hangar at t = ${f.left_hangar_s.toFixed(1)} s: flight ended${saved}`);
      else say(`the task's time is up: flight ended${saved}`, true);
    }
    if (f.state === "warming_up") say("warming up the flight code (compiled once per machine: up to a minute on a first start); Start waits for it", true);
    else if (lastState === "warming_up") say("ready to fly", true);
    if (f.state === "flying" && f.sim) track(f);
    if (lastState === "flying" && f.state !== "flying") endCard();
    lastState = f.state;
    const badge = $("hud-state");
    badge.textContent = f.state.replace("_", " ").toUpperCase();
    badge.className = `badge ${f.state}`;
    // the api input flown by this page's gamepad or keyboard is named as such
    const input = f.input === "api" && device && f.state === "flying" ? device : f.input;
    $("hud-task").textContent = f.task ? f.task.id + (input ? ` · ${input}` : "") : "no flight";
    $("hud-reached").hidden = !f.reached;
    // the task's countdown: its duration less the flight time so far
    const flying = f.state === "flying" && f.task && f.sim;
    $("hud-left").hidden = !flying;
    if (flying) $("hud-left").textContent = `${Math.max(0, f.task.duration_s - f.sim.t).toFixed(0)} s left`;
    const left = f.left_hangar_s !== null && f.left_hangar_s !== undefined;
    $("hud-hangar").hidden = !left;
    if (left) $("hud-hangar").textContent = `⚠ left the hangar at t = ${f.left_hangar_s.toFixed(1)} s`;
    $("start").disabled = f.state !== "idle";
    $("stop").disabled = f.state !== "flying";
    if (f.sim) {
      const s = f.sim, e = f.error;
      $("hud-t").textContent = s.t.toFixed(1);
      $("hud-dx").textContent = fmt(e.dx); $("hud-dy").textContent = fmt(e.dy); $("hud-dz").textContent = fmt(e.dz);
      $("hud-dpsi").textContent = fmt(deg(e.dpsi), 1);
      $("hud-u").textContent = fmt(s.u); $("hud-w").textContent = fmt(s.w); $("hud-r").textContent = fmt(deg(s.r), 1);
      $("hud-tm").textContent = s.thrust_main.toFixed(2); $("hud-mu").textContent = fmt(deg(s.tilt), 0);
      $("hud-tt").textContent = fmt(s.thrust_tail); $("hud-h").textContent = (-s.z).toFixed(2);
    }
    const l = f.link;
    if (l) {
      $("link-dot").className = `dot ${l.ok ? "ok" : "bad"}`;
      const age = l.last_frame_age_s === null ? "—" : `${l.last_frame_age_s.toFixed(2)} s`;
      // a failsafe only matters while the serial link flies; otherwise it is just no signal
      const flown = f.state === "flying" && f.input === "serial";
      const health = l.ok ? "link ok" : flown ? "LINK LOST — failsafe" : "no signal";
      if (!l.ok && !flown) $("link-dot").className = "dot";
      $("link-text").textContent = `serial${l.port ? ` ${l.port}` : ""}: ${health} · frames ${l.frames} · malformed ${l.malformed} · age ${age}${l.error ? ` · ${l.error}` : ""}`;
    } else {
      $("link-dot").className = "dot";
      $("link-text").textContent = "no link";
    }
    if (f.recorder_error) say(`recording failed: ${f.recorder_error}`);
  } catch (e) {
    $("health").className = "dot bad";
  } finally { polling = false; }
}
setInterval(poll, 200);

// -- the end-of-flight card: return, in the box at the end, time in the box ---------
let flown = null;  // the flight being followed: {task, recording_id, duration_s, t, in_box_s, reached}
function track(f) {
  if (!flown || flown.recording_id !== f.recording_id || f.sim.t < flown.t) {
    flown = { task: f.task.id, recording_id: f.recording_id, duration_s: f.task.duration_s, t: f.sim.t, in_box_s: 0, reached: false };
  }
  if (f.reached && flown.reached) flown.in_box_s += f.sim.t - flown.t;  // polled: to ~0.2 s
  flown.t = f.sim.t;
  flown.reached = f.reached;
}
async function endCard() {
  const f = flown;
  flown = null;
  if (!f) return;
  let ret = null;
  for (let i = 0; i < 10 && f.recording_id && ret === null; i++) {  // the recording is being finished
    try {
      const r = (await api("GET", "/api/recordings")).find((x) => x.id === f.recording_id);
      if (r) ret = r.return;
    } catch (e) { /* try again */ }
    if (ret === null) await new Promise((ok) => setTimeout(ok, 500));
  }
  const card = $("flight-card");
  card.replaceChildren(el("b", { textContent: `${f.task}: ${f.t.toFixed(1)} of ${f.duration_s.toFixed(0)} s flown` }),
    el("div", { textContent: `return ${ret === null ? "— (not recorded)" : ret.toFixed(1)}` }),
    el("div", { textContent: `${f.reached ? "in the box at the end" : "not in the box at the end"} · in the box for ${f.in_box_s.toFixed(1)} s` }));
  card.hidden = false;
}

// -- gamepad (Gamepad API → PUT /api/flight/sticks) -----------------------------
// RC pulse widths, µs, from GET /api/flight/sticks/range (DESIGN.md §3): the stick range
// and the neutral sticks the gamepad and keyboard sticks are built on; null until read
let RC = null;
const keys = new Set();
const kb = { main: 0, tilt: 0, tail: 0, t: performance.now() };
api("GET", "/api/flight/sticks/range").then((r) => {
  RC = r;
  Object.assign(kb, r.neutral_us);
  for (const k of ["main", "tilt", "tail"]) {
    Object.assign($(`gp-${k}`), { min: r.stick_min_us, max: r.stick_max_us, value: r.neutral_us[k] });
  }
}).catch((e) => say(`stick range: ${e.message}`));
const clamp = (v) => Math.max(RC.stick_min_us, Math.min(RC.stick_max_us, v));
const clampUs = (v) => clamp(Math.round(v));
const halfRange = () => RC.stick_max_us - RC.stick_centre_us;
let lastSent = "";
let lastSentAt = 0;
function readGamepad() {
  const pads = navigator.getGamepads ? [...navigator.getGamepads()].filter(Boolean) : [];
  if (!pads.length) return null;
  const gp = pads[0];
  $("gamepad-name").textContent = gp.id;
  const [am, at, ar] = $("gp-axes").value.split(",").map((x) => parseInt(x, 10));
  const ax = (i) => (Number.isInteger(i) && i < gp.axes.length ? gp.axes[i] : 0);
  const up = -ax(am); // stick up = −1 on the Gamepad API
  const c = RC.stick_centre_us;
  const main = $("gp-throttle").value === "full" ? c + halfRange() * up
    : RC.stick_min_us + (RC.stick_max_us - RC.stick_min_us) * Math.max(0, up);
  return { main: clampUs(main), tilt: clampUs(c - halfRange() * ax(at)), tail: clampUs(c + halfRange() * ax(ar)) };
}
// keyboard: W/S throttle and ↑/↓ tilt move at RATE_US per second and stay; ←/→ rudder
// is full deflection while held and springs back; space = neutral sticks
const RATE_US = 500;
// where keys type instead of flying
const TEXT_ENTRY = "input:not([type=radio]):not([type=checkbox]):not([type=range]), textarea, select";
window.addEventListener("keydown", (e) => {
  if (!RC || inputChoice() !== "keyboard" || e.target.matches(TEXT_ENTRY)) return;
  if (e.key === " ") { kb.main = RC.neutral_us.main; kb.tilt = RC.neutral_us.tilt; }
  keys.add(e.key.length === 1 ? e.key.toLowerCase() : e.key);
  if (e.key.startsWith("Arrow") || e.key === " ") e.preventDefault();
});
window.addEventListener("keyup", (e) => keys.delete(e.key.length === 1 ? e.key.toLowerCase() : e.key));
window.addEventListener("blur", () => keys.clear());
function readKeyboard() {
  const now = performance.now();
  const step = (RATE_US * (now - kb.t)) / 1000;
  kb.t = now;
  kb.main = clamp(kb.main + step * ((keys.has("w") ? 1 : 0) - (keys.has("s") ? 1 : 0)));
  kb.tilt = clamp(kb.tilt + step * ((keys.has("ArrowUp") ? 1 : 0) - (keys.has("ArrowDown") ? 1 : 0)));
  const rudder = (keys.has("ArrowRight") || keys.has("d") ? 1 : 0) - (keys.has("ArrowLeft") || keys.has("a") ? 1 : 0);
  return { main: clampUs(kb.main), tilt: clampUs(kb.tilt), tail: clampUs(RC.stick_centre_us + halfRange() * rudder) };
}
// Keys reach this page only while it has the focus: a click into the 3D view (its own
// frame) or a text field takes it. Then a banner over the view says so, and a click on it
// gives the focus back.
function keyboardCaptured() {
  const a = document.activeElement;
  return document.hasFocus() && !(a && (a.tagName === "IFRAME" || a.matches(TEXT_ENTRY)));
}
let captureShown = null;  // the state last drawn: the DOM is touched only when it changes
function showCapture(choice) {
  const kbd = choice === "keyboard";
  const ok = kbd && keyboardCaptured();
  if (captureShown === `${kbd} ${ok}`) return;
  captureShown = `${kbd} ${ok}`;
  $("kb-capture").hidden = !kbd || ok;
  $("kb-state").hidden = !kbd;
  $("kb-state").className = `hint ${ok ? "ok" : "bad"}`;
  $("kb-state").textContent = ok ? "✓ the keyboard flies" : "✗ the keys go elsewhere: click the banner over the 3D view";
}
$("kb-capture").addEventListener("click", () => {
  $("kb-capture").blur();
  window.focus();
});
// One stick PUT in flight at a time, the newest sticks sent when it returns: requests
// fired at the frame rate could be answered out of order (an older value applied last)
// and queue up behind a slow server.
let stickPut = null;  // the PUT in flight
let stickNext = null; // the newest sticks not yet sent
function sendSticks(sticks) {
  stickNext = sticks;
  if (stickPut) return;
  const pwm = stickNext;
  stickNext = null;
  stickPut = api("PUT", "/api/flight/sticks", { pwm })
    .catch((e) => say(e.message))
    .finally(() => { stickPut = null; if (stickNext) sendSticks(stickNext); });
}
function gamepadTick() {
  const choice = inputChoice();
  showCapture(choice);
  if (RC && (choice === "gamepad" || choice === "keyboard")) {
    const sticks = choice === "gamepad" ? readGamepad() : readKeyboard();
    if (sticks) {
      for (const k of ["main", "tilt", "tail"]) { $(`gp-${k}`).value = sticks[k]; $(`gp-${k}-v`).textContent = sticks[k]; }
      const key = JSON.stringify(sticks);
      const now = performance.now();
      if (key !== lastSent || now - lastSentAt > 200) {
        lastSent = key; lastSentAt = now;
        sendSticks(sticks);
      }
    }
  } else kb.t = performance.now();
  requestAnimationFrame(gamepadTick);
}
requestAnimationFrame(gamepadTick);
window.addEventListener("gamepadconnected", (e) => { $("gamepad-name").textContent = e.gamepad.id; });

// -- serial link and calibration --------------------------------------------------
$("serial-apply").addEventListener("click", async () => {
  try {
    const l = await api("PUT", "/api/flight/serial", { port: $("serial-port").value, baud: parseInt($("serial-baud").value, 10) });
    say(`serial ${l.port}: connecting`, true);
  } catch (e) { say(e.message); }
});
const STICKS = ["main", "tilt", "tail"];
const CAL_FIELDS = ["channel", "min_us", "centre_us", "max_us", "deadband_us"];
function showCalibration(cal) {
  const body = $("cal-table").querySelector("tbody");
  body.innerHTML = "";
  for (const s of STICKS) {
    const tr = document.createElement("tr");
    tr.innerHTML = `<td>${s}</td>` + CAL_FIELDS.map((f) => `<td><input data-stick="${s}" data-field="${f}" type="number" value="${cal[s][f]}"></td>`).join("") +
      `<td><input data-stick="${s}" data-field="reverse" type="checkbox" ${cal[s].reverse ? "checked" : ""}></td>`;
    body.appendChild(tr);
  }
}
async function loadCalibration() { showCalibration(await api("GET", "/api/flight/calibration")); }
$("cal-save").addEventListener("click", async () => {
  const cal = {};
  for (const s of STICKS) cal[s] = {};
  for (const input of $("cal-table").querySelectorAll("input")) {
    cal[input.dataset.stick][input.dataset.field] = input.type === "checkbox" ? input.checked : parseInt(input.value, 10);
  }
  try { showCalibration(await api("PUT", "/api/flight/calibration", cal)); say("calibration saved", true); } catch (e) { say(e.message); }
});
async function captureStep(step) {
  try {
    const out = await api("POST", "/api/flight/calibration/capture", { step });
    if (out.calibration) showCalibration(out.calibration);
    $("cal-progress").textContent = out.progress ? JSON.stringify(out.progress) : "";
    say(`calibration: ${step}`, true);
  } catch (e) { say(e.message); }
}
for (const step of ["begin", "centre", "finish", "cancel"]) $(`cal-${step}`).addEventListener("click", () => captureStep(step));
setInterval(async () => {  // live extremes while the pilot sweeps the sticks
  if (!$("serial-section").open) return;
  try {
    const c = await api("GET", "/api/flight/calibration/capture");
    if (c.capturing) {
      $("cal-progress").textContent = ["main", "tilt", "tail"].map((s) => {
        const p = c.progress[s];
        return `${s}: ${p.min_us ?? "—"} … ${p.max_us ?? "—"} µs${p.centre_us ? `, centre ${p.centre_us}` : ""}`;
      }).join("\n") + `\n${c.progress.frames} frames`;
    }
  } catch (e) { /* shown by the next action */ }
}, 300);

// -- start-up ---------------------------------------------------------------------
(async () => {
  try {
    await Promise.all([loadView(), loadTasks(), loadCalibration()]);
  } catch (e) { say(e.message); }
  poll();
})();
