// The page's own cost, measured where it is spent: the JS work of every animation frame (state →
// scene buffers, render submission) and every other piece of app JS (WebSocket messages, plots,
// panels), so the numbers mean something even where the GPU (or a software rasteriser) is slow.
// Counters are cumulative (a reader takes two samples and subtracts); the last `capacity` frames
// are kept for percentiles. Recording a frame does not allocate.

export class PerfMeter {
  constructor(capacity = 600) {
    this.work = new Float32Array(capacity);    // ms of JS per animation frame
    this.apply = new Float32Array(capacity);   // of which: applying a new state frame to the scene
    this.interval = new Float32Array(capacity); // ms between animation frames
    this.head = 0;
    this.size = 0;
    this.frames = 0;        // animation frames since start
    this.workTotal = 0;     // ms of JS in animation frames since start
    this.busyTotal = 0;     // ms of all app JS since start (frames + messages + timers)
    this.lastFrameAt = 0;
  }

  /** Records one animation frame: its timestamp (rAF argument) and JS work [ms]. */
  frame(t, workMs, applyMs) {
    const k = this.head;
    this.work[k] = workMs;
    this.apply[k] = applyMs;
    this.interval[k] = this.lastFrameAt ? t - this.lastFrameAt : NaN;
    this.lastFrameAt = t;
    this.head = (k + 1) % this.work.length;
    if (this.size < this.work.length) this.size++;
    this.frames++;
    this.workTotal += workMs;
    this.busyTotal += workMs;
  }

  /** Adds JS time spent outside animation frames. */
  busy(ms) { this.busyTotal += ms; }

  /** fn wrapped so that its run time counts as app JS. */
  wrap(fn) {
    return (...args) => {
      const t0 = performance.now();
      try { return fn(...args); } finally { this.busyTotal += performance.now() - t0; }
    };
  }

  /** Mean of the last n recorded frames' work [ms] (cheap; for the corner display). */
  recentWork(n = 60) {
    const len = this.work.length, m = Math.min(n, this.size);
    let sum = 0;
    for (let i = 1; i <= m; i++) sum += this.work[(this.head - i + len) % len];
    return m ? sum / m : 0;
  }

  /** Statistics over the kept window (allocates: call on demand, not per frame). */
  stats() {
    const pick = (a) => {
      const v = Array.from(a.subarray(0, this.size)).filter(Number.isFinite).sort((x, y) => x - y);
      if (!v.length) return { mean: NaN, p50: NaN, p95: NaN, max: NaN };
      const q = (f) => v[Math.min(v.length - 1, Math.floor(f * v.length))];
      return { mean: v.reduce((s, x) => s + x, 0) / v.length, p50: q(0.5), p95: q(0.95), max: v[v.length - 1] };
    };
    const interval = pick(this.interval);
    return {
      window: this.size, frames: this.frames, workTotal: this.workTotal, busyTotal: this.busyTotal,
      work: pick(this.work), apply: pick(this.apply), interval, fps: 1000 / interval.mean,
    };
  }
}
