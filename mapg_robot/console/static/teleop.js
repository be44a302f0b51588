// mapg web console: teleop. Arrow keys / WASD (Q / E strafe) and the on-screen joystick send the
// operator's intent {forward, left, turn} (fractions of console.teleop_* speeds) to the console
// server, which publishes it for the control node (collision monitor, clamp, deadman); never
// /cmd_vel. Repeated while held (the deadman needs it), one zero on release, blur or a hidden tab.
"use strict";

const TELEOP_KEYS = { arrowup: [1, 0, 0], w: [1, 0, 0], arrowdown: [-1, 0, 0], s: [-1, 0, 0],
  arrowleft: [0, 0, 1], a: [0, 0, 1], arrowright: [0, 0, -1], d: [0, 0, -1], q: [0, 1, 0], e: [0, -1, 0] };
const TP = { keys: new Set(), stick: null, timer: null, hz: 10, sent: 0, last: [0, 0, 0], moving: false };
window.mapgTeleop = TP;

function teleopVector() {
  if (TP.stick) return TP.stick;
  const v = [0, 0, 0];
  for (const k of TP.keys) TELEOP_KEYS[k].forEach((x, i) => { v[i] += x; });
  return v.map((x) => Math.max(-1, Math.min(1, x)));
}

function teleopSend(v) {
  TP.last = v; TP.sent += 1;
  send({ type: "teleop", forward: v[0], left: v[1], turn: v[2] });
}

function teleopUpdate() {
  const v = teleopVector(), moving = v.some((x) => x !== 0);
  if (moving) {
    teleopSend(v);
    if (!TP.timer) TP.timer = setInterval(() => teleopSend(teleopVector()), 1000 / TP.hz);
    if (!TP.moving) setStatus("moving", "teleop: driving by hand");
  } else {
    if (TP.timer) { clearInterval(TP.timer); TP.timer = null; }
    if (TP.moving) teleopSend([0, 0, 0]);   // key release / joystick let go: zero at once
  }
  TP.moving = moving;
  const pad = document.getElementById("joystick");
  if (pad) pad.classList.toggle("active", moving);
}

function teleopRelease() { TP.keys.clear(); TP.stick = null; teleopUpdate(); knob(0, 0); }

function typing() {
  const a = document.activeElement;
  return a && (a.tagName === "INPUT" || a.tagName === "TEXTAREA" || a.isContentEditable);
}

document.addEventListener("keydown", (e) => {
  const k = e.key.toLowerCase();
  if (!(k in TELEOP_KEYS) || typing() || e.ctrlKey || e.metaKey || e.altKey) return;
  e.preventDefault();
  if (!TP.keys.has(k)) { TP.keys.add(k); teleopUpdate(); }
});
document.addEventListener("keyup", (e) => {
  const k = e.key.toLowerCase();
  if (TP.keys.delete(k)) teleopUpdate();
});
window.addEventListener("blur", teleopRelease);
document.addEventListener("visibilitychange", () => { if (document.hidden) teleopRelease(); });

// ---------------------------------------------------------------- joystick: up = forward, sideways = turn
function knob(x, y) {
  const k = document.getElementById("joystick-knob");
  if (k) k.style.transform = `translate(${x}px, ${y}px)`;
}

function stickAt(pad, e) {
  const r = pad.getBoundingClientRect(), R = r.width / 2;
  let dx = e.clientX - (r.left + R), dy = e.clientY - (r.top + R);
  const d = Math.hypot(dx, dy), lim = R * 0.8;
  if (d > lim) { dx *= lim / d; dy *= lim / d; }
  knob(dx, dy);
  const f = -dy / lim, t = -dx / lim, dead = 0.12;
  TP.stick = [Math.abs(f) < dead ? 0 : +f.toFixed(3), 0, Math.abs(t) < dead ? 0 : +t.toFixed(3)];
  teleopUpdate();
}

function joystickInit() {
  const pad = document.getElementById("joystick");
  if (!pad) return;
  pad.addEventListener("pointerdown", (e) => { e.preventDefault(); pad.setPointerCapture(e.pointerId); stickAt(pad, e); });
  pad.addEventListener("pointermove", (e) => { if (pad.hasPointerCapture(e.pointerId)) stickAt(pad, e); });
  const end = () => { TP.stick = null; knob(0, 0); teleopUpdate(); };
  pad.addEventListener("pointerup", end); pad.addEventListener("pointercancel", end);
  pad.addEventListener("lostpointercapture", end);
}
