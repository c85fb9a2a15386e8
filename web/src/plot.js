// A small time-series plot on a 2-D canvas: fixed-capacity ring buffers per series (no allocation
// while running), optional horizontal reference lines (d_s, d_i), linear or log y axis, legend.

export class Series {
  constructor(name, color, capacity) {
    this.name = name;
    this.label = name; // shown in the legend (an object pair's object name can change)
    this.unit = null; // the legend's unit (null: the plot's)
    this.color = color;
    this.t = new Float64Array(capacity);
    this.v = new Float32Array(capacity);
    this.head = 0;
    this.size = 0;
    this.last = NaN;
  }
  push(t, v) {
    const cap = this.t.length;
    this.t[this.head] = t;
    this.v[this.head] = v;
    this.head = (this.head + 1) % cap;
    if (this.size < cap) this.size++;
    this.last = v;
  }
  clear() { this.head = 0; this.size = 0; this.last = NaN; }
}

export class Plot {
  /** opts: {title, unit, scale (value multiplier for display), log, window (s), capacity, min, max,
   *  empty (text without series), missing (legend text for a series whose last value is NaN)} */
  constructor(canvas, opts = {}) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.opts = { window: 20, capacity: 1500, scale: 1, unit: '', log: false, digits: 1, ...opts };
    this.series = new Map();
    this.refs = []; // {value, color, label, dash}
    this.now = 0;
    this.dirty = true;
  }

  ensure(name, color) {
    let s = this.series.get(name);
    if (!s) {
      s = new Series(name, color, this.opts.capacity);
      this.series.set(name, s);
    }
    return s;
  }

  remove(name) { this.series.delete(name); this.dirty = true; }

  push(name, color, t, v, label = name, unit = null) {
    const s = this.ensure(name, color);
    s.label = label;
    s.unit = unit;
    s.push(t, v);
    this.now = Math.max(this.now, t);
    this.dirty = true;
  }

  setRefs(refs) { this.refs = refs; this.dirty = true; }

  resize() {
    const dpr = Math.min(window.devicePixelRatio || 1, 2);
    const w = this.canvas.clientWidth, h = this.canvas.clientHeight;
    if (this.canvas.width !== Math.round(w * dpr) || this.canvas.height !== Math.round(h * dpr)) {
      this.canvas.width = Math.round(w * dpr);
      this.canvas.height = Math.round(h * dpr);
      this.dirty = true;
    }
    return dpr;
  }

  draw() {
    const dpr = this.resize();
    if (!this.dirty) return;
    this.dirty = false;
    const { ctx, canvas, opts } = this;
    const W = canvas.width / dpr, H = canvas.height / dpr;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, W, H);
    const L = 46, R = 8, T = 20, B = 18;
    const pw = W - L - R, ph = H - T - B;
    // Where things went (the layout test checks the plot area and its reference lines fit).
    const geom = this.geom || (this.geom = { W: 0, H: 0, L, T, pw: 0, ph: 0, refs: [] });
    geom.W = W; geom.H = H; geom.pw = pw; geom.ph = ph; geom.refs.length = 0;
    if (pw < 20 || ph < 20) return;
    const t1 = this.now, t0 = t1 - opts.window;

    // y range over visible data + refs
    let lo = Infinity, hi = -Infinity;
    for (const s of this.series.values()) {
      const cap = s.t.length;
      for (let k = 0; k < s.size; k++) {
        const idx = (s.head - 1 - k + cap) % cap;
        if (s.t[idx] < t0) break;
        const v = s.v[idx] * opts.scale;
        if (!Number.isFinite(v) || (opts.log && v <= 0)) continue;
        if (v < lo) lo = v;
        if (v > hi) hi = v;
      }
    }
    for (const r of this.refs) {
      const v = r.value * opts.scale;
      if (v < lo) lo = v;
      if (v > hi) hi = v;
    }
    if (opts.min !== undefined) lo = Math.min(lo, opts.min);
    if (!Number.isFinite(lo)) { lo = opts.log ? 1e-4 : 0; hi = opts.log ? 1 : 1; }
    if (opts.log) {
      lo = Math.max(lo, 1e-9);
      hi = Math.max(hi, lo * 10);
      lo = 10 ** Math.floor(Math.log10(lo));
      hi = 10 ** Math.ceil(Math.log10(hi));
    } else {
      if (hi - lo < 1e-9) { hi = lo + 1; }
      const pad = (hi - lo) * 0.08;
      lo = opts.min !== undefined ? Math.min(lo, opts.min) : lo - pad;
      hi += pad;
    }
    const ly0 = opts.log ? Math.log10(lo) : lo, ly1 = opts.log ? Math.log10(hi) : hi;
    const yOf = (v) => {
      const y = opts.log ? Math.log10(Math.max(v, 1e-12)) : v;
      return T + ph - ((y - ly0) / (ly1 - ly0)) * ph;
    };
    const xOf = (t) => L + ((t - t0) / (t1 - t0)) * pw;

    // grid + axes labels
    ctx.font = '10px system-ui, sans-serif';
    ctx.fillStyle = '#7f8fa3';
    ctx.strokeStyle = 'rgba(255,255,255,0.07)';
    ctx.lineWidth = 1;
    ctx.textAlign = 'right';
    ctx.textBaseline = 'middle';
    const ticks = opts.log ? logTicks(lo, hi) : niceTicks(lo, hi, 4);
    for (const v of ticks) {
      const y = Math.round(yOf(v)) + 0.5;
      ctx.beginPath(); ctx.moveTo(L, y); ctx.lineTo(L + pw, y); ctx.stroke();
      ctx.fillText(fmt(v, opts), L - 4, y);
    }
    ctx.textAlign = 'center';
    ctx.textBaseline = 'top';
    for (let s = Math.ceil(t0 / 5) * 5; s <= t1; s += 5) {
      const x = Math.round(xOf(s)) + 0.5;
      ctx.beginPath(); ctx.moveTo(x, T); ctx.lineTo(x, T + ph); ctx.stroke();
      const label = `${s.toFixed(0)} s`, half = ctx.measureText(label).width / 2;
      if (x - half >= 0 && x + half <= W) ctx.fillText(label, x, T + ph + 3);
    }

    // reference lines
    for (const r of this.refs) {
      const y = yOf(r.value * opts.scale);
      geom.refs.push({ label: r.label, y });
      ctx.save();
      ctx.strokeStyle = r.color;
      ctx.setLineDash(r.dash || [5, 4]);
      ctx.beginPath(); ctx.moveTo(L, y); ctx.lineTo(L + pw, y); ctx.stroke();
      ctx.restore();
      ctx.fillStyle = r.color;
      ctx.textAlign = 'left';
      ctx.textBaseline = 'bottom';
      ctx.fillText(r.label, L + 4, y - 1);
    }

    // series
    ctx.save();
    ctx.beginPath();
    ctx.rect(L, T, pw, ph);
    ctx.clip();
    ctx.lineWidth = 1.5;
    for (const s of this.series.values()) {
      const cap = s.t.length;
      ctx.strokeStyle = s.color;
      ctx.beginPath();
      let started = false;
      const first = Math.max(0, s.size - cap);
      for (let k = first; k < s.size; k++) {
        const idx = (s.head - s.size + k + cap) % cap;
        const t = s.t[idx];
        if (t < t0 - 1) continue;
        const v = s.v[idx] * opts.scale;
        if (!Number.isFinite(v)) { started = false; continue; }
        const x = xOf(t), y = yOf(v);
        if (!started) { ctx.moveTo(x, y); started = true; } else ctx.lineTo(x, y);
      }
      ctx.stroke();
    }
    ctx.restore();

    // title, then the legend as a column in the top-right corner of the plot area
    ctx.textAlign = 'left';
    ctx.textBaseline = 'top';
    ctx.fillStyle = '#c9d4e0';
    ctx.font = '600 11px system-ui, sans-serif';
    ctx.fillText(opts.title || '', L, 4);
    ctx.font = '10px system-ui, sans-serif';
    let wMax = 0;
    const labels = [];
    for (const s of this.series.values()) {
      const label = `${s.label}  ${Number.isFinite(s.last) ? fmt(s.last * opts.scale, opts) + (s.unit ?? opts.unit) : opts.missing || '–'}`;
      labels.push([s.color, label]);
      wMax = Math.max(wMax, ctx.measureText(label).width);
    }
    const rows = Math.min(labels.length, Math.max(1, Math.floor((ph - 4) / 13)));
    if (rows > 0 && labels.length) {
      const bx = L + pw - wMax - 20, by = T + 2;
      ctx.fillStyle = 'rgba(20,27,36,0.82)';
      ctx.fillRect(bx - 4, by - 2, wMax + 22, rows * 13 + 3);
      for (let r = 0; r < rows; r++) {
        const [color, label] = labels[r];
        ctx.fillStyle = color;
        ctx.fillRect(bx, by + r * 13 + 5, 9, 3);
        ctx.fillStyle = '#b4c2d2';
        ctx.fillText(label, bx + 13, by + r * 13 + 1);
      }
    }
    if (this.series.size === 0 && opts.empty) {
      ctx.fillStyle = '#6b7a8c';
      ctx.textAlign = 'center';
      ctx.textBaseline = 'middle';
      ctx.fillText(opts.empty, L + pw / 2, T + ph / 2);
    }
  }
}

function fmt(v, opts) {
  if (opts.log) return v >= 1 ? v.toFixed(0) : v.toExponential(0);
  const a = Math.abs(v);
  return a >= 100 ? v.toFixed(0) : v.toFixed(opts.digits);
}

function niceTicks(lo, hi, n) {
  const span = hi - lo;
  const step0 = span / n;
  const mag = 10 ** Math.floor(Math.log10(step0));
  const norm = step0 / mag;
  const step = (norm < 1.5 ? 1 : norm < 3 ? 2 : norm < 7 ? 5 : 10) * mag;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-12; v += step) out.push(Math.abs(v) < step * 1e-6 ? 0 : v);
  return out;
}

function logTicks(lo, hi) {
  const out = [];
  for (let e = Math.round(Math.log10(lo)); e <= Math.round(Math.log10(hi)); e++) out.push(10 ** e);
  return out;
}
