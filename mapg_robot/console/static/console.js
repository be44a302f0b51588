// mapg web console: map view, commands, clarifications, STOP and push-to-talk over one websocket.
// No libraries and no build step. Coordinates from the server are in the `map` frame (m, rad).
"use strict";

const $ = (id) => document.getElementById(id);
const S = { map: null, mapImg: null, density: null, densImg: null, pose: null, graph: null, candidates: [],
  path: [], traj: [], goal: null, progress: null, result: null, lastControl: null, history: [], hIndex: -1, ws: null,
  pendingSend: null };
window.mapgMetrics = [];   // {text, sentMs, resultMs, pathMs}: read by tests and the latency benchmark
window.mapgEvents = [];    // event types received, in order (tests wait on them)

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

function send(obj) {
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
    case "hello": $("logout").hidden = !ev.login; break;
    case "map": S.map = decodeGrid(ev); S.mapImg = gridImage(S.map, occColour);
      if (["idle", "connecting"].includes(status())) setStatus("mapping", "map received"); break;
    case "density": S.density = decodeGrid(ev); S.densImg = gridImage(S.density, densColour); break;
    case "pose": S.pose = [ev.x, ev.y, ev.yaw]; break;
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
  const el = $("status"); el.dataset.status = s; el.textContent = s; el.className = `status s-${s}`;
  if (detail !== undefined) $("status-detail").textContent = detail;
}
function text(el, s, cls) { const e = document.createElement(el); e.textContent = s; if (cls) e.className = cls; return e; }
function fmt(v, d = 2) { return Number(v).toFixed(d); }

function showError(msg) { $("clarification").replaceChildren(text("div", msg, "error")); $("options").replaceChildren(); }

function showAnswerError(r) {
  // an answer the grounding node refused (late, superseded, repeated, not offered): one sentence
  $("answer-error").textContent = r.message || r.error || "the answer was refused";
  if (r.answer_to && r.answer_to.reason === "not_offered") { setStatus("clarification", "the question is still open"); return; }
  $("options").replaceChildren();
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
  $("options").replaceChildren();
  $("warnings").replaceChildren(...(r.warnings || []).map((w) => text("div", w)));
  if (r.selected_objects && r.selected_objects.length) {
    $("goal").textContent = "answer: " + r.selected_objects.map((o, k) => `${k + 1}. ${o.id} (${o.label})`).join(", ");
  }
  if (r.status === "grounded" && r.will_move === false) {
    setStatus("idle", `answered: ${r.query}`);
  } else if (r.status === "grounded") {
    setStatus("planning", r.query);
    if (r.waypoints) S.candidates = r.waypoints.map((w) => [w[0], w[1], 0]);
  } else if (r.status === "clarification") {
    setStatus("clarification", "the robot asks a question");
    $("clarification").textContent = r.clarification || "please clarify";
    // one numbered button per option; typing its number, its words or "yes" / "no" answers too
    (r.options || []).forEach((o, k) => {
      const words = o.text || o.description || (o.frame ? `${o.frame} frame` : o.label || o.id || `option ${k + 1}`);
      const b = text("button", `${k + 1}. ${words}`);
      b.type = "button"; b.dataset.option = o.option_id || String(k); b.dataset.kind = o.kind || "";
      b.onclick = () => answer(r, o, words); $("options").appendChild(b);
    });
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
    if (!["clarification", "error"].includes(status())) setStatus("stopped", st);
  }
  else if (["stale", "diverged", "error", "timeout"].includes(st)) setStatus("error", `follower ${st}${c.reason ? ": " + c.reason : ""}`);
}

function showNode(ev) {
  let el = document.querySelector(`#nodes [data-node="${ev.node}"]`);
  if (!el) { el = text("span", ""); el.dataset.node = ev.node; $("nodes").appendChild(el); }
  el.textContent = ev.node; el.className = `l${ev.level}`; el.title = ev.message;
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

// ---------------------------------------------------------------- map drawing
function view(cv) {
  const g = S.map; const W = cv.width, H = cv.height;
  if (!g) return null;
  const wm = g.w * g.res, hm = g.h * g.res, s = Math.min(W / wm, H / hm) * 0.98;
  const x0 = (W - wm * s) / 2, y0 = (H - hm * s) / 2;
  return { s, px: (x) => x0 + (x - g.ox) * s, py: (y) => y0 + (hm - (y - g.oy)) * s, x0, y0, wm, hm };
}

function draw() {
  const cv = $("map"), r = cv.getBoundingClientRect();
  if (cv.width !== Math.round(r.width) || cv.height !== Math.round(r.height)) { cv.width = Math.round(r.width); cv.height = Math.round(r.height); }
  const ctx = cv.getContext("2d");
  ctx.clearRect(0, 0, cv.width, cv.height);
  const v = view(cv);
  if (!v) { ctx.fillStyle = "#aaa"; ctx.font = "16px DejaVu Sans"; ctx.fillText("waiting for a map on the bus…", 20, 30); return; }
  ctx.imageSmoothingEnabled = false;
  ctx.drawImage(S.mapImg, v.x0, v.y0, v.wm * v.s, v.hm * v.s);
  if (S.densImg && $("show-density").checked) {
    const d = S.density;
    ctx.drawImage(S.densImg, v.px(d.ox), v.py(d.oy + d.h * d.res), d.w * d.res * v.s, d.h * d.res * v.s);
  }
  const labels = $("show-labels").checked;
  if (S.graph) {
    ctx.lineWidth = 1.5;
    for (const room of S.graph.rooms || []) {
      if (!room.polygon || room.polygon.length < 3) continue;
      ctx.strokeStyle = "rgba(80,160,255,0.6)"; ctx.beginPath();
      room.polygon.forEach(([x, y], i) => i ? ctx.lineTo(v.px(x), v.py(y)) : ctx.moveTo(v.px(x), v.py(y)));
      ctx.closePath(); ctx.stroke();
      if (labels) { const cx = room.polygon.reduce((a, p) => a + p[0], 0) / room.polygon.length,
        cy = room.polygon.reduce((a, p) => a + p[1], 0) / room.polygon.length;
        ctx.fillStyle = "rgba(120,180,255,0.8)"; ctx.font = "bold 13px DejaVu Sans"; ctx.fillText(room.label, v.px(cx) - 20, v.py(cy)); }
    }
    const anchorId = S.result && S.result.anchor ? S.result.anchor.id : null;
    for (const o of S.graph.objects || []) {
      if (!o.center) continue;
      const [sx, sy] = o.size || [0.3, 0.3], yaw = o.yaw || 0, hi = o.id === anchorId;
      ctx.save(); ctx.translate(v.px(o.center[0]), v.py(o.center[1])); ctx.rotate(-yaw);
      ctx.strokeStyle = hi ? "#ffcc00" : "#e0904a"; ctx.lineWidth = hi ? 3 : 1.2;
      ctx.strokeRect(-sx * v.s / 2, -sy * v.s / 2, Math.max(sx * v.s, 2), Math.max(sy * v.s, 2));
      ctx.restore();
      if (labels || hi) { ctx.fillStyle = hi ? "#ffcc00" : "#f0c090"; ctx.font = `${hi ? "bold " : ""}11px DejaVu Sans`;
        ctx.fillText(o.label, v.px(o.center[0]) + 3, v.py(o.center[1]) - 3); }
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
    ctx.fillText(String(k + 1), v.px(p[0]) + 6, v.py(p[1]) + 4);
  });
  if (S.goal) arrow(ctx, v, S.goal, "#ff66cc", 0.35);
  if (S.pose) arrow(ctx, v, S.pose, "#ffcc00", 0.5);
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
    fetch("/stop", { method: "POST", credentials: "same-origin" }).then((r) => setStatus(r.ok ? "stopped" : "error",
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
  if (e.key === "Escape" || (e.key === " " && !typing)) { e.preventDefault(); stop(); }
});
$("show-density").addEventListener("change", draw);
$("show-labels").addEventListener("change", draw);
window.addEventListener("resize", draw);

// ---------------------------------------------------------------- push-to-talk: 16 kHz mono int16 PCM
const MIC = { ctx: null, stream: null, node: null, src: null, on: false, carry: 0, acc: 0, n: 0 };

function resampleTo16k(x, rate) {
  // box-filter decimation: average the input samples falling into each 1/16000 s output bin
  const out = [], step = rate / 16000;
  for (let i = 0; i < x.length; i++) {
    MIC.acc += x[i]; MIC.n += 1; MIC.carry += 1;
    if (MIC.carry >= step) { out.push(MIC.acc / MIC.n); MIC.carry -= step; MIC.acc = 0; MIC.n = 0; }
  }
  const pcm = new Int16Array(out.length);
  for (let i = 0; i < out.length; i++) pcm[i] = Math.max(-32768, Math.min(32767, Math.round(out[i] * 32767)));
  return pcm;
}

function onAudio(samples) { if (MIC.on && S.ws && S.ws.readyState === 1) S.ws.send(resampleTo16k(samples, MIC.ctx.sampleRate).buffer); }

async function micStart() {
  if (MIC.on) return;
  try {
    if (!MIC.ctx) {
      MIC.stream = await navigator.mediaDevices.getUserMedia({ audio: { channelCount: 1, echoCancellation: false, noiseSuppression: false, autoGainControl: false } });
      MIC.ctx = new AudioContext();
      MIC.src = MIC.ctx.createMediaStreamSource(MIC.stream);
      if (MIC.ctx.audioWorklet) {
        await MIC.ctx.audioWorklet.addModule("/static/tap-worklet.js");  // a file: the CSP allows no blob: script
        MIC.node = new AudioWorkletNode(MIC.ctx, "mapg-tap");
        MIC.node.port.onmessage = (m) => onAudio(m.data);
      } else {
        MIC.node = MIC.ctx.createScriptProcessor(4096, 1, 1);
        MIC.node.onaudioprocess = (e) => onAudio(e.inputBuffer.getChannelData(0));
      }
      MIC.src.connect(MIC.node); MIC.node.connect(MIC.ctx.destination);
    }
    await MIC.ctx.resume();
    MIC.carry = 0; MIC.acc = 0; MIC.n = 0;
    if (!send({ type: "ptt_start" })) { showError("not connected to the console server"); return; }
    MIC.on = true; $("mic").classList.add("recording");
  } catch (err) {
    $("speech").textContent = `microphone unavailable: ${err.message || err}`;
  }
}

function micEnd() {
  if (!MIC.on) return;
  MIC.on = false; $("mic").classList.remove("recording");
  send({ type: "ptt_end" });
}

$("mic").addEventListener("pointerdown", (e) => { e.preventDefault(); micStart(); });
$("mic").addEventListener("pointerup", micEnd);
$("mic").addEventListener("pointerleave", micEnd);
window.mapgMic = { start: micStart, end: micEnd };

connect();
draw();
