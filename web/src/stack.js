// The stack panel: one card per priority level with its tasks, their error (bar on a log scale),
// gain/damping fields and push/pop/move/remove controls that map onto the protocol's stack
// commands (push_task, insert_task, pop_task, move_task, remove_task, update_task).

import { escapeHtml } from './scene.js';
import { cm, errorUnit, pairLabel } from './names.js';

const INEQUALITY = new Set(['joint_limits', 'collision']);

export class StackPanel {
  constructor(root, app) {
    this.root = root;
    this.app = app;
    this.rows = new Map(); // task name -> {err, bar, active}
    this.levelHeads = [];
    this.stack = null;
    root.addEventListener('click', (e) => this.onClick(e));
    root.addEventListener('change', (e) => this.onChange(e));
  }

  setStack(stack) {
    // Every model reload (any stack or pair event) comes here: rebuild only when what is drawn
    // changed, so that the panel neither loses the field being typed in nor jumps.
    const key = JSON.stringify(stack.map((lv) => lv.map((t) => [t.name, t.type, t.link, t.gain, t.damping])));
    this.stack = stack;
    if (key === this.key) return;
    this.key = key;
    this.rows.clear();
    this.levelHeads = [];
    const html = [];
    stack.forEach((level, k) => {
      html.push(`<li class="level" data-level="${k}"><div class="level-head"><b>Level ${k}</b>` +
        `<span class="rows"></span><span class="act"></span></div>`);
      for (const t of level) {
        const n = escapeHtml(t.name);
        const what = t.link ? `${escapeHtml(t.type)} · ${escapeHtml(t.link)}` : escapeHtml(t.type);
        html.push(`<div class="task" data-task="${n}" data-level="${k}">` +
          `<div class="tname" title="${what}">${n}<small>${what}</small></div>` +
          `<div class="tools">` +
          `<label title="K: gain in 1/s, how fast the task closes its error (update_task)">K<input type="number" step="any" min="0" data-param="gain" value="${num(t.gain)}" ${t.gain === undefined ? 'disabled' : ''}></label>` +
          `<label title="λ: damping, no unit: regularises the level near singularities (update_task)">λ<input type="number" step="any" min="0" data-param="damping" value="${num(t.damping)}" ${t.damping === undefined ? 'disabled' : ''}></label>` +
          `<button class="btn" data-act="up" title="Move to a level of its own above">↑</button>` +
          `<button class="btn" data-act="down" title="Move to a level of its own below">↓</button>` +
          `<button class="btn" data-act="share" title="Join the level above (same priority)" ${k === 0 ? 'disabled' : ''}>⇡</button>` +
          `<button class="btn" data-act="remove" title="Remove this task">✕</button>` +
          `</div><div class="bar" title="error norm (log scale)"><i style="transform:scaleX(0)"></i></div><div class="err"></div>` +
          // one line kept for the tasks that list active rows, so that the panels below do not jump
          `<div class="active-list${t.type === 'collision' || t.type === 'joint_limits' ? ' reserved' : ''}"></div></div>`);
      }
      html.push('</li>');
    });
    this.root.innerHTML = html.join('');
    for (const el of this.root.querySelectorAll('.task')) {
      this.rows.set(el.dataset.task, {
        err: el.querySelector('.err'), bar: el.querySelector('.bar i'), active: el.querySelector('.active-list'),
        type: stack[+el.dataset.level].find((t) => t.name === el.dataset.task)?.type,
      });
      this.rows.get(el.dataset.task).unit = errorUnit(this.rows.get(el.dataset.task).type);
    }
    for (const el of this.root.querySelectorAll('.level')) {
      this.levelHeads.push({ rows: el.querySelector('.rows'), act: el.querySelector('.act') });
    }
    // Filled at once (not at the next 4 Hz update): empty rows would be shorter, and everything
    // below the panel (the collision matrix) would move for a moment.
    if (this.app.state) this.update(this.app.state);
  }

  /** Live values from a state frame (called at a few Hz). */
  update(s) {
    if (!this.stack || !s.levels) return;
    s.levels.forEach((lv, k) => {
      const h = this.levelHeads[k];
      if (!h) return;
      h.rows.textContent = `${lv.rows} rows · residual ${fmtErr(lv.residual)} (m/s, rad/s)`;
      // "active" means inequality rows in the active set: only levels with inequality tasks have them.
      const ineq = this.stack[k]?.some((t) => INEQUALITY.has(t.type));
      h.act.textContent = ineq ? (lv.active ? `${lv.active} active` : 'none active') : '';
      h.act.classList.toggle('on', ineq && lv.active > 0);
      for (const t of lv.tasks) {
        const r = this.rows.get(t.name);
        if (!r) continue;
        r.err.textContent = `${r.type === 'collision' ? 'd − d_s' : r.type === 'joint_limits' ? 'over limits' : 'error'} ${fmtErr(t.error)} ${r.unit}`.trim();
        const w = Math.max(0, Math.min(1, (Math.log10(Math.max(t.error, 1e-6)) + 4) / 4.5));
        // scaleX, not width: a width transition is a layout and paint of the panel in every
        // animation frame (most of the time, at 4 Hz updates); a transform is only composited.
        r.bar.style.transform = `scaleX(${w.toFixed(3)})`;
        r.bar.style.background = t.error > 0.05 ? 'var(--amber)' : 'var(--accent)';
        if (r.type === 'collision') {
          const act = [];
          for (const p of s.pairs || []) if (p.active) act.push(p);
          act.sort((a, b) => a.d - b.d);
          const text = act.length
            ? `active: ${act.slice(0, 4).map((p) => `${pairLabel(this.app.pairByIndex?.get(p.i), s.objects) || p.name} ${cm(p.d)}`).join(', ')}${act.length > 4 ? ` and ${act.length - 4} more pairs` : ''}`
            : '';
          r.active.textContent = text;
          r.active.title = text; // the line is one row high (the panels below do not jump): all of it here
        } else if (r.type === 'joint_limits') {
          r.active.textContent = lv.active ? `${lv.active} joint-limit rows active` : '';
        }
      }
    });
  }

  levelOf(name) {
    return this.stack.findIndex((lv) => lv.some((t) => t.name === name));
  }

  onClick(e) {
    const btn = e.target.closest('button[data-act]');
    if (!btn) return;
    const task = btn.closest('.task').dataset.task;
    const k = this.levelOf(task);
    const alone = this.stack[k].length === 1;
    const last = this.stack.length - 1;
    switch (btn.dataset.act) {
      case 'remove':
        this.app.command('remove_task', { name: task });
        break;
      case 'up': // indices count after removal: alone -> swap with the level above; else split above
        if (alone && k === 0) return;
        this.app.command('move_task', { name: task, level: alone ? k - 1 : k, share: false });
        break;
      case 'down':
        if (alone && k === last) return;
        this.app.command('move_task', { name: task, level: k + 1, share: false });
        break;
      case 'share':
        if (k === 0) return;
        this.app.command('move_task', { name: task, level: k - 1, share: true });
        break;
    }
  }

  onChange(e) {
    const input = e.target.closest('input[data-param]');
    if (!input) return;
    const task = input.closest('.task').dataset.task;
    const v = Number(input.value);
    if (!Number.isFinite(v)) return;
    this.app.command('update_task', { name: task, params: { [input.dataset.param]: v } });
  }
}

function num(v) { return v === undefined ? '' : String(v); }
export function fmtErr(e) {
  if (!Number.isFinite(e)) return '–';
  if (e === 0) return '0';
  if (e < 1e-3) return e.toExponential(1);
  return e < 1 ? e.toFixed(4) : e.toFixed(2);
}
