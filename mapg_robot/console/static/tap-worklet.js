// The push-to-talk tap: hands each block of microphone samples to the page (console.js sends it on).
// A file of its own because the console's Content-Security-Policy allows scripts from the server only.
class Tap extends AudioWorkletProcessor {
  process(inputs) {
    if (inputs[0] && inputs[0][0]) this.port.postMessage(inputs[0][0].slice(0));
    return true;
  }
}
registerProcessor("mapg-tap", Tap);
