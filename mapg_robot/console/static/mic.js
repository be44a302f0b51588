// mapg web console: push-to-talk (loaded after console.js: uses its S, send, $ and showError).
"use strict";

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
