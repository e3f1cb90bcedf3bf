// The teaching page (drivers/teach/server.py serves it): frames of the cell, the takes' buttons (beside a
// run, `state.mode` "correct": Take over, Done, Give up), the gripper dragged in the table plane and jogged by keys. Commands go to POST /command one at a time, in order; of
// the drags (and camera moves) waiting to be sent only the newest is kept. `window.teach` is what page
// drivers (tests/teach/page_driver.py) read: `state`, `camera`, `project`, `unproject`, `idle()`.
"use strict";

const view = document.getElementById("view");
const teach = { state: null, camera: null, frame: 0, queue: [], inFlight: false, errors: 0, answered: 0 };
window.teach = teach;

const KEYS = {  // key -> [op, fields]; with shift (W S Q E) a tenth of the step, for fine work
  w: ["height", { steps: 1 }], PageUp: ["height", { steps: 1 }],
  s: ["height", { steps: -1 }], PageDown: ["height", { steps: -1 }],
  q: ["turn", { steps: 1 }], e: ["turn", { steps: -1 }],
  W: ["height", { steps: 0.1 }], S: ["height", { steps: -0.1 }],
  Q: ["turn", { steps: 0.1 }], E: ["turn", { steps: -0.1 }],
  c: ["grip", { open: false }], o: ["grip", { open: true }],
};
const COALESCED = new Set(["drag", "camera"]);

// -- camera: the one each frame was drawn from (X-Camera), pixels <-> base frame ------------------------
function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

// [clientX, clientY] of the point (x, y, z) m, or null when it is behind the camera
teach.project = function (x, y, z) {
  const c = teach.camera;
  if (!c) return null;
  const d = [x - c.pos[0], y - c.pos[1], z - c.pos[2]];
  const right = cross(c.forward, c.up);
  const depth = dot(d, c.forward);
  if (depth <= 1e-6) return null;
  const nx = dot(d, right) / (depth * c.tan * c.aspect), ny = dot(d, c.up) / (depth * c.tan);
  const r = view.getBoundingClientRect();
  return [r.left + (nx + 1) / 2 * r.width, r.top + (1 - ny) / 2 * r.height];
};

// [x, y] m where the ray through the client pixel meets the plane at height z, or null
teach.unproject = function (clientX, clientY, z) {
  const c = teach.camera;
  if (!c) return null;
  const r = view.getBoundingClientRect();
  const nx = 2 * (clientX - r.left) / r.width - 1, ny = 1 - 2 * (clientY - r.top) / r.height;
  const right = cross(c.forward, c.up);
  const ray = [0, 1, 2].map(i => c.forward[i] + right[i] * nx * c.tan * c.aspect + c.up[i] * ny * c.tan);
  if (Math.abs(ray[2]) < 1e-9) return null;
  const t = (z - c.pos[2]) / ray[2];
  if (t <= 0) return null;
  return [c.pos[0] + t * ray[0], c.pos[1] + t * ray[1]];
};

teach.idle = () => teach.queue.length === 0 && !teach.inFlight;

async function frames() {
  let shown = null;
  for (;;) {
    try {
      const reply = await fetch(`/frame.jpg?after=${teach.frame}`, { cache: "no-store" });
      if (!reply.ok) throw new Error(reply.status);
      const n = Number(reply.headers.get("X-Frame"));
      const camera = JSON.parse(reply.headers.get("X-Camera") || "null");
      const url = URL.createObjectURL(await reply.blob());
      await new Promise(done => { view.onload = view.onerror = done; view.src = url; });
      if (shown) URL.revokeObjectURL(shown);
      shown = url;
      teach.frame = n;
      teach.camera = camera;
    } catch (err) {
      await new Promise(done => setTimeout(done, 500));   // the server went away, or is starting
    }
  }
}

// -- commands ----------------------------------------------------------------------------------------
function send(op, fields = {}) {
  const command = { op, ...fields };
  if (COALESCED.has(op)) {
    const i = teach.queue.findIndex(c => c.op === op);
    if (i >= 0) { teach.queue[i] = command; return; }
  }
  teach.queue.push(command);
  pump();
}

async function pump() {
  if (teach.inFlight || teach.queue.length === 0) return;
  teach.inFlight = true;
  const command = teach.queue.shift();
  try {
    const reply = await fetch("/command", {
      method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(command) });
    const body = await reply.json();
    teach.answered += 1;
    if (reply.ok) show(body);
    else { teach.errors += 1; document.getElementById("message").textContent = body.error; }
  } catch (err) {
    document.getElementById("message").textContent = `the server did not answer: ${err}`;
  } finally {
    teach.inFlight = false;
    pump();
  }
}

// -- what the page shows -----------------------------------------------------------------------------
function fmt(v) { return v.map(x => x.toFixed(3)).join(", "); }

function show(state) {
  teach.state = state;
  const correct = state.mode === "correct";
  document.getElementById("title").textContent = correct ? "Correct" : "Teach";
  document.getElementById("skill").textContent = state.skill;
  document.getElementById("robot").textContent = state.robot === "sim" ? "MuJoCo" : "xArm, free drive";
  const phase = document.getElementById("phase");
  phase.className = state.phase;
  phase.textContent = `${state.phase}${state.node ? ` (${state.node})` : ""}: ${state.samples} samples, `
    + `${state.seconds.toFixed(2)} s at ${state.rate} Hz`;
  if (state.message) document.getElementById("message").textContent = state.message;
  document.getElementById("tcp").textContent = `${fmt(state.tcp.position)} m, gripper ${state.tcp.gripper.toFixed(0)}`
    + (state.held ? `, holding ${state.held}` : "");
  document.getElementById("target").textContent = state.target
    ? `${fmt(state.target.position)} m, yaw ${state.target.yaw_deg.toFixed(0)} deg` : "by hand (free drive)";
  const kept = document.getElementById("kept");
  kept.replaceChildren(...state.kept.map(p => Object.assign(document.createElement("li"), { textContent: p })));
  document.getElementById("takes").hidden = correct;
  document.getElementById("corrections").hidden = !correct;
  const enabled = { start: state.phase === "idle", stop: state.phase === "recording",
                    discard: state.phase === "stopped", keep: state.phase === "stopped",
                    scene: state.robot === "sim" && state.phase !== "recording",
                    takeover: state.phase === "running" || state.phase === "offered",
                    done: state.phase === "correcting",
                    giveup: ["offered", "stopping", "correcting"].includes(state.phase) };
  for (const [id, on] of Object.entries(enabled)) document.getElementById(id).disabled = !on;
}

async function poll() {
  for (;;) {
    try {
      const answered = teach.answered;
      const reply = await fetch("/state", { cache: "no-store" });
      const state = reply.ok ? await reply.json() : null;
      // a command answered meanwhile showed a newer state than this one, asked before it
      if (state && answered === teach.answered) show(state);
    } catch (err) { /* the server went away: keep asking */ }
    await new Promise(done => setTimeout(done, 200));
  }
}

// -- input -------------------------------------------------------------------------------------------
let drag = null;   // {mode: "move" | "orbit", x, y}

view.addEventListener("mousedown", e => {
  e.preventDefault();
  drag = { mode: e.button === 2 || e.shiftKey ? "orbit" : "move", x: e.clientX, y: e.clientY };
  if (drag.mode === "move") moveTo(e.clientX, e.clientY);
});
function dragged(e) {
  if (!drag) return;
  if (drag.mode === "move") moveTo(e.clientX, e.clientY);
  else if (e.clientX !== drag.x || e.clientY !== drag.y) orbit(e.clientX - drag.x, e.clientY - drag.y);
  drag.x = e.clientX; drag.y = e.clientY;
}
document.addEventListener("mousemove", dragged);
// the release counts as the last move: the browser may have merged the moves before it into none
document.addEventListener("mouseup", e => { dragged(e); drag = null; });
view.addEventListener("contextmenu", e => e.preventDefault());
view.addEventListener("wheel", e => {
  e.preventDefault();
  const o = currentOrbit();
  if (!o) return;
  o.distance = Math.min(3, Math.max(0.3, o.distance * (e.deltaY > 0 ? 1.1 : 1 / 1.1)));
  sendCamera(o);
}, { passive: false });

function moveTo(clientX, clientY) {
  if (!teach.state || !teach.state.target) return;
  const at = teach.unproject(clientX, clientY, teach.state.target.position[2]);
  if (at) send("drag", { x: at[0], y: at[1] });
}

// the orbit the page steers, started from the server's (state.camera) and kept here
let orbitState = null;
function currentOrbit() {
  if (!orbitState && teach.state) orbitState = { ...teach.state.camera };
  return orbitState;
}
function orbit(dx, dy) {
  const o = currentOrbit();
  if (!o) return;
  o.azimuth -= 0.3 * dx;
  o.elevation = Math.min(-5, Math.max(-89, o.elevation - 0.3 * dy));
  sendCamera(o);
}
// the whole orbit each time: a camera command waiting to be sent is replaced by the newer one
function sendCamera(o) { send("camera", { azimuth: o.azimuth, elevation: o.elevation, distance: o.distance }); }

document.addEventListener("keydown", e => {
  const key = KEYS[e.key];
  if (!key || e.ctrlKey || e.metaKey || e.altKey) return;
  e.preventDefault();
  send(key[0], key[1]);
});

for (const button of document.querySelectorAll("header nav button")) {
  button.addEventListener("click", () => send(button.dataset.op));
}

frames();
poll();
