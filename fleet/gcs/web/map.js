// The live map: draws /api/layout once and every frame of /api/feed (Server-Sent Events).
// Field frame: metres east (e) and north (n) of the field's origin; SVG y points down, so y = -n.
"use strict";

const VERBS = [["start", "start"], ["hold", "hold"], ["resume", "resume"],
               ["go-home", "go home"], ["land", "land"], ["abort", "abort"]];
const PALETTE = ["#4aa3ff", "#ff8c42", "#c86bfa", "#2ec4b6", "#ffd23f", "#ef476f", "#06d6a0",
                 "#a0c4ff", "#f4a261", "#e9c46a"];
const DISC_COLOURS = {red: "#e53935", green: "#43a047", blue: "#1e63d6", yellow: "#fdd835",
                      orange: "#fb8c00"};
const SVG_NS = "http://www.w3.org/2000/svg";
const token = new URLSearchParams(location.search).get("token");
const stats = {frames: 0, times: [], last: null, layout: null};
window.fleetMap = stats;  // read by the browser test and handy in the console

function colourOf(uav) { return PALETTE[(uav - 1 + PALETTE.length) % PALETTE.length]; }
function el(tag, attrs = {}, parent = null) {
  const node = document.createElementNS(SVG_NS, tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (parent) parent.appendChild(node);
  return node;
}
function html(tag, attrs = {}, text = null, parent = null) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (text !== null) node.textContent = text;
  if (parent) parent.appendChild(node);
  return node;
}
function pts(ring) { return ring.map(([e, n]) => `${e},${-n}`).join(" "); }
function withToken(url) { return token ? `${url}${url.includes("?") ? "&" : "?"}token=${encodeURIComponent(token)}` : url; }
function fmt(v, digits = 1, unit = "") { return v === null || v === undefined ? "-" : `${Number(v).toFixed(digits)}${unit}`; }

// ---- the static layer ------------------------------------------------------------------

const view = {minE: -20, maxE: 20, minN: -20, maxN: 20, fixed: false, glyph: 1};

function fitView(points) {
  if (!points.length) return;
  const es = points.map(p => p[0]), ns = points.map(p => p[1]);
  const pad = Math.max(3, 0.08 * Math.max(Math.max(...es) - Math.min(...es), Math.max(...ns) - Math.min(...ns)));
  Object.assign(view, {minE: Math.min(...es) - pad, maxE: Math.max(...es) + pad,
                       minN: Math.min(...ns) - pad, maxN: Math.max(...ns) + pad});
  const svg = document.getElementById("map");
  svg.setAttribute("viewBox", `${view.minE} ${-view.maxN} ${view.maxE - view.minE} ${view.maxN - view.minN}`);
  svg.setAttribute("preserveAspectRatio", "xMidYMid meet");
  view.glyph = Math.max(0.3, (view.maxE - view.minE) / 50);  // drone symbols scale with the view
  drawOverlay();
}

function niceLength(span) {
  const target = span / 5, p = Math.pow(10, Math.floor(Math.log10(target)));
  for (const m of [5, 2, 1]) if (m * p <= target) return m * p;
  return p;
}

function drawOverlay() {
  const g = document.getElementById("layer-overlay");
  g.replaceChildren();
  const w = view.maxE - view.minE, len = niceLength(w);
  const x0 = view.minE + 0.04 * w, y0 = -view.minN - 0.04 * (view.maxN - view.minN);
  const bar = el("g", {class: "scalebar", id: "scale-bar", "data-metres": len}, g);
  el("line", {x1: x0, y1: y0, x2: x0 + len, y2: y0}, bar);
  el("line", {x1: x0, y1: y0 - 0.4, x2: x0, y2: y0 + 0.4}, bar);
  el("line", {x1: x0 + len, y1: y0 - 0.4, x2: x0 + len, y2: y0 + 0.4}, bar);
  el("text", {x: x0, y: y0 - 0.7}, bar).textContent = `${len} m`;
  const north = el("g", {class: "north"}, g);
  const nx = view.maxE - 0.05 * w, ny = -view.maxN + 0.06 * (view.maxN - view.minN);
  el("path", {d: `M ${nx} ${ny - 1} L ${nx - 0.5} ${ny + 0.6} L ${nx + 0.5} ${ny + 0.6} Z`}, north);
  el("text", {x: nx - 0.3, y: ny + 1.7}, north).textContent = "N";
}

function drawLayout(layout) {
  stats.layout = layout;
  document.getElementById("fleet-id").textContent = layout.fleet || "";
  const field = document.getElementById("layer-field");
  const lanes = document.getElementById("layer-lanes");
  const zone = document.getElementById("layer-zone");
  field.replaceChildren(); lanes.replaceChildren(); zone.replaceChildren();
  if (layout.area.length) el("polygon", {class: "field", id: "field", points: pts(layout.area)}, field);
  for (const u of layout.uavs) {
    const c = colourOf(u.uav);
    el("polygon", {class: "partition", points: pts(u.partition), fill: c, stroke: c,
                   "data-uav": u.uav}, field);
    for (const ln of u.lanes) {
      el("line", {class: "lane", id: `lane-${ln.id}`, x1: ln.start[0], y1: -ln.start[1],
                  x2: ln.end[0], y2: -ln.end[1], stroke: c, "data-planned": u.uav}, lanes);
    }
    el("circle", {class: "spot", cx: u.wait[0], cy: -u.wait[1], r: 0.4}, field);
    el("rect", {class: "spot", x: u.home[0] - 0.4, y: -u.home[1] - 0.4, width: 0.8, height: 0.8}, field);
  }
  layout.drop_zones.forEach((ring, i) =>
    el("polygon", {class: "dropzone", id: `dropzone-${i}`, points: pts(ring)}, zone));
  const all = layout.area.concat(...layout.uavs.map(u => [u.home]));
  if (all.length) { view.fixed = true; fitView(all); }
  buildDroneCards(layout.roster || []);
}

// ---- drones ----------------------------------------------------------------------------

function buttonsFor(container, target) {
  container.replaceChildren();
  for (const [verb, label] of VERBS) {
    const b = html("button", {type: "button", "data-verb": verb, "data-target": target,
                              class: verb === "abort" ? "danger" : ""}, label, container);
    b.addEventListener("click", () => askToSend(verb, target));
  }
}

function buildDroneCards(roster) {
  const box = document.getElementById("drones");
  for (const uav of roster) {
    if (document.getElementById(`drone-card-${uav}`)) continue;
    const card = html("div", {class: "drone-card", id: `drone-card-${uav}`, "data-uav": uav}, null, box);
    const head = html("div", {class: "head"}, null, card);
    html("b", {style: `color:${colourOf(uav)}`}, `UAV ${uav}`, head);
    html("span", {class: "badge unknown", "data-field": "status"}, "unknown", head);
    html("span", {"data-field": "state"}, "-", head);
    const facts = html("div", {class: "facts"}, null, card);
    for (const f of ["age", "pos", "battery", "holding", "worker", "lanes"]) html("span", {"data-field": f}, "", facts);
    buttonsFor(html("div", {class: "buttons", "data-uav": uav}, null, card), String(uav));
  }
}

function updateDrone(d) {
  buildDroneCards([d.uav]);
  const card = document.getElementById(`drone-card-${d.uav}`);
  card.className = `drone-card ${d.status}`;
  card.dataset.status = d.status;
  card.dataset.state = d.state || "";
  const set = (f, text) => { card.querySelector(`[data-field="${f}"]`).textContent = text; };
  const badge = card.querySelector('[data-field="status"]');
  badge.className = `badge ${d.status}`;
  badge.textContent = d.status;
  set("state", d.state || "-");
  set("age", `age ${fmt(d.age_s, 1, " s")}`);
  set("pos", d.e_m === null ? "no position" : `${fmt(d.e_m)} E ${fmt(d.n_m)} N ${fmt(d.alt_m)} m`);
  set("battery", `battery ${fmt(d.battery_pct, 0, " %")}`);
  set("holding", d.holding ? "holding a disc" : "");
  set("worker", d.worker_alive ? "" : "worker down");
  set("lanes", d.taken_over.length ? `took over lanes ${d.taken_over.join(", ")}` : "");

  const layer = document.getElementById("layer-drones");
  let g = document.getElementById(`drone-${d.uav}`);
  if (!g) {
    g = el("g", {class: "drone", id: `drone-${d.uav}`, "data-uav": d.uav}, layer);
    el("circle", {class: "halo", r: 1.3}, g);
    el("path", {class: "body", d: "M 0 -1 L 0.7 0.8 L 0 0.4 L -0.7 0.8 Z", fill: colourOf(d.uav)}, g);
    el("path", {class: "cross", d: "M -0.9 -0.9 L 0.9 0.9 M 0.9 -0.9 L -0.9 0.9", visibility: "hidden"}, g);
    el("text", {class: "label", x: 1.2, y: -1.0}, g);
  }
  g.setAttribute("class", `drone ${d.status}`);
  g.dataset.status = d.status;
  g.dataset.state = d.state || "";
  if (d.e_m === null) { g.setAttribute("visibility", "hidden"); return; }
  g.setAttribute("visibility", "visible");
  g.dataset.e = d.e_m; g.dataset.n = d.n_m;
  g.setAttribute("transform", `translate(${d.e_m} ${-d.n_m}) scale(${view.glyph})`);
  g.querySelector(".body").setAttribute("transform", `rotate(${d.course_deg || 0})`);
  g.querySelector(".cross").setAttribute("visibility", d.status === "lost" ? "visible" : "hidden");
  g.querySelector(".label").textContent = `${d.uav} ${d.status === "alive" ? d.state : d.status.toUpperCase()}`;

  const tracks = document.getElementById("layer-tracks");
  let tr = document.getElementById(`track-${d.uav}`);
  if (!tr) tr = el("polyline", {class: "track", id: `track-${d.uav}`, stroke: colourOf(d.uav)}, tracks);
  tr.setAttribute("points", pts(d.track));
}

function updateLanes(drones) {
  for (const line of document.querySelectorAll("#layer-lanes .lane")) {
    line.classList.remove("taken");
    line.setAttribute("stroke", colourOf(Number(line.dataset.planned)));
  }
  for (const d of drones) {
    for (const id of d.lanes) {
      const line = document.getElementById(`lane-${id}`);
      if (line) line.setAttribute("stroke", colourOf(d.uav));
    }
    for (const id of d.taken_over) {
      const line = document.getElementById(`lane-${id}`);
      if (line) { line.classList.add("taken"); line.dataset.owner = d.uav; }
    }
  }
}

// ---- discs, zones, alerts --------------------------------------------------------------

function updateDiscs(discs) {
  const layer = document.getElementById("layer-discs");
  layer.replaceChildren();
  const list = document.getElementById("discs");
  list.replaceChildren();
  discs.forEach((d, i) => {
    const c = DISC_COLOURS[d.color] || "#dddddd";
    el("circle", {class: `disc ${d.status}`, id: `disc-${i}`, cx: d.e_m, cy: -d.n_m, r: 0.45,
                  fill: d.status === "found" ? "none" : c, stroke: d.status === "delivered" ? "#3ccf6e" : c,
                  "data-status": d.status}, layer);
    html("div", {}, `${d.color || "disc"} at ${fmt(d.e_m)} E ${fmt(d.n_m)} N: ${d.status}` +
         (d.by ? ` (UAV ${d.by})` : d.found_by ? ` (seen by UAV ${d.found_by})` : ""), list);
  });
  if (!discs.length) html("p", {class: "muted"}, "none found yet", list);
}

function updateZones(zones) {
  const box = document.getElementById("zones");
  box.replaceChildren();
  const names = Object.keys(zones);
  if (!names.length) html("p", {class: "muted"}, "no zone view yet", box);
  for (const name of names) {
    const z = zones[name];
    const row = html("div", {class: "zone", "data-zone": name, "data-holder": z.holder ?? ""}, null, box);
    html("b", {}, `${name}: `, row);
    row.append(z.holder ? `held by UAV ${z.holder}, ${fmt(z.remaining_s, 1, " s")} left` : "free");
    row.append(z.queue && z.queue.length ? `; queue ${z.queue.join(", ")}` : "; no queue");
  }
  const held = names.some(n => zones[n].holder);
  for (const p of document.querySelectorAll(".dropzone")) p.classList.toggle("held", held);
}

const seenAlerts = new Set();
function updateAlerts(alerts) {
  const list = document.getElementById("alerts");
  for (const a of alerts) {
    const key = JSON.stringify([a.stamp_s, a.kind, a.uav, a.text]);
    if (seenAlerts.has(key)) continue;
    seenAlerts.add(key);
    const t = a.stamp_s ? new Date(a.stamp_s * 1000).toLocaleTimeString() : "";
    const li = html("li", {class: a.severity || "warning", "data-kind": a.kind || ""},
                    `${t} ${a.uav ? `UAV ${a.uav}: ` : ""}${a.text || a.kind}`);
    list.prepend(li);
  }
}

// ---- commands --------------------------------------------------------------------------

let pending = null;
function askToSend(verb, target) {
  pending = {verb, target};
  const who = target === "all" ? "every drone" : `UAV ${target}`;
  document.getElementById("confirm-text").textContent = `Send ${verb.toUpperCase()} to ${who}?`;
  document.getElementById("confirm").showModal();
}

document.getElementById("confirm").addEventListener("close", async () => {
  const dlg = document.getElementById("confirm");
  if (dlg.returnValue !== "ok" || !pending) { pending = null; return; }
  const {verb, target} = pending;
  pending = null;
  const box = document.getElementById("command-results");
  const entry = html("div", {class: "command", "data-verb": verb, "data-target": target,
                             "data-done": "false"}, `${verb} -> ${target}: sending...`);
  box.querySelector(".muted")?.remove();
  box.prepend(entry);
  try {
    const headers = {"Content-Type": "application/json"};
    if (token) headers["X-Fleet-Token"] = token;
    const r = await fetch("/api/command", {method: "POST", headers,
      body: JSON.stringify({verb, uavs: target === "all" ? "all" : [Number(target)]})});
    const body = await r.json();
    entry.replaceChildren();
    if (!r.ok) { entry.textContent = `${verb} -> ${target}: ${body.error}`; entry.dataset.done = "error"; return; }
    html("div", {}, `${verb} -> ${target}:`, entry);
    for (const a of body.answers) {
      const cls = a.answer === "accepted" ? "ok" : a.answer === "not_applicable" ? "na" : "bad";
      const line = html("div", {class: "ack", "data-uav": a.uav, "data-answer": a.answer}, null, entry);
      html("span", {class: cls}, `UAV ${a.uav}: ${a.answer.replace("_", " ")}`, line);
      if (a.why) line.append(` (${a.why})`);
    }
    entry.dataset.done = "true";
  } catch (err) {
    entry.textContent = `${verb} -> ${target}: ${err}`;
    entry.dataset.done = "error";
  }
});

// ---- the feed --------------------------------------------------------------------------

function onFrame(frame) {
  const now = performance.now();
  stats.frames += 1; stats.last = frame; stats.times.push(now);
  while (stats.times.length && now - stats.times[0] > 2000) stats.times.shift();
  for (const d of frame.drones) updateDrone(d);
  updateLanes(frame.drones);
  updateDiscs(frame.discs);
  updateZones(frame.zones);
  updateAlerts(frame.alerts);
  if (!view.fixed) {
    const p = frame.drones.filter(d => d.e_m !== null).map(d => [d.e_m, d.n_m]);
    if (p.length) fitView(p);
  }
  const badge = document.getElementById("feed-status");
  badge.className = "badge alive"; badge.textContent = "live"; badge.dataset.status = "live";
}

setInterval(() => {
  const rate = stats.times.length / 2;
  document.getElementById("feed-rate").textContent = `${rate.toFixed(1)} updates/s`;
  document.getElementById("clock").textContent = new Date().toLocaleTimeString();
  const last = stats.times[stats.times.length - 1];
  if (!last || performance.now() - last > 2000) {
    const badge = document.getElementById("feed-status");
    badge.className = "badge lost"; badge.textContent = "feed lost"; badge.dataset.status = "lost";
  }
}, 500);

buttonsFor(document.querySelector('.all-row .buttons'), "all");
fetch(withToken("/api/layout")).then(r => r.json()).then(layout => {
  drawLayout(layout);
  const source = new EventSource(withToken("/api/feed"));
  source.onmessage = (e) => onFrame(JSON.parse(e.data));
});
