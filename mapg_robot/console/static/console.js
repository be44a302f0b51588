// mapg web console: map view, commands, clarifications, STOP and push-to-talk over one websocket.
// No libraries and no build step. Coordinates from the server are in the `map` frame (m, rad).
"use strict";

const $ = (id) => document.getElementById(id);
const S = { map: null, mapImg: null, density: null, densImg: null, pose: null, graph: null, candidates: [],
  path: [], traj: [], goal: null, progress: null, result: null, lastControl: null, history: [], hIndex: -1, ws: null,
  pendingSend: null };
window.mapgMetrics = [];   // {text, sentMs, resultMs, pathMs}: read by tests and the latency benchmark
window.mapgEvents = [];    // event types received, in order (tests wait on them)
window.mapgNotices = [];   // {level, text, status}: the status line's sentences, in order

// ---------------------------------------------------------------- websocket
function connect() {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  const ws = new WebSocket(`${proto}//${location.host}/ws`);
  S.ws = ws;
  ws.onopen = () => setStatus(S.map ? "mapping" : "idle", "connected");
  ws.onclose = () => { setStatus("disconnected", "connection lost; reconnecting"); setTimeout(reconnect, 1000); };
  ws.onmessage = (m) => { try { onEvent(JSON.parse(m.data)); } catch (e) { console.error(e); } };
}

// a closed websocket may mean a lost login (expired session, logged out): then back to the login page
function reconnect() {
  fetch("/", { redirect: "manual", cache: "no-store", credentials: "same-origin" }).then((r) => {
    if (r.type === "opaqueredirect") { location.href = "/login"; return; }
    if (r.status === 401) { setStatus("error", "not authorised any more: open the page again with the token"); return; }
    connect();
  }).catch(() => setTimeout(reconnect, 1000));
}

function send(obj) {  // every message names the robot the page shows (robots.js): never another one
  if (S.robot !== undefined && obj.robot === undefined) obj = { ...obj, robot: S.robot };
  if (S.ws && S.ws.readyState === WebSocket.OPEN) { S.ws.send(JSON.stringify(obj)); return true; }
  return false;
}

function decodeGrid(ev) {
  const bin = atob(ev.data), n = bin.length, data = new Int8Array(n);
  for (let i = 0; i < n; i++) data[i] = bin.charCodeAt(i) << 24 >> 24;
  return { w: ev.w, h: ev.h, res: ev.res, ox: ev.ox, oy: ev.oy, data };
}

function gridImage(g, colour) {
  const c = document.createElement("canvas"); c.width = g.w; c.height = g.h;
  const ctx = c.getContext("2d"), img = ctx.createImageData(g.w, g.h);
  for (let r = 0; r < g.h; r++) {            // grid row 0 = lowest y: flip so +y is up on screen
    for (let col = 0; col < g.w; col++) {
      const v = g.data[r * g.w + col], o = ((g.h - 1 - r) * g.w + col) * 4, px = colour(v);
      img.data[o] = px[0]; img.data[o + 1] = px[1]; img.data[o + 2] = px[2]; img.data[o + 3] = px[3];
    }
  }
  ctx.putImageData(img, 0, 0);
  return c;
}
const occColour = (v) => v < 0 ? [70, 74, 80, 255] : v >= 65 ? [15, 15, 18, 255] : [235 - v, 235 - v, 230 - v, 255];
const densColour = (v) => v <= 0 ? [0, 0, 0, 0] : [255, 40, 40, Math.min(220, 40 + 2 * v)];

function onEvent(ev) {
  window.mapgEvents.push(ev.type);
  switch (ev.type) {
    case "hello": $("logout").hidden = !ev.login; if (ev.teleop_hz) window.mapgTeleop.hz = ev.teleop_hz; break;
    case "map": {
      const g = decodeGrid(ev); g.frame = ev.frame || "";
      if (S.map && S.map.frame && g.frame && S.map.frame !== g.frame) resetSession(`the map is now in frame '${g.frame}'`);
      S.map = g; S.mapImg = gridImage(S.map, occColour);
      if (["idle", "connecting"].includes(status())) setStatus("mapping", "map received"); break;
    }
    case "reset": resetSession(ev.reason); break;
    case "robots": onRobots(ev); break;
    case "fleet": onFleet(ev); break;
    case "notice": showNotice(ev); break;
    case "density": S.density = decodeGrid(ev); S.densImg = gridImage(S.density, densColour); break;
    case "pose": S.pose = [ev.x, ev.y, ev.yaw]; window.mapgPose = S.pose; break;
    case "graph": S.graph = ev; break;
    case "candidates": S.candidates = ev.poses; break;
    case "goal_pose": S.goal = ev.poses[0]; break;
    case "path": S.path = ev.poses;
      if (ev.poses.length >= 2) { markPath(); if (status() === "planning") setStatus("moving", "path planned"); }
      break;
    case "trajectory": S.traj = ev.poses; S.progress = 0; setStatus("moving", `trajectory ${ev.duration_s.toFixed(1)} s`); break;
    case "control": showControl(ev); break;
    case "plan": showPlan(ev); break;
    case "result": showResult(ev); break;
    case "sent": if (ev.source !== "typed") addHistory(ev.text); setStatus("grounding", ev.text); break;
    case "stopped": setStatus("stopped", "STOP sent"); break;
    case "status": showNode(ev); break;
    case "speech": showSpeech(ev); break;
    case "error": setStatus("error", ev.message); $("speech").textContent = ""; showError(ev.message); break;
  }
  draw();
}

// ---------------------------------------------------------------- panels
function status() { return $("status").dataset.status; }
function setStatus(s, detail) {
  const el = $("status"); el.dataset.status = s; el.textContent = s.replace("-", " "); el.className = `status s-${s}`;
  if (detail !== undefined) $("status-detail").textContent = detail;
}
// a new run or a new map frame: nothing of the old session stays on the map, the view is fitted again
function resetSession(reason) {
  Object.assign(S, { map: null, mapImg: null, density: null, densImg: null, pose: null, graph: null, candidates: [],
    path: [], traj: [], goal: null, progress: null, result: null });
  window.mapgPose = null; mvReset();
  $("clarification").textContent = ""; $("options").replaceChildren(); $("dismiss").replaceChildren();
  setStatus("idle", `map view reset: ${reason}`);
}

// one sentence of what is happening (server/narrate.py): the status line, coloured by level
function showNotice(n) {
  window.mapgNotices.push(n);
  if (n.status) setStatus(n.status);
  const d = $("status-detail"); d.textContent = n.text; d.className = `detail n-${n.level}`; d.title = n.text;
}

// node chips: amber on WARN, red on ERROR, grey when their status stopped arriving
function markSilentNodes() {
  const now = Date.now();
  for (const el of document.querySelectorAll("#nodes [data-node]")) {
    const silent = now - Number(el.dataset.seen || now) > 5000;
    el.classList.toggle("silent", silent);
    if (silent) el.title = `${el.dataset.node}: no status for ${Math.round((now - el.dataset.seen) / 1000)} s`;
  }
}
setInterval(markSilentNodes, 1000);

function text(el, s, cls) { const e = document.createElement(el); e.textContent = s; if (cls) e.className = cls; return e; }
function fmt(v, d = 2) { return Number(v).toFixed(d); }

function showError(msg) { $("clarification").replaceChildren(text("div", msg, "error")); $("options").replaceChildren(); $("dismiss").replaceChildren(); }

function showAnswerError(r) {
  // an answer the grounding node refused (late, superseded, repeated, not offered): one sentence
  $("answer-error").textContent = r.message || r.error || "the answer was refused";
  if (r.answer_to && r.answer_to.reason === "not_offered") { setStatus("clarification", "the question is still open"); return; }
  $("options").replaceChildren(); $("dismiss").replaceChildren();
  setStatus("error", r.message);
}

function showResult(r) {
  if (r.status === "error" && r.kind === "bad_answer") { showAnswerError(r); return; }
  S.result = r;
  $("answer-error").textContent = "";
  const m = window.mapgMetrics[window.mapgMetrics.length - 1];
  if (m && m.resultMs === null) m.resultMs = performance.now() - m.t0;
  const clauses = (r.clauses || []).map((c) => {
    const a2 = c.anchor2 ? ` and ${c.anchor2.text}` : "";
    const d = c.distance_m !== null && c.distance_m !== undefined ? `, ${c.distance_m} m` : "";
    return text("li", `${c.predicate} ${c.anchor ? c.anchor.text : "?"}${a2}${d} (frame ${c.frame})`);
  });
  $("clauses").replaceChildren(...clauses);
  const a = r.anchor;
  $("anchor").textContent = a && a.id ? `${a.id} (${a.label}), p=${fmt(a.belief[0] ? a.belief[0][1] : 0)}` : "—";
  $("goal").textContent = r.nav_pose ? `go to x=${fmt(r.nav_pose[0])} y=${fmt(r.nav_pose[1])} facing ` +
    `${fmt(r.nav_pose[2] * 180 / Math.PI, 0)}°` + (r.frame ? `, frame ${r.frame}` : "")
    : r.goal_xyz ? `goal at x=${fmt(r.goal_xyz[0])} y=${fmt(r.goal_xyz[1])}` + (r.nav_reason ? ` (${r.nav_reason})` : "") : "—";
  $("clarification").textContent = "";
  $("options").replaceChildren(); $("dismiss").replaceChildren();
  $("warnings").replaceChildren(...(r.warnings || []).map((w) => text("div", w)));
  if (r.selected_objects && r.selected_objects.length) {
    $("goal").textContent = "answer: " + r.selected_objects.map((o, k) => `${k + 1}. ${o.id} (${o.label})`).join(", ");
  }
  if (r.status === "grounded" && r.will_move === false) {
    setStatus("idle", `answered: ${r.query}`);
  } else if (r.status === "grounded") {
    setStatus("planning", r.query);
    if (r.waypoints) S.candidates = r.waypoints.map((w) => [w[0], w[1], 0]);
  } else if (r.status === "clarification" && r.clarification_kind === "absent_anchor") {
    // not a question: the answer is that it is not there; near misses, if any, are offered to go to instead
    setStatus("not-found", r.clarification || "that is not in the map");
    $("clarification").textContent = r.clarification || "that is not in the map";
    offerOptions(r, (r.options || []).filter((o) => o.kind !== "decline")
      .map((o) => ({ o, words: `the ${o.label || o.text || o.id} instead` })));
  } else if (r.status === "clarification") {
    setStatus("clarification", r.clarification || "please choose one of the options");
    $("clarification").textContent = r.clarification || "please clarify";
    // one numbered button per option; typing its number, its words or "yes" / "no" answers too
    offerOptions(r, (r.options || []).map((o, k) => ({ o, words: o.text || o.description ||
      (o.frame ? `${o.frame} frame` : o.label || o.id || `option ${k + 1}`) })));
  } else if (r.status === "sent") {
    setStatus("grounding", r.message);
  } else if (r.status === "stopped") {
    setStatus("stopped", r.message || "stopped");
  } else if (r.status === "declined") {
    setStatus("idle", r.message || "nothing moves");
  } else {
    setStatus("error", r.message || r.error || "the command failed");
    showError(r.message || r.error || "the command failed");
  }
}

// one numbered button per option (typing its number, its words or "yes" / "no" answers too), and
// always a last one that drops the question: a question never leaves the operator without a choice
function offerOptions(r, opts) {
  opts.forEach(({ o, words }, k) => {
    const b = text("button", `${k + 1}. ${words}`);
    b.type = "button"; b.dataset.option = o.option_id || String(k); b.dataset.kind = o.kind || "";
    b.onclick = () => answer(r, o, words); $("options").appendChild(b);
  });
  const n = text("button", opts.length ? "never mind" : "OK"); n.type = "button";
  n.onclick = () => { $("options").replaceChildren(); $("dismiss").replaceChildren(); $("clarification").textContent = "";
    setStatus("idle", "question dropped"); };
  $("dismiss").replaceChildren(n);
}

function showPlan(p) {
  const ok = ["planned", "fallback"].includes(p.status);
  if (p.status === "cancelled") { $("plan").textContent = `plan cancelled${p.message ? ": " + p.message : ""}`; return; }
  const times = ["plan_ms", "smooth_ms"].filter((k) => p[k] !== undefined).map((k) => `${k.replace("_ms", "")} ${fmt(p[k], 0)} ms`);
  const len = p.length_m !== undefined ? `, ${fmt(p.length_m, 1)} m in ${fmt(p.duration_s, 1)} s` : "";
  $("plan").textContent = ok ? `${p.status}${times.length ? ": " + times.join(", ") : ""}${len}` +
    (p.status === "fallback" && p.message ? ` (${p.message})` : "") : `plan ${p.status}: ${p.message || p.error || ""}`;
  if (!ok) setStatus("error", $("plan").textContent);
}

function showControl(c) {
  const st = String(c.status || "");
  const frac = typeof c.progress === "number" ? c.progress : (c.progress && c.progress.fraction);
  if (typeof frac === "number") { S.progress = Math.max(0, Math.min(1, frac)); $("progress-bar").style.width = `${100 * S.progress}%`; }
  $("control").textContent = `follower: ${st}` + (c.tracking_error_m !== undefined ? `, tracking error ${fmt(c.tracking_error_m, 3)} m` : "");
  if (st === S.lastControl) return;   // states repeat at state_hz: only a change moves the status line
  S.lastControl = st;
  if (["following", "moving", "rotating", "replanning", "starting"].includes(st)) setStatus("moving", st);
  else if (st === "arrived") setStatus("arrived", "goal reached");
  else if (["stopped", "cancelled"].includes(st)) {
    // a question or an error cancels the old motion: keep showing what the operator must act on
    if (!["clarification", "error", "not-found"].includes(status())) setStatus("stopped", st);
  }
  else if (["stale", "diverged", "error", "timeout"].includes(st)) setStatus("error", `follower ${st}${c.reason ? ": " + c.reason : ""}`);
}

function showNode(ev) {
  let el = document.querySelector(`#nodes [data-node="${ev.node}"]`);
  if (!el) { el = text("span", ""); el.dataset.node = ev.node; $("nodes").appendChild(el); }
  el.textContent = ev.node; el.className = `l${ev.level}`; el.title = `${ev.node}: ${ev.message}`;
  el.dataset.seen = String(Date.now());
}

function showSpeech(ev) {
  const el = $("speech");
  if (ev.state === "listening") el.textContent = "listening…";
  else if (ev.state === "received") el.textContent = `heard ${fmt(ev.seconds, 1)} s of audio; recognising…`;
  else if (ev.state === "error") { el.textContent = ev.message; window.mapgSpeech = ev; }
  else if (ev.state === "done") {
    window.mapgSpeech = ev;
    el.textContent = ev.text ? `heard: "${ev.text}" (confidence ${fmt(ev.confidence)})` : "";
    if (ev.message) el.textContent += (el.textContent ? " — " : "") + ev.message;
    if (ev.confirm && ev.text) $("command").value = ev.text;
  }
}

function addHistory(t) {
  if (S.history[S.history.length - 1] !== t) S.history.push(t);
  S.hIndex = S.history.length;
  const li = text("li", t); li.onclick = () => { $("command").value = t; $("command").focus(); };
  $("history").prepend(li);
}

function markPath() {
  const m = window.mapgMetrics[window.mapgMetrics.length - 1];
  if (m && m.pathMs === null) m.pathMs = performance.now() - m.t0;
}

// ---------------------------------------------------------------- map drawing (transform: mapview.js)
function draw() {
  const cv = $("map"), r = cv.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
  const W = Math.round(r.width), H = Math.round(r.height);
  if (cv.width !== Math.round(W * dpr) || cv.height !== Math.round(H * dpr)) { cv.width = Math.round(W * dpr); cv.height = Math.round(H * dpr); }
  const ctx = cv.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, W, H);
  const g = S.map;
  if (!g) { ctx.fillStyle = "#aaa"; ctx.font = "16px 'DejaVu Sans', sans-serif"; ctx.fillText("waiting for a map on the bus…", 20, 30); return; }
  const v = mvView(g, W, H);
  ctx.imageSmoothingEnabled = false;
  ctx.drawImage(S.mapImg, v.px(g.ox), v.py(g.oy + g.h * g.res), g.w * g.res * v.s, g.h * g.res * v.s);
  if (S.densImg && $("show-density").checked) {
    const d = S.density;
    ctx.drawImage(S.densImg, v.px(d.ox), v.py(d.oy + d.h * d.res), d.w * d.res * v.s, d.h * d.res * v.s);
  }
  mvAxes(ctx, v);
  const showLabels = $("show-labels").checked, labels = [];
  const font = (px, bold) => `${bold ? "bold " : ""}${px}px 'DejaVu Sans', sans-serif`;
  if (S.graph) {
    ctx.lineWidth = 1.5;
    for (const room of S.graph.rooms || []) {
      if (!room.polygon || room.polygon.length < 3) continue;
      ctx.strokeStyle = "rgba(80,160,255,0.6)"; ctx.beginPath();
      room.polygon.forEach(([x, y], i) => i ? ctx.lineTo(v.px(x), v.py(y)) : ctx.moveTo(v.px(x), v.py(y)));
      ctx.closePath(); ctx.stroke();
      const cx = room.polygon.reduce((a, p) => a + p[0], 0) / room.polygon.length,
        cy = room.polygon.reduce((a, p) => a + p[1], 0) / room.polygon.length;
      if (showLabels) labels.push({ text: room.label, x: v.px(cx), y: v.py(cy), colour: "#9cc8ff", font: font(13, true), prio: 1 });
    }
    const anchorId = S.result && S.result.anchor ? S.result.anchor.id : null;
    for (const o of S.graph.objects || []) {
      if (!o.center) continue;
      const [sx, sy] = o.size || [0.3, 0.3], yaw = o.yaw || 0, hi = o.id === anchorId;
      ctx.save(); ctx.translate(v.px(o.center[0]), v.py(o.center[1])); ctx.rotate(-yaw);
      ctx.strokeStyle = hi ? "#ffcc00" : "#e0904a"; ctx.lineWidth = hi ? 3 : 1.2;
      ctx.strokeRect(-sx * v.s / 2, -sy * v.s / 2, Math.max(sx * v.s, 2), Math.max(sy * v.s, 2));
      ctx.restore();
      if (showLabels || hi) labels.push({ text: o.label, x: v.px(o.center[0]), y: v.py(o.center[1]),
        colour: hi ? "#ffcc00" : "#f0c090", font: font(12, hi), prio: hi ? 10 : 2 });
    }
  }
  polyline(ctx, v, S.traj, "#54e08a", 2);
  polyline(ctx, v, S.path, "#3da5ff", 3);
  if (S.traj.length && S.progress !== null) {
    const p = S.traj[Math.min(S.traj.length - 1, Math.round(S.progress * (S.traj.length - 1)))];
    ctx.fillStyle = "#54e08a"; ctx.beginPath(); ctx.arc(v.px(p[0]), v.py(p[1]), 5, 0, 7); ctx.fill();
  }
  S.candidates.forEach((p, k) => {
    ctx.fillStyle = "#ff66cc"; ctx.beginPath(); ctx.arc(v.px(p[0]), v.py(p[1]), k ? 4 : 6, 0, 7); ctx.fill();
    labels.push({ text: String(k + 1), x: v.px(p[0]), y: v.py(p[1]), colour: "#ff99dd", font: font(11, true), prio: 5 });
  });
  if (S.goal) arrow(ctx, v, S.goal, "#ff66cc", 0.35);
  if (typeof drawFleet === "function") drawFleet(ctx, v, labels);   // robots.js: the other robots, names
  if (S.pose) arrow(ctx, v, S.pose, "#ffcc00", 0.5);
  mvLabels(ctx, labels);
}

function polyline(ctx, v, pts, colour, w) {
  if (!pts || pts.length < 2) return;
  ctx.strokeStyle = colour; ctx.lineWidth = w; ctx.beginPath();
  pts.forEach(([x, y], i) => i ? ctx.lineTo(v.px(x), v.py(y)) : ctx.moveTo(v.px(x), v.py(y)));
  ctx.stroke();
}

function arrow(ctx, v, [x, y, yaw], colour, len) {
  const L = Math.max(len * v.s, 10);
  ctx.save(); ctx.translate(v.px(x), v.py(y)); ctx.rotate(-yaw);
  ctx.fillStyle = colour; ctx.strokeStyle = "#000"; ctx.lineWidth = 1;
  ctx.beginPath(); ctx.moveTo(L * 0.6, 0); ctx.lineTo(-L * 0.4, L * 0.35); ctx.lineTo(-L * 0.2, 0); ctx.lineTo(-L * 0.4, -L * 0.35);
  ctx.closePath(); ctx.fill(); ctx.stroke(); ctx.restore();
}

// ---------------------------------------------------------------- stop, commands
function stop() {
  $("stop").classList.add("flash"); setTimeout(() => $("stop").classList.remove("flash"), 300);
  if (!send({ type: "stop" })) {   // websocket down: the HTTP fallback
    fetch(S.robot ? `/stop?robot=${encodeURIComponent(S.robot)}` : "/stop", { method: "POST", credentials: "same-origin" }).then((r) => setStatus(r.ok ? "stopped" : "error",
      r.ok ? "STOP sent (HTTP)" : "STOP failed")).catch(() => setStatus("error", "STOP could not reach the console server"));
  }
}

function newCommand(t) {
  window.mapgMetrics.push({ text: t, t0: performance.now(), resultMs: null, pathMs: null });
  S.path = []; S.traj = []; S.candidates = []; S.progress = null; draw();
}

function answer(r, o, label) {
  // the question's id and the option's id go to the grounding node, which resumes that command
  newCommand(`(answer) ${label}`);
  $("answer-error").textContent = "";
  if (!send({ type: "answer", clarification_id: r.clarification_id || null, option_id: o.option_id, label }))
    showError("not connected to the console server; the answer was not sent");
}

function submitCommand(t) {
  t = t.trim();
  if (!t) { showError("the command is empty: type what the robot should do, e.g. 'go to the fridge'"); return; }
  newCommand(t);
  addHistory(t);
  if (!send({ type: "command", text: t })) showError("not connected to the console server; the command was not sent");
  $("command").value = "";
}

$("stop").addEventListener("click", stop);
$("command-form").addEventListener("submit", (e) => { e.preventDefault(); submitCommand($("command").value); });
$("command").addEventListener("keydown", (e) => {
  if (e.key === "ArrowUp" || e.key === "ArrowDown") {
    e.preventDefault();
    S.hIndex = Math.max(0, Math.min(S.history.length, S.hIndex + (e.key === "ArrowUp" ? -1 : 1)));
    $("command").value = S.history[S.hIndex] || "";
  }
});
document.addEventListener("keydown", (e) => {
  const typing = document.activeElement === $("command");
  if (e.key === "Escape" || (e.key === " " && !typing)) { e.preventDefault(); teleopRelease(); stop(); }
});
$("show-density").addEventListener("change", draw);
$("follow").addEventListener("click", () => { mvSetFollow(!window.mapgView.follow); draw(); });
$("fit").addEventListener("click", () => { mvReset(); draw(); });
$("zoom-in").addEventListener("click", () => { mvZoom(1.5, window.mapgView.W / 2, window.mapgView.H / 2); draw(); });
$("zoom-out").addEventListener("click", () => { mvZoom(1 / 1.5, window.mapgView.W / 2, window.mapgView.H / 2); draw(); });
mvAttach($("map"), draw);
joystickInit();
$("show-labels").addEventListener("change", draw);
window.addEventListener("resize", draw);


connect();
draw();
