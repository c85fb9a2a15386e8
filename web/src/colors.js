// Distance colouring shared by the 3-D view, the collision matrix and the plots.
// d <= d_s: red (inside the security distance), d_s < d < d_i: amber fading to green as the pair
// leaves the influence distance, d >= d_i: green (the constraint does not act).

export const RED = [0.94, 0.27, 0.27];
export const AMBER = [0.98, 0.68, 0.16];
export const GREEN = [0.2, 0.78, 0.45];
export const NEUTRAL = [0.55, 0.68, 0.86];

/** 0 at/inside d_s, 1 at/after d_i. */
export function closeness(d, ds, di) {
  if (!(di > ds)) return d <= ds ? 0 : 1;
  return Math.min(1, Math.max(0, (d - ds) / (di - ds)));
}

/** Writes the RGB colour of distance d into out[o..o+2]; returns the band 0 red, 1 amber, 2 green. */
export function distanceColor(d, ds, di, out, o = 0) {
  if (d <= ds) {
    out[o] = RED[0]; out[o + 1] = RED[1]; out[o + 2] = RED[2];
    return 0;
  }
  if (d >= di) {
    out[o] = GREEN[0]; out[o + 1] = GREEN[1]; out[o + 2] = GREEN[2];
    return 2;
  }
  const t = closeness(d, ds, di);
  // amber near d_s, blending into green towards d_i (the first 60 % stays amber-ish)
  const u = Math.max(0, (t - 0.35) / 0.65);
  out[o] = AMBER[0] + (GREEN[0] - AMBER[0]) * u;
  out[o + 1] = AMBER[1] + (GREEN[1] - AMBER[1]) * u;
  out[o + 2] = AMBER[2] + (GREEN[2] - AMBER[2]) * u;
  return 1;
}

const tmp = [0, 0, 0];
export function distanceCss(d, ds, di, alpha = 1) {
  distanceColor(d, ds, di, tmp);
  return `rgba(${(tmp[0] * 255) | 0},${(tmp[1] * 255) | 0},${(tmp[2] * 255) | 0},${alpha})`;
}

export const SERIES = ['#5eb1ff', '#ff8a5e', '#c792ea', '#7fdbca', '#f7d774', '#ff6b9a', '#9ccc65', '#4dd0e1',
  '#ffab40', '#b39ddb', '#80cbc4', '#e6ee9c'];
