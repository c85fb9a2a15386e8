// WebSocket client for capstack-server (docs/protocol.md): one connection to /ws, commands with
// ids answered by exactly one ack/error (in order), reconnection with exponential back-off that
// restores the subscription, and the link statistics the connection panel shows.

const BACKOFF_MIN = 0.25; // s
const BACKOFF_MAX = 8; // s

function median(samples, n) {
  const a = Array.prototype.slice.call(samples, 0, n).sort((x, y) => x - y);
  return n % 2 ? a[(n - 1) / 2] : 0.5 * (a[n / 2 - 1] + a[n / 2]);
}

export class Connection extends EventTarget {
  constructor(url) {
    super();
    this.url = url;
    this.ws = null;
    this.state = 'idle'; // idle | connecting | open | waiting (for a reconnection) | closed
    this.nextId = 1;
    this.pending = new Map(); // id -> {resolve, reject, sent, type, timer}
    this.subscription = { state: true, events: true, rate: 0 };
    this.hello = null;
    this.session = null;
    this.attempt = 0;
    this.reconnectAt = 0;
    this.reconnectTimer = 0;
    this.backoff = []; // the delays [s] of the reconnection attempts since the last open
    this.stopped = false;
    // Statistics.
    this.rtt = NaN; // s, median round-trip time of the last 32 acknowledged commands
    this.rttSamples = new Float64Array(32);
    this.rttIdx = 0;
    this.rttLast = NaN;
    this.lastSeq = -1;
    this.framesReceived = 0;
    this.framesDropped = 0;
    this.lastFrameAt = 0; // performance.now() of the last state frame
    this.lastFrameStamp = 0; // server wall-clock stamp of that frame
    this.connects = 0;
    this.lastClose = null;
    this.frameTimes = new Float64Array(64); // arrival times for the received-rate estimate
    this.frameTimesIdx = 0;
    this.framesSinceOpen = 0; // the rate is that of the current connection
  }

  start() {
    this.stopped = false;
    this.open();
  }

  stop() {
    this.stopped = true;
    clearTimeout(this.reconnectTimer);
    if (this.ws) this.ws.close(1000, 'bye');
  }

  open() {
    clearTimeout(this.reconnectTimer);
    this.setState('connecting');
    let ws;
    try {
      ws = new WebSocket(this.url);
    } catch (e) {
      this.scheduleReconnect();
      return;
    }
    this.ws = ws;
    ws.onopen = () => {
      this.attempt = 0;
      this.lastBackoff = this.backoff;
      this.backoff = [];
      this.connects++;
      this.lastSeq = -1;
      this.framesSinceOpen = 0;
      this.setState('open');
      // A new session is subscribed to state + events at the stream rate; restore what we had.
      if (this.subscription.rate > 0 || !this.subscription.state || !this.subscription.events) {
        this.send('subscribe', { ...this.subscription }).catch(() => {});
      }
    };
    ws.onmessage = (ev) => {
      const t0 = performance.now();
      this.onMessage(ev.data);
      if (this.onBusy) this.onBusy(performance.now() - t0);
    };
    ws.onerror = () => {}; // followed by close; the close event carries what we need
    ws.onclose = (ev) => {
      if (this.ws !== ws) return;
      this.ws = null;
      this.lastClose = { code: ev.code, reason: ev.reason, at: Date.now() };
      this.failPending('connection closed');
      this.session = null;
      this.dispatchEvent(new CustomEvent('disconnected', { detail: this.lastClose }));
      if (this.stopped) this.setState('closed');
      else this.scheduleReconnect();
    };
  }

  scheduleReconnect() {
    const delay = Math.min(BACKOFF_MAX, BACKOFF_MIN * 2 ** this.attempt) * (0.8 + 0.4 * Math.random());
    this.attempt++;
    if (this.backoff.length < 16) this.backoff.push(delay);
    this.reconnectAt = performance.now() + delay * 1000;
    this.setState('waiting');
    this.reconnectTimer = setTimeout(() => this.open(), delay * 1000);
  }

  reconnectNow() {
    if (this.state === 'waiting') this.open();
  }

  setState(s) {
    this.state = s;
    this.dispatchEvent(new CustomEvent('statechange', { detail: s }));
  }

  failPending(why) {
    for (const [, p] of this.pending) {
      clearTimeout(p.timer);
      p.reject(Object.assign(new Error(why), { code: 'disconnected' }));
    }
    this.pending.clear();
  }

  onMessage(data) {
    if (typeof data !== 'string') return;
    let msg;
    try {
      msg = JSON.parse(data);
    } catch {
      return;
    }
    switch (msg.type) {
      case 'state': {
        const now = performance.now();
        if (this.lastSeq >= 0 && msg.seq > this.lastSeq + 1) this.framesDropped += msg.seq - this.lastSeq - 1;
        this.lastSeq = msg.seq;
        this.framesReceived++;
        this.lastFrameAt = now;
        this.lastFrameStamp = msg.stamp;
        this.frameTimes[this.frameTimesIdx++ % this.frameTimes.length] = now;
        this.framesSinceOpen++;
        this.dispatchEvent(new CustomEvent('state', { detail: msg }));
        break;
      }
      case 'hello':
        this.hello = msg;
        this.session = msg.session;
        this.dispatchEvent(new CustomEvent('hello', { detail: msg }));
        break;
      case 'ack':
      case 'error': {
        const p = this.pending.get(msg.id);
        if (p) {
          this.pending.delete(msg.id);
          clearTimeout(p.timer);
          const rtt = (performance.now() - p.sent) / 1000;
          this.rttLast = rtt;
          this.rttSamples[this.rttIdx++ % this.rttSamples.length] = rtt;
          this.rtt = median(this.rttSamples, Math.min(this.rttIdx, this.rttSamples.length));
          if (msg.type === 'ack') p.resolve(msg);
          else p.reject(Object.assign(new Error(msg.message || msg.code), { code: msg.code, command: msg.command }));
        }
        if (msg.type === 'error') this.dispatchEvent(new CustomEvent('commanderror', { detail: msg }));
        break;
      }
      case 'event':
        this.dispatchEvent(new CustomEvent('event', { detail: msg }));
        break;
      default:
        this.dispatchEvent(new CustomEvent('message', { detail: msg }));
    }
  }

  /** Sends a command; resolves with its ack, rejects with its error (err.code) or on disconnect. */
  send(type, fields = {}, { timeout = 5000 } = {}) {
    if (!this.ws || this.ws.readyState !== WebSocket.OPEN) {
      return Promise.reject(Object.assign(new Error('not connected'), { code: 'disconnected' }));
    }
    const id = this.nextId++;
    if (type === 'subscribe') {
      for (const k of ['state', 'events', 'rate']) if (k in fields) this.subscription[k] = fields[k];
    }
    return new Promise((resolve, reject) => {
      const p = { resolve, reject, sent: performance.now(), type, timer: 0 };
      p.timer = setTimeout(() => {
        if (this.pending.delete(id)) reject(Object.assign(new Error(`${type}: no answer`), { code: 'timeout' }));
      }, timeout);
      this.pending.set(id, p);
      this.ws.send(JSON.stringify({ type, id, ...fields }));
    });
  }

  /** Frames per second received over the last 64 frames. */
  receiveRate() {
    const n = Math.min(this.framesSinceOpen, this.frameTimes.length);
    if (n < 2) return 0;
    const last = this.frameTimes[(this.frameTimesIdx - 1) % this.frameTimes.length];
    const first = this.frameTimes[(this.frameTimesIdx - n) % this.frameTimes.length];
    return last > first ? ((n - 1) * 1000) / (last - first) : 0;
  }

  /** Seconds since the last state frame arrived (Infinity before the first). */
  frameAge() {
    return this.lastFrameAt ? (performance.now() - this.lastFrameAt) / 1000 : Infinity;
  }
}
