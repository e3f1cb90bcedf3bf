// The live tree page: draws the snapshots streamed on /events (see server.py and docs/bus.md).
"use strict";

const COLOURS = { RUNNING: "#d49a00", SUCCESS: "#2f9e44", FAILURE: "#e03131", INVALID: "#9aa0a6" };
const trees = new Map();   // name -> {run, history: [snapshot], segments: [[[time, status], ...] per node]}
const requests = new Map(); // id -> hri.request message
let allowHri = false;
let selected = null;
let position = 0;          // index into the selected tree's history
let drawn = null;          // {tree, run, items: [{li, status, feedback}]} of the DOM tree
let pending = false;

const $ = (id) => document.getElementById(id);
const el = (tag, cls, text) => {
  const e = document.createElement(tag);
  if (cls) e.className = cls;
  if (text !== undefined) e.textContent = text;
  return e;
};

function onStatus(snap) {
  let entry = trees.get(snap.tree);
  if (!entry || entry.run !== snap.run) {
    entry = { run: snap.run, history: [], segments: snap.nodes.map(() => []) };
    trees.set(snap.tree, entry);
    if (selected === snap.tree) drawn = null;
  }
  entry.history.push(snap);
  snap.status.forEach((status, i) => {
    const segs = entry.segments[i];
    if (segs && (!segs.length || segs[segs.length - 1][1] !== status)) segs.push([snap.time, status]);
  });
  if (selected === null) selected = snap.tree;
  if (selected === snap.tree && $("live").checked) position = entry.history.length - 1;
  schedule();
}

function schedule() {
  if (!pending) {
    pending = true;
    requestAnimationFrame(() => { pending = false; render(); });
  }
}

function renderTabs() {
  const nav = $("trees");
  nav.replaceChildren(...[...trees.keys()].sort().map((name) => {
    const b = el("button", name === selected ? "selected" : "", name);
    b.onclick = () => { selected = name; drawn = null; position = trees.get(name).history.length - 1; schedule(); };
    return b;
  }));
}

function buildTree(snap) {
  const items = [];
  const lists = new Map();
  const root = $("tree");
  root.replaceChildren();
  for (const node of snap.nodes) {
    const li = el("li", "node");
    li.dataset.id = node.id;
    li.dataset.path = node.path;
    li.title = node.location || node.path;
    const row = el("div", "row");
    const status = el("span", "status");
    const feedback = el("span", "feedback");
    row.append(el("span", "dot"), el("span", "name", node.name), el("span", "type", node.type), status, feedback);
    li.append(row);
    const parent = node.parent === null ? root : lists.get(node.parent);
    parent.append(li);
    const children = el("ul");
    li.append(children);
    lists.set(node.id, children);
    items.push({ li, status, feedback });
  }
  return items;
}

function renderTree(entry, snap) {
  if (!drawn || drawn.tree !== snap.tree || drawn.run !== entry.run) {
    drawn = { tree: snap.tree, run: entry.run, items: buildTree(snap) };
  }
  drawn.items.forEach((item, i) => {
    const status = snap.status[i] || "INVALID";
    item.li.dataset.status = status;
    item.status.textContent = status;
    item.feedback.textContent = status !== "INVALID" ? (snap.feedback[String(i)] || "") : "";
  });
  const st = snap.stats || {};
  $("summary").textContent = `${snap.tree}: ${snap.root}${snap.done ? " (finished)" : ""} · tick ${snap.tick}` +
    ` · t = ${snap.time.toFixed(2)} s · ${st.rate_hz || 0} Hz · tick ${st.mean_ms || 0} ms mean, ${st.max_ms || 0} ms max`;
  $("summary").dataset.root = snap.root;
}

function renderBlackboard(snap) {
  const body = $("blackboard").tBodies[0];
  body.replaceChildren(...Object.keys(snap.blackboard).sort().map((key) => {
    const tr = el("tr");
    tr.dataset.key = key;
    tr.append(el("td", "key", key), el("td", "value", JSON.stringify(snap.blackboard[key])));
    return tr;
  }));
}

function renderTimeline(entry, snap) {
  const canvas = $("timeline");
  const rows = entry.segments.length;
  const rowH = 11, gap = 3, labelW = 160;
  const width = canvas.clientWidth || 800;
  canvas.width = width;
  canvas.height = Math.max(20, rows * (rowH + gap) + gap);
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const t0 = entry.history[0].time;
  const tLast = entry.history[entry.history.length - 1].time;
  const t1 = tLast + Math.max(0.05 * (tLast - t0), 1e-3); // room to see the latest status
  const x = (t) => labelW + (width - labelW - 4) * (t - t0) / (t1 - t0);
  ctx.font = "10px monospace";
  snap.nodes.forEach((node, i) => {
    const y = gap + i * (rowH + gap);
    ctx.fillStyle = "#444";
    ctx.fillText(("  ".repeat(Math.min(depth(snap, i), 8)) + node.name).slice(0, 30), 2, y + rowH - 2);
    const segs = entry.segments[i] || [];
    segs.forEach(([start, status], k) => {
      const end = k + 1 < segs.length ? segs[k + 1][0] : t1;
      ctx.fillStyle = COLOURS[status] || "#000";
      ctx.fillRect(x(start), y, Math.max(1, x(end) - x(start)), rowH);
    });
  });
  ctx.fillStyle = "#000";
  ctx.fillRect(x(snap.time), 0, 1, canvas.height);
  canvas.onclick = (ev) => {
    const t = t0 + (ev.offsetX - labelW) / (width - labelW - 4) * (t1 - t0);
    let i = entry.history.findIndex((s) => s.time > t);
    i = i < 0 ? entry.history.length - 1 : Math.max(0, i - 1);
    $("live").checked = i === entry.history.length - 1;
    position = i;
    schedule();
  };
}

function depth(snap, i) {
  let d = 0;
  for (let p = snap.nodes[i].parent; p !== null && d < 64; p = snap.nodes[p].parent) d++;
  return d;
}

function renderRequests() {
  const list = $("requests");
  if (!requests.size) { list.replaceChildren(el("li", "none", "none")); return; }
  list.replaceChildren(...[...requests.values()].map((req) => {
    const li = el("li", "request");
    li.dataset.id = req.id;
    const left = req.deadline ? ` (${Math.max(0, req.deadline - Date.now() / 1000).toFixed(0)} s left)` : "";
    li.append(el("span", "prompt", req.prompt + left));
    if (allowHri) {
      for (const answer of ["confirm", "refuse"]) {
        const b = el("button", answer, answer);
        b.onclick = () => fetch("hri", { method: "POST", headers: { "Content-Type": "application/json" },
                                         body: JSON.stringify({ id: req.id, answer }) });
        li.append(b);
      }
    }
    return li;
  }));
}

function render() {
  renderTabs();
  renderRequests();
  const entry = trees.get(selected);
  if (!entry) return;
  position = Math.min(position, entry.history.length - 1);
  const snap = entry.history[position];
  const scrubber = $("scrubber");
  scrubber.max = entry.history.length - 1;
  scrubber.value = position;
  $("position").textContent = `snapshot ${position + 1} / ${entry.history.length}`;
  renderTree(entry, snap);
  renderBlackboard(snap);
  renderTimeline(entry, snap);
}

$("scrubber").addEventListener("input", (ev) => {
  position = Number(ev.target.value);
  const entry = trees.get(selected);
  $("live").checked = entry && position === entry.history.length - 1;
  schedule();
});
$("live").addEventListener("change", (ev) => {
  const entry = trees.get(selected);
  if (ev.target.checked && entry) { position = entry.history.length - 1; schedule(); }
});

const events = new EventSource("events");
events.onopen = () => { $("connection").dataset.state = "open"; $("connection").textContent = "connected"; };
events.onerror = () => { $("connection").dataset.state = "closed"; $("connection").textContent = "reconnecting…"; };
events.addEventListener("hello", (ev) => {
  const hello = JSON.parse(ev.data);
  allowHri = hello.allow_hri;
  if (hello.mode === "replay") $("live").checked = false;
  trees.clear(); requests.clear(); drawn = null; // a reconnect replays the history
  schedule();
});
events.addEventListener("status", (ev) => onStatus(JSON.parse(ev.data)));
events.addEventListener("hri.request", (ev) => { const m = JSON.parse(ev.data); requests.set(m.id, m); schedule(); });
events.addEventListener("hri.response", (ev) => { requests.delete(JSON.parse(ev.data).id); schedule(); });
