// The live tree page: draws the snapshots streamed on /events (see server.py and docs/viewing.md) as a
// top-down tree of boxes, folds what is finished or untouched, follows the running node, and shows a
// node's parameters and blackboard entries on click, the blackboard, and a timeline to scrub; served by
// `bt-runtime debug view`, the debugger's buttons too (a breakpoint toggle on every node; step, resume,
// reload) and its state (the node the tree is paused before, the breakpoints, the last reload).
"use strict";

const COLOURS = { RUNNING: "#d49a00", SUCCESS: "#2f9e44", FAILURE: "#e03131", HANDLED: "#e9b9b9", INVALID: "#c4c8cc" };
const ICONS = { RUNNING: "●", SUCCESS: "✔", FAILURE: "✘", HANDLED: "✘", INVALID: "○" };
const BOX_W = 168, BOX_H = 54, GAP_X = 14, GAP_Y = 34, MARGIN = 16;
const trees = new Map();   // name -> entry {run, nodes, children, depth, history: [snapshot], segments}
const requests = new Map(); // id -> hri.request message
let allowHri = false;
let allowDebug = false;
const debuggers = new Map(); // tree -> the debugger's state (bt_runtime.run.debugger)
let selected = null;       // the tree shown
let position = 0;          // index into the shown tree's history
let picked = null;         // the node whose details are shown
let drawn = null;          // the DOM of the shown tree: {tree, run, boxes, folds: Map id -> bool, layoutKey}
let pending = false;

const $ = (id) => document.getElementById(id);
const el = (tag, cls, text) => {
  const e = document.createElement(tag);
  if (cls) e.className = cls;
  if (text !== undefined) e.textContent = text;
  return e;
};

// ---- snapshots -----------------------------------------------------------------------------------

function newEntry(snap) {
  const children = snap.nodes.map(() => []);
  const depth = [];
  snap.nodes.forEach((node, i) => {
    depth[i] = node.parent === null ? 0 : depth[node.parent] + 1;
    if (node.parent !== null) children[node.parent].push(i);
  });
  return { run: snap.run, nodes: snap.nodes, children, depth, history: [], segments: snap.nodes.map(() => []) };
}

// What each node's status means for a reader: a failure that an ancestor absorbed (a Fallback that went on
// to its next child, a ForceSuccess, an Inverter) is normal routing, HANDLED, not a red FAILURE.
function displayStatus(entry, status) {
  const out = new Array(status.length);
  const absorbed = new Array(status.length);
  entry.nodes.forEach((node, i) => {
    const p = node.parent;
    absorbed[i] = p !== null && (status[p] !== "FAILURE" || absorbed[p]);
    out[i] = status[i] === "FAILURE" && absorbed[i] ? "HANDLED" : (status[i] || "INVALID");
  });
  return out;
}

function onStatus(snap) {
  let entry = trees.get(snap.tree);
  if (!entry || entry.run !== snap.run) {
    entry = newEntry(snap);
    trees.set(snap.tree, entry);
    if (selected === snap.tree) { drawn = null; picked = null; }
  }
  delete snap.nodes; // the static part is the entry's; a snapshot keeps only what changes
  snap.display = displayStatus(entry, snap.status);
  entry.history.push(snap);
  snap.display.forEach((shown, i) => {
    const segs = entry.segments[i];
    if (segs && (!segs.length || segs[segs.length - 1][1] !== shown)) segs.push([snap.time, shown]);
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

// ---- folding and layout --------------------------------------------------------------------------

// Per node: the subtree's size and its statuses counted (typed arrays, one per shown status, as this
// runs on every frame), which decide what folds: a subtree holding a running node or a failure that was
// not handled stays unfolded.
const SHOWN = ["RUNNING", "SUCCESS", "FAILURE", "HANDLED", "INVALID"];
function aggregate(entry, display) {
  const n = display.length;
  const counts = Object.fromEntries(SHOWN.map((s) => [s, new Int32Array(n)]));
  const size = new Int32Array(n).fill(1);
  for (let i = 0; i < n; i++) counts[display[i]][i] = 1;
  for (let i = n - 1; i > 0; i--) {
    const p = entry.nodes[i].parent;
    size[p] += size[i];
    for (const s of SHOWN) counts[s][p] += counts[s][i];
  }
  return { counts, size, autofold: $("autofold").checked };
}

function isFolded(entry, i, agg) {
  if (!entry.children[i].length || agg.open.has(i)) return false;
  if (drawn.folds.has(i)) return drawn.folds.get(i);
  return agg.autofold && i !== 0 && !agg.counts.RUNNING[i] && !agg.counts.FAILURE[i];
}

function visibleNodes(entry, agg) {
  const out = [];
  const walk = (i) => {
    out.push(i);
    if (!isFolded(entry, i, agg)) entry.children[i].forEach(walk);
  };
  walk(0);
  return out;
}

// A tidy top-down layout (after Reingold and Tilford): each subtree keeps its left and right contour per
// depth; siblings are pushed apart until their contours clear, and a parent sits centred over its
// children. Hand-written because it is thirty lines and the page needs no build step or download.
function layout(entry, shown) {
  const visible = new Set(shown);
  const kids = (i) => entry.children[i].filter((k) => visible.has(k));
  const offset = new Map(); // node -> x relative to its parent
  const step = BOX_W + GAP_X;
  const contour = (i) => {
    const ks = kids(i);
    if (!ks.length) return { left: [0], right: [0] };
    let left = null, right = null;
    const xs = ks.map((k) => {
      const c = contour(k);
      if (!left) { left = c.left.slice(); right = c.right.slice(); return 0; }
      let x = 0;
      for (let d = 0; d < Math.min(right.length, c.left.length); d++) x = Math.max(x, right[d] - c.left[d] + step);
      c.left.forEach((v, d) => {
        if (d < right.length) right[d] = c.right[d] + x;
        else { left.push(v + x); right.push(c.right[d] + x); }
      });
      return x;
    });
    const mid = (xs[0] + xs[xs.length - 1]) / 2;
    ks.forEach((k, j) => offset.set(k, xs[j] - mid));
    return { left: [0, ...left.map((v) => v - mid)], right: [0, ...right.map((v) => v - mid)] };
  };
  const extent = contour(0);
  const x0 = MARGIN - Math.min(...extent.left);
  const pos = new Map();
  for (const i of shown) { // pre-order: a parent is placed before its children
    const p = entry.nodes[i].parent;
    const x = i === 0 ? x0 : pos.get(p).x + offset.get(i);
    pos.set(i, { x, y: MARGIN + entry.depth[i] * (BOX_H + GAP_Y) });
  }
  const width = x0 + Math.max(...extent.right) + BOX_W + MARGIN;
  const height = MARGIN + (Math.max(...shown.map((i) => entry.depth[i])) + 1) * (BOX_H + GAP_Y);
  return { pos, width, height };
}

function edge(a, b) {
  const mid = b.y - GAP_Y / 2;
  return `M${a.x + BOX_W / 2},${a.y + BOX_H}V${mid}H${b.x + BOX_W / 2}V${b.y}`;
}

// ---- drawing the tree ----------------------------------------------------------------------------

function buildBoxes(entry) {
  const layer = $("boxes");
  layer.replaceChildren();
  return entry.nodes.map((node, i) => {
    const box = el("div", "node");
    box.dataset.id = i;
    box.dataset.path = node.path;
    box.title = node.location || node.path;
    box.append(el("div", "name", node.name), el("div", "type", node.type), el("div", "feedback"));
    if (allowDebug) {
      const bp = el("button", "bp", "●");
      bp.type = "button";
      bp.title = "pause before this node starts";
      bp.onclick = (ev) => {
        ev.stopPropagation();
        const state = debuggers.get(drawn.tree);
        debug(state && state.armed.includes(i) ? "clear" : "break", node.path);
      };
      box.append(bp);
    }
    if (entry.children[i].length) {
      const fold = el("button", "fold");
      fold.type = "button";
      fold.onclick = (ev) => {
        ev.stopPropagation();
        drawn.folds.set(i, box.dataset.folded !== "true");
        schedule();
      };
      box.append(fold);
    }
    box.onclick = () => { picked = i; schedule(); };
    box.style.display = "none";
    layer.append(box);
    return box;
  });
}

function renderTree(entry, snap) {
  if (!drawn || drawn.tree !== snap.tree || drawn.run !== entry.run) {
    drawn = { tree: snap.tree, run: entry.run, boxes: buildBoxes(entry), folds: new Map(), layoutKey: "", pos: null,
              cache: [], shownStatus: [] };
  }
  const display = snap.display;
  const agg = aggregate(entry, display);
  const dbg = debuggers.get(snap.tree);
  const live = dbg && dbg.running && position === entry.history.length - 1;
  const paused = live && dbg.paused_id !== null && dbg.paused_id < entry.nodes.length ? dbg.paused_id : null;
  const armed = new Set(live ? dbg.armed : []);
  agg.open = new Set(); // the paused node's ancestors (not ticked yet in this tick) stay unfolded
  for (let p = paused === null ? null : entry.nodes[paused].parent; p !== null; p = entry.nodes[p].parent) agg.open.add(p);
  const shown = visibleNodes(entry, agg);
  const folded = shown.map((i) => isFolded(entry, i, agg));
  const key = shown.map((i, j) => (folded[j] ? `${i}+` : i)).join(",");
  if (key !== drawn.layoutKey) {
    const { pos, width, height } = layout(entry, shown);
    Object.assign(drawn, { layoutKey: key, pos, width, height });
    for (const box of drawn.boxes) box.style.display = "none";
    for (const i of shown) {
      const box = drawn.boxes[i];
      box.style.display = "";
      box.style.transform = `translate(${pos.get(i).x}px, ${pos.get(i).y}px)`;
    }
    for (const layer of [$("boxes"), $("edges")]) {
      layer.style.width = `${width}px`;
      layer.style.height = `${height}px`;
    }
    $("edges").firstElementChild.setAttribute("d",
      shown.slice(1).map((i) => edge(pos.get(entry.nodes[i].parent), pos.get(i))).join(""));
  }
  const cache = drawn.cache;
  shown.forEach((i, j) => {
    const box = drawn.boxes[i];
    const feedback = display[i] !== "INVALID" ? (snap.feedback[String(i)] || "") : "";
    const state = `${snap.status[i]}|${display[i]}|${folded[j]}|${i === picked}|${feedback}|${armed.has(i)}|${i === paused}`;
    drawn.shownStatus[i] = display[i];
    const label = entry.children[i].length ? (folded[j] ? foldLabel(agg, i) : "▾") : "";
    if (cache[i] === state + label) return;
    cache[i] = state + label;
    box.dataset.status = snap.status[i] || "INVALID";
    box.dataset.muted = String(display[i] === "HANDLED");
    box.dataset.folded = String(folded[j]);
    box.dataset.picked = String(i === picked);
    box.dataset.breakpoint = String(armed.has(i));
    box.dataset.paused = String(i === paused);
    box.children[2].textContent = feedback;
    box.children[2].title = feedback;
    if (label) box.lastChild.textContent = label;
  });
  const focus = paused !== null ? paused : focusNode(entry, snap, shown);
  if ($("follow").checked && focus !== null) keepInView(drawn.pos.get(focus));
  const st = snap.stats || {};
  const focusPath = focus !== null ? ` · at ${entry.nodes[focus].path}` : "";
  $("summary").textContent = `${snap.tree}: ${snap.root}${snap.done ? " (finished)" : ""} · tick ${snap.tick}` +
    ` · t = ${snap.time.toFixed(2)} s · ${st.rate_hz || 0} Hz · tick ${st.mean_ms || 0} ms mean,` +
    ` ${st.max_ms || 0} ms max · ${entry.nodes.length} nodes${focusPath}`;
  $("summary").dataset.root = snap.root;
  renderDebug(dbg);
  return shown;
}

function foldLabel(agg, i) { // the hidden descendants, counted by status
  const parts = SHOWN.map((s) => [s, agg.counts[s][i] - (drawn.shownStatus[i] === s ? 1 : 0)])
    .filter(([, n]) => n > 0).map(([s, n]) => `${ICONS[s]}${n}`);
  return `▸ ${agg.size[i] - 1} · ${parts.join(" ")}`;
}

// The node to keep in view: the deepest running node (the last in pre-order), else a failure that was
// not handled, else none; when the user folded it away, its nearest shown ancestor.
function focusNode(entry, snap, shown) {
  let focus = null;
  for (const wanted of ["RUNNING", "FAILURE"]) {
    for (let i = snap.display.length - 1; i >= 0 && focus === null; i--) if (snap.display[i] === wanted) focus = i;
    if (focus !== null) break;
  }
  if (focus === null) return null;
  const visible = new Set(shown);
  while (!visible.has(focus)) focus = entry.nodes[focus].parent;
  return focus;
}

// The graph's scroll position and size, kept here so that following the running node reads no layout.
const view = { left: 0, top: 0, width: 0, height: 0, ours: false, timeline: 800 };
function keepInView(p) {
  const inside = p.x >= view.left && p.x + BOX_W <= view.left + view.width &&
                 p.y >= view.top && p.y + BOX_H <= view.top + view.height;
  if (inside) return;
  const clamp = (v, most) => Math.max(0, Math.min(v, most));
  view.left = clamp(p.x + BOX_W / 2 - view.width / 2, drawn.width - view.width);
  view.top = clamp(p.y + BOX_H / 2 - view.height / 2, drawn.height - view.height);
  view.ours = true; // our own scrolls do not turn following off
  $("graph").scrollTo(view.left, view.top);
}

// ---- the side panels -----------------------------------------------------------------------------

// A value as a person reads it: numbers to 4 decimals, short lists inline, long text cut (the whole
// value is in the cell's title).
function fmt(value, depth = 0) {
  if (typeof value === "number") return Number.isInteger(value) ? String(value) : String(+value.toFixed(4));
  if (value === null || typeof value !== "object") return JSON.stringify(value);
  if (depth > 2) return Array.isArray(value) ? "[…]" : "{…}";
  if (Array.isArray(value)) return `[${value.map((v) => fmt(v, depth + 1)).join(", ")}]`;
  return `{${Object.entries(value).map(([k, v]) => `${k}: ${fmt(v, depth + 1)}`).join(", ")}}`;
}

function valueCell(value) {
  const text = fmt(value);
  const td = el("td", "value", text.length > 160 ? text.slice(0, 157) + "…" : text);
  td.title = JSON.stringify(value, null, 1);
  return td;
}

function keyCell(key) {
  const td = el("td", "key");
  const cut = key.lastIndexOf("/") + 1;
  td.append(el("span", "scope", key.slice(0, cut)), key.slice(cut));
  return td;
}

function renderBlackboard(entry, snap) {
  const before = entry.history[position - 1]?.blackboard || {};
  const ports = new Set(picked !== null ? (entry.nodes[picked].ports || []).map((p) => p.key) : []);
  const body = $("blackboard").tBodies[0];
  const signature = JSON.stringify(snap.blackboard) + [...ports].join();
  if (body.dataset.signature === signature) return;
  body.dataset.signature = signature;
  body.replaceChildren(...Object.keys(snap.blackboard).sort().map((key) => {
    const tr = el("tr");
    tr.dataset.key = key;
    const changed = JSON.stringify(before[key]) !== JSON.stringify(snap.blackboard[key]) && position > 0;
    tr.className = [changed ? "changed" : "", ports.has(key) ? "port" : ""].join(" ").trim();
    tr.append(keyCell(key), valueCell(snap.blackboard[key]));
    return tr;
  }));
}

function renderDetails(entry, snap) {
  const box = $("details");
  if (picked === null) return;
  const node = entry.nodes[picked];
  const status = snap.display[picked];
  const signature = JSON.stringify([picked, status, snap.feedback[String(picked)],
    (node.ports || []).map((p) => snap.blackboard[p.key])]);
  if (box.dataset.signature === signature) return;
  box.dataset.signature = signature;
  const head = el("div", "head");
  head.append(el("strong", "", node.name), ` ${node.type} · `,
              el("span", "status " + status, status === "HANDLED" ? "FAILURE (handled by a parent)" : status));
  const rows = [["path", node.path], ["defined at", node.location || "—"],
                ["feedback", snap.feedback[String(picked)] || "—"]];
  const facts = el("table", "facts");
  for (const [k, v] of rows) {
    const tr = el("tr");
    tr.append(el("th", "", k), el("td", "", v));
    facts.append(tr);
  }
  const params = el("table", "params");
  params.append(header(["parameter", "value"]));
  for (const [k, v] of Object.entries(node.params || {})) {
    if (k === "name") continue;
    const tr = el("tr");
    tr.append(el("td", "key", k), valueCell(v));
    params.append(tr);
  }
  const ports = el("table", "ports");
  ports.append(header(["port", "", "entry", "value now"]));
  for (const port of node.ports || []) {
    const tr = el("tr");
    tr.dataset.key = port.key;
    const value = port.key in snap.blackboard ? valueCell(snap.blackboard[port.key]) : el("td", "value none", "not set");
    tr.append(el("td", "key", port.param), el("td", "dir", port.dir === "out" ? "writes" : "reads"),
              keyCell(port.key), value);
    ports.append(tr);
  }
  box.replaceChildren(head, facts, el("h3", "", "Parameters"), params, el("h3", "", "Blackboard entries"),
                      (node.ports || []).length ? ports : el("p", "none", "none"));
}

function header(names) {
  const tr = el("tr");
  for (const name of names) tr.append(el("th", "", name));
  return tr;
}

function renderTabs() {
  const nav = $("trees");
  const names = [...trees.keys()].sort();
  if (nav.dataset.names === names.join("\n") + selected) return;
  nav.dataset.names = names.join("\n") + selected;
  nav.replaceChildren(...names.map((name) => {
    const b = el("button", name === selected ? "selected" : "", name);
    b.onclick = () => { selected = name; drawn = null; picked = null; position = trees.get(name).history.length - 1; schedule(); };
    return b;
  }));
}

function renderRequests() {
  const list = $("requests");
  if (!requests.size) {
    if (!list.querySelector(".none")) list.replaceChildren(el("li", "none", "none"));
    return;
  }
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

// ---- the debugger ---------------------------------------------------------------------------------

function debug(op, node) {
  const body = { tree: selected, op };
  if (node !== undefined) body.node = node;
  fetch("debug", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) })
    .then((r) => r.json().catch(() => ({ ok: false, error: `HTTP ${r.status}` })))
    .then((reply) => { $("debug-note").textContent = reply.ok ? reply.result.note : reply.error; })
    .catch((err) => { $("debug-note").textContent = String(err); });
}

function renderDebug(state) {
  const bar = $("debugbar");
  bar.hidden = !allowDebug;
  if (!allowDebug) return;
  const where = !state ? "no debugger (run the tree with --publish --debug)" : !state.running ? "the run ended"
    : state.paused ? `paused before ${state.paused}` : state.stepping ? "running: pausing at the next node" : "running";
  $("debug-state").textContent = where;
  $("debug-state").dataset.paused = String(Boolean(state && state.paused));
  $("debug-breakpoints").textContent = state && state.breakpoints.length ? `breakpoints: ${state.breakpoints.join(", ")}` : "";
  const reload = state && state.reload;
  $("debug-reload").textContent = reload ? `reload ${reload.state}: ${reload.message}` : "";
  $("debug-reload").dataset.state = reload ? reload.state : "";
  for (const id of ["debug-step", "debug-resume", "debug-reload-button"]) $(id).disabled = !(state && state.running);
}

// ---- the timeline: one row per node shown in the tree ---------------------------------------------

function renderTimeline(entry, snap, shown) {
  const canvas = $("timeline");
  const rowH = 11, gap = 3, labelW = 180;
  const width = view.timeline;
  const height = Math.max(20, shown.length * (rowH + gap) + gap);
  if (canvas.width !== width) canvas.width = width;
  if (canvas.height !== height) canvas.height = height;
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const t0 = entry.history[0].time;
  const tLast = entry.history[entry.history.length - 1].time;
  const t1 = tLast + Math.max(0.05 * (tLast - t0), 1e-3); // room to see the latest status
  const x = (t) => labelW + (width - labelW - 4) * (t - t0) / (t1 - t0);
  ctx.font = "10px monospace";
  shown.forEach((i, row) => {
    const y = gap + row * (rowH + gap);
    ctx.fillStyle = "#444";
    ctx.fillText(("  ".repeat(Math.min(entry.depth[i], 8)) + entry.nodes[i].name).slice(0, 32), 2, y + rowH - 2);
    const segs = entry.segments[i];
    let drawnTo = -1;
    segs.forEach(([start, shownStatus], k) => {
      const end = x(k + 1 < segs.length ? segs[k + 1][0] : t1);
      if (end - drawnTo < 1 && k + 1 < segs.length) return; // under a pixel: the next one paints it
      ctx.fillStyle = COLOURS[shownStatus] || "#000";
      const from = Math.max(x(start), drawnTo);
      ctx.fillRect(from, y, Math.max(1, end - from), rowH);
      drawnTo = end;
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
  const shown = renderTree(entry, snap);
  renderDetails(entry, snap);
  renderBlackboard(entry, snap);
  timelineSoon(entry, snap, shown);
}

// The timeline is redrawn at most every 100 ms (drawing it is most of a frame's paint at 50 Hz updates).
let timelineAt = 0, timelineTimer = null;
function timelineSoon(entry, snap, shown) {
  clearTimeout(timelineTimer);
  const wait = timelineAt + 100 - performance.now();
  if (wait > 0) { timelineTimer = setTimeout(schedule, wait); return; }
  timelineAt = performance.now();
  renderTimeline(entry, snap, shown);
}

// ---- controls ------------------------------------------------------------------------------------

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
$("follow").addEventListener("change", schedule);
$("autofold").addEventListener("change", () => { if (drawn) drawn.folds.clear(); schedule(); });
$("expand-all").addEventListener("click", () => {
  const entry = trees.get(selected);
  if (!entry || !drawn) return;
  entry.children.forEach((ks, i) => { if (ks.length) drawn.folds.set(i, false); });
  schedule();
});
const graph = $("graph");
graph.addEventListener("scroll", () => {
  if (!view.ours) $("follow").checked = false;
  view.ours = false;
  view.left = graph.scrollLeft;
  view.top = graph.scrollTop;
});
new ResizeObserver(() => {
  Object.assign(view, { width: graph.clientWidth, height: graph.clientHeight, timeline: $("timeline").clientWidth });
  schedule();
}).observe(document.body);
graph.addEventListener("mousedown", (ev) => { // drag the background to pan
  if (ev.target !== graph && ev.target.closest(".node")) return;
  const start = { x: ev.clientX, y: ev.clientY, left: graph.scrollLeft, top: graph.scrollTop };
  const move = (e) => graph.scrollTo(start.left - (e.clientX - start.x), start.top - (e.clientY - start.y));
  const up = () => { window.removeEventListener("mousemove", move); window.removeEventListener("mouseup", up); };
  window.addEventListener("mousemove", move);
  window.addEventListener("mouseup", up);
});

const events = new EventSource("events");
events.onopen = () => { $("connection").dataset.state = "open"; $("connection").textContent = "connected"; };
events.onerror = () => { $("connection").dataset.state = "closed"; $("connection").textContent = "reconnecting…"; };
events.addEventListener("hello", (ev) => {
  const hello = JSON.parse(ev.data);
  allowHri = hello.allow_hri;
  allowDebug = Boolean(hello.allow_debug);
  if (hello.mode === "replay") $("live").checked = false;
  trees.clear(); requests.clear(); debuggers.clear(); drawn = null; picked = null; // a reconnect replays the history
  schedule();
});
events.addEventListener("status", (ev) => onStatus(JSON.parse(ev.data)));
events.addEventListener("debug", (ev) => { const m = JSON.parse(ev.data); debuggers.set(m.tree, m); schedule(); });
$("debug-step").addEventListener("click", () => debug("step"));
$("debug-resume").addEventListener("click", () => debug("resume"));
$("debug-reload-button").addEventListener("click", () => debug("reload"));
events.addEventListener("hri.request", (ev) => { const m = JSON.parse(ev.data); requests.set(m.id, m); schedule(); });
events.addEventListener("hri.response", (ev) => { requests.delete(JSON.parse(ev.data).id); schedule(); });
