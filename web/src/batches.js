// Batched drawing for the 3-D view: every capsule-like shape (robot capsules, spheres and capsules of
// objects, target and current-position balls) in one instanced draw, boxes in another, and every
// line (closest-point lines, capsule centre lines, link frames, world axes, dashed target lines) in
// one LineSegments buffer. Without a GPU (SwiftShader) each draw call, each triangle and each
// shaded pixel costs CPU time in the GPU process; measured in docs/dashboard.md (Performance).

import * as THREE from 'three';

// Per-vertex (Gouraud) Lambert shading, fog and the sRGB encoding in the vertex shader, so the
// fragment shader only writes an interpolated colour: a software rasteriser runs it per covered
// pixel of every translucent layer. Capsules are stretched here: the vertices of the unit capsule's
// upper half (side = +1) move up by iHalf, those of the lower half down (boxes: side = 0).
const VERTEX = /* glsl */ `
attribute vec4 iColor;
attribute float iHalf;
attribute float side;
uniform vec3 skyColor;
uniform vec3 groundColor;
uniform vec3 sunColor;
uniform vec3 sunDir;
uniform vec3 fogColor;
uniform float fogNear;
uniform float fogFar;
varying vec4 vColor;
void main() {
  vec3 p = position;
  p.y += side * iHalf;
  mat4 m = modelMatrix * instanceMatrix;
  vec4 mv = viewMatrix * m * vec4(p, 1.0);
  gl_Position = projectionMatrix * mv;
  vec3 n = normalize(mat3(m) * normal);
  vec3 light = mix(groundColor, skyColor, 0.5 + 0.5 * n.z) + sunColor * max(dot(n, sunDir), 0.0);
  vec3 c = mix(iColor.rgb * light, fogColor, smoothstep(fogNear, fogFar, -mv.z));
  c = clamp(c, 0.0, 1.0);
  c = mix(c * 12.92, 1.055 * pow(c, vec3(0.41666)) - 0.055, step(0.0031308, c));
  vColor = vec4(c, iColor.a);
}`;
const FRAGMENT = /* glsl */ `
varying vec4 vColor;
void main() { gl_FragColor = vColor; }`;

// Lines and points: RGBA per vertex (linear RGB), sRGB-encoded per vertex (a segment has one
// colour, so this is exact), no fog; the fragment shader writes the colour.
const LINE_VERTEX = /* glsl */ `
attribute vec4 color;
uniform float pointSize;
uniform float opacity;
varying vec4 vColor;
void main() {
  gl_Position = projectionMatrix * modelViewMatrix * vec4(position, 1.0);
  gl_PointSize = pointSize;
  vec3 c = clamp(color.rgb, 0.0, 1.0);
  vColor = vec4(mix(c * 12.92, 1.055 * pow(c, vec3(0.41666)) - 0.055, step(0.0031308, c)), color.a * opacity);
}`;

/** Material of the line batch, the floor grid and the witness points (`pointSize` in pixels of the
 *  drawing buffer: scale it with the pixel ratio). */
export function lineMaterial({ depthTest = false, depthWrite = false, opacity = 1, pointSize = 1 } = {}) {
  return new THREE.ShaderMaterial({
    vertexShader: LINE_VERTEX,
    fragmentShader: FRAGMENT,
    transparent: true,
    depthTest,
    depthWrite,
    uniforms: { opacity: { value: opacity }, pointSize: { value: pointSize } },
  });
}

/** The floor grid in the xy plane: `divisions` cells of size/divisions, the centre lines in
 *  `center`, the others in `color` (hex sRGB), drawn with lineMaterial under everything. */
export function floorGrid(size, divisions, center, color, opacity) {
  const c1 = new THREE.Color(center), c2 = new THREE.Color(color);
  const pos = [], col = [];
  const half = size / 2, step = size / divisions;
  for (let i = 0; i <= divisions; i++) {
    const k = -half + i * step, c = 2 * i === divisions ? c1 : c2;
    pos.push(-half, k, 0, half, k, 0, k, -half, 0, k, half, 0);
    for (let v = 0; v < 4; v++) col.push(c.r, c.g, c.b, 1);
  }
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.Float32BufferAttribute(pos, 3));
  g.setAttribute('color', new THREE.Float32BufferAttribute(col, 4));
  const grid = new THREE.LineSegments(g, lineMaterial({ depthTest: true, opacity }));
  grid.frustumCulled = false;
  return grid;
}

/** The shared material of the solid batches: translucent, lit per vertex. `lights`: hemisphere
 *  sky/ground colours and a sun (colour, direction towards it); `fog`: THREE.Fog (linear). */
export function solidMaterial({ sky, ground, sun, sunDir, fog }) {
  // Three's Lambert divides the irradiance by π; so does this, to look the same.
  const k = 1 / Math.PI;
  return new THREE.ShaderMaterial({
    vertexShader: VERTEX,
    fragmentShader: FRAGMENT,
    transparent: true,
    depthWrite: false,
    uniforms: {
      skyColor: { value: new THREE.Color(sky[0]).multiplyScalar(sky[1] * k) },
      groundColor: { value: new THREE.Color(ground[0]).multiplyScalar(ground[1] * k) },
      sunColor: { value: new THREE.Color(sun[0]).multiplyScalar(sun[1] * k) },
      sunDir: { value: new THREE.Vector3(...sunDir).normalize() },
      fogColor: { value: fog.color.clone() },
      fogNear: { value: fog.near },
      fogFar: { value: fog.far },
    },
  });
}

/** Unit capsule along y (radius 1, no cylinder length: the shader stretches it by iHalf) with
 *  `radial` sides and `rings` latitude steps per half-sphere; attribute `side` ±1 per half. */
export function unitCapsuleGeometry(radial = 10, rings = 3) {
  const pos = [], nrm = [], side = [], idx = [];
  const ring = [];
  for (const s of [1, -1]) {
    const rows = [];
    for (let j = 0; j <= rings; j++) {
      const phi = (j / rings) * Math.PI / 2, y = Math.sin(phi) * s, r = Math.cos(phi);
      const row = [];
      const count = j === rings ? 1 : radial;
      for (let i = 0; i < count; i++) {
        const th = (i / radial) * Math.PI * 2;
        const x = r * Math.cos(th), z = r * Math.sin(th);
        row.push(pos.length / 3);
        pos.push(x, y, z); nrm.push(x, y, z); side.push(s);
      }
      rows.push(row);
    }
    ring.push(rows);
  }
  const tri = (a, b, c) => {
    // outward winding (counter-clockwise seen from outside): flip when the face normal points in
    const v = (k) => new THREE.Vector3(pos[3 * k], pos[3 * k + 1], pos[3 * k + 2]);
    const A = v(a), B = v(b), C = v(c);
    const n = B.clone().sub(A).cross(C.clone().sub(A));
    const out = A.add(B).add(C);
    if (n.dot(out) < 0) idx.push(a, c, b); else idx.push(a, b, c);
  };
  for (const rows of ring) {
    for (let j = 0; j < rings; j++) {
      const r0 = rows[j], r1 = rows[j + 1];
      for (let i = 0; i < radial; i++) {
        const i1 = (i + 1) % radial;
        if (r1.length === 1) tri(r0[i], r0[i1], r1[0]);
        else { tri(r0[i], r0[i1], r1[i1]); tri(r0[i], r1[i1], r1[i]); }
      }
    }
  }
  // the band between the two equators (the cylinder, once stretched): its normals are horizontal
  const top = ring[0][0], bot = ring[1][0];
  for (let i = 0; i < radial; i++) {
    const i1 = (i + 1) % radial;
    // winding by the horizontal normal (the equators coincide before stretching)
    const a = top[i], b = top[i1], c = bot[i1], d = bot[i];
    const th = ((i + 0.5) / radial) * Math.PI * 2;
    const out = new THREE.Vector3(Math.cos(th), 0, Math.sin(th));
    const A = new THREE.Vector3(pos[3 * a], 1, pos[3 * a + 2]), B = new THREE.Vector3(pos[3 * b], 1, pos[3 * b + 2]);
    const C = new THREE.Vector3(pos[3 * c], -1, pos[3 * c + 2]);
    const n = B.clone().sub(A).cross(C.clone().sub(A));
    if (n.dot(out) < 0) idx.push(a, c, b, a, d, c); else idx.push(a, b, c, a, c, d);
  }
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.Float32BufferAttribute(pos, 3));
  g.setAttribute('normal', new THREE.Float32BufferAttribute(nrm, 3));
  g.setAttribute('side', new THREE.Float32BufferAttribute(side, 1));
  g.setIndex(idx);
  return g;
}

/** Unit box (edge 1) for the batch: `side` 0 (no stretching). */
export function unitBoxGeometry() {
  const g = new THREE.BoxGeometry(1, 1, 1);
  g.deleteAttribute('uv');
  g.setAttribute('side', new THREE.Float32BufferAttribute(new Float32Array(g.attributes.position.count), 1));
  return g;
}

/** A fixed pool of instances of one geometry with the solid material: per instance a matrix
 *  (position, orientation, scale), an RGBA colour (linear RGB) and a half length (capsules). Fill
 *  it from 0 every update (`begin`, `add`..., `end`): only the used range is uploaded. */
export class SolidBatch {
  constructor(geometry, material, capacity) {
    // the geometry is the caller's template; the batch's copy gets the instance attributes
    const g = new THREE.BufferGeometry();
    g.setIndex(geometry.index);
    for (const name of ['position', 'normal', 'side']) g.setAttribute(name, geometry.attributes[name]);
    this.color = new THREE.InstancedBufferAttribute(new Float32Array(capacity * 4), 4).setUsage(THREE.DynamicDrawUsage);
    this.half = new THREE.InstancedBufferAttribute(new Float32Array(capacity), 1).setUsage(THREE.DynamicDrawUsage);
    g.setAttribute('iColor', this.color);
    g.setAttribute('iHalf', this.half);
    this.mesh = new THREE.InstancedMesh(g, material, capacity);
    this.mesh.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
    this.mesh.frustumCulled = false;
    this.mesh.count = 0;
    this.capacity = capacity;
    this.n = 0;
    this.m = new THREE.Matrix4();
    this.s = new THREE.Vector3();
  }

  begin() { this.n = 0; }

  /** Appends an instance: position p, quaternion q, scale (sx, sy, sz), half length (in units of
   *  sy), colour rgb (linear) and alpha. Returns its index, or -1 when the pool is full. */
  add(p, q, sx, sy, sz, half, r, g, b, a) {
    const i = this.n;
    if (i >= this.capacity) return -1;
    this.m.compose(p, q, this.s.set(sx, sy, sz));
    this.mesh.setMatrixAt(i, this.m);
    this.half.array[i] = half;
    const c = this.color.array;
    c[4 * i] = r; c[4 * i + 1] = g; c[4 * i + 2] = b; c[4 * i + 3] = a;
    this.n++;
    return i;
  }

  end() {
    const n = this.n;
    this.mesh.count = n;
    this.mesh.visible = n > 0;
    mark(this.mesh.instanceMatrix, n * 16);
    mark(this.color, n * 4);
    mark(this.half, n);
  }

  /** RGBA of instance i (for tests). */
  colorAt(i) { return Array.from(this.color.array.subarray(4 * i, 4 * i + 4)); }

  dispose() {
    this.mesh.geometry.dispose();
    this.mesh.dispose();
  }
}

/** A fixed pool of coloured line segments (RGBA per vertex, linear RGB) drawn in one call, over
 *  everything (no depth test). Fill it from 0 every update: `begin`, `add`..., `end`. */
export class LineBatch {
  constructor(capacity) {
    const g = new THREE.BufferGeometry();
    this.pos = new THREE.BufferAttribute(new Float32Array(capacity * 6), 3).setUsage(THREE.DynamicDrawUsage);
    this.col = new THREE.BufferAttribute(new Float32Array(capacity * 8), 4).setUsage(THREE.DynamicDrawUsage);
    g.setAttribute('position', this.pos);
    g.setAttribute('color', this.col);
    g.setDrawRange(0, 0);
    this.lines = new THREE.LineSegments(g, lineMaterial());
    this.lines.frustumCulled = false;
    this.capacity = capacity;
    this.n = 0;
  }

  begin() { this.n = 0; }

  /** Appends the segment a→b (a, b: arrays or array-likes at offsets ao, bo). */
  add(a, ao, b, bo, r, g, bl, al) {
    const k = this.n;
    if (k >= this.capacity) return -1;
    const p = this.pos.array, o = 6 * k;
    p[o] = a[ao]; p[o + 1] = a[ao + 1]; p[o + 2] = a[ao + 2];
    p[o + 3] = b[bo]; p[o + 4] = b[bo + 1]; p[o + 5] = b[bo + 2];
    const c = this.col.array, q = 8 * k;
    c[q] = c[q + 4] = r; c[q + 1] = c[q + 5] = g; c[q + 2] = c[q + 6] = bl; c[q + 3] = c[q + 7] = al;
    this.n++;
    return k;
  }

  end() {
    const n = this.n;
    this.lines.geometry.setDrawRange(0, 2 * n);
    this.lines.visible = n > 0;
    mark(this.pos, n * 6);
    mark(this.col, n * 8);
  }

  dispose() {
    this.lines.geometry.dispose();
    this.lines.material.dispose();
  }
}

function mark(attr, count) {
  if (count <= 0) return; // (an empty range would upload the whole pool)
  attr.clearUpdateRanges();
  attr.addUpdateRange(0, count);
  attr.needsUpdate = true;
}
