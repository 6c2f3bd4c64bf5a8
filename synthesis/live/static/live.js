// The live page: the face (face-gl.js), the microphone streamed to /ws, the latency, and file mode.
import { FaceGL } from "./face-gl.js";

const CHUNK_MS = 20; // audio per WebSocket message (8 ms chunks measured no better: docs/live.md)
const $ = (id) => document.getElementById(id);
const canvas = $("live-face");
const startButton = $("live-start");
const status = (text) => { $("live-status").textContent = text; };

let face, renderer, rest, shown, lastPaint = 0;
// Painted frames, for the page's readers (tests, the curious): {frame, time_s, mouth, level_db, latency_ms}
window.liveLog = [];

function show(y, frame, loop) {
  const shape = renderer.draw(y, loop);
  const mouth = renderer.mouthOpening(shape);
  shown = y;
  lastPaint = performance.now();
  canvas.dataset.frame = String(frame);
  canvas.dataset.loopFrame = String(renderer.shownLoop);
  canvas.dataset.mouth = mouth.toFixed(2);
  canvas.dataset.params = JSON.stringify(Array.from(y.slice(0, 4), (v) => +v.toFixed(2)));
  return mouth;
}

// At most one paint a display frame: the live stream's newest frame, or the file's, each over the rest loop's
// frame of the moment; with neither for a loop frame's time, the last face over the loop's next frame (the
// face is alive between words too, and a stream's own paints are not doubled by the loop's).
function frameLoop() {
  let painted = false;
  if (live && live.running) painted = live.paint();
  else if (fileTrack && !audio.paused) painted = paintFile();
  const now = performance.now();
  if (!painted && renderer.loopFrames > 1 && now - lastPaint >= 1000 / face.loop.fps
      && renderer.loopFrameAt(now) !== renderer.shownLoop) {
    show(shown, +canvas.dataset.frame);
  }
  requestAnimationFrame(frameLoop);
}

async function loadFace() {
  const [desc, blob] = await Promise.all([
    fetch("/face.json").then((r) => r.json()), fetch("/face.bin").then((r) => r.arrayBuffer())]);
  face = desc;
  renderer = await FaceGL.create(canvas, face, blob);
  rest = new Float32Array(face.n_params);
  canvas.dataset.restMouth = show(rest, -1).toFixed(2);
  const choice = $("live-model");
  for (const m of face.models) {
    const option = new Option(`${m.name} (look-ahead ${Math.round(m.lookahead_ms)} ms)`, m.name, false, m.name === face.model);
    option.dataset.lookahead = m.lookahead_ms;
    choice.add(option);
  }
  $("live-model-choice").hidden = face.models.length < 2;
  const chosen = () => { $("lookahead").textContent = Math.round(choice.selectedOptions[0].dataset.lookahead); };
  choice.addEventListener("change", chosen);
  chosen();
  // for tests and the curious: draw any parameter vector
  window.liveFace = { draw: (y, loop) => show(Float32Array.from(y), -2, loop), nParams: face.n_params,
                      loop: face.loop };
}

// ------------------------------------------------------------------------------------------ live
class Live {
  constructor() {
    this.offsets = []; // performance.now() - (its last sample's time) for the recent chunks, ms
    this.origin = undefined;
    this.levels = new Map(); // chunk index -> RMS level, dBFS
    this.sentAt = new Map(); // chunk index -> performance.now() when it was sent
    this.latest = null; // the newest frame not yet painted: {index, y}
    this.pendingReport = [];
    this.recent = [];
    this.painted = 0;
  }

  async start() {
    this.stream = await navigator.mediaDevices.getUserMedia({
      audio: { echoCancellation: false, noiseSuppression: false, autoGainControl: false, channelCount: 1 } });
    this.ctx = new AudioContext({ sampleRate: face.rate });
    this.rate = this.ctx.sampleRate;
    this.chunk = Math.round(this.rate * CHUNK_MS / 1000);
    await this.ctx.audioWorklet.addModule("/static/capture-worklet.js");
    const source = this.ctx.createMediaStreamSource(this.stream);
    this.node = new AudioWorkletNode(this.ctx, "capture", { processorOptions: { chunk: this.chunk } });
    const mute = this.ctx.createGain();
    mute.gain.value = 0; // the worklet must reach the destination to run; nobody should hear it
    source.connect(this.node).connect(mute).connect(this.ctx.destination);

    const scheme = location.protocol === "https:" ? "wss:" : "ws:";
    this.ws = new WebSocket(`${scheme}//${location.host}/ws`);
    this.ws.binaryType = "arraybuffer";
    this.ws.onopen = () => this.ws.send(JSON.stringify({ type: "start", rate: this.rate, model: $("live-model").value }));
    this.ws.onmessage = (e) => this.message(e);
    this.ws.onclose = (e) => this.closed(e);
    this.node.port.onmessage = (e) => this.captured(e.data);
    this.reporter = setInterval(() => this.report(), 1000);
    this.running = true;
  }

  captured({ pcm, end }) {
    // When was sample n captured? At origin + n / rate, where origin is the earliest that any chunk's last
    // sample reached the page: a busy page receives chunks late, never early, so the minimum over the
    // last 10 s is the capture clock (a chunk stamped late would otherwise make its frames look early).
    this.offsets.push(performance.now() - end / this.rate * 1000);
    if (this.offsets.length > 500) this.offsets.shift();
    this.origin = Math.min(...this.offsets);
    const index = end / this.chunk - 1;
    const x = new Int16Array(pcm);
    let sum = 0;
    for (let i = 0; i < x.length; i++) sum += x[i] * x[i];
    this.levels.set(index, 10 * Math.log10(sum / x.length / 32768 / 32768 + 1e-12));
    this.levels.delete(index - 500);
    if (this.ready && this.ws.readyState === WebSocket.OPEN) {
      // the stream starts with the first chunk sent (the chunks captured before "ready" are not part of
      // it): its sample s was captured as the worklet's sample streamStart + s
      if (this.streamStart === undefined) this.streamStart = end - x.length;
      this.ws.send(pcm);
      this.lastSent = index;
      this.sentAt.set(index, performance.now());
      this.sentAt.delete(index - 500);
    }
  }

  message(e) {
    if (typeof e.data === "string") {
      const msg = JSON.parse(e.data);
      if (msg.type === "ready") {
        this.ready = true;
        this.fps = msg.fps;
        this.lookahead = msg.lookahead_ms;
        status(`Listening: session ${msg.session}, ${msg.model} (look-ahead ${Math.round(msg.lookahead_ms)} ms)`);
        $("live-model").disabled = true;
        startButton.textContent = "Stop";
        startButton.disabled = false;
      }
      return;
    }
    const head = new Uint32Array(e.data, 0, 3);
    const [first, count, dims] = head;
    const last = first + count - 1;
    this.latest = { index: last, y: new Float32Array(e.data, 12 + (count - 1) * dims * 4, dims), arrived: performance.now(),
                    chunk: this.lastSent }; // the chunk that completed it: the last one sent before it came
  }

  // Paint the newest frame if one came since the last paint; whether it did.
  paint() {
    const f = this.latest;
    if (!f) return false;
    this.latest = null;
    const mouth = show(f.y, f.index);
    const now = performance.now();
    // the sound of frame k is at the stream's sample k / fps * rate: the worklet's streamStart later
    const sample = this.streamStart + Math.round(f.index / this.fps * this.rate);
    const ci = Math.floor(sample / this.chunk);
    if (this.origin !== undefined) {
      const latency = now - (this.origin + sample / this.rate * 1000);
      this.pendingReport.push(Math.round(latency * 10) / 10);
      this.recent.push(latency);
      if (this.recent.length > 15) this.recent.shift();
      const sorted = [...this.recent].sort((a, b) => a - b);
      $("live-latency").textContent = String(Math.round(sorted[sorted.length >> 1]));
      window.liveLog.push({ frame: f.index, time_s: f.index / this.fps, mouth,
                            level_db: this.levels.get(ci), latency_ms: latency, ...this.stages(sample, f, now) });
      if (window.liveLog.length > 20000) window.liveLog.splice(0, 10000);
    }
    this.painted++;
    return true;
  }

  // The latency's stages beyond the model's look-ahead for a frame whose sound is at `sample` (they add up
  // to it): the wait from the look-ahead's end to the end of the chunk that completed the frame (negative
  // where the frame needed less sound than the model's figure, its most), that chunk's delivery to the page
  // after its last sample was captured, the network and the server to the frame's message, and the paint.
  stages(sample, { chunk, arrived }, painted) {
    const needed = sample + this.lookahead / 1000 * this.rate;
    const end = (chunk + 1) * this.chunk; // the chunk's last sample, plus one
    const captured = this.origin + end / this.rate * 1000;
    const sent = this.sentAt.get(chunk);
    return { chunk_wait_ms: (end - needed) / this.rate * 1000, delivery_ms: sent - captured,
             server_ms: arrived - sent, paint_wait_ms: painted - arrived };
  }

  report() {
    if (this.ws.readyState !== WebSocket.OPEN || !this.pendingReport.length) return;
    this.ws.send(JSON.stringify({ type: "latency", ms: this.pendingReport.splice(0, 240) }));
  }

  closed(e) {
    this.stop();
    status(e.code === 1000 || e.code === 1005 ? "Stopped." : `The server closed the session: ${e.reason || e.code}`);
  }

  stop() {
    if (!this.running) return;
    this.running = false;
    clearInterval(this.reporter);
    this.report();
    if (this.ws.readyState <= WebSocket.OPEN) this.ws.close(1000);
    this.stream.getTracks().forEach((t) => t.stop());
    this.ctx.close();
    startButton.textContent = "Start the microphone";
    startButton.disabled = false;
    $("live-model").disabled = false;
    show(rest, -1);
  }
}

let live = null;
startButton.addEventListener("click", async () => {
  if (live && live.running) { live.stop(); status("Stopped."); return; }
  startButton.disabled = true;
  status("Asking for the microphone…");
  live = new Live();
  try {
    await live.start();
  } catch (err) {
    status(`No microphone: ${err.message}` + (window.isSecureContext ? "" : " (the page must be served over https)"));
    startButton.disabled = false;
  }
});

// ------------------------------------------------------------------------------------------ file mode
const fileInput = $("file-input"), drop = $("drop"), audio = $("file-audio");
let fileTrack = null;

async function animateFile(file) {
  if (live && live.running) live.stop();
  $("file-status").textContent = `Predicting ${file.name}…`;
  $("file-downloads").hidden = true;
  const model = encodeURIComponent($("live-model").value);
  const resp = await fetch(`/file?name=${encodeURIComponent(file.name)}&model=${model}`, { method: "POST", body: file });
  if (!resp.ok) { $("file-status").textContent = await resp.text(); return; }
  const result = await resp.json();
  fileTrack = { fps: result.fps, params: result.params.map((p) => Float32Array.from(p)) };
  for (const ext of ["mp4", "csv", "json", "npy"]) $(`dl-${ext}`).href = `/file/${result.id}.${ext}`;
  $("file-downloads").hidden = false;
  $("file-status").textContent = `${result.name}: ${result.frames} frames at ${result.fps} fps. Press play.`;
  if (audio.src) URL.revokeObjectURL(audio.src);
  audio.src = URL.createObjectURL(file);
  audio.hidden = false;
  canvas.dataset.fileFrames = String(result.frames);
}

function paintFile() {
  const k = Math.min(Math.floor(audio.currentTime * fileTrack.fps), fileTrack.params.length - 1);
  if (String(k) === canvas.dataset.frame) return false;
  show(fileTrack.params[k], k);
  return true;
}
audio.addEventListener("ended", () => show(rest, -1));

fileInput.addEventListener("change", () => fileInput.files[0] && animateFile(fileInput.files[0]));
drop.addEventListener("dragover", (e) => { e.preventDefault(); drop.classList.add("over"); });
drop.addEventListener("dragleave", () => drop.classList.remove("over"));
drop.addEventListener("drop", (e) => {
  e.preventDefault();
  drop.classList.remove("over");
  if (e.dataTransfer.files[0]) animateFile(e.dataTransfer.files[0]);
});

loadFace().then(() => {
  startButton.disabled = false;
  status("Ready: press Start and speak.");
  requestAnimationFrame(frameLoop);
}).catch((err) => status(`The face could not be drawn: ${err.message}`));
