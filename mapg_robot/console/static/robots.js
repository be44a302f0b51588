// mapg web console: the robots on the bus and which one this console commands (console/robots.py).
// The selector lists every namespace with live mapg nodes; choosing one asks the server to command it.
// Every message to the server carries the robot the page shows (console.js send()), so a command or a
// STOP never reaches another robot than the one on screen.
"use strict";

window.mapgRobots = { list: [], selected: null };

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

function initRobots() {
  $("robot").addEventListener("change", (e) => {
    const ns = e.target.value;
    if (ns && ns !== S.robot) send({ type: "select", robot: ns });
  });
}
initRobots();
