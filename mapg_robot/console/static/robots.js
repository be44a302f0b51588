// mapg web console: the robots on the bus and which one this console commands (console/robots.py).
// The selector lists every namespace with live mapg nodes; choosing one asks the server to command it.
// Every message to the server carries the robot the page shows (console.js send()), so a command or a
// STOP never reaches another robot than the one on screen.
// The fleet (console/fleet.py): every listed robot's pose, state and map id. The others are drawn on the
// map only when their map is the selected robot's (the same map id: one site map); a robot on its own
// map is listed with its pose and state in the Robots panel and not drawn (its frame is not this map's).
"use strict";

window.mapgRobots = { list: [], selected: null };
window.mapgFleet = { selected: null, robots: [] };
window.mapgFleetDrawn = [];   // {namespace, x, y (canvas px), selected}: what the last draw put on the map
const STALE_POSE_S = 5;

const robotName = (ns) => ns === "/" ? "(no namespace)" : ns.replace(/^\//, "");

function onRobots(ev) {
  const sel = $("robot"), R = window.mapgRobots;
  R.list = ev.robots || []; R.selected = ev.selected; S.robot = ev.selected;
  sel.textContent = "";
  for (const r of R.list) {
    const o = document.createElement("option");
    o.value = r.namespace;
    o.textContent = r.namespace === "/" ? "(no namespace)" : r.namespace;
    o.title = r.nodes.length ? `nodes: ${r.nodes.join(", ")}` : "no nodes seen yet";
    o.selected = r.namespace === ev.selected;
    sel.appendChild(o);
  }
  $("robot-count").textContent = `${R.list.length} robot${R.list.length === 1 ? "" : "s"}`;
  sel.disabled = R.list.length < 2;
}

// the Robots panel: one line per robot, its state, where it is and whether it is on this map
function onFleet(ev) {
  window.mapgFleet = ev;
  const items = (ev.robots || []).map((r) => {
    const li = document.createElement("li");
    li.dataset.robot = r.namespace;
    li.className = r.selected ? "selected" : r.same_map ? "on-map" : "own-map";
    const where = r.pose ? `x ${fmt(r.pose[0])} y ${fmt(r.pose[1])} facing ${fmt(r.pose[2] * 180 / Math.PI, 0)}°` +
      (r.pose_age_s > STALE_POSE_S ? ` (${Math.round(r.pose_age_s)} s ago)` : "") : "no pose yet";
    const map = r.selected ? "commanding" : r.same_map ? "on this map" : r.map_id ? "own map, not drawn" : "no map yet";
    li.textContent = `${robotName(r.namespace)}: ${r.status || "no state"}, ${where}; ${map}`;
    if (r.reason) li.title = r.reason;
    return li;
  });
  $("fleet").replaceChildren(...items);
}

// the other robots on the selected robot's map: a cyan arrow and its name; the selected one is the
// yellow arrow (console.js), ringed and named here. Called by draw() with its view and label list.
function drawFleet(ctx, v, labels) {
  const drawn = [];
  const font = (bold) => `${bold ? "bold " : ""}12px 'DejaVu Sans', sans-serif`;
  for (const r of window.mapgFleet.robots || []) {
    const pose = r.selected ? S.pose : r.pose;
    if (!pose || !(r.selected || r.same_map)) continue;
    const x = v.px(pose[0]), y = v.py(pose[1]);
    if (r.selected) {
      ctx.save(); ctx.strokeStyle = "#ffcc00"; ctx.lineWidth = 2;
      ctx.beginPath(); ctx.arc(x, y, Math.max(0.45 * v.s, 12), 0, 7); ctx.stroke(); ctx.restore();
    } else {
      ctx.save(); ctx.globalAlpha = r.pose_age_s > STALE_POSE_S ? 0.45 : 1;
      arrow(ctx, v, pose, "#5fd3ff", 0.45); ctx.restore();
    }
    labels.push({ text: robotName(r.namespace), x, y, colour: r.selected ? "#ffcc00" : "#9fe4ff", font: font(r.selected),
      prio: r.selected ? 9 : 8 });
    drawn.push({ namespace: r.namespace, x, y, selected: r.selected });
  }
  window.mapgFleetDrawn = drawn;
}

function initRobots() {
  $("robot").addEventListener("change", (e) => {
    const ns = e.target.value;
    if (ns && ns !== S.robot) send({ type: "select", robot: ns });
  });
}
initRobots();
