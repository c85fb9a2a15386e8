// Why the robot lags the operator (docs/protocol.md, state `skeleton.lag`): for every retargeted
// point more than 2 cm behind its target with a limiting constraint, one line naming it — a joint
// at its limit, a joint's velocity bound, or a collision pair. Placed under the skeleton status.

const POINTS = ['left_elbow', 'left_wrist', 'right_elbow', 'right_wrist'];
const SHOW = 0.02; // [m]

function describe(limit) {
  if (limit.kind === 'joint_limit') return `${limit.joint} at its ${limit.side} limit`;
  if (limit.kind === 'velocity') return `${limit.joint} at its velocity bound`;
  return `collision ${limit.pair}`;
}

export class SkeletonLag {
  /** anchor: the element after which the lines go. */
  constructor(anchor) {
    this.el = document.createElement('div');
    this.el.id = 'skeleton-lag';
    this.el.className = 'small';
    if (anchor) anchor.after(this.el);
    this.text = '';
  }

  onState(s) {
    const lag = s.skeleton && s.skeleton.lag;
    const lines = [];
    if (lag) {
      for (const p of POINTS) {
        const l = lag[p];
        if (l && l.limit && l.distance > SHOW) lines.push(`${p.replace('_', ' ')} ${(l.distance * 100).toFixed(0)} cm behind: ${describe(l.limit)}`);
      }
    }
    const text = lines.join('\n');
    if (text === this.text) return;
    this.text = text;
    this.el.replaceChildren(...lines.map((t) => { const d = document.createElement('div'); d.textContent = t; return d; }));
  }
}
