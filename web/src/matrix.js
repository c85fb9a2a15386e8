// The collision matrix: capsules as rows, capsules (lower triangle) and object slots as columns;
// each cell a pair of /api/model coloured by its distance in the latest state frame.

import { distanceCss } from './colors.js';
import { pairLabel, cm } from './names.js';

const OBJECT_LABEL_MAX = 'empty slot 00'; // the longest object column label drawn (longer names are cut with …)

export class MatrixView extends EventTarget {
  constructor(canvas) {
    super();
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.model = null;
    this.dist = new Float32Array(0); // per pair index: distance in the latest frame, NaN = culled
    this.active = new Uint8Array(0);
    this.selected = -1;
    this.hover = -1;
    this.plotted = new Set();
    this.labelRects = []; // {kind, text, x, y, w, h} of the labels drawn (test hook)
    this.objects = [];
    this.dirty = true;
    canvas.addEventListener('click', (e) => {
      const i = this.pairAt(e);
      if (i < 0) return;
      this.dispatchEvent(new CustomEvent(e.shiftKey ? 'toggle' : 'select', { detail: i }));
    });
    canvas.addEventListener('pointermove', (e) => {
      const i = this.pairAt(e);
      if (i !== this.hover) { this.hover = i; this.dirty = true; }
      const p = i >= 0 ? this.model.pairs[this.pos.get(i)] : null;
      const d = i >= 0 ? this.dist[i] : NaN;
      canvas.title = p ? `${pairLabel(p, this.objects)}: ${Number.isFinite(d) ? 'd = ' + cm(d) : 'd not computed (culled: bounding spheres far apart)'}` +
        `${p.enabled ? '' : ' — disabled'}\nd_s ${cm(p.d_s)} · d_i ${cm(p.d_i)} · ε ${p.epsilon} m/s` : '';
    });
    canvas.addEventListener('pointerleave', () => { this.hover = -1; this.dirty = true; });
    // The side panel's width follows the window's: so does the cell size.
    new ResizeObserver(() => {
      const w = canvas.parentElement.clientWidth;
      if (this.model && w !== this.wrapW) { this.wrapW = w; this.layout(); this.dirty = true; }
    }).observe(canvas.parentElement);
  }

  setModel(model) {
    this.model = model;
    const n = model.capsules.length, k = model.object_capacity || 0;
    this.names = model.capsules.map((c) => c.name);
    this.cols = n + k;
    this.cell = new Map(); // "r,c" -> pair index
    this.cellOf = new Map(); // pair index -> [r, c]
    this.pos = new Map(); // pair index -> position in model.pairs
    const idx = new Map(this.names.map((x, i) => [x, i]));
    model.pairs.forEach((p, j) => {
      this.pos.set(p.index, j);
      let r = idx.get(p.a), c;
      if (p.b == null) c = n + (p.object_slot ?? 0);
      else {
        c = idx.get(p.b);
        if (c > r) [r, c] = [c, r];
      }
      if (r === undefined || c === undefined) return;
      this.cell.set(`${r},${c}`, p.index);
      this.cellOf.set(p.index, [r, c]);
    });
    const maxIndex = model.pairs.reduce((m, p) => Math.max(m, p.index), -1) + 1;
    if (this.dist.length !== maxIndex) {
      this.dist = new Float32Array(maxIndex);
      this.active = new Uint8Array(maxIndex);
    }
    this.dist.fill(NaN);
    this.layout();
    this.dirty = true;
  }

  /** Cell size from the panel's width; column labels stand upright (one cell wide each, so they
   *  cannot overlap) in a font no taller than a cell, and the label margins fit the longest label. */
  layout() {
    const wrapW = this.canvas.parentElement.clientWidth || 350;
    const ctx = this.ctx;
    const rowFont = 11;
    ctx.font = `${rowFont}px system-ui, sans-serif`;
    this.labelW = Math.ceil(Math.max(...this.names.map((x) => ctx.measureText(short(x)).width), 20)) + 8;
    this.cs = Math.max(8, Math.min(16, Math.floor((wrapW - this.labelW - 4) / Math.max(1, this.cols))));
    this.font = Math.min(11, this.cs - 1);
    ctx.font = `${this.font}px system-ui, sans-serif`;
    this.colTextMax = Math.ceil(Math.max(ctx.measureText(OBJECT_LABEL_MAX).width, ...this.names.map((x) => ctx.measureText(short(x)).width)));
    this.labelH = this.colTextMax + 8;
    this.rowFont = Math.min(rowFont, this.cs);
    const w = this.labelW + this.cols * this.cs + 2, h = this.labelH + this.names.length * this.cs + 2;
    const dpr = Math.min(window.devicePixelRatio || 1, 2);
    this.canvas.width = Math.round(w * dpr);
    this.canvas.height = Math.round(h * dpr);
    this.canvas.style.width = `${w}px`;
    this.canvas.style.height = `${h}px`;
    this.dpr = dpr;
  }

  /** A pair's cell centre (test hook): in CSS px from the canvas's top left, and in page coordinates. */
  cellScreen(i) {
    const rc = this.cellOf?.get(i);
    if (!rc) return null;
    const r = this.canvas.getBoundingClientRect();
    const ox = this.labelW + (rc[1] + 0.5) * this.cs, oy = this.labelH + (rc[0] + 0.5) * this.cs;
    return { x: r.left + ox, y: r.top + oy, offsetX: ox, offsetY: oy };
  }

  update(s) {
    if (!this.model) return;
    this.dist.fill(NaN);
    this.active.fill(0);
    for (const p of s.pairs || []) {
      if (p.i < this.dist.length) { this.dist[p.i] = p.d; this.active[p.i] = p.active ? 1 : 0; }
    }
    // Object names by slot (the column of an object pair is its slot).
    this.objects = s.objects || [];
    const names = this.objectNames || (this.objectNames = []);
    names.length = 0;
    for (const o of s.objects || []) if (o.slot != null) names[o.slot] = o.name;
    this.dirty = true;
  }

  pairAt(e) {
    if (!this.model) return -1;
    const r = this.canvas.getBoundingClientRect();
    const x = e.clientX - r.left - this.labelW, y = e.clientY - r.top - this.labelH;
    if (x < 0 || y < 0) return -1;
    const row = Math.floor(y / this.cs), col = Math.floor(x / this.cs);
    return this.cell.get(`${row},${col}`) ?? -1;
  }

  draw() {
    if (!this.dirty || !this.model) return;
    this.dirty = false;
    const { ctx, cs, labelW, labelH } = this;
    const n = this.names.length;
    ctx.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    ctx.clearRect(0, 0, this.canvas.width, this.canvas.height);
    ctx.font = `${this.rowFont}px system-ui, sans-serif`;
    ctx.fillStyle = '#8194a9';
    ctx.textAlign = 'right';
    ctx.textBaseline = 'middle';
    const hoverCell = this.hover >= 0 ? this.cellOf.get(this.hover) : null;
    const rects = this.labelRects;
    rects.length = 0;
    for (let r = 0; r < n; r++) {
      ctx.fillStyle = hoverCell && hoverCell[0] === r ? '#d7e0ea' : '#8194a9';
      const text = short(this.names[r]), w = ctx.measureText(text).width, y = labelH + r * cs + cs / 2;
      ctx.fillText(text, labelW - 4, y);
      rects.push({ kind: 'row', text, x: labelW - 4 - w, y: y - this.rowFont / 2, w, h: this.rowFont });
    }
    ctx.font = `${this.font}px system-ui, sans-serif`;
    for (let c = 0; c < this.cols; c++) {
      const x = labelW + c * cs + cs / 2, y = labelH - 4;
      ctx.save();
      ctx.translate(x, y);
      ctx.rotate(-Math.PI / 2);
      ctx.textAlign = 'left';
      ctx.textBaseline = 'middle';
      ctx.fillStyle = hoverCell && hoverCell[1] === c ? '#d7e0ea' : c >= n ? '#b58cff' : '#8194a9';
      const text = fitText(ctx, c < n ? short(this.names[c]) : (this.objectNames?.[c - n] ?? `empty slot ${c - n}`), this.colTextMax);
      ctx.fillText(text, 0, 0);
      ctx.restore();
      const w = ctx.measureText(text).width;
      rects.push({ kind: 'column', text, x: x - this.font / 2, y: y - w, w: this.font, h: w });
    }
    // object column separator
    ctx.strokeStyle = '#3a4d63';
    ctx.beginPath();
    ctx.moveTo(labelW + n * cs + 0.5, labelH);
    ctx.lineTo(labelW + n * cs + 0.5, labelH + n * cs);
    ctx.stroke();
    for (const p of this.model.pairs) {
      const rc = this.cellOf.get(p.index);
      if (!rc) continue;
      const x = labelW + rc[1] * cs, y = labelH + rc[0] * cs;
      const d = this.dist[p.index];
      if (!p.enabled) {
        ctx.fillStyle = '#1c2430';
        ctx.fillRect(x + 1, y + 1, cs - 2, cs - 2);
        ctx.strokeStyle = '#4a5566';
        ctx.beginPath();
        ctx.moveTo(x + 2, y + cs - 2);
        ctx.lineTo(x + cs - 2, y + 2);
        ctx.stroke();
      } else if (p.b == null && !this.objectNames?.[rc[1] - n]) {
        ctx.strokeStyle = '#263243'; // empty object slot
        ctx.strokeRect(x + 1.5, y + 1.5, cs - 3, cs - 3);
      } else {
        ctx.fillStyle = Number.isFinite(d) ? distanceCss(d, p.d_s, p.d_i, d >= p.d_i ? 0.55 : 1) : '#2a3544';
        ctx.fillRect(x + 1, y + 1, cs - 2, cs - 2);
        if (this.active[p.index]) {
          ctx.strokeStyle = '#fff';
          ctx.strokeRect(x + 1.5, y + 1.5, cs - 3, cs - 3);
        }
      }
      if (this.plotted.has(p.index)) {
        ctx.fillStyle = '#0b1016';
        ctx.beginPath();
        ctx.arc(x + cs / 2, y + cs / 2, Math.max(1.5, cs / 6), 0, Math.PI * 2);
        ctx.fill();
      }
      if (p.index === this.selected || p.index === this.hover) {
        ctx.strokeStyle = p.index === this.selected ? '#5eb1ff' : '#d7e0ea';
        ctx.lineWidth = 1.5;
        ctx.strokeRect(x + 0.5, y + 0.5, cs - 1, cs - 1);
        ctx.lineWidth = 1;
      }
    }
  }
}

/** text, cut with … to at most maxW pixels in the context's font. */
function fitText(ctx, text, maxW) {
  if (ctx.measureText(text).width <= maxW) return text;
  let t = text;
  while (t.length > 1 && ctx.measureText(t + '…').width > maxW) t = t.slice(0, -1);
  return t + '…';
}

function short(name) {
  return name.length > 13 ? name.slice(0, 12) + '…' : name;
}
