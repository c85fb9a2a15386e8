// Distance colouring shared by the 3-D view, the collision matrix and the plots.
// d <= d_s: red (inside the security distance), d_s < d < d_i: yellow fading to blue as the pair
// leaves the influence distance, d >= d_i: blue (the constraint does not act).
// Red, yellow and blue stay apart for deuteranopes and protanopes (red/amber/green did not: the
// browser test simulates deuteranopia and checks the bands' separation).

export const BAND_HEX = ['#e8402e', '#f5d63d', '#4b9fe6']; // near, acting, far (also in styles.css)
const rgb01 = (h) => [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16) / 255);
export const NEAR = rgb01(BAND_HEX[0]);
export const ACTING = rgb01(BAND_HEX[1]);
export const FAR = rgb01(BAND_HEX[2]);
export const NEUTRAL = [0.55, 0.68, 0.86];

/** 0 at/inside d_s, 1 at/after d_i. */
export function closeness(d, ds, di) {
  if (!(di > ds)) return d <= ds ? 0 : 1;
  return Math.min(1, Math.max(0, (d - ds) / (di - ds)));
}

/** Writes the RGB colour of distance d into out[o..o+2]; returns the band: 0 near, 1 acting, 2 far. */
export function distanceColor(d, ds, di, out, o = 0) {
  if (d <= ds) {
    out[o] = NEAR[0]; out[o + 1] = NEAR[1]; out[o + 2] = NEAR[2];
    return 0;
  }
  if (d >= di) {
    out[o] = FAR[0]; out[o + 1] = FAR[1]; out[o + 2] = FAR[2];
    return 2;
  }
  const t = closeness(d, ds, di);
  // yellow near d_s, blending into the far colour towards d_i (the first 35 % stays yellow)
  const u = Math.max(0, (t - 0.35) / 0.65);
  out[o] = ACTING[0] + (FAR[0] - ACTING[0]) * u;
  out[o + 1] = ACTING[1] + (FAR[1] - ACTING[1]) * u;
  out[o + 2] = ACTING[2] + (FAR[2] - ACTING[2]) * u;
  return 1;
}

const tmp = [0, 0, 0];
export function distanceCss(d, ds, di, alpha = 1) {
  distanceColor(d, ds, di, tmp);
  return `rgba(${(tmp[0] * 255) | 0},${(tmp[1] * 255) | 0},${(tmp[2] * 255) | 0},${alpha})`;
}

export const SERIES = ['#5eb1ff', '#ff8a5e', '#c792ea', '#7fdbca', '#f7d774', '#ff6b9a', '#9ccc65', '#4dd0e1',
  '#ffab40', '#b39ddb', '#80cbc4', '#e6ee9c'];
