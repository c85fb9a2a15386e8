// Dynamic resolution of the 3-D view: lowers the pixel ratio while the page has something to render
// on (nearly) every animation frame and cannot keep up with the display, raises it again when it
// can. A level that proved too slow right after being tried is not tried again for a while, and
// the wait doubles each time it fails (up to maxHoldMs): the resolution settles instead of
// bouncing between two levels. Pure logic (no DOM, no three.js), tested in
// tests/browser/dashboard.test.mjs.

export class ResolutionGovernor {
  /** max/min: pixel-ratio bounds; step between levels; refresh: the display's frame rate. */
  constructor({ max = 1, min = 0.5, step = 0.25, refresh = 60, holdMs = 8000, maxHoldMs = 300000 } = {}) {
    this.max = max;
    this.min = Math.min(min, max);
    this.step = step;
    this.slowBelow = 0.84 * refresh; // fps under which a busy page is too slow (50 at 60 Hz)
    this.fastAbove = 0.95 * refresh; // fps at which a busy page keeps up (57 at 60 Hz)
    this.holdMs = holdMs;
    this.maxHoldMs = maxHoldMs;
    this.ratio = max;
    this.slowChecks = 0;
    this.hold = new Map(); // level -> {until, wait}: when it may be tried again, the next wait
    this.raisedAt = -Infinity; // when the current level was entered from below
  }

  /** Called about once a second. fps: renders per second since the last call; busy: whether
   *  (nearly) every animation frame had something to render; now: ms. Returns the pixel ratio. */
  update(now, fps, busy) {
    const slow = busy && fps < this.slowBelow;
    this.slowChecks = slow ? this.slowChecks + 1 : 0;
    if (this.slowChecks >= 2 && this.ratio > this.min) {
      const level = this.ratio;
      // Entered from below not long ago and already too slow: hold it off, longer each time.
      if (now - this.raisedAt < 2 * this.holdMs) {
        const h = this.hold.get(level);
        const wait = h ? Math.min(this.maxHoldMs, h.wait * 2) : this.holdMs;
        this.hold.set(level, { until: now + wait, wait });
      }
      this.ratio = Math.max(this.min, level - this.step);
      this.slowChecks = 0;
      return this.ratio;
    }
    if (this.ratio < this.max && (!busy || fps >= this.fastAbove)) {
      const next = Math.min(this.max, this.ratio + this.step);
      const h = this.hold.get(next);
      if (!h || now >= h.until) {
        this.ratio = next;
        this.raisedAt = now;
        this.slowChecks = 0;
      }
    }
    return this.ratio;
  }
}
