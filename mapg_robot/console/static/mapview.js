// mapg web console: the map view's transform (zoom, pan, follow the robot), scale bar, metric
// axes and label placement without overlaps. Loaded before console.js; no libraries.
"use strict";

// scale = canvas px per metre; (cx, cy) = the map point at the canvas centre; fitted = no zoom/pan yet
const MV = { scale: 0, cx: 0, cy: 0, follow: false, fitted: true, W: 0, H: 0, pointers: new Map(), pinch: null,
  minScale: 1, maxScale: 800 };
window.mapgView = MV;

// fit the whole grid into the canvas (the initial view, "Fit", a reset or a new map frame)
function mvFit(g, W, H) {
  const wm = g.w * g.res, hm = g.h * g.res;
  MV.scale = Math.min(W / wm, H / hm) * 0.98;
  MV.cx = g.ox + wm / 2; MV.cy = g.oy + hm / 2; MV.fitted = true;
}

// the view of one draw: map metres <-> canvas pixels (+y up on screen)
function mvView(g, W, H) {
  MV.W = W; MV.H = H;
  if (MV.fitted || !MV.scale) mvFit(g, W, H);
  if (MV.follow && window.mapgPose) { MV.cx = window.mapgPose[0]; MV.cy = window.mapgPose[1]; }
  const s = MV.scale;
  return { s, px: (x) => W / 2 + (x - MV.cx) * s, py: (y) => H / 2 - (y - MV.cy) * s,
    mx: (px) => MV.cx + (px - W / 2) / s, my: (py) => MV.cy - (py - H / 2) / s };
}

function mvZoom(factor, px, py) {
  // zoom about canvas point (px, py): that map point stays under it
  if (!MV.scale) return;
  const W = MV.W, H = MV.H, s0 = MV.scale;
  const s1 = Math.max(MV.minScale, Math.min(MV.maxScale, s0 * factor));
  const mx = MV.cx + (px - W / 2) / s0, my = MV.cy - (py - H / 2) / s0;
  MV.scale = s1; MV.fitted = false;
  if (!MV.follow) { MV.cx = mx - (px - W / 2) / s1; MV.cy = my + (py - H / 2) / s1; }
}

function mvPan(dx, dy) {
  if (!MV.scale) return;
  MV.cx -= dx / MV.scale; MV.cy += dy / MV.scale; MV.fitted = false;
  if (MV.follow) mvSetFollow(false);   // dragging the map away from the robot ends following
}

function mvSetFollow(on) {
  MV.follow = on; if (on) MV.fitted = false;
  const b = document.getElementById("follow");
  if (b) { b.setAttribute("aria-pressed", String(on)); b.classList.toggle("on", on); }
}

function mvReset() { MV.fitted = true; mvSetFollow(false); }

// "nice" step: 1, 2 or 5 x 10^k metres, about `target` metres
function niceStep(target) {
  const p = Math.pow(10, Math.floor(Math.log10(target))), f = target / p;
  return (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * p;
}
const fmtM = (m) => (Math.abs(m) < 1 && m !== 0 ? `${Math.round(m * 100)} cm` : `${+m.toFixed(2)} m`);

// metric axes: tick labels along the left and bottom edges, faint grid lines, and a scale bar
function mvAxes(ctx, v) {
  const W = MV.W, H = MV.H, step = niceStep(90 / v.s);
  ctx.save();
  ctx.strokeStyle = "rgba(255,255,255,0.07)"; ctx.lineWidth = 1;
  ctx.fillStyle = "#c8c8c8"; ctx.font = "11px 'DejaVu Sans', sans-serif";
  const x0 = Math.ceil(v.mx(0) / step) * step, y0 = Math.ceil(v.my(H) / step) * step;
  const tick = (t, x, y) => {   // a tick label on a dark backing: readable over free and occupied cells
    const w = ctx.measureText(t).width + 4, left = ctx.textAlign === "center" ? x - w / 2 : x - 2;
    const top = ctx.textBaseline === "bottom" ? y - 13 : y - 7;
    ctx.fillStyle = "rgba(20,22,26,0.7)"; ctx.fillRect(left, top, w, 14);
    ctx.fillStyle = "#e0e0e0"; ctx.fillText(t, x, y);
  };
  ctx.textAlign = "center"; ctx.textBaseline = "bottom";
  for (let x = x0; v.px(x) < W; x += step) {
    const p = Math.round(v.px(x)) + 0.5;
    ctx.beginPath(); ctx.moveTo(p, 0); ctx.lineTo(p, H); ctx.stroke();
    tick(`${+x.toFixed(2)}`, p, H - 2);
  }
  ctx.textAlign = "left"; ctx.textBaseline = "middle";
  for (let y = y0; v.py(y) > 0; y += step) {
    const p = Math.round(v.py(y)) + 0.5;
    ctx.beginPath(); ctx.moveTo(0, p); ctx.lineTo(W, p); ctx.stroke();
    tick(`${+y.toFixed(2)}`, 3, p);
  }
  // scale bar, bottom right
  const bar = niceStep(120 / v.s), L = bar * v.s, bx = W - L - 16, by = H - 22;
  ctx.fillStyle = "rgba(0,0,0,0.55)"; ctx.fillRect(bx - 6, by - 16, L + 12, 24);
  ctx.strokeStyle = "#fff"; ctx.lineWidth = 2;
  ctx.beginPath(); ctx.moveTo(bx, by - 4); ctx.lineTo(bx, by); ctx.lineTo(bx + L, by); ctx.lineTo(bx + L, by - 4); ctx.stroke();
  ctx.fillStyle = "#fff"; ctx.textAlign = "center"; ctx.textBaseline = "bottom";
  ctx.fillText(fmtM(bar), bx + L / 2, by - 3);
  ctx.restore();
  MV.scaleBarM = bar;
}

// labels: each {text, x, y (canvas px of its anchor), colour, font, prio}; higher prio placed first;
// tried right, above, left, below the anchor; a label that overlaps a placed one is left out
function mvLabels(ctx, labels) {
  const placed = [], shown = [];
  labels.sort((a, b) => b.prio - a.prio);
  for (const l of labels) {
    ctx.font = l.font;
    const w = ctx.measureText(l.text).width + 4, h = parseInt(l.font.match(/(\d+)px/)[1], 10) + 3;
    const tries = [[5, -h / 2], [-w / 2, -h - 5], [-w - 5, -h / 2], [-w / 2, 5], [5, -h - 3], [-w - 5, 3]];
    for (const [dx, dy] of tries) {
      const r = { x: l.x + dx, y: l.y + dy, w, h };
      if (r.x < 0 || r.y < 0 || r.x + w > MV.W || r.y + h > MV.H) continue;
      if (placed.some((p) => r.x < p.x + p.w && p.x < r.x + r.w && r.y < p.y + p.h && p.y < r.y + r.h)) continue;
      placed.push(r);
      ctx.fillStyle = "rgba(20,22,26,0.72)"; ctx.fillRect(r.x, r.y, w, h);
      ctx.fillStyle = l.colour; ctx.textAlign = "left"; ctx.textBaseline = "top";
      ctx.fillText(l.text, r.x + 2, r.y + 1.5);
      shown.push(l.text);
      break;
    }
  }
  MV.labelsShown = shown; MV.labelsWanted = labels.length;
  return placed;
}

// input: wheel zoom about the cursor, drag to pan (mouse, pen or one finger), pinch to zoom
function mvAttach(cv, redraw) {
  const at = (e) => { const r = cv.getBoundingClientRect(); return [e.clientX - r.left, e.clientY - r.top]; };
  cv.addEventListener("wheel", (e) => {
    e.preventDefault();
    const [x, y] = at(e); mvZoom(Math.exp(-e.deltaY * (e.deltaMode === 1 ? 0.05 : 0.0015)), x, y); redraw();
  }, { passive: false });
  cv.addEventListener("pointerdown", (e) => { cv.setPointerCapture(e.pointerId); MV.pointers.set(e.pointerId, at(e)); MV.pinch = null; });
  cv.addEventListener("pointermove", (e) => {
    const prev = MV.pointers.get(e.pointerId); if (!prev) return;
    const cur = at(e); MV.pointers.set(e.pointerId, cur);
    if (MV.pointers.size === 1) { mvPan(cur[0] - prev[0], cur[1] - prev[1]); redraw(); return; }
    const [a, b] = [...MV.pointers.values()], d = Math.hypot(a[0] - b[0], a[1] - b[1]);
    if (MV.pinch) mvZoom(d / MV.pinch, (a[0] + b[0]) / 2, (a[1] + b[1]) / 2);
    MV.pinch = d; redraw();
  });
  const up = (e) => { MV.pointers.delete(e.pointerId); MV.pinch = null; };
  cv.addEventListener("pointerup", up); cv.addEventListener("pointercancel", up);
  cv.addEventListener("dblclick", (e) => { const [x, y] = at(e); mvZoom(2, x, y); redraw(); });
}
