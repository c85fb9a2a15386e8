// Forward kinematics of the model document's links (their "kinematics" field, docs/protocol.md):
// link poses of any configuration, as the server computes them — for the commanded robot (ghost),
// whose poses the state frames do not carry. No three.js, no allocation per call.

/** Pose arrays [x, y, z, qx, qy, qz, qw] of every link (the order of model.links) for q, written
 *  into `out` (an array of 7-element arrays, reused). The root link is the world frame. Returns
 *  false when the model has no kinematics (an older server). */
export function linkPoses(model, q, out) {
  const links = model.links;
  const index = model._linkIndex || (model._linkIndex = new Map(links.map((l, i) => [l.name, i])));
  for (let i = 0; i < links.length; i++) {
    const l = links[i], o = out[i] || (out[i] = new Float64Array(7));
    const k = l.kinematics;
    if (k === undefined) return false;
    if (!k) { o.fill(0); o[6] = 1; continue; }
    const p = out[index.get(l.parent)];
    // parent pose ∘ joint origin
    compose(p, k.origin, o);
    const value = k.q == null ? 0 : k.multiplier * q[k.q] + k.offset;
    if (k.type === 'prismatic') {
      const t = rotate(o, k.axis[0] * value, k.axis[1] * value, k.axis[2] * value);
      o[0] += t[0]; o[1] += t[1]; o[2] += t[2];
    } else if (k.type === 'revolute' || k.type === 'continuous') {
      const h = value / 2, s = Math.sin(h);
      ROT[3] = k.axis[0] * s; ROT[4] = k.axis[1] * s; ROT[5] = k.axis[2] * s; ROT[6] = Math.cos(h);
      compose(o, ROT, o);
    }
  }
  return true;
}

const ROT = new Float64Array(7), TMP = new Float64Array(7), V = new Float64Array(3);

/** a ∘ b for poses [x, y, z, qx, qy, qz, qw] (b may be out; a may be out). */
function compose(a, b, out) {
  const ax = a[3], ay = a[4], az = a[5], aw = a[6];
  const bx = b[3], by = b[4], bz = b[5], bw = b[6];
  const t = rotate(a, b[0], b[1], b[2]);
  TMP[0] = a[0] + t[0]; TMP[1] = a[1] + t[1]; TMP[2] = a[2] + t[2];
  TMP[3] = aw * bx + ax * bw + ay * bz - az * by;
  TMP[4] = aw * by - ax * bz + ay * bw + az * bx;
  TMP[5] = aw * bz + ax * by - ay * bx + az * bw;
  TMP[6] = aw * bw - ax * bx - ay * by - az * bz;
  for (let i = 0; i < 7; i++) out[i] = TMP[i];
}

/** The rotation of pose a applied to (x, y, z). */
function rotate(a, x, y, z) {
  const qx = a[3], qy = a[4], qz = a[5], qw = a[6];
  // v + 2 w (u × v) + 2 u × (u × v)
  const cx = qy * z - qz * y, cy = qz * x - qx * z, cz = qx * y - qy * x;
  V[0] = x + 2 * (qw * cx + qy * cz - qz * cy);
  V[1] = y + 2 * (qw * cy + qz * cx - qx * cz);
  V[2] = z + 2 * (qw * cz + qx * cy - qy * cx);
  return V;
}
