// What the panels call things: one spelling everywhere (3-D tooltip, matrix, pair editor, plots,
// stack cards, status line), and the units of the numbers they show.

/** A pair as the user knows it: the model's "a|b", with the object's current name for an object
 *  pair ("arm_right_5|ball", not "arm_right_5|object:0"). `objects`: the state frame's list. */
export function pairLabel(mp, objects) {
  if (!mp) return '';
  if (mp.b != null) return mp.name;
  const o = objects?.find((x) => x.slot === mp.object_slot);
  return `${mp.a}|${o ? o.name : `empty object slot ${mp.object_slot ?? 0}`}`;
}

/** A distance [m] shown in cm with its symbol. */
export const cm = (d, digits = 1) => `${(d * 100).toFixed(digits)} cm`;

/** The unit of a task's error norm, by task type (position-like: m; angles: rad). The collision
 *  task's "error" is its closest pair's margin d − d_s [m], the joint-limit task's its largest
 *  limit violation [rad]. */
export function errorUnit(type) {
  switch (type) {
    case 'position': case 'multi_point': case 'collision': return 'm';
    case 'orientation': case 'gaze': case 'posture': case 'joint_limits': return 'rad';
    case 'pose': return '(m, rad)';
    default: return '';
  }
}

/** Wall-clock time of day, 24 h, HH:MM:SS: the one time format of the events list. */
export function clock(date = new Date()) {
  const p = (n) => String(n).padStart(2, '0');
  return `${p(date.getHours())}:${p(date.getMinutes())}:${p(date.getSeconds())}`;
}
