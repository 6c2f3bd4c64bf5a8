// Audio capture: the microphone's samples in chunks of `chunk` frames, as 16-bit PCM, to the page.
class Capture extends AudioWorkletProcessor {
  constructor(options) {
    super();
    this.chunk = options.processorOptions.chunk;
    this.buf = new Int16Array(this.chunk);
    this.fill = 0;
    this.sent = 0; // samples posted so far
  }
  process(inputs) {
    const input = inputs[0];
    if (!input || !input.length) return true;
    const ch = input[0];
    for (let i = 0; i < ch.length; i++) {
      const v = Math.max(-1, Math.min(1, ch[i]));
      this.buf[this.fill++] = v < 0 ? v * 32768 : v * 32767;
      if (this.fill === this.chunk) {
        this.port.postMessage({ pcm: this.buf.buffer, end: this.sent + this.chunk }, [this.buf.buffer]);
        this.sent += this.chunk;
        this.buf = new Int16Array(this.chunk);
        this.fill = 0;
      }
    }
    return true;
  }
}
registerProcessor("capture", Capture);
